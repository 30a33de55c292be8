//! What a leaf of the tree answers on a whole grid cell, when the cell's
//! box decides it: nothing (outside the feasible set), or per input a
//! bound that the clamp returns or the one law whose value it returns.
//!
//! Two leaves with the same answer on a cell give every state of the cell
//! the same `control()` output, bit for bit: a bound is returned as the
//! rounded constant `U_MIN`/`U_MAX`, and a law's value is `g + f·x` in the
//! same arithmetic whether a single-law leaf or a lattice leaf computes it
//! (a lattice's max-min selects one of its law values, it does not change
//! it). So the grid may send a cell's states to one leaf of each answer
//! (`emit::grid`): the walk between leaves of one answer is dropped, and a
//! cell where one answer holds throughout costs no test at all. Only
//! `control()` may take such a shortcut; `region()` walks from the root.
//!
//! An answer is decided from the interval that a law's value takes on the
//! cell's box (`g + f·c ± |f|·r`, centre `c`, half-widths `r`), widened by
//! the emitted arithmetic's round-off, so a decided answer holds for every
//! float state of the cell. A leaf with a guard that may fail on part of
//! the cell has no answer (its states differ), nor has a scan leaf.

use crate::ir::walk::Real;
use crate::ir::ExplicitLaw;
use crate::tree::{Lattice, Leaf};

/// Safety factor on the round-off of a row `c + a·x` over a box (a grid
/// test, `c = 0`, or a law value): the emitted sum errs by at most
/// `γ_{n+1} (|c| + Σ|a_j x_j|)` (Higham eq. 3.5), below `(n + 2) ε (|c| +
/// Σ|a_j| |x_j|)`, and the `f64` interval of the box's extreme values by as
/// much again; twice that covers both with room to spare.
const ROUNDOFF_MARGIN: f64 = 2.0;

/// What one input of `control()` is on a whole cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub(super) enum Input {
    /// The lower bound `U_MIN` (the value is at most it everywhere).
    Low,
    /// The upper bound `U_MAX` (the value is at least it everywhere).
    High,
    /// Law `k`'s value, clamped.
    Law(usize),
}

/// What a leaf answers on a whole cell.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub(super) enum Answer {
    /// `None`: the leaf is outside the feasible set, or one of its guards
    /// fails on all of the cell.
    Outside,
    /// These inputs, per input.
    Inputs(Vec<Input>),
}

/// A cell's box: per axis its centre, half-width and largest magnitude.
pub(super) struct CellBox<'a> {
    pub centre: &'a [f64],
    pub half: &'a [f64],
    pub reach: &'a [f64],
}

/// A row's value on a box: the exact interval `[lo, hi]` and the
/// round-off `margin` of the emitted arithmetic on it.
#[derive(Clone, Copy)]
pub(super) struct Span {
    pub lo: f64,
    pub hi: f64,
    pub margin: f64,
}

impl CellBox<'_> {
    /// `c + a·x` over the box: `c + a·m ± |a|·r` (centre `m`, half-widths
    /// `r`), with the round-off margin of the emitted arithmetic in the
    /// type of unit round-off `unit`.
    pub(super) fn span(&self, a: &[f64], c: f64, unit: f64) -> Span {
        let (mut mid, mut spread, mut mag) = (c, 0.0, c.abs());
        for (((a, m), h), r) in a.iter().zip(self.centre).zip(self.half).zip(self.reach) {
            mid += a * m;
            spread += a.abs() * h;
            mag += a.abs() * r;
        }
        Span {
            lo: mid - spread,
            hi: mid + spread,
            margin: ROUNDOFF_MARGIN * (a.len() + 2) as f64 * unit * mag,
        }
    }
}

/// The law tables rounded to the emitted type and the leaves that stand
/// for an answer wherever it holds.
pub(super) struct AnswerCtx {
    n: usize,
    n_u: usize,
    unit: f64,
    /// Per law and input: `f` then `g`, rounded to the emitted type.
    rows: Vec<f64>,
    /// Per input: the clamp's bounds rounded to the emitted type.
    bounds: Vec<(f64, f64)>,
    /// Per law: the first single-law leaf of it without guards.
    law_leaf: Vec<Option<usize>>,
    /// Single-law leaves without guards whose inputs are all at a bound on
    /// the whole region box, the first of each pattern.
    saturated: Vec<(Vec<Input>, usize)>,
    /// The first leaf outside the feasible set.
    outside: Option<usize>,
}

