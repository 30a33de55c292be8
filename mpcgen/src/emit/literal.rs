//! Float and index literals as tokens.
//!
//! A float is printed shortest round-trip (`{:?}`, so `0.1`, `1e-20`) in the
//! emitted type: an `f32` table entry is first rounded to `f32` and printed
//! as an `f32`, so the literal parses back to exactly the value that
//! [`crate::ir::ExplicitLaw::evaluate_emitted`] uses. `-0.0` is written
//! `0.0` (the two compare equal and give the same products' sums here, and
//! one spelling keeps the bytes stable).

use std::str::FromStr;

use proc_macro2::{Literal, TokenStream};
use quote::quote;

use crate::error::Error;
use crate::ir::FloatKind;

/// The literal of `v` in the emitted float type; an error for a value that
/// is not finite in that type.
pub fn float(v: f64, kind: FloatKind, what: &str) -> Result<TokenStream, Error> {
    let text = match kind {
        FloatKind::F64 => {
            if !v.is_finite() {
                return Err(Error::Emit(format!("{what}: {v} is not finite")));
            }
            format!("{:?}", v.abs())
        }
        FloatKind::F32 => {
            let r = v as f32;
            if !r.is_finite() {
                return Err(Error::Emit(format!("{what}: {v} is not finite as f32")));
            }
            format!("{:?}", r.abs())
        }
    };
    let lit = Literal::from_str(&text)
        .map_err(|e| Error::Emit(format!("{what}: cannot write {text} as a literal: {e}")))?;
    // `v < 0.0` is false for -0.0, which is thereby written as 0.0.
    Ok(if v < 0.0 && text != "0.0" {
        quote! { -#lit }
    } else {
        quote! { #lit }
    })
}

/// An unsuffixed integer literal (the array's type gives its type).
pub fn index(v: usize) -> Literal {
    Literal::usize_unsuffixed(v)
}
