//! Link probe: exports, for every generated module `NAME`, C functions that
//! call its `control` and `region` and run it through `runtime::Controller`
//! (its `Law` from `runtime::impl_control_law!`, as a firmware crate
//! embedding the module would), so that every module and the runtime are
//! linked into a `no_std` static library. Nothing here is meant to be called; it exists to be built.
#![no_std]
// `#[export_name]` is the only lint `unsafe_code` would flag here; there is
// no unsafe block.
#![allow(unsafe_code)]

use runtime::{Controller, Fallback, InputBounds, Source};

/// A panic in a `no_std` library ends here; the no-panic check asserts that
/// nothing reachable from the exports can get here.
#[panic_handler]
fn panic(_: &core::panic::PanicInfo<'_>) -> ! {
    loop {}
}

macro_rules! probe {
    ($name:ident) => {
        /// Exports of one generated module.
        pub mod $name {
            runtime::impl_control_law!(pub mod law = generated::$name);
            use law::{Law, Real, N_U, N_X};

            /// `control(x)` into `u`; false when the law gives no input.
            #[export_name = concat!("probe_", stringify!($name), "_control")]
            pub extern "C" fn control(x: &[Real; N_X], u: &mut [Real; N_U]) -> bool {
                match generated::$name::control(x) {
                    Some(v) => {
                        *u = v;
                        true
                    }
                    None => false,
                }
            }

            /// `region(x)`, or -1.
            #[export_name = concat!("probe_", stringify!($name), "_region")]
            pub extern "C" fn region(x: &[Real; N_X]) -> i64 {
                match generated::$name::region(x) {
                    Some(r) => r as i64,
                    None => -1,
                }
            }

            /// One step of the runtime controller (unbounded inputs, zero
            /// fallback); returns whether the law acted.
            #[export_name = concat!("probe_", stringify!($name), "_step")]
            pub extern "C" fn step(x: &[Real; N_X], u: &mut [Real; N_U]) -> bool {
                let mut c =
                    super::Controller::new(Law, super::InputBounds::unbounded(), super::Fallback::Zero);
                let out = c.step(x);
                *u = out.u;
                out.source == super::Source::Law
            }
        }
    };
}

generated::for_each_module!(probe);

/// The firmware path of a pursuer: tracking error (eq. 9-11), the paper's
/// explicit MPC, feedforward, robot limits, and the DLQR gain (read back
/// from its one-region law) as the saturated linear fallback. Writes
/// (v_p, ω_p) and returns the `Source` that acted as a number.
#[export_name = "probe_unicycle_step"]
pub extern "C" fn unicycle_step(
    target: &[f32; 3],
    target_velocity: &[f32; 2],
    pursuer: &[f32; 3],
    command: &mut [f32; 2],
) -> u8 {
    use runtime::{linear_gain, Pose, UnicycleController, Velocity};
    let pose = |p: &[f32; 3]| Pose {
        x: p[0],
        y: p[1],
        theta: p[2],
    };
    let fallback = match linear_gain(&unicycle_dlqr::law::Law) {
        Some(gain) => Fallback::Linear { gain },
        None => Fallback::Zero,
    };
    let limits =
        |lo: [f32; 2], hi: [f32; 2]| InputBounds::new(lo, hi).unwrap_or(InputBounds::unbounded());
    let mut c = UnicycleController::new(
        unicycle_paper::law::Law,
        limits([-0.3, -1.0], [0.3, 1.0]),
        fallback,
        limits([-0.5, -2.0], [0.5, 2.0]),
    );
    let out = c.step(
        &pose(target),
        &Velocity {
            v: target_velocity[0],
            omega: target_velocity[1],
        },
        &pose(pursuer),
    );
    *command = [out.command.v, out.command.omega];
    out.source as u8
}
