//! How agents move datagrams: a [`Transport`] trait, its UDP implementation
//! on `std::net` (one socket per agent on 127.0.0.1, unicast to neighbours)
//! and an in-process implementation for deterministic tests.
//!
//! A transport knows the address of every robot, so it can tell which robot
//! a datagram came from ([`Received::from`]); anything from an unknown
//! address is reported with `from: None` and refused by the agent as
//! [`RejectReason::Source`](super::wire::RejectReason::Source).

use std::collections::VecDeque;
use std::net::{Ipv4Addr, SocketAddr, UdpSocket};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use super::wire::RobotId;

/// Largest datagram read in one piece. Anything longer is cut to this size
/// by the socket, which is still not [`MESSAGE_LEN`](super::wire::MESSAGE_LEN)
/// long and so is refused for its length.
pub const RECV_BUFFER_LEN: usize = 2048;

/// Errors of the transports.
#[derive(Debug, thiserror::Error)]
pub enum NetError {
    /// A socket operation failed.
    #[error("udp socket {op}: {source}")]
    Io {
        /// Which operation (bind, send, receive, ...).
        op: &'static str,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// A send to a robot that the transport has no address for.
    #[error("no robot {0} in this network")]
    UnknownRobot(RobotId),
}

/// One datagram taken from the transport.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Received {
    /// The robot whose socket sent it, or `None` for any other source.
    pub from: Option<RobotId>,
    /// Bytes written into the caller's buffer.
    pub len: usize,
}

/// A datagram link from one agent to the robots of its platoon.
pub trait Transport: Send {
    /// This endpoint's robot id.
    fn id(&self) -> RobotId;
    /// Send one datagram to robot `to` (no delivery guarantee).
    fn send_to(&mut self, to: RobotId, datagram: &[u8]) -> Result<(), NetError>;
    /// Take the next datagram, waiting for one if `timeout` is not zero;
    /// `Ok(None)` when none came. The in-process transport waits `timeout`;
    /// UDP waits one slice of [`MAX_READ_WAIT`] whatever the timeout, so
    /// callers loop to their own deadline.
    fn recv_timeout(
        &mut self,
        buf: &mut [u8],
        timeout: Duration,
    ) -> Result<Option<Received>, NetError>;
}

/// UDP endpoint of one agent: a socket bound to 127.0.0.1 and the address of
/// every robot's socket.
#[derive(Debug)]
pub struct UdpTransport {
    id: RobotId,
    socket: UdpSocket,
    peers: Vec<SocketAddr>,
    mode: Option<ReadMode>,
}

/// How the socket is set to read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ReadMode {
    NonBlocking,
    Timeout(Duration),
}

/// Longest single blocking read: a caller waiting longer loops, so the
/// socket's timeout setting changes rarely (one value serves every wait).
pub const MAX_READ_WAIT: Duration = Duration::from_millis(20);

impl UdpTransport {
    /// Bind one socket per robot on 127.0.0.1 (ports chosen by the system)
    /// and give each the address table of all of them.
    pub fn bind_platoon(robots: u16) -> Result<Vec<UdpTransport>, NetError> {
        let io = |op| move |source| NetError::Io { op, source };
        let mut sockets = Vec::with_capacity(usize::from(robots));
        for _ in 0..robots {
            sockets.push(UdpSocket::bind((Ipv4Addr::LOCALHOST, 0)).map_err(io("bind"))?);
        }
        let peers = sockets
            .iter()
            .map(|s| s.local_addr().map_err(io("local_addr")))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(sockets
            .into_iter()
            .enumerate()
            .map(|(i, socket)| UdpTransport {
                id: i as RobotId,
                socket,
                peers: peers.clone(),
                mode: None,
            })
            .collect())
    }

    /// Address of this endpoint's socket (where a flood would be aimed).
    pub fn local_addr(&self) -> SocketAddr {
        self.peers[usize::from(self.id)]
    }
}

impl Transport for UdpTransport {
    fn id(&self) -> RobotId {
        self.id
    }

