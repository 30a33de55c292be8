//! Float and index literals, as `syn` expressions and array literals.
//!
//! A float is printed shortest round-trip (`{:?}`, so `0.1`, `1e-20`) in the
//! emitted type: an `f32` table entry is first rounded to `f32` and printed
//! as an `f32`, so the literal parses back to exactly the value that
//! [`crate::ir::ExplicitLaw::evaluate_emitted`] uses. `-0.0` is written
//! `0.0` (the two compare equal and give the same products' sums here, and
//! one spelling keeps the bytes stable).
//!
//! The tables are built as syntax trees, element by element, rather than as
//! tokens for `syn` to parse: the parse of a large table costs several times
//! its construction, and the tree is the one the parser would build (a
//! negative entry is `-` applied to a literal).

use std::str::FromStr;

use proc_macro2::Literal;
use syn::punctuated::Punctuated;
use syn::{Expr, ExprArray, ExprLit, ExprUnary, Lit, UnOp};

use crate::error::Error;
use crate::ir::FloatKind;

/// The literal expression of `v` in the emitted float type; an error for a
/// value that is not finite in that type.
pub fn float(v: f64, kind: FloatKind, what: &str) -> Result<Expr, Error> {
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
    let lit = literal(lit);
    // `v < 0.0` is false for -0.0, which is thereby written as 0.0.
    Ok(if v < 0.0 && text != "0.0" {
        Expr::Unary(ExprUnary {
            attrs: Vec::new(),
            op: UnOp::Neg(Default::default()),
            expr: Box::new(lit),
        })
    } else {
        lit
    })
}

/// An unsuffixed integer literal (the array's type gives its type), as a
/// token for `quote`.
pub fn index(v: usize) -> Literal {
    Literal::usize_unsuffixed(v)
}

/// [`index`] as an expression, for the tables.
pub fn index_expr(v: usize) -> Expr {
    literal(index(v))
}

/// The array literal `[e0, e1, …]`.
pub fn array(elems: impl IntoIterator<Item = Expr>) -> Expr {
    Expr::Array(ExprArray {
        attrs: Vec::new(),
        bracket_token: Default::default(),
        elems: Punctuated::from_iter(elems),
    })
}

/// A literal token as an expression (`Lit::new` classifies it as the parser
/// does: an integer, a float, ...).
fn literal(token: Literal) -> Expr {
    Expr::Lit(ExprLit {
        attrs: Vec::new(),
        lit: Lit::new(token),
    })
}
