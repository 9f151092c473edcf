//! The wire protocol between a robot (or a simulator) and the loop: one UDP datagram per
//! message, little-endian, fixed maximum sizes. `PROTOCOL.md` beside the crate gives the
//! byte offsets; this module is their only implementation.
//!
//! - [`State`]: the robot to the loop: its session (drawn anew at each start of the sender),
//!   joint positions, vehicle pose and body velocity, the object's pose as last perceived
//!   with its time stamp.
//! - [`Command`]: the loop to the robot: `y` (or zeros flagged unsafe, with a [`Reason`]),
//!   the session and sequence number of the state it answers, the step's compute time.
//! - [`Coordination`]: one cooperating agent to the other (`tpik_core::coop`): its object
//!   velocity, its feasible projector, its weight and hold, at the link's rate.
//!
//! No heap, `core` only (plus nalgebra's types at the edges): a client or a microcontroller
//! can use it as is. Decoding never panics on any input (property-tested on arbitrary bytes)
//! and returns only messages whose every used number is finite and whose quaternions are
//! unit; encoding writes what it is given, non-finite numbers included (tests need them).

use core::fmt;

use nalgebra::{Isometry3, Vector6};
use tpik_core::coop::Message;

/// The protocol version both messages carry; any other is rejected. Version 2 added the
/// session (a state's bytes 28-31, a command's 104-107).
pub const VERSION: u16 = 2;
/// The first four bytes of a state message.
pub const STATE_MAGIC: [u8; 4] = *b"TPKS";
/// The first four bytes of a command message.
pub const COMMAND_MAGIC: [u8; 4] = *b"TPKC";
/// The most arm joints a state carries (`tpik_core::dynamic::MAX_DOF − 6`).
pub const MAX_JOINTS: usize = 14;
/// The most entries of `y` a command carries.
pub const MAX_DOF: usize = MAX_JOINTS + 6;
/// A state's fixed part; `q` follows it.
pub const STATE_HEADER: usize = 200;
/// The largest state message (14 joints).
pub const STATE_MAX: usize = STATE_HEADER + 8 * MAX_JOINTS;
/// A command's fixed part; `y` follows it.
pub const COMMAND_HEADER: usize = 112;
/// The largest command message (20 entries of `y`).
pub const COMMAND_MAX: usize = COMMAND_HEADER + 8 * MAX_DOF;
/// The first four bytes of a coordination message (agent to agent).
pub const COORDINATION_MAGIC: [u8; 4] = *b"TPKA";
/// A coordination message's length (fixed).
pub const COORDINATION_LEN: usize = 256;
/// How far a quaternion's norm may be from 1.
pub const UNIT_TOLERANCE: f64 = 1e-6;

/// Bits of a state's `flags` field.
pub mod state_flags {
    /// The vehicle velocity field holds a measurement (enables the arm-vehicle
    /// coordination).
    pub const VELOCITY: u16 = 1 << 0;
    /// The object pose and its time stamp hold an estimate (else the object has not been
    /// seen yet and the loop answers [`super::Reason::NoObject`]).
    pub const OBJECT: u16 = 1 << 1;
    /// Every defined bit; any other set is malformed.
    pub const ALL: u16 = VELOCITY | OBJECT;
}

/// Bits of a command's `flags` field.
pub mod command_flags {
    /// `y` and the vehicle reference are zero: do not move. Set exactly when the reason is
    /// not [`super::Reason::Ok`].
    pub const UNSAFE: u16 = 1 << 0;
    /// `y` was computed in this cycle from a state received in it (else it is held from an
    /// earlier cycle, or unsafe).
    pub const FRESH: u16 = 1 << 1;
    /// The arm part was recomputed with the measured vehicle velocity.
    pub const COORDINATED: u16 = 1 << 2;
    /// Every defined bit.
    pub const ALL: u16 = UNSAFE | FRESH | COORDINATED;
}

/// Bits of a coordination message's `flags` field.
pub mod coordination_flags {
    /// The sender hears its peer (its newest message from it is fresh).
    pub const HEARING: u16 = 1 << 0;
    /// Every defined bit.
    pub const ALL: u16 = HEARING;
}

/// Why a command is what it is: [`Reason::Ok`], or why it is the zero (safe) command.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u16)]
pub enum Reason {
    /// `y` is the controller's.
    Ok = 0,
    /// No valid state has been received yet.
    NoState = 1,
    /// The last valid state is older than the state timeout.
    Stale = 2,
    /// The object's pose is older than the largest age allowed (stale vision).
    ObjectStale = 3,
    /// A message that is not a state of this protocol: bad magic, unknown flags, non-zero
    /// reserved bytes, too long, a joint count the robot does not have, a non-unit
    /// quaternion.
    Malformed = 4,
    /// A message shorter than its header or its joint count says.
    Truncated = 5,
    /// A state of another protocol version.
    WrongVersion = 6,
    /// A NaN or an infinity in a field the controller would use.
    NonFinite = 7,
    /// A sequence number not above the last accepted one (replayed or out of order).
    Sequence = 8,
    /// The controller returned an error for this state.
    ControllerError = 9,
    /// The state says the object has not been seen yet.
    NoObject = 10,
    /// A state of another session than the current one while the current one is live (a
    /// state of it accepted within the state timeout), or of a session the loop has left.
    Session = 11,
}

impl Reason {
    /// Every reason, by code.
    pub const ALL: [Reason; 12] = [
        Reason::Ok,
        Reason::NoState,
        Reason::Stale,
        Reason::ObjectStale,
        Reason::Malformed,
        Reason::Truncated,
        Reason::WrongVersion,
        Reason::NonFinite,
        Reason::Sequence,
        Reason::ControllerError,
        Reason::NoObject,
        Reason::Session,
    ];

    /// The reason of a wire code.
    pub fn from_code(code: u16) -> Option<Self> {
        Self::ALL.get(usize::from(code)).copied()
    }

    /// Its wire code.
    pub fn code(self) -> u16 {
        self as u16
    }

    /// Its name in reports (snake case).
    pub fn name(self) -> &'static str {
        match self {
            Reason::Ok => "ok",
            Reason::NoState => "no_state",
            Reason::Stale => "stale",
            Reason::ObjectStale => "object_stale",
            Reason::Malformed => "malformed",
            Reason::Truncated => "truncated",
            Reason::WrongVersion => "wrong_version",
            Reason::NonFinite => "non_finite",
            Reason::Sequence => "sequence",
            Reason::ControllerError => "controller_error",
            Reason::NoObject => "no_object",
            Reason::Session => "session",
        }
    }
}

