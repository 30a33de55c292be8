//! The control-law trait that every generated module implements.
//!
//! A module that `mpcgen` emits (`INTERFACES.md`) is a set of free items
//! plus a unit struct `Law`; [`impl_control_law!`] turns those items into
//! a [`ControlLaw`] impl, invoked by the crate that embeds the module.

use crate::saturation::{InputBounds, InputBoundsError};
use crate::scalar::Scalar;

/// An explicit control law u = κ(x) over an `NX`-dimensional state with
/// `NU` inputs, defined on a box of states (`X_MIN`..`X_MAX`).
///
/// The dimensions are const parameters of the trait (not associated consts)
/// because arrays sized by associated consts need the unstable
/// `generic_const_exprs`; each type implements it for exactly one `(NX, NU)`.
pub trait ControlLaw<const NX: usize, const NU: usize> {
    /// Scalar type of the law's tables, states and inputs.
    type Real: Scalar;
    /// Number of critical regions of the partition.
    const N_REGIONS: usize;
    /// Longest root-to-leaf path of the point-location tree.
    const DEPTH: usize;
    /// Lower corner of the region box.
    const X_MIN: [Self::Real; NX];
    /// Upper corner of the region box.
    const X_MAX: [Self::Real; NX];
    /// Lower input bounds that [`ControlLaw::control`] never passes (the
    /// spec's `constraints.u_min`, `-∞` where unbounded; the default is
    /// unbounded, for laws written by hand).
    const U_MIN: [Self::Real; NU] = [<Self::Real as Scalar>::NEG_INFINITY; NU];
    /// Upper input bounds that [`ControlLaw::control`] never passes (the
    /// spec's `constraints.u_max`, `∞` where unbounded).
    const U_MAX: [Self::Real; NU] = [<Self::Real as Scalar>::INFINITY; NU];

    /// First optimal input u₀*(x); `None` outside the feasible set, outside
    /// the region box, or when `x` has a non-finite entry.
    fn control(&self, x: &[Self::Real; NX]) -> Option<[Self::Real; NU]>;

    /// Index of the critical region containing `x`, under the same rules.
    fn region(&self, x: &[Self::Real; NX]) -> Option<usize>;
}

/// Implements [`ControlLaw`] for the `Law` of a module that `mpcgen`
/// emitted, from the module's free items (`N_X`, `N_U`, `Real`,
/// `N_REGIONS`, `DEPTH`, `X_MIN`, `X_MAX`, `U_MIN`, `U_MAX`, `control`,
/// `region`). The crate that embeds the module invokes it, in one of two
/// forms:
///
/// * `impl_control_law!(path::to::module)`, for a module of the invoking
///   crate (the emitted `NAME.rs` included with `mod NAME;`): implements
///   the trait for its `Law`.
/// * `impl_control_law!(pub mod name = other_crate::module)`, for a module
///   of another crate (such as this repository's `generated`). A crate may
///   implement a trait of `runtime` only for its own types (the orphan
///   rule), so this form declares, in the invoking crate, a module `name`
///   that re-exports every item of `other_crate::module` except `Law`, and
///   its own unit struct `Law` that implements the trait. The path must
///   resolve from inside the new module (an extern crate, or `crate::…`);
///   attributes before `mod` go on the module.
///
/// ```
/// /// Stand-in for an emitted module: u = −x/2 on |x| ≤ 1.
/// mod half {
///     pub type Real = f32;
///     pub const N_X: usize = 1;
///     pub const N_U: usize = 1;
///     pub const N_REGIONS: usize = 1;
///     pub const DEPTH: usize = 0;
///     pub const X_MIN: [Real; N_X] = [-1.0];
///     pub const X_MAX: [Real; N_X] = [1.0];
///     pub const U_MIN: [Real; N_U] = [Real::NEG_INFINITY];
///     pub const U_MAX: [Real; N_U] = [Real::INFINITY];
///     pub struct Law;
///     pub fn control(x: &[Real; N_X]) -> Option<[Real; N_U]> {
///         (x[0].abs() <= 1.0).then(|| [-0.5 * x[0]])
///     }
///     pub fn region(x: &[Real; N_X]) -> Option<usize> {
///         (x[0].abs() <= 1.0).then_some(0)
///     }
/// }
/// runtime::impl_control_law!(half);
///
/// // A module of the `generated` crate gets a `Law` of this crate.
/// runtime::impl_control_law!(pub mod paper = generated::unicycle_paper);
///
/// use runtime::ControlLaw;
/// assert_eq!(half::Law.control(&[0.5]), Some([-0.25]));
/// assert_eq!(<paper::Law as ControlLaw<3, 2>>::X_MIN, paper::X_MIN);
/// ```
#[macro_export]
macro_rules! impl_control_law {
    ($(#[$attr:meta])* $vis:vis mod $name:ident = $($path:ident)::+) => {
        $(#[$attr])*
        #[doc = concat!(
            "The items of `", stringify!($($path)::+), "`, with a `Law` of this crate ",
            "that implements `runtime::ControlLaw`."
        )]
        $vis mod $name {
            pub use $($path)::+::*;

            /// The module as a value of this crate, for `runtime::ControlLaw`.
            #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
            pub struct Law;

            $crate::impl_control_law!(self);
        }
    };
    ($($path:ident)::+) => {
        impl $crate::ControlLaw<{ $($path)::+::N_X }, { $($path)::+::N_U }>
            for $($path)::+::Law
        {
            type Real = $($path)::+::Real;
            const N_REGIONS: usize = $($path)::+::N_REGIONS;
            const DEPTH: usize = $($path)::+::DEPTH;
            const X_MIN: [Self::Real; $($path)::+::N_X] = $($path)::+::X_MIN;
            const X_MAX: [Self::Real; $($path)::+::N_X] = $($path)::+::X_MAX;
            const U_MIN: [Self::Real; $($path)::+::N_U] = $($path)::+::U_MIN;
            const U_MAX: [Self::Real; $($path)::+::N_U] = $($path)::+::U_MAX;

            #[inline]
            fn control(
                &self,
                x: &[Self::Real; $($path)::+::N_X],
            ) -> ::core::option::Option<[Self::Real; $($path)::+::N_U]> {
                $($path)::+::control(x)
            }

            #[inline]
            fn region(
                &self,
                x: &[Self::Real; $($path)::+::N_X],
            ) -> ::core::option::Option<usize> {
                $($path)::+::region(x)
            }
        }
    };
}

