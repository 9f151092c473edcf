//! The loop as one of two cooperating agents (`tpik-rt --agent`; `tpik_core::coop`): each
//! state is answered with the two-solve step of the policy, its coordination messages going
//! to, and coming from, the peer over a socket of their own (PROTOCOL.md, "Coordination").
//!
//! Per state (the agent's side of Simetti & Casalino 2017, as `tpik_sim::cooperative` runs
//! it in process):
//! 1. the non-cooperative solve, down to the object's level ([`AnyController::local`]);
//! 2. the agent's message, sent to `peer` when the link's period has come on the states'
//!    clock (the agents share it);
//! 3. every pending message from `peer`: decoded, checked and kept if newest;
//! 4. the cooperative velocity ([`Cooperation::velocity`]), then the cooperative solve
//!    ([`AnyController::constrained`]).
//!
//! A new session of states (the robot restarted) forgets the peer: the agent holds until it
//! hears it again. Nothing allocates after start-up.

use std::io;
use std::net::{SocketAddr, UdpSocket};

use nalgebra::Isometry3;
use tpik_core::coop::{Cooperation, Policy, defaults};
use tpik_core::dynamic::{AnyController, AnyError, StepInfo};
use tpik_core::{Error, Regularization};

use crate::protocol::{COORDINATION_LEN, Coordination};
use crate::report::Counters;

/// How the loop cooperates (the binary's `--agent` flags).
#[derive(Clone, Debug, PartialEq)]
pub struct CoopConfig {
    /// This agent: 0 (`a`) or 1 (`b`).
    pub agent: u8,
    /// The address coordination messages come in on.
    pub bind: SocketAddr,
    /// Where they go, and the only address they are taken from: the peer's `bind`, or the
    /// acoustic modem (in hardware in the loop, the simulator's link).
    pub peer: SocketAddr,
    /// The stack's level of the object's velocity, by name.
    pub object_level: String,
    /// Messages per second of the states' clock.
    pub rate: f64,
    /// The policy.
    pub policy: Policy<f64>,
}

impl CoopConfig {
    /// Agent `agent` with the policy's defaults (`tpik_core::coop::defaults`), level
    /// `"object"`, 10 messages per second.
    pub fn new(agent: u8, bind: SocketAddr, peer: SocketAddr) -> Result<Self, Error> {
        let regularization = Regularization::new(defaults::LAMBDA, defaults::THRESHOLD)?;
        Ok(Self {
            agent,
            bind,
            peer,
            object_level: "object".into(),
            rate: 10.0,
            policy: Policy::new(
                defaults::MU0,
                regularization,
                defaults::STALE_AFTER,
                defaults::HOLD_TIME,
                defaults::SMOOTHING,
            )?,
        })
    }
}

/// The agent's side of the link, started up.
pub(crate) struct Agent {
    socket: UdpSocket,
    peer: SocketAddr,
    fresh: Cooperation<f64>,
    cooperation: Cooperation<f64>,
    level: usize,
    rate: f64,
    /// The first state's time of the session, and the last link period a message went in.
    clock: Option<(f64, i64)>,
    rx: [u8; 2 * COORDINATION_LEN],
}

impl Agent {
    /// Binds the socket (non-blocking); `level` is the object's level in the stack.
    pub fn new(config: &CoopConfig, level: usize) -> Result<Self, String> {
        if !(config.rate.is_finite() && config.rate > 0.0) {
            return Err(format!("--coop-rate {}: must be above 0", config.rate));
        }
        if config.peer.ip().is_unspecified() || config.peer.port() == 0 {
            return Err(format!(
                "--coop-peer {}: must be one address and port",
                config.peer
            ));
        }
        let cooperation =
            Cooperation::new(config.policy, config.agent).map_err(|e| format!("--agent: {e}"))?;
        let socket = UdpSocket::bind(config.bind)
            .and_then(|s| s.set_nonblocking(true).map(|()| s))
            .map_err(|e| format!("--coop-bind {}: {e}", config.bind))?;
        Ok(Self {
            socket,
            peer: config.peer,
            fresh: cooperation.clone(),
            cooperation,
            level,
            rate: config.rate,
            clock: None,
            rx: [0; 2 * COORDINATION_LEN],
        })
    }

    /// The bound address.
    pub fn local_addr(&self) -> io::Result<SocketAddr> {
        self.socket.local_addr()
    }

    /// A new session of states: the peer forgotten, the link's clock restarted.
    pub fn reset(&mut self) {
        self.cooperation.clone_from(&self.fresh);
        self.clock = None;
    }

    /// The policy's step on one state at `time` (the states' clock).
    #[allow(clippy::too_many_arguments)]
    pub fn step(
        &mut self,
        controller: &mut dyn AnyController,
        q: &[f64],
        vehicle: Isometry3<f64>,
        object: Isometry3<f64>,
        velocity: Option<[f64; 6]>,
        time: f64,
        y: &mut [f64],
        c: &mut Counters,
    ) -> Result<StepInfo, AnyError> {
        let local = controller.local(q, vehicle, object, time, self.level, y)?;
        // one message per period of the link, at the first state of each (a small margin:
        // states on the period's boundary count in it, whatever the rounding of their time)
        let (start, last) = *self.clock.get_or_insert((time, -1));
        let period = ((time - start) * self.rate + 1e-6).floor() as i64;
        if period > last {
            self.clock = Some((start, period));
            let m = self.cooperation.message(&local, time);
            match self.socket.send_to(&Coordination(m).to_bytes(), self.peer) {
                Ok(_) => c.coop_sent += 1,
                Err(_) => c.send_errors += 1,
            }
        }
        self.receive(c);
        let decision = self
            .cooperation
            .velocity(&local, time)
            .map_err(AnyError::Core)?;
        if decision.hold < 1.0 {
            c.coop_holding += 1;
        }
        controller.constrained(&decision.velocity, velocity, y)
    }

    /// Every pending datagram of the socket: the peer's messages kept, the rest counted.
    fn receive(&mut self, c: &mut Counters) {
        loop {
            match self.socket.recv_from(&mut self.rx) {
                Ok((len, from)) => {
                    if from != self.peer {
                        c.coop_foreign += 1;
                        continue;
                    }
                    let kept = Coordination::decode(&self.rx[..len.min(self.rx.len())])
                        .ok()
                        .and_then(|m| self.cooperation.receive(&m.0).ok());
                    match kept {
                        Some(true) => c.coop_received += 1,
                        Some(false) => c.coop_late += 1,
                        None => c.coop_rejected += 1,
                    }
                }
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => break,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                Err(_) => {
                    c.recv_errors += 1;
                    break;
                }
            }
        }
    }
}
