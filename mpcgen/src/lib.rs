//! # mpcgen
//!
//! Turns a linear MPC problem (a JSON spec, `SPEC-FORMAT.md`) into an exact
//! explicit controller and emits it as a dependency-free `no_std` Rust module.
//!
//! The pipeline, each stage a plain value that the next consumes:
//!
//! ```text
//! spec JSON ─► Spec ─► Mpqp ─► Partition ─► ExplicitLaw ─► emitted .rs
//!  (spec)     (model,  (explore)  (partition) (ir + tree)   (emit)
//!              mpqp)
//! ```
//!
//! * [`spec`] reads and validates a spec (unknown and repeated keys
//!   rejected; [`input`] bounds what is read, [`json`] refuses repeated keys).
//! * [`model`] discretises and computes the Riccati terminal weight.
//! * [`mpqp`] condenses the MPC problem into
//!   `min ½ zᵀHz + (Fθ + c)ᵀz  s.t.  Gz ≤ w + Sθ`.
//! * [`explore`] solves the mpQP into a [`partition::Partition`].
//! * [`ir`] flattens it into the [`ir::ExplicitLaw`] (`NAME.law.json`).
//! * [`tree`] and [`emit`] turn the law into firmware code.
//! * [`verify()`] compares the law with an online QP solve.
//! * [`coverage`] finds a state in every leaf of the tree (the firmware
//!   check measures each leaf's cost there).
//! * [`certify`] checks the closed loop: invariance of the law's feasible
//!   set and the decrease of the value function.
//!
//! The items most programs need are re-exported at the crate root: load a
//! spec with [`load_problem`], build its checked law with [`law_of`], emit
//! the module with [`emit_within`] (or [`emit_module`]), and compare a law
//! with the online solve with [`verify()`]. The command line (`cli`,
//! `progress`, `plot`) is the default feature `cli`; without it the
//! library needs neither clap, indicatif nor the plotting crate.

pub mod admissible;
pub mod certify;
pub mod check;
#[cfg(feature = "cli")]
pub mod cli;
pub mod coverage;
pub mod deadline;
pub mod emit;
pub mod error;
pub mod exact_penalty;
pub mod explore;
pub mod fsio;
pub mod geometry;
pub mod input;
pub mod inspect;
pub mod ir;
pub mod json;
pub mod model;
pub mod mpqp;
pub mod partition;
pub mod pipeline;
#[cfg(feature = "cli")]
pub mod plot;
pub mod precondition;
#[cfg(feature = "cli")]
pub mod progress;
pub mod qp;
pub mod regen;
pub mod spec;
pub mod tol;
pub mod tree;
pub mod verify;

pub use emit::{emit_module, emit_module_with, EmitPlan};
pub use error::{Error, SolveError};
pub use ir::ExplicitLaw;
pub use partition::Partition;
pub use pipeline::{build_law, emit_within, law_of, load_problem, solve, Problem, SolveOptions};
pub use spec::{ControllerKind, FloatKind};
pub use verify::{verify, verify_within};
