//! The C ABI of the generated modules: `int32_t NAME_control(const
//! NAME_real x[N_X], NAME_real u[N_U])` for every module, declared by the
//! header that `mpcgen build --c-header` writes (`NAME.h`). A C program
//! links the crate's static library (`libfirmware.a`, built for the host or
//! for the target) and calls it.
//!
//! The arrays are Rust references in the signature (a C pointer that is
//! not null and points to `N_X` / `N_U` values, which the header asks of
//! the caller), so the entry points read and write them without `unsafe`.

/// [`NAME_control`]'s return code: `u` holds the input.
pub const OK: i32 = 0;
/// [`NAME_control`]'s return code: no input (outside the feasible set, the
/// region box, or a non-finite entry); `u` is untouched.
pub const NO_INPUT: i32 = 1;

/// Defines `NAME_control` for module `NAME` (in a module of that name).
macro_rules! c_entry {
    ($name:ident) => {
        /// The C entry point of this generated module.
        pub mod $name {
            use generated::$name as m;

            /// `u = control(x)`: [`super::OK`], or [`super::NO_INPUT`] with
            /// `u` untouched.
            // The symbol name is the C ABI's; `unsafe_code` flags every
            // exported name, since two crates could export the same one.
            #[allow(unsafe_code)]
            #[export_name = concat!(stringify!($name), "_control")]
            pub extern "C" fn control(x: &[m::Real; m::N_X], u: &mut [m::Real; m::N_U]) -> i32 {
                match m::control(x) {
                    Some(v) => {
                        *u = v;
                        super::OK
                    }
                    None => super::NO_INPUT,
                }
            }
        }
    };
}

generated::for_each_module!(c_entry);
