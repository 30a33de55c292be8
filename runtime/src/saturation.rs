//! Saturation of an input vector to per-entry limits.

use crate::scalar::Scalar;

/// Why a pair of limit vectors was rejected.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum InputBoundsError {
    /// `min[index]` or `max[index]` is NaN.
    NotANumber {
        /// Offending entry.
        index: usize,
    },
    /// `min[index] > max[index]`.
    Empty {
        /// Offending entry.
        index: usize,
    },
}

impl core::fmt::Display for InputBoundsError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            InputBoundsError::NotANumber { index } => write!(f, "limit {index} is NaN"),
            InputBoundsError::Empty { index } => write!(f, "limit {index}: min is above max"),
        }
    }
}

/// Per-entry limits `min ≤ u ≤ max`; infinite entries mean unbounded.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InputBounds<R, const N: usize> {
    min: [R; N],
    max: [R; N],
}

impl<R: Scalar, const N: usize> InputBounds<R, N> {
    /// Limits `min ≤ u ≤ max`, checked: no NaN, `min[i] ≤ max[i]`.
    pub fn new(min: [R; N], max: [R; N]) -> Result<Self, InputBoundsError> {
        for (index, (lo, hi)) in min.iter().zip(max.iter()).enumerate() {
            if lo.is_nan() || hi.is_nan() {
                return Err(InputBoundsError::NotANumber { index });
            }
            if lo > hi {
                return Err(InputBoundsError::Empty { index });
            }
        }
        Ok(InputBounds { min, max })
    }

    /// Symmetric limits `−limit ≤ u ≤ limit`.
    pub fn symmetric(limit: [R; N]) -> Result<Self, InputBoundsError> {
        let mut min = limit;
        for m in min.iter_mut() {
            *m = -*m;
        }
        Self::new(min, limit)
    }

    /// No limits (every entry in (−∞, ∞)).
    pub fn unbounded() -> Self {
        let inf = R::ONE / R::ZERO;
        InputBounds {
            min: [-inf; N],
            max: [inf; N],
        }
    }

    /// Lower limits.
    pub fn min(&self) -> &[R; N] {
        &self.min
    }

    /// Upper limits.
    pub fn max(&self) -> &[R; N] {
        &self.max
    }

    /// Clamps `u` into the limits in place; returns whether any entry moved.
    /// `u` must be finite (the controller checks before calling).
    pub fn clamp(&self, u: &mut [R; N]) -> bool {
        let mut moved = false;
        for ((ui, &lo), &hi) in u.iter_mut().zip(self.min.iter()).zip(self.max.iter()) {
            if *ui < lo {
                *ui = lo;
                moved = true;
            } else if *ui > hi {
                *ui = hi;
                moved = true;
            }
        }
        moved
    }

    /// Whether `u` lies within the limits.
    pub fn contains(&self, u: &[R; N]) -> bool {
        u.iter()
            .zip(self.min.iter().zip(self.max.iter()))
            .all(|(ui, (lo, hi))| lo <= ui && ui <= hi)
    }
}

#[cfg(test)]
mod tests {
    use super::{InputBounds, InputBoundsError};

    #[test]
    fn clamp_moves_only_entries_outside() {
        let b = InputBounds::new([-1.0, 0.0], [1.0, 2.0]).unwrap();
        let mut u = [0.5, 1.0];
        assert!(!b.clamp(&mut u));
        assert_eq!(u, [0.5, 1.0]);
        let mut u = [-3.0, 2.5];
        assert!(b.clamp(&mut u));
        assert_eq!(u, [-1.0, 2.0]);
        assert!(b.contains(&u));
    }

    #[test]
    fn bad_limits_are_rejected_with_the_entry() {
        assert_eq!(
            InputBounds::new([0.0, 1.0], [1.0, 0.5]),
            Err(InputBoundsError::Empty { index: 1 })
        );
        assert_eq!(
            InputBounds::new([f32::NAN], [1.0]),
            Err(InputBoundsError::NotANumber { index: 0 })
        );
    }

    #[test]
    fn unbounded_never_clamps() {
        let b = InputBounds::<f64, 2>::unbounded();
        let mut u = [1e300, -1e300];
        assert!(!b.clamp(&mut u));
        assert_eq!(u, [1e300, -1e300]);
    }
}
