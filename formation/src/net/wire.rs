//! The neighbour message on the wire: one fixed-size, little-endian,
//! versioned datagram per robot per step (paper, section 5: each robot sends
//! its state and input information `(x_e, y_e, θ_e, v, ω)` to its neighbours).
//!
//! Layout of version 1 ([`MESSAGE_LEN`] = 88 bytes; `formation/docs/wire-format.md`
//! documents it byte by byte):
//!
//! | offset | size | field |
//! | --- | --- | --- |
//! | 0 | 2 | magic `b"FM"` |
//! | 2 | 1 | version, [`VERSION`] |
//! | 3 | 1 | flags ([`FLAG_FRONT_LOST`], [`FLAG_STOPPING`]; other bits zero) |
//! | 4 | 2 | robot id `u16` (0 = leader) |
//! | 6 | 2 | platoon size `u16` as the sender knows it |
//! | 8 | 4 | sequence number `u32`, one per step |
//! | 12 | 8 | timestamp `u64`, microseconds of the sender's sample time |
//! | 20 | 24 | pose `x, y, θ` as `f64` (m, m, rad, world frame) |
//! | 44 | 24 | error state `x_e, y_e, θ_e` as `f64` (eq. 20-27) |
//! | 68 | 16 | inputs `v, ω` as `f64` (m/s, rad/s) applied from the timestamp on |
//! | 84 | 4 | CRC-32 (IEEE 802.3) of bytes 0..84 |
//!
//! [`decode`] is a pure function: it never panics and never allocates, and
//! every refusal carries a [`RejectReason`] that a [`RejectCounts`] tallies.

/// Size of every version-1 message in bytes.
pub const MESSAGE_LEN: usize = 88;
/// The two bytes that open every message (`"FM"`, for formation).
pub const MAGIC: [u8; 2] = *b"FM";
/// The wire version this code writes and accepts.
pub const VERSION: u8 = 1;
/// Flag: the sender has lost its front neighbour's data and is degrading.
pub const FLAG_FRONT_LOST: u8 = 0b0000_0001;
/// Flag: the sender's speed cap is below its nominal limit (slowing or stopped).
pub const FLAG_STOPPING: u8 = 0b0000_0010;
/// Bits of the flags byte that version 1 defines; any other bit set is refused.
const KNOWN_FLAGS: u8 = FLAG_FRONT_LOST | FLAG_STOPPING;
/// Offset of the checksum: it covers every byte before it.
const CRC_OFFSET: usize = 84;

/// Identifier of a robot in the platoon (0 = leader).
pub type RobotId = u16;

/// One robot's state and input information as carried by a datagram.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NeighbourMessage {
    /// Sender's robot id.
    pub robot: RobotId,
    /// Platoon size as the sender knows it.
    pub robots: u16,
    /// Flags ([`FLAG_FRONT_LOST`], [`FLAG_STOPPING`]).
    pub flags: u8,
    /// Sequence number: the sender's step counter.
    pub seq: u32,
    /// Sender's sample time in microseconds.
    pub timestamp_us: u64,
    /// World-frame pose `[x, y, θ]` at the timestamp.
    pub pose: [f64; 3],
    /// Neighbour-referenced error state `[x_e, y_e, θ_e]` (eq. 20-27).
    pub error: [f64; 3],
    /// Linear velocity `v` applied from the timestamp on.
    pub v: f64,
    /// Angular velocity `ω` applied from the timestamp on.
    pub omega: f64,
}

/// Why a datagram was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum RejectReason {
    /// Not exactly [`MESSAGE_LEN`] bytes.
    Length,
    /// Does not start with [`MAGIC`].
    Magic,
    /// A version other than [`VERSION`].
    Version,
    /// The CRC-32 does not match the contents.
    Checksum,
    /// A flag bit that version 1 does not define.
    Flags,
    /// Robot id not in the platoon, platoon size not ours, or not a neighbour.
    RobotId,
    /// A pose, error or input field is NaN or infinite.
    NonFinite,
    /// Arrived from an address that is not the claimed robot's socket.
    Source,
}

