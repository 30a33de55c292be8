//! Controller runtime for generated explicit laws.
#![no_std]
