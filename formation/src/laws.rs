//! The generated modules this crate runs, each with a `Law` of this crate
//! that implements `runtime::ControlLaw` (`runtime::impl_control_law!`).

runtime::impl_control_law!(pub mod unicycle_paper = generated::unicycle_paper);
runtime::impl_control_law!(pub mod unicycle_dlqr = generated::unicycle_dlqr);