impl AnswerCtx {
    pub(super) fn new<R: Real>(law: &ExplicitLaw) -> Self {
        let (n, n_u) = (law.n_x, law.n_u);
        let round = |v: f64| R::from_f64(v).to_f64();
        let mut rows = Vec::with_capacity(law.laws.len() * n_u * (n + 1));
        for l in &law.laws {
            for i in 0..n_u {
                let f = l.f.get(i * n..(i + 1) * n).unwrap_or(&[]);
                rows.extend(f.iter().map(|v| round(*v)));
                rows.resize(rows.len() + n - f.len(), 0.0);
                rows.push(round(l.g.get(i).copied().unwrap_or(0.0)));
            }
        }
        let bounds = (0..n_u)
            .map(|i| match &law.spec_facts {
                // Infinite bounds stay infinite (the emitted clamp never
                // returns them), so no input is decided at them.
                Some(f) => {
                    let (lo, hi) = f.input_bounds(i);
                    (round(lo), round(hi))
                }
                None => (f64::NEG_INFINITY, f64::INFINITY),
            })
            .collect();
        let mut ctx = AnswerCtx {
            n,
            n_u,
            unit: R::UNIT,
            rows,
            bounds,
            law_leaf: vec![None; law.laws.len()],
            saturated: Vec::new(),
            outside: None,
        };
        let centre: Vec<f64> = law
            .x_min
            .iter()
            .zip(&law.x_max)
            .map(|(a, b)| 0.5 * (a + b))
            .collect();
        let half: Vec<f64> = law
            .x_min
            .iter()
            .zip(&law.x_max)
            .map(|(a, b)| 0.5 * (b - a))
            .collect();
        let reach: Vec<f64> = law
            .x_min
            .iter()
            .zip(&law.x_max)
            .map(|(a, b)| a.abs().max(b.abs()))
            .collect();
        let whole = CellBox {
            centre: &centre,
            half: &half,
            reach: &reach,
        };
        for (i, leaf) in law.tree.leaves.iter().enumerate() {
            if leaf.is_outside() {
                ctx.outside.get_or_insert(i);
                continue;
            }
            let Some(k) = single_law(leaf) else { continue };
            if !leaf.guards.is_empty() {
                continue;
            }
            if let Some(slot) = ctx.law_leaf.get_mut(k) {
                slot.get_or_insert(i);
            }
            if let Some(p) = ctx.law_answer(k, &whole) {
                let bound = p.iter().all(|v| !matches!(v, Input::Law(_)));
                if bound && !ctx.saturated.iter().any(|(q, _)| *q == p) {
                    ctx.saturated.push((p, i));
                }
            }
        }
        ctx
    }

    /// Law `k`'s input `i` on the box.
    fn span(&self, k: usize, i: usize, b: &CellBox<'_>) -> Option<Span> {
        let n = self.n;
        let start = (k * self.n_u + i) * (n + 1);
        let row = self.rows.get(start..start + n + 1)?;
        let (f, g) = row.split_at(n);
        Some(b.span(f, *g.first()?, self.unit))
    }

    /// Input `i` at a bound when its value lies in `s` everywhere: `v <=
    /// lo` returns `lo` (as the clamp or as the value itself), `v >= hi`
    /// returns `hi`.
    fn at_bound(&self, i: usize, s: Span) -> Option<Input> {
        let (lo, hi) = *self.bounds.get(i)?;
        if s.hi + s.margin <= lo {
            Some(Input::Low)
        } else if s.lo - s.margin >= hi {
            Some(Input::High)
        } else {
            None
        }
    }

