//! The generic controller: an explicit law, saturation and a fallback for
//! states where the law gives no input.
//!
//! Each [`Controller::step`]:
//! 1. evaluates the law at x; if it returns a finite input, that input is
//!    used ([`Source::Law`]);
//! 2. otherwise (x outside the law's box or feasible set, or not finite)
//!    the configured [`Fallback`] supplies the input;
//! 3. the input is clamped to the [`Bounds`], and remembered as the last
//!    applied input (for [`Fallback::HoldLast`]).

use crate::law::ExplicitLaw;
use crate::saturation::Bounds;
use crate::scalar::Scalar;

/// What to apply when the law gives no input (x outside its box or
/// feasible set, or x not finite).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Fallback<R, const NX: usize, const NU: usize> {
    /// Repeat the last applied input; zero before any input was applied
    /// (reported as [`Source::Zero`]).
    HoldLast,
    /// Apply u = 0 (for the unicycle error model: the pursuer applies the
    /// target's velocities as pure feedforward).
    Zero,
    /// Apply the saturated linear law u = sat(−K x), for example the DLQR
    /// gain of eq. 15 (see [`crate::linear_gain`]); `gain[i][j]` = K_ij.
    /// When x is not finite, u = 0 is applied instead ([`Source::Zero`]).
    Linear {
        /// K, `NU` rows of `NX` entries.
        gain: [[R; NX]; NU],
    },
}

/// Which rule produced the applied input.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Source {
    /// The explicit law (x was inside its feasible set).
    Law,
    /// [`Fallback::HoldLast`]: the previous input was repeated.
    HoldLast,
    /// Zero input: [`Fallback::Zero`], or a fallback that could not act
    /// (no previous input yet, or a linear law at a non-finite state).
    Zero,
    /// [`Fallback::Linear`]: u = sat(−K x).
    Linear,
    /// The unicycle controller's pose or feedforward was not finite, so
    /// the robot was commanded to stop (see [`crate::UnicycleController`]).
    Stop,
}

/// One step's result.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Output<R, const NU: usize> {
    /// The applied (saturated) input.
    pub u: [R; NU],
    /// Which rule produced it.
    pub source: Source,
    /// Whether saturation changed it.
    pub saturated: bool,
}

/// An explicit law with input saturation and a fallback (module docs).
#[derive(Clone, Debug)]
pub struct Controller<L, const NX: usize, const NU: usize>
where
    L: ExplicitLaw<NX, NU>,
{
    law: L,
    bounds: Bounds<L::Real, NU>,
    fallback: Fallback<L::Real, NX, NU>,
    last: Option<[L::Real; NU]>,
}

impl<L, R, const NX: usize, const NU: usize> Controller<L, NX, NU>
where
    L: ExplicitLaw<NX, NU, Real = R>,
    R: Scalar,
{
    /// A controller applying `law`, clamped to `bounds`, with `fallback`
    /// outside the law's feasible set.
    pub fn new(law: L, bounds: Bounds<R, NU>, fallback: Fallback<R, NX, NU>) -> Self {
        Controller {
            law,
            bounds,
            fallback,
            last: None,
        }
    }

    /// The input for state `x` (module docs for the order of rules).
    pub fn step(&mut self, x: &[R; NX]) -> Output<R, NU> {
        let (mut u, source) = match self.law.control(x) {
            Some(u) if all_finite(&u) => (u, Source::Law),
            _ => self.fallback_input(x),
        };
        let saturated = self.bounds.clamp(&mut u);
        self.last = Some(u);
        Output {
            u,
            source,
            saturated,
        }
    }

    /// The fallback's input at `x`, before saturation.
    fn fallback_input(&self, x: &[R; NX]) -> ([R; NU], Source) {
        let zero = ([R::ZERO; NU], Source::Zero);
        match &self.fallback {
            Fallback::HoldLast => match self.last {
                Some(u) => (u, Source::HoldLast),
                None => zero,
            },
            Fallback::Zero => zero,
            Fallback::Linear { gain } => {
                let mut u = [R::ZERO; NU];
                for (ui, row) in u.iter_mut().zip(gain.iter()) {
                    let kx = row
                        .iter()
                        .zip(x.iter())
                        .fold(R::ZERO, |acc, (&k, &xj)| acc + k * xj);
                    *ui = -kx;
                }
                if all_finite(&u) {
                    (u, Source::Linear)
                } else {
                    zero
                }
            }
        }
    }

    /// Forgets the last applied input (so [`Fallback::HoldLast`] gives zero
    /// until the next step), e.g. when the robot is re-enabled.
    pub fn reset(&mut self) {
        self.last = None;
    }

    /// The last applied input, if any.
    pub fn last_input(&self) -> Option<&[R; NU]> {
        self.last.as_ref()
    }

    /// The wrapped law.
    pub fn law(&self) -> &L {
        &self.law
    }

    /// The input limits.
    pub fn bounds(&self) -> &Bounds<R, NU> {
        &self.bounds
    }

    /// The fallback.
    pub fn fallback(&self) -> &Fallback<R, NX, NU> {
        &self.fallback
    }
}

/// Every entry finite.
pub(crate) fn all_finite<R: Scalar, const N: usize>(v: &[R; N]) -> bool {
    v.iter().all(|x| x.is_finite())
}
