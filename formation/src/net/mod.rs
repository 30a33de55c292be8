//! Networked agents: every robot its own agent exchanging its state and
//! input with its neighbours over UDP, as in the paper's section 4.
//!
//! - [`wire`]: the fixed-size, versioned, little-endian neighbour message and
//!   its decoder (`formation/docs/wire-format.md`).
//! - [`transport`]: the [`Transport`](transport::Transport) trait, UDP on
//!   127.0.0.1 and an in-process implementation.
//! - [`fault`]: seeded loss (independent, Gilbert-Elliott), delay,
//!   duplication and reordering on the sending side.
//! - [`agent`]: one robot's agent: neighbour tracking, staleness,
//!   prediction, safe degrade and recovery.
//! - [`plant`]: the robots' true motion.
//! - [`run`]: the lock-step orchestration behind `formation run`.
//! - [`flood`]: garbage datagrams for robustness tests.
//! - [`cli`]: the `formation run` arguments.
//! - [`process`]: each robot its own process (`formation agent`,
//!   `formation launch`).

pub mod agent;
pub mod cli;
pub mod fault;
pub mod flood;
pub mod plant;
pub mod process;
pub mod run;
pub mod transport;
pub mod wire;
