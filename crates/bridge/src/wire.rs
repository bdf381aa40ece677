//! The bridge's wire format: the contract's payloads in a compact fixed encoding.
//!
//! Zero-copy stops at the host, so on the wire each message is its fields in
//! little-endian order, joint arrays cut to the message's `dof` lanes (unused lanes are
//! zero by the contract and are restored as zero): the contract's generated codec
//! ([`ipc_types::codec`]) writes the fields, this module decides what a stamp and a
//! joint vector become. Each message sits behind a two-byte header: the frame
//! kind and the side that sent it. The size of a frame depends only on its kind and
//! `dof`; there is no schema negotiation beyond the [`Hello`] each bridge sends first,
//! which carries the wire and contract versions and the run's shape.
//!
//! Clocks: a stamp is `CLOCK_MONOTONIC` of the sending host, which means nothing on the
//! other one. On the wire every stamp is its offset from the frame's departure, and the
//! receiver puts it back on its own clock as `arrival + offset`: a stamp crossing the
//! bridge is translated as if the wire took no time, with no comparison of the two
//! hosts' clocks. A zero stamp ("did not happen") stays zero.

use ipc_types::codec::{self, WireCodec, WireRead, WireWrite};
use ipc_types::messages::{Announce, Event, State, Telemetry, Torque};
use ipc_types::{Joints, MAX_DOF};

/// Version of this encoding; bridges of different versions refuse each other.
pub const WIRE_VERSION: u16 = 1;

/// Which host's bridge sent a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// The robot's host: plant, monitor.
    Plant = 0,
    /// The controller's host.
    Controller = 1,
}

impl Side {
    pub fn from_u8(v: u8) -> Option<Side> {
        match v {
            0 => Some(Side::Plant),
            1 => Some(Side::Controller),
            _ => None,
        }
    }

    /// The other host's side.
    pub fn peer(self) -> Side {
        match self {
            Side::Plant => Side::Controller,
            Side::Controller => Side::Plant,
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            Side::Plant => "plant",
            Side::Controller => "controller",
        }
    }
}

/// Who a bridge is: its run, the contract it speaks and the run's shape, all of which
/// its peer must share.
#[derive(Debug, Clone, PartialEq)]
pub struct Identity {
    pub run_id: String,
    /// The message contract this bridge speaks: [`ipc_types::CONTRACT_VERSION`], unless
    /// `link::CLAIM_CONTRACT_ENV` says otherwise (how the tests play an older build).
    pub contract: u32,
    pub instance_id: u64,
    /// 0 lockstep, 1 real time.
    pub mode: u8,
    pub dof: u32,
    pub rate_hz: f64,
    pub cycles: u64,
}

/// What a bridge says first, and again until the peer answers: enough to refuse a peer
/// of another contract, another run or another scenario before any cycle runs.
#[derive(Debug, Clone, PartialEq)]
pub struct Hello {
    pub wire_version: u16,
    /// The peer's hello was heard (so the handshake ends when both say so).
    pub heard_peer: bool,
    pub identity: Identity,
}

/// One frame on the wire.
// A frame is decoded, forwarded and dropped at once; boxing the large telemetry would
// add an allocation to every message for nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum Frame {
    Hello(Hello),
    /// Sent every few milliseconds: the peer bridge is alive and the path works.
    Heartbeat {
        count: u64,
    },
    State(State),
    /// A torque and how long the controller side held the state it answers, from its
    /// arrival at the controller-side bridge to the torque's departure from it
    /// ([`NO_RESIDENCE`] if unknown): what the plant side subtracts from the
    /// bridge-to-bridge time to get the network's share, on one clock each.
    Torque {
        torque: Torque,
        residence_ns: u32,
    },
    Telemetry(Telemetry),
    Event(Event),
    Announce(Announce),
}

/// `Frame::Torque::residence_ns` when the controller side did not see the state.
pub const NO_RESIDENCE: u32 = u32::MAX;

