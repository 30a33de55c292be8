//! Laws whose parameter vector holds more than the state.
//!
//! A spec with a Δu weight or rate bounds makes the previous input u₋₁ a
//! parameter of its law, and a spec with `output.reference` the reference
//! r: the law is then u = κ(θ) with θ = (x, u₋₁, r), the parts it has in
//! this order (the module's `N_STATES`, `N_PREV`, `N_REF`). A
//! [`TrackingController`] keeps u₋₁ (the input it applied last, after
//! saturation and fallback) and r between steps, assembles θ from the
//! measured state and runs a [`Controller`] on it.

use crate::controller::{Controller, Output};
use crate::law::ControlLaw;
use crate::scalar::Scalar;

/// The parts given to [`TrackingController::new`] do not add up to the
/// law's parameter vector.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LayoutError {
    /// States (`NS`).
    pub states: usize,
    /// Previous-input entries (0 or `NU`).
    pub previous_input: usize,
    /// Reference entries (`NR`).
    pub reference: usize,
    /// The law's parameters (`NX`).
    pub parameters: usize,
}

impl core::fmt::Display for LayoutError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            "{} states + {} previous inputs + {} references is not the law's {} parameters",
            self.states, self.previous_input, self.reference, self.parameters
        )
    }
}

/// A [`Controller`] over θ = (x, u₋₁, r) that carries u₋₁ and r (module
/// docs): `NS` states, `NR` reference entries, `NX` = `NS` (+ `NU`) + `NR`.
#[derive(Clone, Debug)]
pub struct TrackingController<L, const NX: usize, const NU: usize, const NS: usize, const NR: usize>
where
    L: ControlLaw<NX, NU>,
{
    controller: Controller<L, NX, NU>,
    /// The previous input, when θ holds it.
    previous: Option<[L::Real; NU]>,
    reference: [L::Real; NR],
}

impl<L, R, const NX: usize, const NU: usize, const NS: usize, const NR: usize>
    TrackingController<L, NX, NU, NS, NR>
where
    L: ControlLaw<NX, NU, Real = R>,
    R: Scalar,
{
    /// Runs `controller` on θ. `previous_input` is `Some(u)` for a law
    /// whose θ holds u₋₁ (`N_PREV = N_U`), `u` being the input applied
    /// before the first step (the actuator's current command, often zero),
    /// and `None` for a law without it; `reference` is r (`NR = 0`: none).
    /// An error when the parts do not add up to `NX`.
    pub fn new(
        controller: Controller<L, NX, NU>,
        previous_input: Option<[R; NU]>,
        reference: [R; NR],
    ) -> Result<Self, LayoutError> {
        let previous = if previous_input.is_some() { NU } else { 0 };
        if NS + previous + NR != NX || NS == 0 {
            return Err(LayoutError {
                states: NS,
                previous_input: previous,
                reference: NR,
                parameters: NX,
            });
        }
        Ok(TrackingController {
            controller,
            previous: previous_input,
            reference,
        })
    }

    /// The input for measured state `x` at the current reference; it
    /// becomes the next step's u₋₁.
    pub fn step(&mut self, x: &[R; NS]) -> Output<R, NU> {
        let mut theta = [R::ZERO; NX];
        let previous = self.previous.as_ref().map_or(&[][..], |u| &u[..]);
        let parts = x.iter().chain(previous.iter()).chain(self.reference.iter());
        for (t, v) in theta.iter_mut().zip(parts) {
            *t = *v;
        }
        let out = self.controller.step(&theta);
        if let Some(u) = self.previous.as_mut() {
            *u = out.u;
        }
        out
    }

    /// Sets the reference r for the following steps.
    pub fn set_reference(&mut self, reference: [R; NR]) {
        self.reference = reference;
    }

    /// The reference r.
    pub fn reference(&self) -> &[R; NR] {
        &self.reference
    }

    /// u₋₁ of the next step (the last applied input), when θ holds it.
    pub fn previous_input(&self) -> Option<&[R; NU]> {
        self.previous.as_ref()
    }

    /// Sets u₋₁ of the next step (e.g. the actuator's command after a
    /// manual override).
    pub fn set_previous_input(&mut self, u: [R; NU]) {
        if let Some(p) = self.previous.as_mut() {
            *p = u;
        }
    }

    /// The controller over θ.
    pub fn controller(&self) -> &Controller<L, NX, NU> {
        &self.controller
    }
}