    /// The inputs of law `k` (a single-law leaf's) on the box.
    pub(super) fn law_answer(&self, k: usize, b: &CellBox<'_>) -> Option<Vec<Input>> {
        (0..self.n_u)
            .map(|i| {
                let s = self.span(k, i, b)?;
                Some(self.at_bound(i, s).unwrap_or(Input::Law(k)))
            })
            .collect()
    }

    /// The inputs of a lattice on the box, when decided: per input the
    /// max-min's value at a bound, or one law's value that the max-min
    /// selects everywhere (one term above all others, one law below the
    /// rest of that term, each by more than the round-off of both).
    fn lattice_answer(&self, lat: &Lattice, b: &CellBox<'_>) -> Option<Vec<Input>> {
        let mut out = Vec::with_capacity(self.n_u);
        for (i, terms) in lat.terms.iter().enumerate() {
            let spans: Vec<Span> = lat
                .laws
                .iter()
                .map(|&k| self.span(k, i, b))
                .collect::<Option<_>>()?;
            let margin = spans.iter().map(|s| s.margin).fold(0.0, f64::max);
            // Per term: its value's interval and the law it selects
            // everywhere, if one does.
            let mut term_spans = Vec::with_capacity(terms.len());
            for term in terms {
                let (mut lo, mut hi) = (f64::INFINITY, f64::INFINITY);
                for &j in term {
                    let s = spans.get(j)?;
                    lo = lo.min(s.lo);
                    hi = hi.min(s.hi);
                }
                let least = term.iter().copied().find(|&j| {
                    term.iter()
                        .all(|&o| o == j || spans[j].hi + 2.0 * margin < spans[o].lo)
                });
                term_spans.push((lo, hi, least));
            }
            let lo = term_spans
                .iter()
                .map(|t| t.0)
                .fold(f64::NEG_INFINITY, f64::max);
            let hi = term_spans
                .iter()
                .map(|t| t.1)
                .fold(f64::NEG_INFINITY, f64::max);
            if let Some(v) = self.at_bound(i, Span { lo, hi, margin }) {
                out.push(v);
                continue;
            }
            let top = term_spans.iter().enumerate().find(|(t, s)| {
                term_spans
                    .iter()
                    .enumerate()
                    .all(|(o, r)| o == *t || s.0 - margin > r.1 + margin)
            });
            let j = top.and_then(|(_, s)| s.2)?;
            out.push(Input::Law(*lat.laws.get(j)?));
        }
        (out.len() == self.n_u).then_some(out)
    }

    /// What `leaf` answers on the box, given its guards' status there
    /// (whether one may fail, whether one fails everywhere); `None` when
    /// its states may differ.
    pub(super) fn leaf_answer(
        &self,
        leaf: &Leaf,
        (may_fail, fails): (bool, bool),
        b: &CellBox<'_>,
    ) -> Option<Answer> {
        if leaf.is_outside() || fails {
            return Some(Answer::Outside);
        }
        if may_fail {
            return None;
        }
        let inputs = match (&leaf.lattice, single_law(leaf)) {
            (Some(lat), _) => self.lattice_answer(lat, b)?,
            (None, Some(k)) => self.law_answer(k, b)?,
            (None, None) => return None,
        };
        Some(Answer::Inputs(inputs))
    }

    /// A leaf without guards that gives `answer` on the box wherever the
    /// walk sends a state to it, if the tree has one: the first leaf
    /// outside the feasible set, the first single-law leaf of a law that
    /// the answer names (when that law's inputs are the answer), or the
    /// first saturated single-law leaf of the answer's pattern.
    pub(super) fn standing(&self, answer: &Answer, b: &CellBox<'_>) -> Option<usize> {
        let inputs = match answer {
            Answer::Outside => return self.outside,
            Answer::Inputs(v) => v,
        };
        let named = inputs.iter().find_map(|v| match v {
            Input::Law(k) => Some(*k),
            _ => None,
        });
        match named {
            Some(k) => {
                let leaf = (*self.law_leaf.get(k)?)?;
                (self.law_answer(k, b).as_ref() == Some(inputs)).then_some(leaf)
            }
            None => self
                .saturated
                .iter()
                .find(|(p, _)| p == inputs)
                .map(|(_, l)| *l),
        }
    }
}