impl RejectReason {
    /// Every reason, in the order used by [`RejectCounts`].
    pub const ALL: [RejectReason; 8] = [
        RejectReason::Length,
        RejectReason::Magic,
        RejectReason::Version,
        RejectReason::Checksum,
        RejectReason::Flags,
        RejectReason::RobotId,
        RejectReason::NonFinite,
        RejectReason::Source,
    ];

    /// Short snake_case name used in the metrics JSON.
    pub fn name(self) -> &'static str {
        match self {
            RejectReason::Length => "length",
            RejectReason::Magic => "magic",
            RejectReason::Version => "version",
            RejectReason::Checksum => "checksum",
            RejectReason::Flags => "flags",
            RejectReason::RobotId => "robot_id",
            RejectReason::NonFinite => "non_finite",
            RejectReason::Source => "source",
        }
    }

    fn index(self) -> usize {
        self as usize
    }
}

impl std::fmt::Display for RejectReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Tally of refused datagrams per [`RejectReason`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RejectCounts {
    counts: [u64; RejectReason::ALL.len()],
}

impl RejectCounts {
    /// Count one refusal.
    pub fn record(&mut self, reason: RejectReason) {
        self.counts[reason.index()] += 1;
    }

    /// Refusals for one reason.
    pub fn get(&self, reason: RejectReason) -> u64 {
        self.counts[reason.index()]
    }

    /// All refusals.
    pub fn total(&self) -> u64 {
        self.counts.iter().sum()
    }

    /// Add another tally into this one.
    pub fn merge(&mut self, other: &RejectCounts) {
        for (a, b) in self.counts.iter_mut().zip(other.counts.iter()) {
            *a += b;
        }
    }
}

/// What the receiver knows before reading a datagram.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Expect {
    /// Platoon size; a message must carry this size and an id below it.
    pub robots: u16,
}

/// Write `msg` into a fixed-size datagram.
pub fn encode(msg: &NeighbourMessage) -> [u8; MESSAGE_LEN] {
    let mut out = [0u8; MESSAGE_LEN];
    out[0..2].copy_from_slice(&MAGIC);
    out[2] = VERSION;
    out[3] = msg.flags & KNOWN_FLAGS;
    out[4..6].copy_from_slice(&msg.robot.to_le_bytes());
    out[6..8].copy_from_slice(&msg.robots.to_le_bytes());
    out[8..12].copy_from_slice(&msg.seq.to_le_bytes());
    out[12..20].copy_from_slice(&msg.timestamp_us.to_le_bytes());
    let reals = [
        msg.pose[0],
        msg.pose[1],
        msg.pose[2],
        msg.error[0],
        msg.error[1],
        msg.error[2],
        msg.v,
        msg.omega,
    ];
    for (i, r) in reals.iter().enumerate() {
        let at = 20 + 8 * i;
        out[at..at + 8].copy_from_slice(&r.to_le_bytes());
    }
    let crc = crc32(&out[..CRC_OFFSET]);
    out[CRC_OFFSET..].copy_from_slice(&crc.to_le_bytes());
    out
}