    fn send_to(&mut self, to: RobotId, datagram: &[u8]) -> Result<(), NetError> {
        let addr = *self
            .peers
            .get(usize::from(to))
            .ok_or(NetError::UnknownRobot(to))?;
        self.socket
            .send_to(datagram, addr)
            .map(|_| ())
            .map_err(|source| NetError::Io { op: "send", source })
    }

    fn recv_timeout(
        &mut self,
        buf: &mut [u8],
        timeout: Duration,
    ) -> Result<Option<Received>, NetError> {
        let io = |op| move |source| NetError::Io { op, source };
        // Linux rounds a socket read timeout up to a scheduler tick (several
        // ms), so a poll for "anything there now?" uses non-blocking mode,
        // and every wait the one fixed slice MAX_READ_WAIT (set once).
        let mode = if timeout.is_zero() {
            ReadMode::NonBlocking
        } else {
            ReadMode::Timeout(MAX_READ_WAIT)
        };
        if self.mode != Some(mode) {
            match mode {
                ReadMode::NonBlocking => self
                    .socket
                    .set_nonblocking(true)
                    .map_err(io("set_nonblocking"))?,
                ReadMode::Timeout(t) => {
                    self.socket
                        .set_nonblocking(false)
                        .map_err(io("set_nonblocking"))?;
                    self.socket
                        .set_read_timeout(Some(t))
                        .map_err(io("set_read_timeout"))?;
                }
            }
            self.mode = Some(mode);
        }
        match self.socket.recv_from(buf) {
            Ok((len, src)) => Ok(Some(Received {
                from: self
                    .peers
                    .iter()
                    .position(|p| *p == src)
                    .map(|i| i as RobotId),
                len,
            })),
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                Ok(None)
            }
            // Linux reports an earlier send's ICMP "port unreachable" on the next
            // receive; that is not a datagram for us, so it reads as "nothing".
            Err(e) if e.kind() == std::io::ErrorKind::ConnectionRefused => Ok(None),
            Err(source) => Err(NetError::Io {
                op: "receive",
                source,
            }),
        }
    }
}

/// One queued in-process datagram.
type Packet = (Option<RobotId>, Vec<u8>);

/// Mailboxes of an in-process network, one per robot.
#[derive(Debug, Default)]
struct Mailboxes {
    queues: Vec<(Mutex<VecDeque<Packet>>, Condvar)>,
}

impl Mailboxes {
    fn push(&self, to: RobotId, packet: Packet) -> Result<(), NetError> {
        let (queue, ready) = self
            .queues
            .get(usize::from(to))
            .ok_or(NetError::UnknownRobot(to))?;
        let mut q = queue.lock().unwrap_or_else(|p| p.into_inner());
        q.push_back(packet);
        ready.notify_one();
        Ok(())
    }
}

/// In-process endpoint: FIFO mailboxes shared by the platoon, no sockets, no
/// loss unless a [`FaultLayer`](super::fault::FaultLayer) adds it.
#[derive(Debug, Clone)]
pub struct InprocTransport {
    id: RobotId,
    boxes: Arc<Mailboxes>,
}

/// Handle that drops datagrams from an unknown source into a mailbox, as a
/// stranger on the network would (used for garbage floods in tests).
#[derive(Debug, Clone)]
pub struct InprocInjector {
    boxes: Arc<Mailboxes>,
}

impl InprocInjector {
    /// Deliver `datagram` to robot `to` as if from an unknown address.
    pub fn inject(&self, to: RobotId, datagram: &[u8]) -> Result<(), NetError> {
        self.boxes.push(to, (None, datagram.to_vec()))
    }
}

impl InprocTransport {
    /// One endpoint per robot plus an injector for foreign datagrams.
    pub fn platoon(robots: u16) -> (Vec<InprocTransport>, InprocInjector) {
        let boxes = Arc::new(Mailboxes {
            queues: (0..robots)
                .map(|_| (Mutex::new(VecDeque::new()), Condvar::new()))
                .collect(),
        });
        let ends = (0..robots)
            .map(|id| InprocTransport {
                id,
                boxes: Arc::clone(&boxes),
            })
            .collect();
        (ends, InprocInjector { boxes })
    }
}

