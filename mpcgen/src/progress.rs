//! Progress of a solve on the terminal: regions found, exploration queue
//! length and elapsed time, as one indicatif status line on standard error.
//!
//! Shown only when standard error is a terminal and `--quiet` is not given;
//! otherwise every call is a no-op on a hidden bar. [`Progress::update`] is
//! called once per region, so it only stores two counters atomically;
//! indicatif redraws at its own rate ([`REFRESH_HZ`]).

use std::io::IsTerminal;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::Duration;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressState, ProgressStyle};

/// Redraws per second: smooth for the eye, negligible next to the solver.
pub const REFRESH_HZ: u8 = 10;

/// Status-line layout; `{queue}` is the custom key defined in [`Progress::new`].
const TEMPLATE: &str = "{spinner} {elapsed_precise} regions {pos} queue {queue}";

/// A live progress line of the mpQP exploration (hidden when not wanted).
#[derive(Debug)]
pub struct Progress {
    bar: ProgressBar,
    queue: Arc<AtomicUsize>,
}

impl Progress {
    /// A progress line on standard error, drawn only when it is a terminal
    /// and `quiet` is false.
    pub fn new(quiet: bool) -> Self {
        let shown = !quiet && std::io::stderr().is_terminal();
        Self::with_target(if shown {
            ProgressDrawTarget::stderr_with_hz(REFRESH_HZ)
        } else {
            ProgressDrawTarget::hidden()
        })
    }

    fn with_target(target: ProgressDrawTarget) -> Self {
        let queue = Arc::new(AtomicUsize::new(0));
        let q = Arc::clone(&queue);
        let style = ProgressStyle::with_template(TEMPLATE)
            .unwrap_or_else(|_| ProgressStyle::default_spinner())
            .with_key(
                "queue",
                move |_: &ProgressState, w: &mut dyn std::fmt::Write| {
                    let _ = write!(w, "{}", q.load(Ordering::Relaxed));
                },
            );
        let bar = ProgressBar::with_draw_target(None, target).with_style(style);
        if !bar.is_hidden() {
            bar.enable_steady_tick(Duration::from_millis(1000 / REFRESH_HZ as u64));
        }
        Progress { bar, queue }
    }

    /// Whether the line is drawn at all.
    pub fn is_shown(&self) -> bool {
        !self.bar.is_hidden()
    }

    /// Records `regions` found so far and `queue` candidates waiting.
    pub fn update(&self, regions: usize, queue: usize) {
        self.queue.store(queue, Ordering::Relaxed);
        self.bar.set_position(regions as u64);
    }

    /// Regions recorded by the last [`Progress::update`].
    pub fn regions(&self) -> usize {
        self.bar.position() as usize
    }

    /// Queue length recorded by the last [`Progress::update`].
    pub fn queue(&self) -> usize {
        self.queue.load(Ordering::Relaxed)
    }

    /// Removes the line (the caller prints its own summary).
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quiet_progress_is_hidden_and_keeps_counts() {
        let p = Progress::new(true);
        assert!(!p.is_shown());
        p.update(17, 4);
        p.update(18, 3);
        assert_eq!((p.regions(), p.queue()), (18, 3));
        p.finish();
    }

    #[test]
    fn template_parses() {
        assert!(ProgressStyle::with_template(TEMPLATE).is_ok());
    }
}
