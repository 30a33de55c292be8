//! Fault injection on the sending side of a [`Transport`]: loss (independent
//! or bursty after Gilbert-Elliott), delay with jitter, duplication and
//! reordering, all drawn from one seeded generator per agent so that a run is
//! reproducible.
//!
//! Time is counted in control steps ("ticks"): a datagram offered at tick `k`
//! is sent at the [`FaultLayer::flush`] of tick `k + delay` (or later when
//! jittered or reordered). The run converts `--delay-ms` to ticks by rounding
//! up to whole sampling periods.
//!
//! Gilbert-Elliott: each link (sender → receiver) is a two-state Markov chain
//! stepped once per datagram; in the good state a datagram is lost with
//! probability `loss`, in the bad state with `loss_bad`; the chain moves good
//! → bad with `p_good_to_bad` and bad → good with `p_bad_to_good`, so bursts
//! last `1 / p_bad_to_good` datagrams on average.

use std::collections::BTreeMap;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::transport::{NetError, Transport};
use super::wire::RobotId;

/// Longest delay plus jitter accepted, in ticks: beyond this a datagram is
/// useless to a controller and the queue would only grow.
pub const MAX_DELAY_TICKS: u32 = 1000;

/// The bursty part of the loss model (Gilbert-Elliott).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GilbertElliott {
    /// Probability per datagram of moving from the good to the bad state.
    pub p_good_to_bad: f64,
    /// Probability per datagram of moving from the bad to the good state.
    pub p_bad_to_good: f64,
    /// Loss probability in the bad state.
    pub loss_bad: f64,
}

/// What the network does wrong.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultConfig {
    /// Loss probability per datagram (in the good state when bursty).
    pub loss: f64,
    /// Bursty loss on top of `loss`, if any.
    pub burst: Option<GilbertElliott>,
    /// Fixed delay in ticks.
    pub delay_ticks: u32,
    /// Extra delay drawn uniformly from `0..=jitter_ticks`.
    pub jitter_ticks: u32,
    /// Probability that a datagram is sent twice.
    pub duplicate: f64,
    /// Probability that a datagram is held one tick and sent after the next one.
    pub reorder: f64,
    /// Seed of the generators.
    pub seed: u64,
}

impl Default for FaultConfig {
    fn default() -> Self {
        FaultConfig {
            loss: 0.0,
            burst: None,
            delay_ticks: 0,
            jitter_ticks: 0,
            duplicate: 0.0,
            reorder: 0.0,
            seed: 0,
        }
    }
}

/// A fault setting out of range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: {problem}")]
pub struct FaultConfigError {
    /// The option at fault (as spelled on the command line).
    pub field: &'static str,
    /// What is wrong with it.
    pub problem: String,
}

impl FaultConfig {
    /// Check every probability is in [0, 1] and the delay is bounded.
    pub fn validate(&self) -> Result<(), FaultConfigError> {
        let prob = |field: &'static str, p: f64| {
            if (0.0..=1.0).contains(&p) {
                Ok(())
            } else {
                Err(FaultConfigError {
                    field,
                    problem: format!("must be a probability in [0, 1], got {p}"),
                })
            }
        };
        prob("--loss", self.loss)?;
        prob("--duplicate", self.duplicate)?;
        prob("--reorder", self.reorder)?;
        if let Some(b) = &self.burst {
            prob("--burst (p_good_to_bad)", b.p_good_to_bad)?;
            prob("--burst (p_bad_to_good)", b.p_bad_to_good)?;
            prob("--burst (loss_bad)", b.loss_bad)?;
        }
        let total = u64::from(self.delay_ticks) + u64::from(self.jitter_ticks);
        if total > u64::from(MAX_DELAY_TICKS) {
            return Err(FaultConfigError {
                field: "--delay-ms",
                problem: format!("delay plus jitter is {total} steps, at most {MAX_DELAY_TICKS}"),
            });
        }
        Ok(())
    }
}

/// Counters of what the fault layer did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FaultStats {
    /// Datagrams handed to the layer.
    pub offered: u64,
    /// Datagrams it discarded (loss).
    pub dropped: u64,
    /// Extra copies it made.
    pub duplicated: u64,
    /// Datagrams it held back one tick behind a newer one.
    pub reordered: u64,
    /// Datagrams sent later than the tick they were offered.
    pub delayed: u64,
    /// Datagrams passed to the transport.
    pub transmitted: u64,
}

impl FaultStats {
    /// Add another agent's counters.
    pub fn merge(&mut self, o: &FaultStats) {
        self.offered += o.offered;
        self.dropped += o.dropped;
        self.duplicated += o.duplicated;
        self.reordered += o.reordered;
        self.delayed += o.delayed;
        self.transmitted += o.transmitted;
    }
}

#[derive(Debug)]
struct Pending {
    release: u64,
    /// 0 for ordinary datagrams, 1 for reordered ones: these go after the
    /// datagrams offered in their release tick.
    class: u8,
    order: u64,
    to: RobotId,
    bytes: Vec<u8>,
}

