//! The neighbour-message decoder: a corpus of malformed datagrams, each
//! refused for its own reason, and random bytes, all refused without a panic
//! and without changing an agent's state.

use formation::net::agent::{Agent, AgentParams, Role};
use formation::net::wire::{
    crc32, decode, encode, Expect, NeighbourMessage, RejectReason, MESSAGE_LEN, VERSION,
};
use formation::{LinearFeedback, PlatoonParams, RobotParams};
use proptest::prelude::*;

const ROBOTS: u16 = 5;
const EXPECT: Expect = Expect { robots: ROBOTS };

fn valid() -> NeighbourMessage {
    NeighbourMessage {
        robot: 1,
        robots: ROBOTS,
        flags: 0,
        seq: 9,
        timestamp_us: 900_000,
        pose: [-1.0, 0.02, 0.01],
        error: [0.001, -0.002, 0.0],
        v: 0.3,
        omega: 0.0,
    }
}

/// Re-seal bytes 0..84 with a correct CRC, so a test reaches the checks
/// behind the checksum.
fn reseal(mut b: Vec<u8>) -> Vec<u8> {
    let crc = crc32(&b[..84]);
    b[84..88].copy_from_slice(&crc.to_le_bytes());
    b
}

fn corpus() -> Vec<(&'static str, Vec<u8>, RejectReason)> {
    let good = encode(&valid()).to_vec();
    let mut out = vec![
        ("empty", vec![], RejectReason::Length),
        (
            "one byte short",
            good[..MESSAGE_LEN - 1].to_vec(),
            RejectReason::Length,
        ),
        (
            "one byte long",
            [good.clone(), vec![0]].concat(),
            RejectReason::Length,
        ),
        (
            "two messages",
            [good.clone(), good.clone()].concat(),
            RejectReason::Length,
        ),
        ("zeros", vec![0; MESSAGE_LEN], RejectReason::Magic),
    ];
    let mut b = good.clone();
    b[0] = b'X';
    out.push(("bad magic", reseal(b), RejectReason::Magic));
    let mut b = good.clone();
    b[2] = VERSION + 1;
    out.push(("future version", reseal(b), RejectReason::Version));
    let mut b = good.clone();
    b[2] = 0;
    out.push(("version 0", reseal(b), RejectReason::Version));
    let mut b = good.clone();
    b[30] ^= 0x10;
    out.push(("flipped bit in y", b, RejectReason::Checksum));
    let mut b = good.clone();
    b[86] ^= 0xFF;
    out.push(("damaged checksum", b, RejectReason::Checksum));
    let mut b = good.clone();
    b[3] = 0x80;
    out.push(("unknown flag", reseal(b), RejectReason::Flags));
    let mut m = valid();
    m.robot = ROBOTS;
    out.push((
        "id beyond platoon",
        encode(&m).to_vec(),
        RejectReason::RobotId,
    ));
    let mut m = valid();
    m.robots = ROBOTS + 1;
    out.push((
        "other platoon size",
        encode(&m).to_vec(),
        RejectReason::RobotId,
    ));
    for (name, field) in [("NaN x", 20usize), ("NaN theta_e", 60), ("NaN omega", 76)] {
        let mut b = good.clone();
        b[field..field + 8].copy_from_slice(&f64::NAN.to_le_bytes());
        out.push((name, reseal(b), RejectReason::NonFinite));
    }
    let mut b = good.clone();
    b[68..76].copy_from_slice(&f64::INFINITY.to_le_bytes());
    out.push(("infinite v", reseal(b), RejectReason::NonFinite));
    let mut b = good;
    b[12..20].copy_from_slice(&f64::NEG_INFINITY.to_le_bytes()[..8]);
    // Bytes of a float in the timestamp are just a large u64: still valid.
    out.push(("float bits in timestamp", reseal(b), RejectReason::Source));
    out
}

fn pursuer(id: u16) -> Agent {
    let law = LinearFeedback {
        gain: [[1.0, 0.0, 0.0], [0.0, 3.0, 2.0]],
        limit: [0.3, 1.0],
    };
    Agent::new(
        id,
        ROBOTS,
        Role::Pursuer(Box::new(law)),
        AgentParams::for_sampling_time(0.1),
        PlatoonParams::default(),
        RobotParams::default(),
    )
}

