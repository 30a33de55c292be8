//! What every generated module carries from its spec (`U_MIN`, `U_MAX`,
//! `TS`, `A_D`, `B_D`, `GAIN`) is the spec's, as `mpcgen` computes it from
//! `specs/NAME.json` (rounded to the module's `Real`), and the runtime
//! reads the bounds through its trait.

use mpcgen::ir::SpecFacts;
use runtime::ControlLaw;

/// Every generated module, with a `Law` of this crate that implements
/// `ControlLaw`.
mod laws {
    macro_rules! law {
        ($name:ident) => {
            runtime::impl_control_law!(pub mod $name = generated::$name);
        };
    }
    generated::for_each_module!(law);
}

/// Largest relative difference between the DLQR gain read back by probing
/// the law (`runtime::linear_gain`) and the emitted `GAIN`: both are the
/// f32 gain, the read-back divided by an f32 probe step (a few ulp).
const GAIN_READBACK_TOL: f64 = 1e-5;

/// The facts `mpcgen` derives from the module's spec.
fn spec_facts(name: &str) -> SpecFacts {
    let spec = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../specs")
        .join(format!("{name}.json"));
    let problem = mpcgen::pipeline::load_problem(&spec).expect("the spec loads");
    SpecFacts::of(&problem)
}

macro_rules! check_facts {
    ($name:ident) => {{
        use crate::laws::$name as m;
        let name = stringify!($name);
        let f = spec_facts(name);
        for i in 0..m::N_U {
            let (lo, hi) = f.input_bounds(i);
            assert_eq!(m::U_MIN[i], lo as m::Real, "{name}: U_MIN[{i}]");
            assert_eq!(m::U_MAX[i], hi as m::Real, "{name}: U_MAX[{i}]");
        }
        // The trait gives the module's own bounds.
        assert_eq!(
            <m::Law as ControlLaw<{ m::N_X }, { m::N_U }>>::U_MIN,
            m::U_MIN
        );
        assert_eq!(
            <m::Law as ControlLaw<{ m::N_X }, { m::N_U }>>::U_MAX,
            m::U_MAX
        );
        let bounds = runtime::input_bounds::<m::Law, { m::N_X }, { m::N_U }>().expect("ordered");
        assert_eq!((bounds.min(), bounds.max()), (&m::U_MIN, &m::U_MAX));
        // The discretised model, row-major in the facts.
        let (a, b) = (
            f.a_d.as_ref().expect("model"),
            f.b_d.as_ref().expect("model"),
        );
        // The states: N_X, or N_STATES where θ also holds u₋₁ or r.
        let ns = m::A_D.len();
        assert_eq!(a.len(), ns * ns, "{name}: A_D");
        for i in 0..ns {
            for j in 0..ns {
                assert_eq!(m::A_D[i][j], a[i * ns + j] as m::Real, "{name}: A_D");
            }
            for j in 0..m::N_U {
                assert_eq!(m::B_D[i][j], b[i * m::N_U + j] as m::Real, "{name}: B_D");
            }
        }
        name
    }};
}

#[test]
fn modules_carry_their_specs_bounds_and_models() {
    let mut checked = Vec::new();
    macro_rules! each {
        ($name:ident) => {
            checked.push(check_facts!($name));
        };
    }
    generated::for_each_module!(each);
    assert!(!checked.is_empty());
}

#[test]
fn sampling_times_and_the_dlqr_gain_are_the_specs() {
    for (name, ts) in [
        ("coupled_masses", generated::coupled_masses::TS),
        ("unicycle_paper", generated::unicycle_paper::TS),
        ("unicycle_dlqr", generated::unicycle_dlqr::TS),
    ] {
        assert_eq!(spec_facts(name).ts, Some(ts), "{name}: TS");
    }
    // A discrete model has no sampling time (the module has no `TS`).
    assert_eq!(spec_facts("double_integrator").ts, None);

    use laws::unicycle_dlqr as m;
    let k = spec_facts("unicycle_dlqr")
        .gain
        .expect("a DLQR spec has a gain");
    let read_back = runtime::linear_gain(&m::Law).expect("one-region linear law");
    for i in 0..m::N_U {
        for j in 0..m::N_X {
            assert_eq!(m::GAIN[i][j], k[i * m::N_X + j] as f32, "GAIN[{i}][{j}]");
            let (g, r) = (f64::from(m::GAIN[i][j]), f64::from(read_back[i][j]));
            assert!(
                (g - r).abs() <= GAIN_READBACK_TOL * g.abs().max(1.0),
                "GAIN[{i}][{j}] = {g}, read back {r}"
            );
        }
    }
}
