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
//! * [`verify`] compares the law with an online QP solve.

pub mod check;
pub mod cli;
pub mod emit;
pub mod error;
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
pub mod plot;
pub mod precondition;
pub mod progress;
pub mod qp;
pub mod regen;
pub mod spec;
pub mod tol;
pub mod tree;
pub mod verify;
