//! A deadline that many threads read: once one of them sees it passed,
//! every later read says so without the clock, and the work unwinds.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// A deadline (or none) that remembers having passed.
#[derive(Debug)]
pub struct Latch {
    at: Option<Instant>,
    late: AtomicBool,
}

impl Latch {
    /// A latch for `at` (`None`: it never passes).
    pub fn new(at: Option<Instant>) -> Self {
        Latch {
            at,
            late: AtomicBool::new(false),
        }
    }

    /// Whether the deadline has passed (then every later call says so).
    pub fn passed(&self) -> bool {
        if self.late.load(Ordering::Relaxed) {
            return true;
        }
        let late = self.at.is_some_and(|d| Instant::now() > d);
        if late {
            self.late.store(true, Ordering::Relaxed);
        }
        late
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// No deadline never passes; a passed one stays passed.
    #[test]
    fn a_passed_deadline_stays_passed() {
        assert!(!Latch::new(None).passed());
        let soon = Latch::new(Some(Instant::now()));
        std::thread::sleep(std::time::Duration::from_millis(2));
        assert!(soon.passed() && soon.passed());
        let later = Latch::new(Instant::now().checked_add(std::time::Duration::from_secs(3600)));
        assert!(!later.passed());
    }
}
