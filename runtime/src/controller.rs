//! The generic controller: an explicit law, saturation and a fallback for
//! states where the law gives no input.
//!
//! Each [`Controller::step`]:
//! 1. evaluates the law at x; if it returns a finite input, that input is
//!    used ([`Source::Law`]);
//! 2. otherwise, when x is finite and outside the law's box by at most the
//!    edge tolerance on every axis ([`EDGE_TOLERANCE`] of the side's width
//!    by default, [`Controller::with_edge_tolerance`]), the law at x
//!    projected onto the box (each coordinate clamped to its side) is used
//!    ([`Source::Projected`]): a closed loop that runs along a state bound
//!    which is also the box's edge leaves the box by rounding steps, and
//!    the law's input at the nearest state of the box is what it means;
//! 3. otherwise (x outside the law's box or feasible set, or not finite)
//!    the configured [`Fallback`] supplies the input;
//! 4. the input is clamped to the [`InputBounds`], and remembered as the last
//!    applied input (for [`Fallback::HoldLast`]).

use crate::law::ControlLaw;
use crate::saturation::InputBounds;
use crate::scalar::Scalar;

/// How far outside the law's box, as a fraction of the side's width, a
/// state is still projected onto the box (step 2 of the module docs):
/// 1e-5 of the width is about 80 rounding steps of an `f32` coordinate
/// at the edge of a box `[-1, 1]` (ulp 1.2e-7), so states that drifted
/// out by round-off are kept, while a state measurably outside the box
/// (where the law was not computed) goes to the fallback.
pub const EDGE_TOLERANCE: f64 = 1e-5;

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
    /// The law at x projected onto its box: x was outside the box by at
    /// most the edge tolerance ([`EDGE_TOLERANCE`]).
    Projected,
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
    L: ControlLaw<NX, NU>,
{
    law: L,
    bounds: InputBounds<L::Real, NU>,
    fallback: Fallback<L::Real, NX, NU>,
    last: Option<[L::Real; NU]>,
    /// Per axis, how far outside the box a state is projected onto it.
    edge: [L::Real; NX],
}

impl<L, R, const NX: usize, const NU: usize> Controller<L, NX, NU>
where
    L: ControlLaw<NX, NU, Real = R>,
    R: Scalar,
{
    /// A controller applying `law`, clamped to `bounds`, with `fallback`
    /// outside the law's feasible set.
    /// States outside the law's box by at most [`EDGE_TOLERANCE`] of a
    /// side's width are projected onto it (module docs).
    pub fn new(law: L, bounds: InputBounds<R, NU>, fallback: Fallback<R, NX, NU>) -> Self {
        Controller {
            law,
            bounds,
            fallback,
            last: None,
            edge: edge_margins::<L, R, NX, NU>(EDGE_TOLERANCE),
        }
    }

    /// The same controller projecting states outside the box by at most
    /// `relative` of a side's width (0: never; a negative or NaN value
    /// counts as 0).
    pub fn with_edge_tolerance(mut self, relative: f64) -> Self {
        self.edge = edge_margins::<L, R, NX, NU>(relative);
        self
    }

    /// The input for state `x` (module docs for the order of rules).
    pub fn step(&mut self, x: &[R; NX]) -> Output<R, NU> {
        let law = match self.law.control(x) {
            Some(u) if all_finite(&u) => Some((u, Source::Law)),
            _ => self.projected(x).map(|u| (u, Source::Projected)),
        };
        let (mut u, source) = match law {
            Some(found) => found,
            None => self.fallback_input(x),
        };
        let saturated = self.bounds.clamp(&mut u);
        self.last = Some(u);
        Output {
            u,
            source,
            saturated,
        }
    }

    /// The law's input at `x` projected onto the box, when `x` is finite,
    /// outside the box, and within the edge margins of it on every axis.
    fn projected(&self, x: &[R; NX]) -> Option<[R; NU]> {
        let mut p = *x;
        let mut moved = false;
        for (((v, lo), hi), edge) in p
            .iter_mut()
            .zip(L::X_MIN.iter())
            .zip(L::X_MAX.iter())
            .zip(self.edge.iter())
        {
            if !v.is_finite() {
                return None;
            }
            if *v < *lo {
                if *lo - *v > *edge {
                    return None;
                }
                *v = *lo;
                moved = true;
            } else if *v > *hi {
                if *v - *hi > *edge {
                    return None;
                }
                *v = *hi;
                moved = true;
            }
        }
        if !moved {
            return None;
        }
        self.law.control(&p).filter(all_finite)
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
    pub fn bounds(&self) -> &InputBounds<R, NU> {
        &self.bounds
    }

    /// The fallback.
    pub fn fallback(&self) -> &Fallback<R, NX, NU> {
        &self.fallback
    }
}

/// Per axis, `relative` of the box side's width (0 for a negative or NaN
/// `relative`).
fn edge_margins<L, R, const NX: usize, const NU: usize>(relative: f64) -> [R; NX]
where
    L: ControlLaw<NX, NU, Real = R>,
    R: Scalar,
{
    let relative = if relative > 0.0 { relative } else { 0.0 };
    let mut edge = [R::ZERO; NX];
    for ((e, lo), hi) in edge.iter_mut().zip(L::X_MIN.iter()).zip(L::X_MAX.iter()) {
        *e = R::from_f64(relative * (hi.to_f64() - lo.to_f64()));
    }
    edge
}

/// Every entry finite.
pub(crate) fn all_finite<R: Scalar, const N: usize>(v: &[R; N]) -> bool {
    v.iter().all(|x| x.is_finite())
}