/// The input bounds of law `L` ([`ControlLaw::U_MIN`], [`ControlLaw::U_MAX`])
/// as [`InputBounds`], for [`crate::Controller::new`]: the generated module's
/// own limits instead of a hand copy of the spec's. An error only for a
/// hand-written law with NaN or crossed bounds.
pub fn input_bounds<L, const NX: usize, const NU: usize>(
) -> Result<InputBounds<L::Real, NU>, InputBoundsError>
where
    L: ControlLaw<NX, NU>,
{
    InputBounds::new(L::U_MIN, L::U_MAX)
}

/// Relative size of the offset u(0) that [`linear_gain`] accepts, against
/// the largest |u| it probes: an emitted one-region law u = −Kx has a zero
/// offset up to the rounding of its tables (a few ulp of f32).
const LINEAR_OFFSET_TOL: f64 = 1e-5;

/// The gain K of a one-region linear law u = −K x (such as the DLQR module
/// that `mpcgen` emits for `"controller": "dlqr"`), read back by evaluating
/// the law at a point on each positive axis; usable as
/// [`crate::Fallback::Linear`], which applies K outside the law's box.
///
/// `None` when the law has more than one region, when its box does not
/// contain a neighbourhood of the origin, or when u(0) is not zero (the law
/// is affine, not linear).
pub fn linear_gain<L, R, const NX: usize, const NU: usize>(law: &L) -> Option<[[R; NX]; NU]>
where
    L: ControlLaw<NX, NU, Real = R>,
    R: Scalar,
{
    if L::N_REGIONS != 1 {
        return None;
    }
    let zero = [R::ZERO; NX];
    let offset = law.control(&zero)?;
    let mut gain = [[R::ZERO; NX]; NU];
    let mut largest = 0.0_f64;
    for j in 0..NX {
        let (lo, hi) = (L::X_MIN.get(j)?.to_f64(), L::X_MAX.get(j)?.to_f64());
        // Half the distance to the nearer face: strictly inside the box.
        let step = 0.5 * if hi < -lo { hi } else { -lo };
        if step.is_nan() || step <= 0.0 {
            return None;
        }
        let mut x = zero;
        *x.get_mut(j)? = R::from_f64(step);
        let step_real = x.get(j)?.to_f64();
        let u = law.control(&x)?;
        for (row, (&ui, &u0)) in gain.iter_mut().zip(u.iter().zip(offset.iter())) {
            largest = largest.max(Scalar::abs(ui.to_f64()));
            // u(s eⱼ) − u(0) = −K eⱼ s.
            *row.get_mut(j)? = R::from_f64(-(ui.to_f64() - u0.to_f64()) / step_real);
        }
    }
    let offset_ok = offset
        .iter()
        .all(|u0| Scalar::abs(u0.to_f64()) <= LINEAR_OFFSET_TOL * largest.max(f64::MIN_POSITIVE));
    if offset_ok {
        Some(gain)
    } else {
        None
    }
}