#[test]
fn every_malformed_datagram_is_refused_for_its_reason() {
    for (name, bytes, reason) in corpus() {
        let decoded = decode(&bytes, &EXPECT);
        if reason == RejectReason::Source {
            // Well formed: the decoder takes it; only its origin can refuse it.
            assert!(decoded.is_ok(), "{name}: {decoded:?}");
            continue;
        }
        assert_eq!(decoded, Err(reason), "{name}");
    }
}

#[test]
fn agent_counts_each_refusal_and_keeps_its_state() {
    let mut agent = pursuer(2);
    // Robot 1's valid message, from robot 1's socket: taken.
    agent.receive(Some(1), &encode(&valid())).unwrap();
    let before = agent.tracks();
    let mut expected = std::collections::BTreeMap::new();
    for (name, bytes, reason) in corpus() {
        // Arriving from a stranger's address (None), or for Source cases.
        let got = agent.receive(None, &bytes);
        assert_eq!(got, Err(reason), "{name}");
        *expected.entry(reason).or_insert(0u64) += 1;
        assert_eq!(agent.tracks(), before, "{name} changed the agent");
    }
    // A valid message from a robot that is not a neighbour, from its socket.
    let mut m = valid();
    m.robot = 4;
    assert_eq!(
        agent.receive(Some(4), &encode(&m)),
        Err(RejectReason::RobotId)
    );
    *expected.entry(RejectReason::RobotId).or_insert(0) += 1;
    // The front neighbour's message arriving from the back neighbour's socket.
    assert_eq!(
        agent.receive(Some(3), &encode(&valid())),
        Err(RejectReason::Source)
    );
    *expected.entry(RejectReason::Source).or_insert(0) += 1;
    for r in RejectReason::ALL {
        let want = expected.get(&r).copied().unwrap_or(0);
        assert_eq!(agent.stats().rejected.get(r), want, "{r}");
    }
    assert_eq!(agent.stats().received, 1);
    assert_eq!(agent.tracks(), before);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(4000))]

    /// Random bytes of any length: refused, no panic, no state change.
    #[test]
    fn random_bytes_are_refused(bytes in proptest::collection::vec(any::<u8>(), 0..200)) {
        prop_assert!(decode(&bytes, &EXPECT).is_err());
        let mut agent = pursuer(2);
        agent.receive(Some(1), &encode(&valid())).unwrap();
        let before = agent.tracks();
        prop_assert!(agent.receive(Some(1), &bytes).is_err());
        prop_assert_eq!(agent.tracks(), before);
        prop_assert_eq!(agent.stats().rejected.total(), 1);
    }

    /// A valid message with random bytes in its body but the right header:
    /// the checksum refuses it unless the CRC happens to match.
    #[test]
    fn random_bodies_behind_a_good_header_are_refused(body in proptest::collection::vec(any::<u8>(), 84)) {
        let mut b = encode(&valid()).to_vec();
        b[4..88].copy_from_slice(&body);
        prop_assert_eq!(decode(&b, &EXPECT), Err(RejectReason::Checksum));
    }

    /// Any field values round-trip exactly, and the decoded message is the one encoded.
    #[test]
    fn round_trip(robot in 0u16..ROBOTS, seq in any::<u32>(), ts in any::<u64>(),
                  reals in proptest::array::uniform8(-1e6f64..1e6), flags in 0u8..4) {
        let m = NeighbourMessage {
            robot, robots: ROBOTS, flags, seq, timestamp_us: ts,
            pose: [reals[0], reals[1], reals[2]],
            error: [reals[3], reals[4], reals[5]],
            v: reals[6], omega: reals[7],
        };
        prop_assert_eq!(decode(&encode(&m), &EXPECT), Ok(m));
    }
}

#[test]
fn garbage_generator_output_is_all_refused() {
    let mut g = formation::net::flood::Garbage::new(5, 2, ROBOTS);
    let mut agent = pursuer(2);
    let before = agent.tracks();
    for _ in 0..5000 {
        assert!(agent.receive(None, &g.next_datagram()).is_err());
    }
    assert_eq!(agent.tracks(), before);
    assert_eq!(agent.stats().rejected.total(), 5000);
}