/// A transport with faults injected on the way out.
#[derive(Debug)]
pub struct FaultLayer<T> {
    inner: T,
    cfg: FaultConfig,
    rng: ChaCha8Rng,
    /// Gilbert-Elliott state per destination: `true` = bad.
    bad: BTreeMap<RobotId, bool>,
    pending: Vec<Pending>,
    next_order: u64,
    stats: FaultStats,
}

/// Mix an agent id into the seed (splitmix64 finaliser) so agents draw
/// independent streams from one `--seed`.
fn agent_seed(seed: u64, id: RobotId) -> u64 {
    let mut z = seed ^ (u64::from(id) + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl<T: Transport> FaultLayer<T> {
    /// Wrap `inner`; `cfg` must have passed [`FaultConfig::validate`].
    pub fn new(inner: T, cfg: FaultConfig) -> Self {
        let rng = ChaCha8Rng::seed_from_u64(agent_seed(cfg.seed, inner.id()));
        FaultLayer {
            inner,
            cfg,
            rng,
            bad: BTreeMap::new(),
            pending: Vec::new(),
            next_order: 0,
            stats: FaultStats::default(),
        }
    }

    /// The wrapped transport (for receiving).
    pub fn inner_mut(&mut self) -> &mut T {
        &mut self.inner
    }

    /// What the layer has done so far.
    pub fn stats(&self) -> FaultStats {
        self.stats
    }

    /// Datagrams waiting for their release tick.
    pub fn pending(&self) -> usize {
        self.pending.len()
    }

    fn lost(&mut self, to: RobotId) -> bool {
        let mut p = self.cfg.loss;
        if let Some(ge) = self.cfg.burst {
            let bad = self.bad.entry(to).or_insert(false);
            let u: f64 = self.rng.random();
            *bad = if *bad {
                u >= ge.p_bad_to_good
            } else {
                u < ge.p_good_to_bad
            };
            if *bad {
                p = ge.loss_bad;
            }
        }
        let u: f64 = self.rng.random();
        u < p
    }

    fn release_tick(&mut self, tick: u64) -> u64 {
        let jitter = if self.cfg.jitter_ticks > 0 {
            self.rng.random_range(0..=self.cfg.jitter_ticks)
        } else {
            0
        };
        tick + u64::from(self.cfg.delay_ticks) + u64::from(jitter)
    }

    fn queue(&mut self, release: u64, class: u8, to: RobotId, bytes: &[u8], tick: u64) {
        if release > tick {
            self.stats.delayed += 1;
        }
        self.pending.push(Pending {
            release,
            class,
            order: self.next_order,
            to,
            bytes: bytes.to_vec(),
        });
        self.next_order += 1;
    }

    /// Hand one datagram for `to` to the layer at `tick`.
    pub fn offer(&mut self, tick: u64, to: RobotId, bytes: &[u8]) {
        self.stats.offered += 1;
        if self.lost(to) {
            self.stats.dropped += 1;
            return;
        }
        let u: f64 = self.rng.random();
        let (release, class) = if u < self.cfg.reorder {
            self.stats.reordered += 1;
            (self.release_tick(tick) + 1, 1)
        } else {
            (self.release_tick(tick), 0)
        };
        self.queue(release, class, to, bytes, tick);
        let u: f64 = self.rng.random();
        if u < self.cfg.duplicate {
            self.stats.duplicated += 1;
            let again = self.release_tick(tick);
            self.queue(again.max(release), class, to, bytes, tick);
        }
    }

    /// Send every datagram due at or before `tick`, in release order; returns
    /// how many went to each destination.
    pub fn flush(&mut self, tick: u64) -> Result<BTreeMap<RobotId, u32>, NetError> {
        let mut due: Vec<Pending> = Vec::new();
        let mut keep = Vec::with_capacity(self.pending.len());
        for p in self.pending.drain(..) {
            if p.release <= tick {
                due.push(p);
            } else {
                keep.push(p);
            }
        }
        self.pending = keep;
        due.sort_by_key(|p| (p.release, p.class, p.order));
        let mut sent = BTreeMap::new();
        for p in due {
            self.inner.send_to(p.to, &p.bytes)?;
            self.stats.transmitted += 1;
            *sent.entry(p.to).or_insert(0) += 1;
        }
        Ok(sent)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::net::transport::{InprocTransport, RECV_BUFFER_LEN};
    use std::time::Duration;

    /// Tolerance of an observed loss rate against its expectation: over
    /// 20 000 draws the standard deviation of a 20 % rate is 0.28 %, so
    /// 1.5 % is more than five deviations.
    const RATE_TOL: f64 = 0.015;

    fn drain(t: &mut InprocTransport) -> Vec<Vec<u8>> {
        let mut buf = [0u8; RECV_BUFFER_LEN];
        let mut out = Vec::new();
        while let Some(r) = t.recv_timeout(&mut buf, Duration::ZERO).unwrap() {
            out.push(buf[..r.len].to_vec());
        }
        out
    }

    fn layer(cfg: FaultConfig) -> (FaultLayer<InprocTransport>, InprocTransport) {
        let (mut ends, _) = InprocTransport::platoon(2);
        let rx = ends.pop().unwrap();
        (FaultLayer::new(ends.pop().unwrap(), cfg), rx)
    }

    #[test]
    fn independent_loss_rate_matches() {
        let (mut f, mut rx) = layer(FaultConfig {
            loss: 0.2,
            seed: 7,
            ..Default::default()
        });
        let n = 20_000u64;
        for k in 0..n {
            f.offer(k, 1, &k.to_le_bytes());
            f.flush(k).unwrap();
        }
        let got = drain(&mut rx).len() as u64;
        let s = f.stats();
        assert_eq!(s.offered, n);
        assert_eq!(s.dropped + got, n);
        assert_eq!(s.transmitted, got);
        let rate = s.dropped as f64 / n as f64;
        assert!((rate - 0.2).abs() < RATE_TOL, "loss rate {rate}");
    }

    #[test]
    fn gilbert_elliott_losses_come_in_bursts() {
        // Stationary bad share p_gb / (p_gb + p_bg) = 0.05 / 0.25 = 0.2, all lost
        // there: the same 20 % loss as above, but in runs of mean length 5.
        let ge = GilbertElliott {
            p_good_to_bad: 0.05,
            p_bad_to_good: 0.2,
            loss_bad: 1.0,
        };
        let (mut f, mut rx) = layer(FaultConfig {
            loss: 0.0,
            burst: Some(ge),
            seed: 3,
            ..Default::default()
        });
        let n = 20_000u64;
        let mut lost_run = 0u64;
        let mut runs = Vec::new();
        for k in 0..n {
            f.offer(k, 1, &k.to_le_bytes());
            f.flush(k).unwrap();
            if drain(&mut rx).is_empty() {
                lost_run += 1;
            } else if lost_run > 0 {
                runs.push(lost_run);
                lost_run = 0;
            }
        }
        let rate = f.stats().dropped as f64 / n as f64;
        assert!((rate - 0.2).abs() < 3.0 * RATE_TOL, "loss rate {rate}");
        let mean_run = runs.iter().sum::<u64>() as f64 / runs.len() as f64;
        // Independent 20 % loss would give runs of mean 1 / 0.8 = 1.25.
        assert!((mean_run - 5.0).abs() < 1.0, "mean burst length {mean_run}");
    }

    #[test]
    fn delay_holds_datagrams_for_whole_ticks() {
        let (mut f, mut rx) = layer(FaultConfig {
            delay_ticks: 2,
            ..Default::default()
        });
        f.offer(0, 1, b"a");
        assert!(f.flush(0).unwrap().is_empty());
        assert!(f.flush(1).unwrap().is_empty());
        assert_eq!(f.flush(2).unwrap().get(&1), Some(&1));
        assert_eq!(drain(&mut rx), vec![b"a".to_vec()]);
        assert_eq!(f.stats().delayed, 1);
    }

    #[test]
    fn reorder_sends_the_older_datagram_after_the_newer() {
        let (mut f, mut rx) = layer(FaultConfig {
            reorder: 1.0,
            ..Default::default()
        });
        f.offer(0, 1, b"old");
        f.flush(0).unwrap();
        // Reordering everything would hold "new" as well; switch it off.
        f.cfg.reorder = 0.0;
        f.offer(1, 1, b"new");
        f.flush(1).unwrap();
        assert_eq!(drain(&mut rx), vec![b"new".to_vec(), b"old".to_vec()]);
    }

    #[test]
    fn duplicate_sends_twice() {
        let (mut f, mut rx) = layer(FaultConfig {
            duplicate: 1.0,
            ..Default::default()
        });
        f.offer(0, 1, b"x");
        assert_eq!(f.flush(0).unwrap().get(&1), Some(&2));
        assert_eq!(drain(&mut rx).len(), 2);
    }

    #[test]
    fn same_seed_same_faults() {
        let cfg = FaultConfig {
            loss: 0.3,
            jitter_ticks: 3,
            duplicate: 0.1,
            reorder: 0.1,
            seed: 11,
            ..Default::default()
        };
        let run = || {
            let (mut f, mut rx) = layer(cfg);
            let mut seen = Vec::new();
            for k in 0..500u64 {
                f.offer(k, 1, &k.to_le_bytes());
                f.flush(k).unwrap();
                seen.extend(drain(&mut rx));
            }
            seen
        };
        assert_eq!(run(), run());
    }

    #[test]
    fn validate_names_the_option() {
        let e = FaultConfig {
            loss: 1.5,
            ..Default::default()
        }
        .validate()
        .unwrap_err();
        assert_eq!(e.field, "--loss");
        let e = FaultConfig {
            delay_ticks: 2000,
            ..Default::default()
        }
        .validate()
        .unwrap_err();
        assert_eq!(e.field, "--delay-ms");
    }
}