mod tag {
    pub const HELLO: u8 = 1;
    pub const HEARTBEAT: u8 = 2;
    pub const STATE: u8 = 3;
    pub const TORQUE: u8 = 4;
    pub const TELEMETRY: u8 = 5;
    pub const EVENT: u8 = 6;
    pub const ANNOUNCE: u8 = 7;
}

/// Why a frame could not be read.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum WireError {
    Truncated,
    UnknownKind(u8),
    UnknownSide(u8),
    TrailingBytes(usize),
    BadRunId,
}

impl std::fmt::Display for WireError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            WireError::Truncated => write!(f, "frame truncated"),
            WireError::UnknownKind(k) => write!(f, "unknown frame kind {k}"),
            WireError::UnknownSide(s) => write!(f, "unknown side {s}"),
            WireError::TrailingBytes(n) => write!(f, "{n} bytes after the frame"),
            WireError::BadRunId => write!(f, "run id is not UTF-8"),
        }
    }
}

impl std::error::Error for WireError {}

impl From<codec::WireError> for WireError {
    fn from(e: codec::WireError) -> Self {
        match e {
            codec::WireError::Truncated => WireError::Truncated,
            codec::WireError::TrailingBytes(n) => WireError::TrailingBytes(n),
        }
    }
}

struct Writer {
    buf: Vec<u8>,
    departure_ns: u64,
}

impl Writer {
    fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }
    fn u16(&mut self, v: u16) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
}

impl WireWrite for Writer {
    fn u32(&mut self, v: u32) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    fn u64(&mut self, v: u64) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.buf.extend_from_slice(&v.to_bits().to_le_bytes());
    }
    /// A stamp as its offset from the departure; `i64::MIN` keeps a zero stamp zero.
    fn stamp(&mut self, ns: u64) {
        let offset = if ns == 0 {
            i64::MIN
        } else {
            (ns as i128 - self.departure_ns as i128).clamp(i64::MIN as i128 + 1, i64::MAX as i128)
                as i64
        };
        self.buf.extend_from_slice(&offset.to_le_bytes());
    }
    fn lanes(&mut self, joints: &Joints, dof: u32) {
        for v in &joints[..lanes(dof)] {
            self.f64(*v);
        }
    }
}

struct Reader<'a> {
    buf: &'a [u8],
    arrival_ns: u64,
}

impl Reader<'_> {
    fn take<const N: usize>(&mut self) -> Result<[u8; N], codec::WireError> {
        let (head, rest) = self
            .buf
            .split_first_chunk::<N>()
            .ok_or(codec::WireError::Truncated)?;
        self.buf = rest;
        Ok(*head)
    }
    fn u8(&mut self) -> Result<u8, codec::WireError> {
        Ok(self.take::<1>()?[0])
    }
    fn u16(&mut self) -> Result<u16, codec::WireError> {
        Ok(u16::from_le_bytes(self.take()?))
    }
}

impl WireRead for Reader<'_> {
    fn u32(&mut self) -> Result<u32, codec::WireError> {
        Ok(u32::from_le_bytes(self.take()?))
    }
    fn u64(&mut self) -> Result<u64, codec::WireError> {
        Ok(u64::from_le_bytes(self.take()?))
    }
    fn f64(&mut self) -> Result<f64, codec::WireError> {
        Ok(f64::from_bits(self.u64()?))
    }
    fn stamp(&mut self) -> Result<u64, codec::WireError> {
        let offset = i64::from_le_bytes(self.take()?);
        if offset == i64::MIN {
            return Ok(0);
        }
        Ok((self.arrival_ns as i128 + offset as i128).clamp(1, u64::MAX as i128) as u64)
    }
    fn lanes(&mut self, dof: u32) -> Result<Joints, codec::WireError> {
        let mut joints = [0.0; MAX_DOF];
        for v in joints.iter_mut().take(lanes(dof)) {
            *v = self.f64()?;
        }
        Ok(joints)
    }
}

/// Joint lanes carried for `dof` (a malformed dof beyond the arrays carries them all,
/// and its value still reaches the plant, which rejects it).
fn lanes(dof: u32) -> usize {
    (dof as usize).min(MAX_DOF)
}

