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
//! tokens for `syn` to parse: parsing would lex every entry again only to
//! build this same tree (a negative entry is `-` applied to a literal).

use std::str::FromStr;

use proc_macro2::Literal;
use rustc_hash::FxHashMap;
use syn::punctuated::{Pair, Punctuated};
use syn::{Expr, ExprArray, ExprLit, ExprUnary, Lit, LitInt, UnOp};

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
    let token = Literal::from_str(&text)
        .map_err(|e| Error::Emit(format!("{what}: cannot write {text} as a literal: {e}")))?;
    // The token was lexed as one literal from the shortest round-trip text
    // of a finite float; `prettyplease` prints any literal as its token's
    // text, so `Lit::Verbatim` prints what `Lit::Float` would, without
    // re-parsing the digits.
    let lit = Expr::Lit(ExprLit {
        attrs: Vec::new(),
        lit: Lit::Verbatim(token),
    });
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

/// [`index`] as an expression, for the tables: a `Lit::Int`, as the
/// parser gives (`prettyplease` fills lines with arrays of integers).
pub fn index_expr(v: usize) -> Expr {
    Expr::Lit(ExprLit {
        attrs: Vec::new(),
        lit: Lit::Int(LitInt::from(index(v))),
    })
}

/// The expressions of a table whose entries repeat (index codes, the
/// hyperplane of a node that the grid's forest copies): each distinct
/// entry is made once and cloned after, which is cheaper than making its
/// literals again (`syn` reads an integer's digits, a float is formatted).
#[derive(Default)]
pub struct Memo {
    /// The expression of each key seen.
    made: FxHashMap<usize, Expr>,
}

impl Memo {
    /// The expression of `key`, from `make` the first time.
    pub fn get(
        &mut self,
        key: usize,
        make: impl FnOnce() -> Result<Expr, Error>,
    ) -> Result<Expr, Error> {
        if let Some(e) = self.made.get(&key) {
            return Ok(e.clone());
        }
        let e = make()?;
        self.made.insert(key, e.clone());
        Ok(e)
    }

    /// [`index_expr`] of `v` (keyed by `v`).
    pub fn index(&mut self, v: usize) -> Expr {
        self.made.entry(v).or_insert_with(|| index_expr(v)).clone()
    }
}

/// The array literal `[e0, e1, …]`, without a trailing comma (as parsed).
pub fn array(elems: impl IntoIterator<Item = Expr>) -> Expr {
    // Pushed as pairs: `Punctuated::push` boxes every value on the way.
    let mut elems = elems.into_iter().peekable();
    let mut pairs = Vec::with_capacity(elems.size_hint().0);
    while let Some(e) = elems.next() {
        pairs.push(if elems.peek().is_some() {
            Pair::Punctuated(e, Default::default())
        } else {
            Pair::End(e)
        });
    }
    Expr::Array(ExprArray {
        attrs: Vec::new(),
        bracket_token: Default::default(),
        elems: Punctuated::from_iter(pairs),
    })
}
