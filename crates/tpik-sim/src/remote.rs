//! Hardware in the loop (feature `hil`): the kinematic control layer runs in another process,
//! the real-time host binary `tpik-rt`, and the simulator talks to it over UDP with its
//! protocol (crates/tpik-rt/PROTOCOL.md) instead of stepping the controller in-process.
//!
//! At every controller step the simulator sends what its sensors give (encoders, navigation,
//! the vision's estimate with the time its image was taken; the simulated clock as the time
//! stamps) and waits for the command that answers it: the simulation runs in lockstep with
//! the loop, as fast as the loop answers. A command flagged unsafe is obeyed (zero
//! velocities) and counted.

use std::net::SocketAddr;
use std::time::Duration;

use nalgebra::{Isometry3, Vector6};
use tpik_rt::protocol::{Coordination, Object, Pose, State};
use tpik_rt::{Client, Reason};

use crate::error::SimError;

/// The simulator's side of the link to a `tpik-rt` loop.
pub struct Remote {
    client: Client,
    timeout: Duration,
    sequence: u64,
    unsafe_commands: u64,
    last_unsafe: Option<Reason>,
}

impl Remote {
    /// Binds `local` (the address the loop was given as its `--peer`) and talks to the loop
    /// at `server`, waiting at most `timeout` for each answer.
    pub fn connect(
        local: SocketAddr,
        server: SocketAddr,
        timeout: Duration,
    ) -> Result<Self, SimError> {
        let client = Client::bind(local, server).map_err(|e| SimError::Remote {
            time: 0.0,
            message: format!("cannot bind {local}: {e}"),
        })?;
        Ok(Self::from_client(client, timeout))
    }

    /// Uses a bound client.
    pub fn from_client(client: Client, timeout: Duration) -> Self {
        Self {
            client,
            timeout,
            sequence: 0,
            unsafe_commands: 0,
            last_unsafe: None,
        }
    }

    /// The local address (the loop's `--peer`).
    pub fn local_addr(&self) -> Result<SocketAddr, SimError> {
        self.client.local_addr().map_err(|e| SimError::Remote {
            time: 0.0,
            message: e.to_string(),
        })
    }

    /// Commands received flagged unsafe (zero velocities), and the last one's reason.
    pub fn unsafe_commands(&self) -> (u64, Option<Reason>) {
        (self.unsafe_commands, self.last_unsafe)
    }

    /// One exchange: the state out, `y` and the vehicle reference back.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn step(
        &mut self,
        time: f64,
        q: &[f64],
        vehicle: &Isometry3<f64>,
        velocity: Option<[f64; 6]>,
        object: &Isometry3<f64>,
        seen_at: f64,
        y: &mut [f64],
    ) -> Result<Vector6<f64>, SimError> {
        self.send(time, q, vehicle, velocity, object, seen_at)?;
        self.answer(time, y)
    }

    /// The state out (the first half of [`step`](Self::step)).
    pub(crate) fn send(
        &mut self,
        time: f64,
        q: &[f64],
        vehicle: &Isometry3<f64>,
        velocity: Option<[f64; 6]>,
        object: &Isometry3<f64>,
        seen_at: f64,
    ) -> Result<(), SimError> {
        let fail = |message: String| SimError::Remote { time, message };
        self.sequence += 1;
        let mut state = State::new(self.sequence, time, q, Pose::from_isometry(vehicle))
            .map_err(|e| fail(e.to_string()))?;
        state.velocity = velocity;
        state.object = Some(Object {
            pose: Pose::from_isometry(object),
            timestamp: seen_at,
        });
        self.client
            .send(&state)
            .map_err(|e| fail(format!("cannot send a state: {e}")))
    }

    /// The answer to the state sent last: `y` and the vehicle reference (the second half
    /// of [`step`](Self::step)).
    pub(crate) fn answer(&mut self, time: f64, y: &mut [f64]) -> Result<Vector6<f64>, SimError> {
        let fail = |message: String| SimError::Remote { time, message };
        let command = self
            .client
            .answer(self.sequence, self.timeout)
            .map_err(|e| fail(format!("{e} (is tpik-rt running, with this --peer?)")))?;
        if command.y().len() != y.len() {
            return Err(fail(format!(
                "the loop's y has {} entries, the simulated robot {}: another model?",
                command.y().len(),
                y.len()
            )));
        }
        if command.reason != Reason::Ok {
            self.unsafe_commands += 1;
            self.last_unsafe = Some(command.reason);
        }
        y.copy_from_slice(command.y());
        Ok(Vector6::from_column_slice(&command.vehicle_reference))
    }
}