/// The law of a leaf that applies one law (not a scan, not a lattice).
fn single_law(leaf: &Leaf) -> Option<usize> {
    match (leaf.scan, leaf.lattice.is_some()) {
        (false, false) => leaf.law,
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    use super::super::shipped_law as shipped;

    /// Boxes a few hundred floats wide about the states where a law's
    /// value crosses an input bound: every box decided at a bound has the
    /// emitted `g + f·x` (in `R`) on that side of the bound at its corners
    /// and at seeded floats inside, and boxes well clear of the bound are
    /// decided (the round-off margin is not so wide that nothing is).
    fn bounds_hold_in_the_emitted_arithmetic<R: Real>(law: &ExplicitLaw) {
        let ctx = AnswerCtx::new::<R>(law);
        let n = law.n_x;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let (mut decided, mut clear) = (0, 0);
        for (k, l) in law.laws.iter().enumerate() {
            for i in 0..law.n_u {
                let f = &l.f[i * n..(i + 1) * n];
                let Some(j) = (0..n).max_by(|a, b| f[*a].abs().total_cmp(&f[*b].abs())) else {
                    continue;
                };
                if f[j] == 0.0 {
                    continue;
                }
                let (lo, hi) = ctx.bounds[i];
                for bound in [lo, hi] {
                    for trial in 0..40 {
                        // A state on the bound's surface (solved for axis j),
                        // moved off it by a few round-off units or by a lot.
                        let mut x: Vec<f64> = (0..n)
                            .map(|a| rng.random_range(law.x_min[a]..=law.x_max[a]))
                            .collect();
                        let rest: f64 = (0..n).filter(|a| *a != j).map(|a| f[a] * x[a]).sum();
                        let unit = R::UNIT * (1.0 + bound.abs());
                        let off = if trial < 30 {
                            unit * rng.random_range(-400.0..400.0)
                        } else {
                            0.1 * rng.random_range(-1.0..1.0)
                        };
                        x[j] = (bound + off - l.g[i] - rest) / f[j];
                        let half: Vec<f64> = x
                            .iter()
                            .map(|v| unit * (1.0 + v.abs()) * rng.random_range(0.0..100.0))
                            .collect();
                        let reach: Vec<f64> =
                            x.iter().zip(&half).map(|(v, h)| v.abs() + h).collect();
                        let b = CellBox {
                            centre: &x,
                            half: &half,
                            reach: &reach,
                        };
                        let Some(span) = ctx.span(k, i, &b) else {
                            continue;
                        };
                        let Some(side) = ctx.at_bound(i, span) else {
                            continue;
                        };
                        decided += 1;
                        clear += usize::from(trial >= 30);
                        for t in 0..(1usize << n.min(6)) + 20 {
                            let p: Vec<R> = (0..n)
                                .map(|a| {
                                    let s = if t < 1 << n.min(6) {
                                        if (t >> a) & 1 == 0 {
                                            -1.0
                                        } else {
                                            1.0
                                        }
                                    } else {
                                        rng.random_range(-1.0..=1.0)
                                    };
                                    R::from_f64(x[a] + s * half[a])
                                })
                                .collect();
                            let v = R::from_f64(l.g[i]) + crate::ir::walk::dot(f, &p);
                            let v = v.to_f64();
                            match side {
                                Input::Low => assert!(v <= lo, "law {k} input {i}: {v} > {lo}"),
                                Input::High => assert!(v >= hi, "law {k} input {i}: {v} < {hi}"),
                                Input::Law(_) => unreachable!(),
                            }
                        }
                    }
                }
            }
        }
        assert!(
            decided > clear && clear > 0,
            "decided {decided}, clear of the bound {clear}"
        );
    }

    #[test]
    fn a_bound_decided_on_a_box_holds_at_its_floats() {
        for name in [
            "unicycle_paper",
            "coupled_masses",
            "double_integrator",
            "three_masses",
        ] {
            let law = shipped(name);
            bounds_hold_in_the_emitted_arithmetic::<f32>(&law);
            bounds_hold_in_the_emitted_arithmetic::<f64>(&law);
        }
    }
}
