//! Link probe: exports, for every generated module `NAME`, C functions that
//! call its `control` and `region` and run it through `runtime::Controller`,
//! so that every module and the runtime are linked into a `no_std` static
//! library. Nothing here is meant to be called; it exists to be built.
#![no_std]
// `#[export_name]` is the only lint `unsafe_code` would flag here; there is
// no unsafe block.
#![allow(unsafe_code)]

use runtime::{Bounds, Controller, Fallback, Source};

/// A panic in a `no_std` library ends here; the no-panic check asserts that
/// nothing reachable from the exports can get here.
#[panic_handler]
fn panic(_: &core::panic::PanicInfo<'_>) -> ! {
    loop {}
}

macro_rules! probe {
    ($name:ident) => {
        /// Exports of one generated module.
        pub mod $name {
            use generated::$name::{Law, Real, N_U, N_X};

            /// `control(x)` into `u`; false when the law gives no input.
            #[export_name = concat!("probe_", stringify!($name), "_control")]
            pub extern "C" fn control(x: &[Real; N_X], u: &mut [Real; N_U]) -> bool {
                match generated::$name::control(x) {
                    Some(v) => {
                        *u = v;
                        true
                    }
                    None => false,
                }
            }

            /// `region(x)`, or -1.
            #[export_name = concat!("probe_", stringify!($name), "_region")]
            pub extern "C" fn region(x: &[Real; N_X]) -> i64 {
                match generated::$name::region(x) {
                    Some(r) => r as i64,
                    None => -1,
                }
            }

            /// One step of the runtime controller (unbounded inputs, zero
            /// fallback); returns whether the law acted.
            #[export_name = concat!("probe_", stringify!($name), "_step")]
            pub extern "C" fn step(x: &[Real; N_X], u: &mut [Real; N_U]) -> bool {
                let mut c =
                    super::Controller::new(Law, super::Bounds::unbounded(), super::Fallback::Zero);
                let out = c.step(x);
                *u = out.u;
                out.source == super::Source::Law
            }
        }
    };
}

generated::for_each_module!(probe);