/// Read a datagram, refusing anything that is not a well-formed version-1
/// message from a robot of a platoon of `expect.robots`.
pub fn decode(bytes: &[u8], expect: &Expect) -> Result<NeighbourMessage, RejectReason> {
    let b: &[u8; MESSAGE_LEN] = bytes.try_into().map_err(|_| RejectReason::Length)?;
    if b[0..2] != MAGIC {
        return Err(RejectReason::Magic);
    }
    if b[2] != VERSION {
        return Err(RejectReason::Version);
    }
    let crc = u32::from_le_bytes([b[84], b[85], b[86], b[87]]);
    if crc != crc32(&b[..CRC_OFFSET]) {
        return Err(RejectReason::Checksum);
    }
    let flags = b[3];
    if flags & !KNOWN_FLAGS != 0 {
        return Err(RejectReason::Flags);
    }
    let robot = u16::from_le_bytes([b[4], b[5]]);
    let robots = u16::from_le_bytes([b[6], b[7]]);
    if robots != expect.robots || robot >= robots {
        return Err(RejectReason::RobotId);
    }
    let seq = u32::from_le_bytes([b[8], b[9], b[10], b[11]]);
    let mut ts = [0u8; 8];
    ts.copy_from_slice(&b[12..20]);
    let timestamp_us = u64::from_le_bytes(ts);
    let mut reals = [0.0f64; 8];
    for (i, r) in reals.iter_mut().enumerate() {
        let at = 20 + 8 * i;
        let mut f = [0u8; 8];
        f.copy_from_slice(&b[at..at + 8]);
        *r = f64::from_le_bytes(f);
        if !r.is_finite() {
            return Err(RejectReason::NonFinite);
        }
    }
    Ok(NeighbourMessage {
        robot,
        robots,
        flags,
        seq,
        timestamp_us,
        pose: [reals[0], reals[1], reals[2]],
        error: [reals[3], reals[4], reals[5]],
        v: reals[6],
        omega: reals[7],
    })
}

/// CRC-32 (IEEE 802.3, reflected polynomial 0xEDB88320, init and final xor
/// 0xFFFFFFFF), bitwise: 84 bytes per message do not need a table.
pub fn crc32(data: &[u8]) -> u32 {
    let mut crc = 0xFFFF_FFFFu32;
    for &byte in data {
        crc ^= u32::from(byte);
        for _ in 0..8 {
            let mask = (crc & 1).wrapping_neg();
            crc = (crc >> 1) ^ (0xEDB8_8320 & mask);
        }
    }
    !crc
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> NeighbourMessage {
        NeighbourMessage {
            robot: 3,
            robots: 10,
            flags: FLAG_FRONT_LOST,
            seq: 77,
            timestamp_us: 7_700_000,
            pose: [1.5, -2.25, 0.125],
            error: [0.01, -0.02, 0.003],
            v: 0.3,
            omega: -0.05,
        }
    }

    #[test]
    fn crc32_matches_the_standard_check_value() {
        // The CRC catalogue's check value for "123456789" under CRC-32/ISO-HDLC.
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
    }

    /// The example of `formation/docs/wire-format.md`, built independently
    /// with Python's `struct.pack('<2sBBHHIQ8d', ...)` and `zlib.crc32`.
    const DOC_EXAMPLE: &str = "464d0101 03000a00 4d000000 207e7500 00000000 \
        000000000000f83f 00000000000002c0 000000000000c03f 7b14ae47e17a843f \
        7b14ae47e17a94bf fa7e6abc7493683f 333333333333d33f 9a9999999999a9bf 25a745c5";

    #[test]
    fn encoding_matches_the_documented_example() {
        let hex: String = DOC_EXAMPLE.split_whitespace().collect();
        let want: Vec<u8> = (0..hex.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(&hex[i..i + 2], 16).unwrap())
            .collect();
        assert_eq!(encode(&sample()).to_vec(), want);
    }

    #[test]
    fn round_trip_is_exact() {
        let m = sample();
        let bytes = encode(&m);
        assert_eq!(decode(&bytes, &Expect { robots: 10 }), Ok(m));
    }

    #[test]
    fn layout_is_little_endian_at_documented_offsets() {
        let bytes = encode(&sample());
        assert_eq!(&bytes[0..4], &[b'F', b'M', 1, FLAG_FRONT_LOST]);
        assert_eq!(&bytes[4..8], &[3, 0, 10, 0]);
        assert_eq!(&bytes[8..12], &[77, 0, 0, 0]);
        assert_eq!(&bytes[12..20], &7_700_000u64.to_le_bytes());
        assert_eq!(&bytes[20..28], &1.5f64.to_le_bytes());
        assert_eq!(&bytes[76..84], &(-0.05f64).to_le_bytes());
    }
}
