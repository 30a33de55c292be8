//! Controller runtime for the explicit laws that `mpcgen` emits: `no_std`,
//! no allocation, no `unsafe`, no panic path, no dependency.
//!
//! * [`ControlLaw`]: the trait a generated module's `Law` implements, by
//!   [`impl_control_law!`] invoked in the crate that embeds the module:
//!   `runtime::impl_control_law!(my_law)` for an emitted `my_law.rs` of
//!   that crate, `runtime::impl_control_law!(pub mod unicycle_paper =
//!   generated::unicycle_paper)` for a module of another crate (such as
//!   this repository's `generated`), which declares a local module whose
//!   `Law` implements the trait.
//! * [`Controller`]: any law with input saturation ([`InputBounds`]) and a
//!   [`Fallback`] (hold last, zero, saturated linear law) outside its
//!   feasible set; each [`Output`] says which [`Source`] acted.
//! * [`TrackingController`]: a law whose parameters hold the previous
//!   input and a reference besides the state (a spec with Δu terms or
//!   `output.reference`): it carries both between steps.
//! * [`UnicycleController`]: target tracking for a differential-drive robot
//!   (the paper's eq. 9-11 tracking error, the unicycle error model's
//!   feedforward v_p = v_t cos θ_e − u_v, ω_p = ω_t − u_ω, and the robot's
//!   velocity limits).
//!
//! ```
//! use runtime::{InputBounds, Controller, ControlLaw, Fallback, Source};
//!
//! /// u = −x/2 on |x| ≤ 1, a stand-in for a generated law.
//! struct Half;
//! impl ControlLaw<1, 1> for Half {
//!     type Real = f64;
//!     const N_REGIONS: usize = 1;
//!     const DEPTH: usize = 0;
//!     const X_MIN: [f64; 1] = [-1.0];
//!     const X_MAX: [f64; 1] = [1.0];
//!     fn control(&self, x: &[f64; 1]) -> Option<[f64; 1]> {
//!         (x[0].abs() <= 1.0).then(|| [-0.5 * x[0]])
//!     }
//!     fn region(&self, x: &[f64; 1]) -> Option<usize> {
//!         (x[0].abs() <= 1.0).then_some(0)
//!     }
//! }
//!
//! let bounds = InputBounds::symmetric([0.4]).unwrap();
//! let mut c = Controller::new(Half, bounds, Fallback::Linear { gain: [[0.5]] });
//! let out = c.step(&[0.5]);
//! assert_eq!((out.u, out.source, out.saturated), ([-0.25], Source::Law, false));
//! let out = c.step(&[3.0]); // outside the law's box: −K x = −1.5, saturated
//! assert_eq!((out.u, out.source, out.saturated), ([-0.4], Source::Linear, true));
//! ```
//!
//! A firmware loop over a generated module (the shipped double integrator
//! of `generated`, driven here by the module's own discretised model):
//! set up once, then one [`Controller::step`] per sampling period.
//!
//! ```
//! runtime::impl_control_law!(pub mod law = generated::double_integrator);
//! use runtime::{input_bounds, Controller, Fallback, Source};
//!
//! // Start-up: the law, its own input limits (the spec's), a fallback.
//! let bounds = input_bounds::<law::Law, 2, 1>().expect("the module's bounds are finite");
//! let mut controller = Controller::new(law::Law, bounds, Fallback::HoldLast);
//! let mut x = [2.0, -1.0]; // the measured state
//! for _ in 0..60 {
//!     let out = controller.step(&x);
//!     assert_eq!(out.source, Source::Law); // inside the feasible set
//!     assert!(out.u[0] >= law::U_MIN[0] && out.u[0] <= law::U_MAX[0]);
//!     // Apply out.u; the plant moves (here: x⁺ = A_D x + B_D u).
//!     let (a, b, u) = (law::A_D, law::B_D, out.u[0]);
//!     x = [
//!         a[0][0] * x[0] + a[0][1] * x[1] + b[0][0] * u,
//!         a[1][0] * x[0] + a[1][1] * x[1] + b[1][0] * u,
//!     ];
//! }
//! assert!(x[0].abs() < 1e-3 && x[1].abs() < 1e-3, "regulated to the origin: {x:?}");
//! ```
#![cfg_attr(not(test), no_std)]
#![forbid(unsafe_code)]
#![deny(missing_docs)]

mod angle;
mod controller;
mod law;
mod saturation;
mod scalar;
mod tracking;
mod unicycle;

pub use angle::{sin_cos, wrap_angle};
pub use controller::{Controller, Fallback, Output, Source, EDGE_TOLERANCE};
pub use law::{input_bounds, linear_gain, ControlLaw};
pub use saturation::{InputBounds, InputBoundsError};
pub use scalar::Scalar;
pub use tracking::{LayoutError, TrackingController};
pub use unicycle::{tracking_error, Pose, UnicycleController, UnicycleOutput, Velocity};

#[cfg(test)]
mod tests;
