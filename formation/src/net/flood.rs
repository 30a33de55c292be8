//! Garbage datagrams, as a hostile or broken host on the network would send
//! them: random bytes of random length, and near misses of a valid message
//! (right length with a bad checksum, a wrong version, a non-finite number,
//! a stranger's robot id, and well-formed messages that claim to come from a
//! neighbour but arrive from another address).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::wire::{encode, NeighbourMessage, RobotId, MESSAGE_LEN};

/// Longest random datagram produced, bytes.
pub const MAX_GARBAGE_LEN: usize = 300;

/// A seeded source of garbage aimed at robot `target` of a platoon of `robots`.
#[derive(Debug, Clone)]
pub struct Garbage {
    rng: ChaCha8Rng,
    target: RobotId,
    robots: u16,
}

impl Garbage {
    /// Garbage for `target` in a platoon of `robots`, from `seed`.
    pub fn new(seed: u64, target: RobotId, robots: u16) -> Self {
        Garbage {
            rng: ChaCha8Rng::seed_from_u64(seed),
            target,
            robots,
        }
    }

    fn plausible(&mut self) -> NeighbourMessage {
        let front = self.target.saturating_sub(1);
        NeighbourMessage {
            robot: front,
            robots: self.robots,
            flags: 0,
            seq: self.rng.random(),
            timestamp_us: self.rng.random(),
            pose: [self.rng.random(), self.rng.random(), self.rng.random()],
            error: [0.0; 3],
            v: self.rng.random_range(-5.0..5.0),
            omega: self.rng.random_range(-5.0..5.0),
        }
    }

    /// The next garbage datagram.
    pub fn next_datagram(&mut self) -> Vec<u8> {
        match self.rng.random_range(0..7u8) {
            0 => {
                let len = self.rng.random_range(0..=MAX_GARBAGE_LEN);
                (0..len).map(|_| self.rng.random()).collect()
            }
            1 => (0..MESSAGE_LEN).map(|_| self.rng.random()).collect(),
            2 => {
                let mut b = encode(&self.plausible()).to_vec();
                let i = self.rng.random_range(0..MESSAGE_LEN);
                b[i] ^= 1 << self.rng.random_range(0..8u32);
                b
            }
            3 => {
                let mut m = self.plausible();
                m.v = f64::NAN;
                encode(&m).to_vec()
            }
            4 => {
                let mut m = self.plausible();
                m.robot = self.robots.wrapping_add(self.rng.random_range(0..100));
                encode(&m).to_vec()
            }
            5 => {
                let mut b = encode(&self.plausible()).to_vec();
                b.truncate(self.rng.random_range(0..MESSAGE_LEN));
                b
            }
            // A valid message claiming to be the front neighbour: only its
            // source address gives it away.
            _ => encode(&self.plausible()).to_vec(),
        }
    }
}
