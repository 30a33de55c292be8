//! The explicit-law trait that every generated module implements.
//!
//! A generated module `generated::NAME` (`INTERFACES.md`) is a set of free
//! items plus a unit struct `Law`; [`impl_explicit_law!`] turns those items
//! into an [`ExplicitLaw`] impl for `generated::NAME::Law`, and this crate
//! invokes it through `generated::for_each_module!`, so no module list is
//! written by hand.

use crate::saturation::{Bounds, BoundsError};
use crate::scalar::Scalar;

/// An explicit control law u = κ(x) over an `NX`-dimensional state with
/// `NU` inputs, defined on a box of states (`X_MIN`..`X_MAX`).
///
/// The dimensions are const parameters of the trait (not associated consts)
/// because arrays sized by associated consts need the unstable
/// `generic_const_exprs`; each type implements it for exactly one `(NX, NU)`.
pub trait ExplicitLaw<const NX: usize, const NU: usize> {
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
    /// Lower input bounds that [`ExplicitLaw::control`] never passes (the
    /// spec's `constraints.u_min`, `-∞` where unbounded; the default is
    /// unbounded, for laws written by hand).
    const U_MIN: [Self::Real; NU] = [<Self::Real as Scalar>::NEG_INFINITY; NU];
    /// Upper input bounds that [`ExplicitLaw::control`] never passes (the
    /// spec's `constraints.u_max`, `∞` where unbounded).
    const U_MAX: [Self::Real; NU] = [<Self::Real as Scalar>::INFINITY; NU];

    /// First optimal input u₀*(x); `None` outside the feasible set, outside
    /// the region box, or when `x` has a non-finite entry.
    fn control(&self, x: &[Self::Real; NX]) -> Option<[Self::Real; NU]>;

    /// Index of the critical region containing `x`, under the same rules.
    fn region(&self, x: &[Self::Real; NX]) -> Option<usize>;
}

/// Implements [`ExplicitLaw`] for `generated::NAME::Law` from the module's
/// free items: `impl_explicit_law!(NAME)`, invoked in this crate for every
/// module by `generated::for_each_module!`. The form
/// `impl_explicit_law!(root::NAME)` takes the module from another root
/// (used by this crate's unit tests with a hand-written module).
#[macro_export]
macro_rules! impl_explicit_law {
    ($name:ident) => {
        $crate::impl_explicit_law!(generated::$name);
    };
    ($root:ident :: $name:ident) => {
        impl $crate::ExplicitLaw<{ $root::$name::N_X }, { $root::$name::N_U }>
            for $root::$name::Law
        {
            type Real = $root::$name::Real;
            const N_REGIONS: usize = $root::$name::N_REGIONS;
            const DEPTH: usize = $root::$name::DEPTH;
            const X_MIN: [Self::Real; $root::$name::N_X] = $root::$name::X_MIN;
            const X_MAX: [Self::Real; $root::$name::N_X] = $root::$name::X_MAX;
            const U_MIN: [Self::Real; $root::$name::N_U] = $root::$name::U_MIN;
            const U_MAX: [Self::Real; $root::$name::N_U] = $root::$name::U_MAX;

            #[inline]
            fn control(
                &self,
                x: &[Self::Real; $root::$name::N_X],
            ) -> ::core::option::Option<[Self::Real; $root::$name::N_U]> {
                $root::$name::control(x)
            }

            #[inline]
            fn region(&self, x: &[Self::Real; $root::$name::N_X]) -> ::core::option::Option<usize> {
                $root::$name::region(x)
            }
        }
    };
}

/// The input bounds of law `L` ([`ExplicitLaw::U_MIN`], [`ExplicitLaw::U_MAX`])
/// as [`Bounds`], for [`crate::Controller::new`]: the generated module's
/// own limits instead of a hand copy of the spec's. An error only for a
/// hand-written law with NaN or crossed bounds.
pub fn input_bounds<L, const NX: usize, const NU: usize>(
) -> Result<Bounds<L::Real, NU>, BoundsError>
where
    L: ExplicitLaw<NX, NU>,
{
    Bounds::new(L::U_MIN, L::U_MAX)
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
    L: ExplicitLaw<NX, NU, Real = R>,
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