impl fmt::Display for Reason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A pose in the world (ENU, z up): position (m) and unit quaternion `[x, y, z, w]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Position (m).
    pub position: [f64; 3],
    /// Orientation as a unit quaternion `[x, y, z, w]` (ROS order).
    pub orientation: [f64; 4],
}

impl Pose {
    /// The origin, not rotated.
    pub const IDENTITY: Pose = Pose {
        position: [0.0; 3],
        orientation: [0.0, 0.0, 0.0, 1.0],
    };

    /// The pose of an isometry.
    pub fn from_isometry(iso: &Isometry3<f64>) -> Self {
        let t = iso.translation.vector;
        let q = iso.rotation.coords; // [i, j, k, w]
        Self {
            position: [t.x, t.y, t.z],
            orientation: [q[0], q[1], q[2], q[3]],
        }
    }

    /// The isometry of the pose ([`tpik_core::model::pose_xyzw`]: the quaternion as sent
    /// when it is a unit one to rounding, normalized otherwise).
    pub fn to_isometry(&self) -> Isometry3<f64> {
        tpik_core::model::pose_xyzw(self.position, self.orientation)
    }

    fn finite(&self) -> Result<(), (Field, usize)> {
        first_non_finite(&self.position).map_or(Ok(()), |i| Err((Field::Position, i)))?;
        first_non_finite(&self.orientation).map_or(Ok(()), |i| Err((Field::Orientation, i)))
    }

    fn norm(&self) -> f64 {
        self.orientation.iter().map(|v| v * v).sum::<f64>().sqrt()
    }
}

impl Default for Pose {
    fn default() -> Self {
        Self::IDENTITY
    }
}

/// The object's pose as last perceived, with the time (sender's clock) it was seen at.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Object {
    /// Its pose in the world.
    pub pose: Pose,
    /// When it was seen (s, the sender's clock, as the state's time stamp).
    pub timestamp: f64,
}

/// The robot's measured state, sent to the loop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct State {
    /// The sender's session: not 0, drawn anew every time the sender starts (at random, or
    /// a boot counter), the same for all its states. A new session is how the loop knows
    /// the sender restarted and numbers its states from 1 again. [`crate::Client`] stamps
    /// its own on every state it sends.
    pub session: u32,
    /// Strictly increasing within a session, from 1; the loop drops any state of the
    /// session not above the last it accepted.
    pub sequence: u64,
    /// When the state was measured (s, the sender's clock; only differences with the
    /// object's time stamp are used).
    pub timestamp: f64,
    joints: usize,
    q: [f64; MAX_JOINTS],
    /// The vehicle's pose in the world.
    pub vehicle: Pose,
    /// The vehicle's measured body velocity (vehicle frame, linear then angular), if any.
    pub velocity: Option<[f64; 6]>,
    /// The object's pose as last perceived, if it has been.
    pub object: Option<Object>,
}

/// The loop's answer, sent to the robot every cycle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Command {
    /// The session of the state `answers` refers to (the loop's current session; 0 before
    /// any state was accepted). A client takes a command that would move the robot only
    /// from its own session.
    pub session: u32,
    /// The loop's own sequence number, from 1, one per command sent.
    pub sequence: u64,
    /// The sequence number of the state `y` was computed from (the newest accepted; 0
    /// before any).
    pub answers: u64,
    /// The highest sequence number of the current session's states received from the peer
    /// whose fixed part parsed, accepted or not (0 before any): a client knows its state
    /// was seen.
    pub received: u64,
    /// The time stamp of the answered state (echoed: the sender's clock; 0 before any).
    pub state_timestamp: f64,
    /// When the command was sent (s since the loop started).
    pub time: f64,
    /// Why the command is what it is; anything but [`Reason::Ok`] means zero velocities.
    pub reason: Reason,
    /// `y` was computed in this cycle from a state received in it.
    pub fresh: bool,
    /// The arm part was recomputed with the measured vehicle velocity.
    pub coordinated: bool,
    /// Time the controller's step took in this cycle (ns; 0 without one).
    pub compute_ns: u32,
    /// The vehicle velocity the dynamic control layer should track (the first solve's
    /// vehicle part; equal to `y`'s without coordination).
    pub vehicle_reference: [f64; 6],
    dof: usize,
    y: [f64; MAX_DOF],
}

/// A field of a message, named in errors.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Field {
    /// The state's time stamp.
    Timestamp,
    /// A joint position.
    Q,
    /// A position.
    Position,
    /// A quaternion.
    Orientation,
    /// The vehicle's body velocity.
    Velocity,
    /// The object's pose (position or orientation).
    Object,
    /// The object's time stamp.
    ObjectTimestamp,
    /// The command's time.
    Time,
    /// The vehicle reference.
    VehicleReference,
    /// `y`.
    Y,
    /// A coordination message's sender (0 or 1).
    Agent,
    /// A coordination message's object velocity `ẋᵢ`.
    ObjectVelocity,
    /// A coordination message's projector `Hᵢ` (its 21 numbers).
    Feasible,
    /// A coordination message's weight `μᵢ`.
    Weight,
    /// A coordination message's hold factor.
    Hold,
}

/// Why bytes are not a message.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DecodeErrorKind {
    /// Shorter than the fixed part or than the count says.
    Truncated {
        /// Bytes received.
        len: usize,
        /// Bytes needed.
        needed: usize,
    },
    /// Not this message's magic.
    Magic([u8; 4]),
    /// Another protocol version.
    Version(u16),
    /// Longer than the count says.
    Length {
        /// Bytes received.
        len: usize,
        /// Bytes the count says.
        expected: usize,
    },
    /// More joints (or `y` entries) than the protocol carries.
    Count(u16),
    /// Flag bits the protocol does not define.
    Flags(u16),
    /// Reserved bytes that are not zero.
    Reserved,
    /// A state whose session is 0.
    NoSession,
    /// A NaN or an infinity, and where (`index` within the field).
    NonFinite {
        /// The field.
        field: Field,
        /// The entry within it.
        index: usize,
    },
    /// A quaternion whose norm is not 1 within [`UNIT_TOLERANCE`].
    NotUnit(Field),
    /// A command's reason code that does not exist.
    ReasonCode(u16),
    /// A command whose unsafe flag disagrees with its reason, or unsafe with non-zero
    /// velocities.
    Inconsistent,
    /// A coordination message's field outside its range: an agent other than 0 or 1, a
    /// projector's diagonal outside `[0, 1]`, a negative weight, a hold outside `[0, 1]`.
    OutOfRange(Field),
}

/// Why bytes are not a message, with the session and sequence number when the fixed part
/// parsed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DecodeError {
    /// What is wrong.
    pub kind: DecodeErrorKind,
    /// The message's sequence number, when its fixed part parsed.
    pub sequence: Option<u64>,
    /// The message's session, when its fixed part parsed.
    pub session: Option<u32>,
}

impl DecodeError {
    /// The reason code a state rejected for this answers with.
    pub fn reason(&self) -> Reason {
        match self.kind {
            DecodeErrorKind::Truncated { .. } => Reason::Truncated,
            DecodeErrorKind::Version(_) => Reason::WrongVersion,
            DecodeErrorKind::NonFinite { .. } => Reason::NonFinite,
            _ => Reason::Malformed,
        }
    }

    fn header(kind: DecodeErrorKind) -> Self {
        Self {
            kind,
            sequence: None,
            session: None,
        }
    }
}

impl fmt::Display for DecodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.kind {
            DecodeErrorKind::Truncated { len, needed } => {
                write!(f, "truncated: {len} bytes, {needed} needed")
            }
            DecodeErrorKind::Magic(m) => write!(f, "bad magic {m:02x?}"),
            DecodeErrorKind::Version(v) => {
                write!(f, "protocol version {v}, this side speaks {VERSION}")
            }
            DecodeErrorKind::Length { len, expected } => {
                write!(f, "{len} bytes, the count says {expected}")
            }
            DecodeErrorKind::Count(n) => write!(f, "count {n} out of range"),
            DecodeErrorKind::Flags(b) => write!(f, "undefined flag bits {b:#06x}"),
            DecodeErrorKind::Reserved => f.write_str("reserved bytes not zero"),
            DecodeErrorKind::NoSession => f.write_str("session 0 (a sender draws one at start)"),
            DecodeErrorKind::NonFinite { field, index } => {
                write!(f, "non-finite {field:?}[{index}]")
            }
            DecodeErrorKind::NotUnit(field) => write!(f, "{field:?} is not a unit quaternion"),
            DecodeErrorKind::ReasonCode(c) => write!(f, "unknown reason code {c}"),
            DecodeErrorKind::Inconsistent => {
                f.write_str("unsafe flag, reason and velocities disagree")
            }
            DecodeErrorKind::OutOfRange(field) => write!(f, "{field:?} out of its range"),
        }?;
        if let Some(s) = self.sequence {
            write!(f, " (sequence {s}")?;
            if let Some(x) = self.session {
                write!(f, " of session {x:#010x}")?;
            }
            f.write_str(")")?;
        }
        Ok(())
    }
}

impl core::error::Error for DecodeError {}

/// Why a message cannot be built or encoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EncodeError {
    /// More entries than the protocol carries.
    TooMany {
        /// Entries given.
        got: usize,
        /// The most allowed.
        max: usize,
    },
    /// The output buffer is too small.
    Buffer {
        /// Bytes needed.
        needed: usize,
        /// Bytes available.
        got: usize,
    },
}

impl fmt::Display for EncodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EncodeError::TooMany { got, max } => {
                write!(f, "{got} entries, the protocol carries at most {max}")
            }
            EncodeError::Buffer { needed, got } => {
                write!(f, "buffer of {got} bytes, {needed} needed")
            }
        }
    }
}

impl core::error::Error for EncodeError {}

/// An encoded message in a fixed buffer (no heap); derefs to its bytes.
#[derive(Clone, Copy)]
pub struct Encoded<const M: usize> {
    buf: [u8; M],
    len: usize,
}

impl<const M: usize> core::ops::Deref for Encoded<M> {
    type Target = [u8];
    fn deref(&self) -> &[u8] {
        &self.buf[..self.len]
    }
}

impl<const M: usize> fmt::Debug for Encoded<M> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_list().entries(self.iter()).finish()
    }
}

// Byte access. Every caller has checked the length first; `get` keeps a wrong offset from
// ever panicking (it reads zeros instead, and the tests would see it).
fn bytes<const K: usize>(b: &[u8], off: usize) -> [u8; K] {
    let mut a = [0; K];
    if let Some(s) = b.get(off..off + K) {
        a.copy_from_slice(s);
    }
    a
}
fn get_u16(b: &[u8], off: usize) -> u16 {
    u16::from_le_bytes(bytes(b, off))
}
fn get_u32(b: &[u8], off: usize) -> u32 {
    u32::from_le_bytes(bytes(b, off))
}
fn get_u64(b: &[u8], off: usize) -> u64 {
    u64::from_le_bytes(bytes(b, off))
}
fn get_f64(b: &[u8], off: usize) -> f64 {
    f64::from_le_bytes(bytes(b, off))
}
fn get_f64s<const K: usize>(b: &[u8], off: usize) -> [f64; K] {
    core::array::from_fn(|i| get_f64(b, off + 8 * i))
}
fn get_pose(b: &[u8], off: usize) -> Pose {
    Pose {
        position: get_f64s(b, off),
        orientation: get_f64s(b, off + 24),
    }
}
fn put(b: &mut [u8], off: usize, v: &[u8]) {
    if let Some(s) = b.get_mut(off..off + v.len()) {
        s.copy_from_slice(v);
    }
}
fn put_f64s(b: &mut [u8], off: usize, v: &[f64]) {
    for (i, x) in v.iter().enumerate() {
        put(b, off + 8 * i, &x.to_le_bytes());
    }
}
fn put_pose(b: &mut [u8], off: usize, p: &Pose) {
    put_f64s(b, off, &p.position);
    put_f64s(b, off + 24, &p.orientation);
}
fn first_non_finite(v: &[f64]) -> Option<usize> {
    v.iter().position(|x| !x.is_finite())
}
fn unit(p: &Pose) -> bool {
    (p.norm() - 1.0).abs() <= UNIT_TOLERANCE
}

/// Checks magic, version and the minimum length; gives the error of a bad fixed part.
fn check_header(b: &[u8], magic: [u8; 4], header: usize) -> Result<(), DecodeError> {
    if b.len() >= 4 && b[..4] != magic {
        return Err(DecodeError::header(DecodeErrorKind::Magic(bytes(b, 0))));
    }
    if b.len() >= 6 && get_u16(b, 4) != VERSION {
        return Err(DecodeError::header(DecodeErrorKind::Version(get_u16(b, 4))));
    }
    if b.len() < header {
        return Err(DecodeError::header(DecodeErrorKind::Truncated {
            len: b.len(),
            needed: header,
        }));
    }
    Ok(())
}

// State offsets (PROTOCOL.md).
const S_FLAGS: usize = 6;
const S_SEQUENCE: usize = 8;
const S_TIMESTAMP: usize = 16;
const S_JOINTS: usize = 24;
const S_RESERVED: usize = 26;
const S_SESSION: usize = 28;
const S_VEHICLE: usize = 32;
const S_VELOCITY: usize = 88;
const S_OBJECT: usize = 136;
const S_OBJECT_TIMESTAMP: usize = 192;
const S_Q: usize = STATE_HEADER;

impl State {
    /// A state with `q`, the vehicle at `vehicle`, no velocity and no object, and session 0
    /// (not valid on the wire: set [`State::session`], or send it with a
    /// [`crate::Client`], which stamps its own).
    pub fn new(
        sequence: u64,
        timestamp: f64,
        q: &[f64],
        vehicle: Pose,
    ) -> Result<Self, EncodeError> {
        let mut s = Self {
            session: 0,
            sequence,
            timestamp,
            joints: 0,
            q: [0.0; MAX_JOINTS],
            vehicle,
            velocity: None,
            object: None,
        };
        s.set_q(q)?;
        Ok(s)
    }

    /// The joint positions (rad or m), in the model's joint order.
    pub fn q(&self) -> &[f64] {
        &self.q[..self.joints]
    }

    /// Sets the joint positions (at most [`MAX_JOINTS`]).
    pub fn set_q(&mut self, q: &[f64]) -> Result<(), EncodeError> {
        if q.len() > MAX_JOINTS {
            return Err(EncodeError::TooMany {
                got: q.len(),
                max: MAX_JOINTS,
            });
        }
        self.joints = q.len();
        self.q = [0.0; MAX_JOINTS];
        self.q[..q.len()].copy_from_slice(q);
        Ok(())
    }

    /// The number of joints.
    pub fn joints(&self) -> usize {
        self.joints
    }

    /// Its encoded length: [`STATE_HEADER`] + 8 per joint.
    pub fn encoded_len(&self) -> usize {
        STATE_HEADER + 8 * self.joints
    }

    /// The flags field it encodes to.
    pub fn flags(&self) -> u16 {
        let mut f = 0;
        if self.velocity.is_some() {
            f |= state_flags::VELOCITY;
        }
        if self.object.is_some() {
            f |= state_flags::OBJECT;
        }
        f
    }

    /// Writes the message into `buf`; returns its length.
    pub fn encode(&self, buf: &mut [u8]) -> Result<usize, EncodeError> {
        let len = self.encoded_len();
        if buf.len() < len {
            return Err(EncodeError::Buffer {
                needed: len,
                got: buf.len(),
            });
        }
        let b = &mut buf[..len];
        b.fill(0);
        put(b, 0, &STATE_MAGIC);
        put(b, 4, &VERSION.to_le_bytes());
        put(b, S_FLAGS, &self.flags().to_le_bytes());
        put(b, S_SEQUENCE, &self.sequence.to_le_bytes());
        put(b, S_TIMESTAMP, &self.timestamp.to_le_bytes());
        put(b, S_JOINTS, &(self.joints as u16).to_le_bytes());
        put(b, S_SESSION, &self.session.to_le_bytes());
        put_pose(b, S_VEHICLE, &self.vehicle);
        if let Some(v) = &self.velocity {
            put_f64s(b, S_VELOCITY, v);
        }
        if let Some(o) = &self.object {
            put_pose(b, S_OBJECT, &o.pose);
            put(b, S_OBJECT_TIMESTAMP, &o.timestamp.to_le_bytes());
        }
        put_f64s(b, S_Q, self.q());
        Ok(len)
    }

    /// The message in a fixed buffer.
    pub fn to_bytes(&self) -> Encoded<STATE_MAX> {
        let mut buf = [0; STATE_MAX];
        // a State never holds more than MAX_JOINTS joints: the buffer always fits
        let len = self.encode(&mut buf).unwrap_or(0);
        Encoded { buf, len }
    }

    /// Reads a state message: every check of PROTOCOL.md, in its order.
    pub fn decode(b: &[u8]) -> Result<Self, DecodeError> {
        check_header(b, STATE_MAGIC, STATE_HEADER)?;
        let flags = get_u16(b, S_FLAGS);
        if flags & !state_flags::ALL != 0 {
            return Err(DecodeError::header(DecodeErrorKind::Flags(flags)));
        }
        let count = get_u16(b, S_JOINTS);
        let joints = usize::from(count);
        if joints > MAX_JOINTS {
            return Err(DecodeError::header(DecodeErrorKind::Count(count)));
        }
        if b[S_RESERVED..S_SESSION].iter().any(|&x| x != 0) {
            return Err(DecodeError::header(DecodeErrorKind::Reserved));
        }
        let session = get_u32(b, S_SESSION);
        if session == 0 {
            return Err(DecodeError::header(DecodeErrorKind::NoSession));
        }
        let expected = STATE_HEADER + 8 * joints;
        if b.len() < expected {
            return Err(DecodeError::header(DecodeErrorKind::Truncated {
                len: b.len(),
                needed: expected,
            }));
        }
        if b.len() > expected {
            return Err(DecodeError::header(DecodeErrorKind::Length {
                len: b.len(),
                expected,
            }));
        }
        let sequence = get_u64(b, S_SEQUENCE);
        let fail = |kind| DecodeError {
            kind,
            sequence: Some(sequence),
            session: Some(session),
        };
        let non_finite = |field, index| fail(DecodeErrorKind::NonFinite { field, index });
        let timestamp = get_f64(b, S_TIMESTAMP);
        if !timestamp.is_finite() {
            return Err(non_finite(Field::Timestamp, 0));
        }
        let mut q = [0.0; MAX_JOINTS];
        for (i, v) in q.iter_mut().enumerate().take(joints) {
            *v = get_f64(b, S_Q + 8 * i);
            if !v.is_finite() {
                return Err(non_finite(Field::Q, i));
            }
        }
        let vehicle = get_pose(b, S_VEHICLE);
        vehicle.finite().map_err(|(f, i)| non_finite(f, i))?;
        let velocity = if flags & state_flags::VELOCITY != 0 {
            let v: [f64; 6] = get_f64s(b, S_VELOCITY);
            if let Some(i) = first_non_finite(&v) {
                return Err(non_finite(Field::Velocity, i));
            }
            Some(v)
        } else {
            None
        };
        let object = if flags & state_flags::OBJECT != 0 {
            let pose = get_pose(b, S_OBJECT);
            pose.finite()
                .map_err(|(_, i)| non_finite(Field::Object, i))?;
            let timestamp = get_f64(b, S_OBJECT_TIMESTAMP);
            if !timestamp.is_finite() {
                return Err(non_finite(Field::ObjectTimestamp, 0));
            }
            Some(Object { pose, timestamp })
        } else {
            None
        };
        if !unit(&vehicle) {
            return Err(fail(DecodeErrorKind::NotUnit(Field::Orientation)));
        }
        if let Some(o) = &object
            && !unit(&o.pose)
        {
            return Err(fail(DecodeErrorKind::NotUnit(Field::Object)));
        }
        Ok(Self {
            session,
            sequence,
            timestamp,
            joints,
            q,
            vehicle,
            velocity,
            object,
        })
    }
}

// Command offsets (PROTOCOL.md).
const C_FLAGS: usize = 6;
const C_SEQUENCE: usize = 8;
const C_ANSWERS: usize = 16;
const C_RECEIVED: usize = 24;
const C_STATE_TIMESTAMP: usize = 32;
const C_TIME: usize = 40;
const C_REASON: usize = 48;
const C_DOF: usize = 50;
const C_COMPUTE: usize = 52;
const C_VEHICLE_REFERENCE: usize = 56;
const C_SESSION: usize = 104;
const C_RESERVED: usize = 108;
const C_Y: usize = COMMAND_HEADER;

impl Command {
    /// The zero command of `dof` entries (at most [`MAX_DOF`]), unsafe for `reason`
    /// (or `Ok` with zeros: a valid standing-still command).
    pub fn zero(dof: usize, reason: Reason) -> Result<Self, EncodeError> {
        if dof > MAX_DOF {
            return Err(EncodeError::TooMany {
                got: dof,
                max: MAX_DOF,
            });
        }
        Ok(Self {
            session: 0,
            sequence: 0,
            answers: 0,
            received: 0,
            state_timestamp: 0.0,
            time: 0.0,
            reason,
            fresh: false,
            coordinated: false,
            compute_ns: 0,
            vehicle_reference: [0.0; 6],
            dof,
            y: [0.0; MAX_DOF],
        })
    }

    /// `y`: arm joint rates then the vehicle's body velocity (zeros when unsafe).
    pub fn y(&self) -> &[f64] {
        &self.y[..self.dof]
    }

    /// `y`, writable (its length is fixed by [`Command::zero`]).
    pub fn y_mut(&mut self) -> &mut [f64] {
        &mut self.y[..self.dof]
    }

    /// `y`'s length.
    pub fn dof(&self) -> usize {
        self.dof
    }

    /// Whether the robot may move by it (the reason is `Ok`).
    pub fn is_ok(&self) -> bool {
        self.reason == Reason::Ok
    }

    /// Makes it the zero command, unsafe for `reason` (not `Ok`), not fresh.
    pub fn make_unsafe(&mut self, reason: Reason) {
        self.reason = reason;
        self.fresh = false;
        self.coordinated = false;
        self.vehicle_reference = [0.0; 6];
        self.y = [0.0; MAX_DOF];
    }

    /// The flags field it encodes to.
    pub fn flags(&self) -> u16 {
        let mut f = 0;
        if self.reason != Reason::Ok {
            f |= command_flags::UNSAFE;
        }
        if self.fresh {
            f |= command_flags::FRESH;
        }
        if self.coordinated {
            f |= command_flags::COORDINATED;
        }
        f
    }

    /// Its encoded length: [`COMMAND_HEADER`] + 8 per entry of `y`.
    pub fn encoded_len(&self) -> usize {
        COMMAND_HEADER + 8 * self.dof
    }

    /// Writes the message into `buf`; returns its length.
    pub fn encode(&self, buf: &mut [u8]) -> Result<usize, EncodeError> {
        let len = self.encoded_len();
        if buf.len() < len {
            return Err(EncodeError::Buffer {
                needed: len,
                got: buf.len(),
            });
        }
        let b = &mut buf[..len];
        b.fill(0);
        put(b, 0, &COMMAND_MAGIC);
        put(b, 4, &VERSION.to_le_bytes());
        put(b, C_FLAGS, &self.flags().to_le_bytes());
        put(b, C_SEQUENCE, &self.sequence.to_le_bytes());
        put(b, C_ANSWERS, &self.answers.to_le_bytes());
        put(b, C_RECEIVED, &self.received.to_le_bytes());
        put(b, C_STATE_TIMESTAMP, &self.state_timestamp.to_le_bytes());
        put(b, C_TIME, &self.time.to_le_bytes());
        put(b, C_REASON, &self.reason.code().to_le_bytes());
        put(b, C_DOF, &(self.dof as u16).to_le_bytes());
        put(b, C_COMPUTE, &self.compute_ns.to_le_bytes());
        put_f64s(b, C_VEHICLE_REFERENCE, &self.vehicle_reference);
        put(b, C_SESSION, &self.session.to_le_bytes());
        put_f64s(b, C_Y, self.y());
        Ok(len)
    }

    /// The message in a fixed buffer.
    pub fn to_bytes(&self) -> Encoded<COMMAND_MAX> {
        let mut buf = [0; COMMAND_MAX];
        // a Command never holds more than MAX_DOF entries: the buffer always fits
        let len = self.encode(&mut buf).unwrap_or(0);
        Encoded { buf, len }
    }

    /// Reads a command message: every check of PROTOCOL.md, in its order.
    pub fn decode(b: &[u8]) -> Result<Self, DecodeError> {
        check_header(b, COMMAND_MAGIC, COMMAND_HEADER)?;
        let flags = get_u16(b, C_FLAGS);
        if flags & !command_flags::ALL != 0 {
            return Err(DecodeError::header(DecodeErrorKind::Flags(flags)));
        }
        let count = get_u16(b, C_DOF);
        let dof = usize::from(count);
        if dof > MAX_DOF {
            return Err(DecodeError::header(DecodeErrorKind::Count(count)));
        }
        if b[C_RESERVED..C_Y].iter().any(|&x| x != 0) {
            return Err(DecodeError::header(DecodeErrorKind::Reserved));
        }
        let expected = COMMAND_HEADER + 8 * dof;
        if b.len() < expected {
            return Err(DecodeError::header(DecodeErrorKind::Truncated {
                len: b.len(),
                needed: expected,
            }));
        }
        if b.len() > expected {
            return Err(DecodeError::header(DecodeErrorKind::Length {
                len: b.len(),
                expected,
            }));
        }
        let sequence = get_u64(b, C_SEQUENCE);
        let session = get_u32(b, C_SESSION);
        let fail = |kind| DecodeError {
            kind,
            sequence: Some(sequence),
            session: Some(session),
        };
        let code = get_u16(b, C_REASON);
        let reason = Reason::from_code(code).ok_or(fail(DecodeErrorKind::ReasonCode(code)))?;
        let state_timestamp = get_f64(b, C_STATE_TIMESTAMP);
        let time = get_f64(b, C_TIME);
        for (field, v) in [(Field::Timestamp, state_timestamp), (Field::Time, time)] {
            if !v.is_finite() {
                return Err(fail(DecodeErrorKind::NonFinite { field, index: 0 }));
            }
        }
        let vehicle_reference: [f64; 6] = get_f64s(b, C_VEHICLE_REFERENCE);
        if let Some(index) = first_non_finite(&vehicle_reference) {
            return Err(fail(DecodeErrorKind::NonFinite {
                field: Field::VehicleReference,
                index,
            }));
        }
        let mut y = [0.0; MAX_DOF];
        for (i, v) in y.iter_mut().enumerate().take(dof) {
            *v = get_f64(b, C_Y + 8 * i);
            if !v.is_finite() {
                return Err(fail(DecodeErrorKind::NonFinite {
                    field: Field::Y,
                    index: i,
                }));
            }
        }
        let is_unsafe = flags & command_flags::UNSAFE != 0;
        let moving = y.iter().chain(&vehicle_reference).any(|v| *v != 0.0);
        if is_unsafe != (reason != Reason::Ok) || (is_unsafe && moving) {
            return Err(fail(DecodeErrorKind::Inconsistent));
        }
        Ok(Self {
            session,
            sequence,
            answers: get_u64(b, C_ANSWERS),
            received: get_u64(b, C_RECEIVED),
            state_timestamp,
            time,
            reason,
            fresh: flags & command_flags::FRESH != 0,
            coordinated: flags & command_flags::COORDINATED != 0,
            compute_ns: get_u32(b, C_COMPUTE),
            vehicle_reference,
            dof,
            y,
        })
    }
}

// Coordination offsets (PROTOCOL.md).
const A_FLAGS: usize = 6;
const A_AGENT: usize = 8;
const A_RESERVED: usize = 9;
const A_SEQUENCE: usize = 12;
const A_TIME: usize = 16;
const A_VELOCITY: usize = 24;
const A_FEASIBLE: usize = 72;
const A_WEIGHT: usize = 240;
const A_HOLD: usize = 248;

/// One agent's coordination message to its peer (`tpik_core::coop::Message`): `ẋᵢ`, `Hᵢ`
/// (its upper triangle), `μᵢ`, its hold factor and whether it hears its peer, stamped with
/// the time of the non-cooperative solve (the agents' shared clock).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Coordination(pub Message<f64>);

impl Coordination {
    /// Writes the message into `buf`; returns its length, [`COORDINATION_LEN`].
    pub fn encode(&self, buf: &mut [u8]) -> Result<usize, EncodeError> {
        if buf.len() < COORDINATION_LEN {
            return Err(EncodeError::Buffer {
                needed: COORDINATION_LEN,
                got: buf.len(),
            });
        }
        let m = &self.0;
        let b = &mut buf[..COORDINATION_LEN];
        b.fill(0);
        put(b, 0, &COORDINATION_MAGIC);
        put(b, 4, &VERSION.to_le_bytes());
        let flags = if m.hearing {
            coordination_flags::HEARING
        } else {
            0
        };
        put(b, A_FLAGS, &flags.to_le_bytes());
        put(b, A_AGENT, &[m.agent]);
        put(b, A_SEQUENCE, &m.seq.to_le_bytes());
        put(b, A_TIME, &m.time.to_le_bytes());
        put_f64s(b, A_VELOCITY, m.velocity.as_slice());
        put_f64s(b, A_FEASIBLE, &m.packed());
        put(b, A_WEIGHT, &m.weight.to_le_bytes());
        put(b, A_HOLD, &m.hold.to_le_bytes());
        Ok(COORDINATION_LEN)
    }

    /// The message in a fixed buffer.
    pub fn to_bytes(&self) -> Encoded<COORDINATION_LEN> {
        let mut buf = [0; COORDINATION_LEN];
        let len = self.encode(&mut buf).unwrap_or(0);
        Encoded { buf, len }
    }

    /// Reads a coordination message: every check of PROTOCOL.md, in its order (those of a
    /// state: magic, version, length, flags, reserved bytes, finite numbers; then the
    /// ranges `tpik_core::coop::Message::check` asks for).
    pub fn decode(b: &[u8]) -> Result<Self, DecodeError> {
        check_header(b, COORDINATION_MAGIC, COORDINATION_LEN)?;
        let flags = get_u16(b, A_FLAGS);
        if flags & !coordination_flags::ALL != 0 {
            return Err(DecodeError::header(DecodeErrorKind::Flags(flags)));
        }
        if b[A_RESERVED..A_SEQUENCE].iter().any(|&x| x != 0) {
            return Err(DecodeError::header(DecodeErrorKind::Reserved));
        }
        if b.len() > COORDINATION_LEN {
            return Err(DecodeError::header(DecodeErrorKind::Length {
                len: b.len(),
                expected: COORDINATION_LEN,
            }));
        }
        let seq = get_u32(b, A_SEQUENCE);
        let fail = |kind| DecodeError {
            kind,
            sequence: Some(u64::from(seq)),
            session: None,
        };
        let agent = b[A_AGENT];
        if agent > 1 {
            return Err(fail(DecodeErrorKind::OutOfRange(Field::Agent)));
        }
        let time = get_f64(b, A_TIME);
        let velocity: [f64; 6] = get_f64s(b, A_VELOCITY);
        let packed: [f64; 21] = get_f64s(b, A_FEASIBLE);
        let weight = get_f64(b, A_WEIGHT);
        let hold = get_f64(b, A_HOLD);
        for (field, values) in [
            (Field::Time, core::slice::from_ref(&time)),
            (Field::ObjectVelocity, &velocity[..]),
            (Field::Feasible, &packed[..]),
            (Field::Weight, core::slice::from_ref(&weight)),
            (Field::Hold, core::slice::from_ref(&hold)),
        ] {
            if let Some(index) = first_non_finite(values) {
                return Err(fail(DecodeErrorKind::NonFinite { field, index }));
            }
        }
        let message = Message {
            agent,
            seq,
            time,
            velocity: Vector6::from(velocity),
            feasible: Message::unpack(&packed),
            weight,
            hold,
            hearing: flags & coordination_flags::HEARING != 0,
        };
        // what is left of the core's check once the numbers are finite and H symmetric
        message.check().map_err(|e| {
            let field = match e {
                tpik_core::Error::InvalidParameter { name: "weight", .. } => Field::Weight,
                tpik_core::Error::InvalidParameter { name: "hold", .. } => Field::Hold,
                _ => Field::Feasible,
            };
            fail(DecodeErrorKind::OutOfRange(field))
        })?;
        Ok(Self(message))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_state() -> State {
        let mut s = State::new(
            7,
            12.5,
            &[0.1, -0.2, 0.3, 0.4, -0.5, 0.6, 0.7],
            Pose {
                position: [1.0, 2.0, 3.0],
                orientation: [0.0, 0.0, 0.6, 0.8],
            },
        )
        .unwrap();
        s.session = 0xC0FF_EE01;
        s.velocity = Some([0.1, 0.2, 0.3, 0.01, 0.02, 0.03]);
        s.object = Some(Object {
            pose: Pose {
                position: [0.0, 0.0, 0.15],
                orientation: [0.0, 0.0, 0.0, 1.0],
            },
            timestamp: 12.25,
        });
        s
    }

    #[test]
    fn sizes_are_the_documented_ones() {
        // PROTOCOL.md: a state 200 + 8·n bytes, n ≤ 14 (at most 312); a command 112 + 8·m,
        // m ≤ 20 (at most 272); a coordination message 256
        assert_eq!((STATE_HEADER, STATE_MAX), (200, 312));
        assert_eq!((COMMAND_HEADER, COMMAND_MAX), (112, 272));
        assert_eq!((MAX_JOINTS, MAX_DOF, COORDINATION_LEN), (14, 20, 256));
    }

    #[test]
    fn encoding_errors_say_what_does_not_fit_and_a_message_shows_its_bytes() {
        let too_many = State::new(1, 0.0, &[0.0; MAX_JOINTS + 1], Pose::IDENTITY).unwrap_err();
        assert_eq!(
            too_many.to_string(),
            "15 entries, the protocol carries at most 14"
        );
        let mut small = [0u8; 10];
        let buffer = sample_state().encode(&mut small).unwrap_err();
        assert_eq!(buffer.to_string(), "buffer of 10 bytes, 256 needed");
        let shown = format!("{:?}", sample_state().to_bytes());
        assert!(shown.starts_with("[84, 80, 75, 83, 2, 0, "), "{shown}");
    }

    #[test]
    fn reasons_are_named_and_numbered_as_documented() {
        // PROTOCOL.md's table of reasons, in code order
        let names = [
            "ok",
            "no_state",
            "stale",
            "object_stale",
            "malformed",
            "truncated",
            "wrong_version",
            "non_finite",
            "sequence",
            "controller_error",
            "no_object",
            "session",
        ];
        for (code, (reason, name)) in Reason::ALL.iter().zip(names).enumerate() {
            assert_eq!((usize::from(reason.code()), reason.name()), (code, name));
            assert_eq!(reason.to_string(), name);
        }
    }

    #[test]
    fn offsets_are_the_documented_ones() {
        let s = sample_state();
        let b = s.to_bytes();
        assert_eq!(b.len(), 200 + 7 * 8);
        assert_eq!(&b[0..4], b"TPKS");
        assert_eq!(get_u16(&b, 4), 2);
        assert_eq!(get_u16(&b, 6), 3);
        assert_eq!(get_u64(&b, 8), 7);
        assert_eq!(get_f64(&b, 16), 12.5);
        assert_eq!(get_u16(&b, 24), 7);
        assert_eq!(get_u16(&b, 26), 0);
        assert_eq!(get_u32(&b, 28), 0xC0FF_EE01);
        assert_eq!(get_f64(&b, 32), 1.0);
        assert_eq!(get_f64(&b, 72), 0.6);
        assert_eq!(get_f64(&b, 80), 0.8);
        assert_eq!(get_f64(&b, 88), 0.1);
        assert_eq!(get_f64(&b, 128), 0.03);
        assert_eq!(get_f64(&b, 152), 0.15);
        assert_eq!(get_f64(&b, 184), 1.0);
        assert_eq!(get_f64(&b, 192), 12.25);
        assert_eq!(get_f64(&b, 200), 0.1);
        assert_eq!(get_f64(&b, 248), 0.7);

        let mut c = Command::zero(13, Reason::Ok).unwrap();
        c.session = 0xC0FF_EE01;
        c.sequence = 3;
        c.answers = 7;
        c.received = 8;
        c.state_timestamp = 12.5;
        c.time = 0.25;
        c.fresh = true;
        c.compute_ns = 12_345;
        c.vehicle_reference[5] = -0.5;
        c.y_mut()[12] = 0.75;
        let b = c.to_bytes();
        assert_eq!(b.len(), 112 + 13 * 8);
        assert_eq!(&b[0..4], b"TPKC");
        assert_eq!(get_u16(&b, 4), 2);
        assert_eq!(get_u16(&b, 6), command_flags::FRESH);
        assert_eq!(get_u64(&b, 8), 3);
        assert_eq!(get_u64(&b, 16), 7);
        assert_eq!(get_u64(&b, 24), 8);
        assert_eq!(get_f64(&b, 32), 12.5);
        assert_eq!(get_f64(&b, 40), 0.25);
        assert_eq!(get_u16(&b, 48), 0);
        assert_eq!(get_u16(&b, 50), 13);
        assert_eq!(get_u32(&b, 52), 12_345);
        assert_eq!(get_f64(&b, 96), -0.5);
        assert_eq!(get_u32(&b, 104), 0xC0FF_EE01);
        assert_eq!(get_u32(&b, 108), 0);
        assert_eq!(get_f64(&b, 112 + 12 * 8), 0.75);
    }

    #[test]
    fn round_trips() {
        let s = sample_state();
        assert_eq!(State::decode(&s.to_bytes()), Ok(s));
        let mut bare = s;
        bare.velocity = None;
        bare.object = None;
        assert_eq!(State::decode(&bare.to_bytes()), Ok(bare));
        let mut c = Command::zero(20, Reason::Ok).unwrap();
        c.y_mut()
            .iter_mut()
            .enumerate()
            .for_each(|(i, v)| *v = i as f64);
        c.coordinated = true;
        c.session = u32::MAX;
        assert_eq!(Command::decode(&c.to_bytes()), Ok(c));
        let u = Command::zero(13, Reason::Stale).unwrap();
        assert_eq!(Command::decode(&u.to_bytes()), Ok(u));
        assert_eq!(u.to_bytes()[6], command_flags::UNSAFE as u8);
    }

    fn edit_ok(good: &[u8], off: usize, v: &[u8]) -> Vec<u8> {
        let mut b = good.to_vec();
        b[off..off + v.len()].copy_from_slice(v);
        b
    }

    fn kind(b: &[u8]) -> DecodeErrorKind {
        State::decode(b).unwrap_err().kind
    }

    #[test]
    fn rejects_each_defect_with_its_reason() {
        let good = sample_state().to_bytes();
        let n = good.len();
        // truncated: anywhere short of the full length, including inside the header
        for len in [0, 3, 5, 6, 100, 199, 200, n - 1] {
            let e = State::decode(&good[..len]).unwrap_err();
            assert_eq!(e.reason(), Reason::Truncated, "length {len}");
        }
        // too long
        let mut long = [0u8; STATE_MAX + 8];
        long[..n].copy_from_slice(&good);
        assert!(matches!(
            kind(&long[..n + 1]),
            DecodeErrorKind::Length { .. }
        ));
        // magic, version, flags, count, reserved
        let mut b = [0u8; STATE_MAX];
        let mut edit = |off: usize, v: &[u8]| {
            b[..n].copy_from_slice(&good);
            b[off..off + v.len()].copy_from_slice(v);
            State::decode(&b[..n]).unwrap_err()
        };
        assert_eq!(edit(0, b"TPKC").kind, DecodeErrorKind::Magic(*b"TPKC"));
        assert_eq!(edit(4, &1u16.to_le_bytes()).reason(), Reason::WrongVersion);
        assert_eq!(edit(4, &3u16.to_le_bytes()).reason(), Reason::WrongVersion);
        assert_eq!(edit(6, &4u16.to_le_bytes()).kind, DecodeErrorKind::Flags(4));
        assert_eq!(
            edit(24, &15u16.to_le_bytes()).kind,
            DecodeErrorKind::Count(15)
        );
        assert_eq!(edit(24, &8u16.to_le_bytes()).reason(), Reason::Truncated);
        assert_eq!(edit(24, &6u16.to_le_bytes()).reason(), Reason::Malformed);
        for off in 26..28 {
            for bit in 0..8 {
                assert_eq!(
                    edit(off, &[1 << bit]).kind,
                    DecodeErrorKind::Reserved,
                    "byte {off}"
                );
            }
        }
        // the session: any but 0
        let e = edit(28, &0u32.to_le_bytes());
        assert_eq!(
            (e.kind, e.reason()),
            (DecodeErrorKind::NoSession, Reason::Malformed)
        );
        assert_eq!(
            State::decode(&edit_ok(&good, 28, &1u32.to_le_bytes())).map(|s| s.session),
            Ok(1)
        );
        // non-finite anywhere used, with the sequence number
        for (off, field) in [
            (16, Field::Timestamp),
            (32, Field::Position),
            (80, Field::Orientation),
            (96, Field::Velocity),
            (136, Field::Object),
            (192, Field::ObjectTimestamp),
            (208, Field::Q),
        ] {
            for v in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                let e = edit(off, &v.to_le_bytes());
                assert_eq!(e.reason(), Reason::NonFinite, "{field:?}");
                assert!(
                    matches!(e.kind, DecodeErrorKind::NonFinite { field: f, .. } if f == field)
                );
                assert_eq!(e.sequence, Some(7));
                assert_eq!(e.session, Some(0xC0FF_EE01));
            }
        }
        // not unit
        let e = edit(80, &0.9f64.to_le_bytes());
        assert_eq!(e.kind, DecodeErrorKind::NotUnit(Field::Orientation));
        assert_eq!(e.reason(), Reason::Malformed);
        // an unused (unflagged) field may hold anything
        let mut s = sample_state();
        s.velocity = None;
        let mut raw = s.to_bytes();
        raw.buf[96..104].copy_from_slice(&f64::NAN.to_le_bytes());
        assert_eq!(State::decode(&raw), Ok(s));
    }

    #[test]
    fn command_checks() {
        let c = Command::zero(13, Reason::Ok).unwrap();
        let good = c.to_bytes();
        let n = good.len();
        let mut b = [0u8; COMMAND_MAX];
        let mut edit = |off: usize, v: &[u8]| {
            b[..n].copy_from_slice(&good);
            b[off..off + v.len()].copy_from_slice(v);
            Command::decode(&b[..n]).unwrap_err().kind
        };
        assert_eq!(
            edit(48, &99u16.to_le_bytes()),
            DecodeErrorKind::ReasonCode(99)
        );
        assert_eq!(edit(6, &1u16.to_le_bytes()), DecodeErrorKind::Inconsistent);
        assert_eq!(edit(48, &2u16.to_le_bytes()), DecodeErrorKind::Inconsistent);
        assert_eq!(edit(50, &21u16.to_le_bytes()), DecodeErrorKind::Count(21));
        for off in 108..112 {
            for bit in 0..8 {
                assert_eq!(
                    edit(off, &[1 << bit]),
                    DecodeErrorKind::Reserved,
                    "byte {off}"
                );
            }
        }
        assert!(matches!(
            edit(112, &f64::NAN.to_le_bytes()),
            DecodeErrorKind::NonFinite {
                field: Field::Y,
                index: 0
            }
        ));
        // unsafe, yet moving
        let mut raw = Command::zero(13, Reason::Stale).unwrap().to_bytes();
        raw.buf[112..120].copy_from_slice(&1.0f64.to_le_bytes());
        assert_eq!(
            Command::decode(&raw).unwrap_err().kind,
            DecodeErrorKind::Inconsistent
        );
        assert!(Command::zero(21, Reason::Ok).is_err());
        assert!(State::new(0, 0.0, &[0.0; 15], Pose::IDENTITY).is_err());
        // shorter than its entries say: truncated; longer: not a command of this length
        assert_eq!(
            Command::decode(&good[..n - 8]).unwrap_err().kind,
            DecodeErrorKind::Truncated {
                len: n - 8,
                needed: n
            }
        );
        let mut long = [0u8; COMMAND_MAX];
        long[..n].copy_from_slice(&good);
        assert_eq!(
            Command::decode(&long[..n + 1]).unwrap_err().kind,
            DecodeErrorKind::Length {
                len: n + 1,
                expected: n
            }
        );
    }

    #[test]
    fn encode_needs_room() {
        let s = sample_state();
        let mut small = [0u8; 10];
        assert_eq!(
            s.encode(&mut small),
            Err(EncodeError::Buffer {
                needed: 256,
                got: 10
            })
        );
    }

    #[test]
    fn reasons_round_trip() {
        for r in Reason::ALL {
            assert_eq!(Reason::from_code(r.code()), Some(r));
        }
        assert_eq!(Reason::from_code(11), Some(Reason::Session));
        assert_eq!(Reason::from_code(12), None);
    }

    fn sample_coordination() -> Coordination {
        let mut packed = [0.0; 21];
        for (k, v) in packed.iter_mut().enumerate() {
            *v = 0.01 * k as f64;
        }
        // the diagonal (entries 0, 6, 11, 15, 18, 20 of the upper triangle) in [0, 1]
        for (k, d) in [0, 6, 11, 15, 18, 20].into_iter().enumerate() {
            packed[d] = 0.5 + 0.1 * k as f64;
        }
        Coordination(Message {
            agent: 1,
            seq: 41,
            time: 12.5,
            velocity: Vector6::new(0.1, -0.2, 0.3, -0.01, 0.02, -0.03),
            feasible: Message::unpack(&packed),
            weight: 0.25,
            hold: 0.75,
            hearing: true,
        })
    }

    #[test]
    fn coordination_offsets_are_the_documented_ones() {
        let m = sample_coordination();
        let b = m.to_bytes();
        assert_eq!(b.len(), 256);
        assert_eq!(&b[0..4], b"TPKA");
        assert_eq!(get_u16(&b, 4), 2);
        assert_eq!(get_u16(&b, 6), 1);
        assert_eq!(b[8], 1);
        assert_eq!(&b[9..12], &[0, 0, 0]);
        assert_eq!(get_u32(&b, 12), 41);
        assert_eq!(get_f64(&b, 16), 12.5);
        assert_eq!(get_f64(&b, 24), 0.1);
        assert_eq!(get_f64(&b, 64), -0.03);
        // H's upper triangle row by row: (0, 0), (0, 1), … (5, 5)
        assert_eq!(get_f64(&b, 72), 0.5);
        assert_eq!(get_f64(&b, 80), m.0.feasible[(0, 1)]);
        assert_eq!(get_f64(&b, 72 + 8 * 6), m.0.feasible[(1, 1)]);
        assert_eq!(get_f64(&b, 232), m.0.feasible[(5, 5)]);
        assert_eq!(get_f64(&b, 240), 0.25);
        assert_eq!(get_f64(&b, 248), 0.75);
        assert_eq!(Coordination::decode(&b), Ok(m));
    }

    #[test]
    fn coordination_messages_are_checked_as_states_are() {
        let good = sample_coordination().to_bytes().to_vec();
        let kind = |b: &[u8]| Coordination::decode(b).unwrap_err().kind;
        let edit = |off: usize, v: &[u8]| {
            let mut b = good.clone();
            b[off..off + v.len()].copy_from_slice(v);
            b
        };
        assert_eq!(
            kind(&good[..3]),
            DecodeErrorKind::Truncated {
                len: 3,
                needed: 256
            }
        );
        assert_eq!(
            kind(&good[..255]),
            DecodeErrorKind::Truncated {
                len: 255,
                needed: 256
            }
        );
        assert_eq!(kind(&edit(0, b"TPKS")), DecodeErrorKind::Magic(*b"TPKS"));
        assert_eq!(kind(&edit(4, &[1, 0])), DecodeErrorKind::Version(1));
        assert_eq!(kind(&edit(6, &[2, 0])), DecodeErrorKind::Flags(2));
        // every bit of every reserved byte (9, 10, 11), and only those
        for off in 9..12 {
            for bit in 0..8 {
                assert_eq!(
                    kind(&edit(off, &[1 << bit])),
                    DecodeErrorKind::Reserved,
                    "byte {off} bit {bit}"
                );
            }
        }
        let mut long = good.clone();
        long.push(0);
        assert_eq!(
            kind(&long),
            DecodeErrorKind::Length {
                len: 257,
                expected: 256
            }
        );
        assert_eq!(
            kind(&edit(8, &[2])),
            DecodeErrorKind::OutOfRange(Field::Agent)
        );
        let nan = f64::NAN.to_le_bytes();
        for (off, field, index) in [
            (16, Field::Time, 0),
            (24 + 8 * 5, Field::ObjectVelocity, 5),
            (72 + 8 * 3, Field::Feasible, 3),
            (240, Field::Weight, 0),
            (248, Field::Hold, 0),
        ] {
            assert_eq!(
                kind(&edit(off, &nan)),
                DecodeErrorKind::NonFinite { field, index }
            );
        }
        let inf = f64::INFINITY.to_le_bytes();
        assert_eq!(
            kind(&edit(232, &inf)),
            DecodeErrorKind::NonFinite {
                field: Field::Feasible,
                index: 20
            }
        );
        for (off, v, field) in [
            (72, 1.5, Field::Feasible),
            (232, -0.1, Field::Feasible),
            (240, -1.0, Field::Weight),
            (248, 1.01, Field::Hold),
            (248, -0.01, Field::Hold),
        ] {
            assert_eq!(
                kind(&edit(off, &f64::to_le_bytes(v))),
                DecodeErrorKind::OutOfRange(field),
                "{v} at {off}"
            );
        }
        // the error names the message's number
        let e = Coordination::decode(&edit(248, &nan)).unwrap_err();
        assert_eq!(e.sequence, Some(41));
        assert!(e.to_string().contains("Hold"), "{e}");
        assert!(sample_coordination().encode(&mut [0u8; 255]).is_err());
    }
}
