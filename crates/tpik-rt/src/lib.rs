//! tpik-rt: the task-priority controller as a real-time host process. It loads a robot
//! (URDF) and a stack of tasks (TOML), then runs the controller at a fixed rate with
//! absolute deadlines, taking the robot's state from UDP datagrams and answering every
//! cycle with `y` (or with a zero command flagged unsafe, and why), with no heap
//! allocation after start-up.
//!
//! - [`protocol`]: the two messages, little-endian, fixed sizes, no heap (a client's half:
//!   [`protocol::State::encode`], [`protocol::Command::decode`]); `PROTOCOL.md` has the
//!   byte offsets.
//! - [`runtime`]: the loop ([`runtime::Runtime`]) and its configuration; it follows one
//!   session of the robot at a time, so a robot that restarts is answered again.
//! - [`client`]: a blocking client for the robot's side.
//! - [`coop`]: the loop as one of two cooperating agents (`--agent`): the policy's two
//!   solves per state, coordination messages to and from the peer.
//! - [`report`]: timing (p50, p99, max, overruns), counters and memory, as text and JSON.
//! - `live` (feature `live`, default): the telemetry served to Foxglove over a WebSocket,
//!   handed from the loop through a wait-free ring.
//! - [`plant`]: a deterministic kinematic TRIDENT for clients that need a robot.
//! - [`alloc`], [`histogram`], [`timing`], [`sys`]: the counting allocator, the no-heap
//!   latency histogram, the fixed-rate schedule, the operating system (signals, RSS,
//!   SCHED_FIFO).

#![warn(missing_docs)]

pub mod alloc;
pub mod client;
pub mod coop;
pub mod histogram;
#[cfg(feature = "live")]
pub mod live;
pub mod plant;
pub mod protocol;
pub mod report;
pub mod runtime;
mod spare;
pub mod sys;
pub mod timing;

pub use client::{Client, ClientError};
pub use coop::CoopConfig;
pub use protocol::{Command, Reason, State};
pub use report::{Counters, Report};
pub use runtime::{Config, Runtime, StartError};
