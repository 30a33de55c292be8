//! Explicit controllers emitted by `mpcgen regen` from `specs/*.json`.
//! Do not edit: regenerate.
#![no_std]