/// Encodes `frame` from `side`, leaving at `departure_ns` (this host's clock).
pub fn encode(frame: &Frame, side: Side, departure_ns: u64) -> Vec<u8> {
    let mut w = Writer {
        buf: Vec::with_capacity(160),
        departure_ns,
    };
    let kind = match frame {
        Frame::Hello(_) => tag::HELLO,
        Frame::Heartbeat { .. } => tag::HEARTBEAT,
        Frame::State(_) => tag::STATE,
        Frame::Torque { .. } => tag::TORQUE,
        Frame::Telemetry(_) => tag::TELEMETRY,
        Frame::Event(_) => tag::EVENT,
        Frame::Announce(_) => tag::ANNOUNCE,
    };
    w.u8(kind);
    w.u8(side as u8);
    match frame {
        Frame::Hello(h) => {
            let who = &h.identity;
            w.u16(h.wire_version);
            w.u32(who.contract);
            w.u64(who.instance_id);
            w.u8(who.mode);
            w.u32(who.dof);
            w.f64(who.rate_hz);
            w.u64(who.cycles);
            w.u8(u8::from(h.heard_peer));
            let id = who.run_id.as_bytes();
            w.u8(id.len().min(255) as u8);
            w.buf.extend_from_slice(&id[..id.len().min(255)]);
        }
        Frame::Heartbeat { count } => w.u64(*count),
        Frame::State(s) => s.write_to(&mut w),
        Frame::Torque {
            torque,
            residence_ns,
        } => {
            torque.write_to(&mut w);
            w.u32(*residence_ns);
        }
        Frame::Telemetry(m) => m.write_to(&mut w),
        Frame::Event(e) => e.write_to(&mut w),
        Frame::Announce(a) => a.write_to(&mut w),
    }
    w.buf
}

/// Decodes a frame that arrived at `arrival_ns` (this host's clock): who sent it, and
/// the frame with its stamps on this host's clock.
pub fn decode(bytes: &[u8], arrival_ns: u64) -> Result<(Side, Frame), WireError> {
    let mut r = Reader {
        buf: bytes,
        arrival_ns,
    };
    let kind = r.u8()?;
    let side = r.u8()?;
    let side = Side::from_u8(side).ok_or(WireError::UnknownSide(side))?;
    let frame = match kind {
        tag::HELLO => {
            let wire_version = r.u16()?;
            let contract = r.u32()?;
            let instance_id = r.u64()?;
            let mode = r.u8()?;
            let dof = r.u32()?;
            let rate_hz = r.f64()?;
            let cycles = r.u64()?;
            let heard_peer = r.u8()? != 0;
            let len = r.u8()? as usize;
            if r.buf.len() < len {
                return Err(WireError::Truncated);
            }
            let (id, rest) = r.buf.split_at(len);
            r.buf = rest;
            Frame::Hello(Hello {
                wire_version,
                heard_peer,
                identity: Identity {
                    run_id: String::from_utf8(id.to_vec()).map_err(|_| WireError::BadRunId)?,
                    contract,
                    instance_id,
                    mode,
                    dof,
                    rate_hz,
                    cycles,
                },
            })
        }
        tag::HEARTBEAT => Frame::Heartbeat { count: r.u64()? },
        tag::STATE => Frame::State(State::read_from(&mut r)?),
        tag::TORQUE => Frame::Torque {
            torque: Torque::read_from(&mut r)?,
            residence_ns: r.u32()?,
        },
        tag::TELEMETRY => Frame::Telemetry(Telemetry::read_from(&mut r)?),
        tag::EVENT => Frame::Event(Event::read_from(&mut r)?),
        tag::ANNOUNCE => Frame::Announce(Announce::read_from(&mut r)?),
        other => return Err(WireError::UnknownKind(other)),
    };
    if !r.buf.is_empty() {
        return Err(WireError::TrailingBytes(r.buf.len()));
    }
    Ok((side, frame))
}

#[cfg(test)]
mod tests;