impl Transport for InprocTransport {
    fn id(&self) -> RobotId {
        self.id
    }

    fn send_to(&mut self, to: RobotId, datagram: &[u8]) -> Result<(), NetError> {
        self.boxes.push(to, (Some(self.id), datagram.to_vec()))
    }

    fn recv_timeout(
        &mut self,
        buf: &mut [u8],
        timeout: Duration,
    ) -> Result<Option<Received>, NetError> {
        let Some((queue, ready)) = self.boxes.queues.get(usize::from(self.id)) else {
            return Err(NetError::UnknownRobot(self.id));
        };
        let deadline = Instant::now() + timeout;
        let mut q = queue.lock().unwrap_or_else(|p| p.into_inner());
        loop {
            if let Some((from, bytes)) = q.pop_front() {
                // Like a socket, cut what does not fit into the buffer.
                let len = bytes.len().min(buf.len());
                buf[..len].copy_from_slice(&bytes[..len]);
                return Ok(Some(Received { from, len }));
            }
            let now = Instant::now();
            if now >= deadline {
                return Ok(None);
            }
            q = ready
                .wait_timeout(q, deadline - now)
                .unwrap_or_else(|p| p.into_inner())
                .0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SHORT: Duration = Duration::from_millis(200);

    fn exchange<T: Transport>(mut ends: Vec<T>) {
        let mut buf = [0u8; RECV_BUFFER_LEN];
        ends[0].send_to(1, b"first").unwrap();
        ends[0].send_to(1, b"second").unwrap();
        ends[2].send_to(1, b"third").unwrap();
        let got: Vec<(Option<RobotId>, Vec<u8>)> = (0..3)
            .map(|_| {
                let r = ends[1].recv_timeout(&mut buf, SHORT).unwrap().unwrap();
                (r.from, buf[..r.len].to_vec())
            })
            .collect();
        assert!(got.contains(&(Some(0), b"first".to_vec())));
        assert!(got.contains(&(Some(0), b"second".to_vec())));
        assert!(got.contains(&(Some(2), b"third".to_vec())));
        let first = got.iter().position(|g| g.1 == b"first").unwrap();
        let second = got.iter().position(|g| g.1 == b"second").unwrap();
        assert!(first < second, "one sender's datagrams stay in order");
        assert_eq!(
            ends[1]
                .recv_timeout(&mut buf, Duration::from_millis(5))
                .unwrap(),
            None
        );
        assert!(matches!(
            ends[0].send_to(9, b"x"),
            Err(NetError::UnknownRobot(9))
        ));
    }

    #[test]
    fn inproc_delivers_with_sender_and_in_order() {
        exchange(InprocTransport::platoon(3).0);
    }

    #[test]
    fn udp_loopback_delivers_with_sender_and_in_order() {
        exchange(UdpTransport::bind_platoon(3).unwrap());
    }

    #[test]
    fn udp_reports_foreign_source_as_unknown() {
        let mut ends = UdpTransport::bind_platoon(2).unwrap();
        let stranger = UdpSocket::bind((Ipv4Addr::LOCALHOST, 0)).unwrap();
        stranger.send_to(b"junk", ends[1].local_addr()).unwrap();
        let mut buf = [0u8; RECV_BUFFER_LEN];
        let r = ends[1].recv_timeout(&mut buf, SHORT).unwrap().unwrap();
        assert_eq!(r, Received { from: None, len: 4 });
    }

    #[test]
    fn inproc_injector_is_unknown_source_and_cut_to_buffer() {
        let (mut ends, inj) = InprocTransport::platoon(2);
        inj.inject(0, &[7u8; 10]).unwrap();
        let mut buf = [0u8; 4];
        let r = ends[0].recv_timeout(&mut buf, SHORT).unwrap().unwrap();
        assert_eq!(r, Received { from: None, len: 4 });
    }
}