/// The acoustic link between two remote agents (`tpik-rt --agent`), simulated: each agent's
/// coordination datagrams (PROTOCOL.md) come in on one socket, the agents' `--coop-peer`;
/// the cooperative simulation passes them through its [`crate::cooperative::Link`] (rate,
/// latency, jitter, losses, on the simulated clock) and forwards each to the other agent
/// when it arrives, from this socket. An agent's address is the one its messages come from
/// (learned from its first valid one); messages of an agent from another address, invalid
/// ones, and those to an agent not heard from yet are counted, never forwarded.
pub struct Relay {
    socket: std::net::UdpSocket,
    agents: [Option<SocketAddr>; 2],
    counts: RelayCounts,
}

/// What the relay saw.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RelayCounts {
    /// Valid messages received from the agents.
    pub received: u64,
    /// Datagrams that were not a valid coordination message, or came from another address
    /// than their agent's.
    pub rejected: u64,
    /// Messages forwarded to an agent.
    pub forwarded: u64,
    /// Messages the link delivered to an agent not heard from yet (no address to send to).
    pub undeliverable: u64,
}

impl Relay {
    /// Binds `local` (the agents' `--coop-peer`).
    pub fn bind(local: SocketAddr) -> Result<Self, SimError> {
        let socket = std::net::UdpSocket::bind(local)
            .and_then(|s| s.set_nonblocking(true).map(|()| s))
            .map_err(|e| SimError::Remote {
                time: 0.0,
                message: format!("the link's relay cannot bind {local}: {e}"),
            })?;
        Ok(Self {
            socket,
            agents: [None; 2],
            counts: RelayCounts::default(),
        })
    }

    /// The bound address.
    pub fn local_addr(&self) -> Result<SocketAddr, SimError> {
        self.socket.local_addr().map_err(|e| SimError::Remote {
            time: 0.0,
            message: e.to_string(),
        })
    }

    /// What it saw so far.
    pub fn counts(&self) -> RelayCounts {
        self.counts
    }

    /// Every pending message from the agents, in the order of their senders (agent 0's
    /// first: the order the in-process run gives them to the link), into `out`.
    pub(crate) fn collect(
        &mut self,
        out: &mut Vec<tpik_core::coop::Message<f64>>,
    ) -> Result<(), SimError> {
        out.clear();
        let mut rx = [0u8; 2 * tpik_rt::protocol::COORDINATION_LEN];
        loop {
            match self.socket.recv_from(&mut rx) {
                Ok((len, from)) => {
                    let Ok(m) = Coordination::decode(&rx[..len.min(rx.len())]) else {
                        self.counts.rejected += 1;
                        continue;
                    };
                    let known = &mut self.agents[usize::from(m.0.agent)];
                    if known.is_some_and(|a| a != from) {
                        self.counts.rejected += 1;
                        continue;
                    }
                    *known = Some(from);
                    self.counts.received += 1;
                    out.push(m.0);
                }
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => break,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => {
                    return Err(SimError::Remote {
                        time: 0.0,
                        message: format!("the link's relay: {e}"),
                    });
                }
            }
        }
        out.sort_by_key(|m| m.agent);
        Ok(())
    }

    /// Sends `message` on to agent `to`.
    pub(crate) fn forward(
        &mut self,
        to: usize,
        message: &tpik_core::coop::Message<f64>,
    ) -> Result<(), SimError> {
        let Some(addr) = self.agents.get(to).copied().flatten() else {
            self.counts.undeliverable += 1;
            return Ok(());
        };
        self.socket
            .send_to(&Coordination(*message).to_bytes(), addr)
            .map_err(|e| SimError::Remote {
                time: message.time,
                message: format!("the link's relay cannot send to agent {to} at {addr}: {e}"),
            })?;
        self.counts.forwarded += 1;
        Ok(())
    }
}
