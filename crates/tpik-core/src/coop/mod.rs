//! Two agents carrying one object (the paper's section 6, the MARIS project; Simetti &
//! Casalino, IEEE J. Oceanic Eng. 2017): each runs its own task-priority controller and the
//! two agree, over a slow and lossy link, on one object velocity both can produce.
//!
//! Per control cycle, agent `i` ([`Controller::local`](crate::Controller::local) and
//! [`Controller::constrained`](crate::Controller::constrained), [`Cooperation`] between):
//! 1. the non-cooperative solve of its own stack, the object's desired velocity `ẋ̄` tracked
//!    below its safety and inequality levels: `ẏᵢ`, and `ẋᵢ = J_o ẏᵢ`;
//! 2. its [`Message`]: `ẋᵢ`, the projector `Hᵢ` onto the object velocities its
//!    higher-priority levels leave it ([`feasible`]), its weight `μᵢ` ([`weight`]);
//! 3. from its own message and the peer's of the same time, the same cooperative velocity
//!    as the peer's: `x̂` ([`blend`]) projected onto both feasible spaces ([`project`]);
//! 4. the cooperative solve: `J_o ẏ = x̃ᵢ` as the highest-priority equality, the stack's other
//!    levels below it, with the arm-vehicle coordination.
//!
//! A peer silent for longer than [`Policy::stale_after`] makes the agent hold: the
//! cooperative velocity ramps to zero over [`Policy::hold_time`] (the object stops through
//! the constraint, never a jump), and ramps back when messages return. Nothing allocates.

mod policy;

pub use policy::{blend, feasible, project, weight};

use nalgebra::{Matrix6, Vector6};

use crate::error::{Error, Input, Result, finite_param};
use crate::regularization::Regularization;
use crate::scalar::Real;

/// The messages an agent keeps of its own, to pair with the peer's of the same time.
pub const HISTORY: usize = 32;

/// What an agent sends its peer each link period.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Message<T> {
    /// The sender: 0 or 1.
    pub agent: u8,
    /// The sender's count of messages, from 0.
    pub seq: u32,
    /// When its non-cooperative solve ran (s; the agents share a clock).
    pub time: T,
    /// `ẋᵢ`: the object velocity its non-cooperative solve produces (world, at the
    /// object's origin; linear then angular).
    pub velocity: Vector6<T>,
    /// `Hᵢ`, symmetric (21 numbers on the wire: [`Message::packed`]).
    pub feasible: Matrix6<T>,
    /// `μᵢ`.
    pub weight: T,
    /// The sender's hold factor in `[0, 1]` (1: moving; 0: holding).
    pub hold: T,
    /// Whether the sender hears its peer (its newest message from it is fresh): a receiver
    /// that is not heard holds too, so that a one-way outage stops both.
    pub hearing: bool,
}

impl<T: Real> Message<T> {
    /// `Hᵢ`'s upper triangle, row by row (21 numbers).
    pub fn packed(&self) -> [T; 21] {
        let mut out = [T::zero(); 21];
        let mut k = 0;
        for r in 0..6 {
            for c in r..6 {
                out[k] = self.feasible[(r, c)];
                k += 1;
            }
        }
        out
    }

    /// The symmetric `Hᵢ` of [`packed`](Self::packed)'s 21 numbers.
    pub fn unpack(packed: &[T; 21]) -> Matrix6<T> {
        let mut h = Matrix6::zeros();
        let mut k = 0;
        for r in 0..6 {
            for c in r..6 {
                h[(r, c)] = packed[k];
                h[(c, r)] = packed[k];
                k += 1;
            }
        }
        h
    }

    /// Checks what a received message holds: a sender 0 or 1, finite numbers, a symmetric
    /// `H` with eigenvalue bounds `[0, 1]` (its diagonal in `[0, 1]`), a weight `≥ 0` and a
    /// hold factor in `[0, 1]`.
    pub fn check(&self) -> Result<()> {
        let bad = |name, value: T, expected| {
            Err(Error::InvalidParameter {
                name,
                value: value.to_f64(),
                expected,
            })
        };
        if self.agent > 1 {
            return bad("agent", T::lit(self.agent as f64), "agent 0 or 1");
        }
        finite_param("time", self.time, "a finite time")?;
        for (r, v) in self.velocity.iter().enumerate() {
            if !v.finite() {
                return Err(Error::NonFinite {
                    level: None,
                    input: Input::Reference,
                    row: r,
                    col: 0,
                });
            }
        }
        for c in 0..6 {
            for r in 0..6 {
                let v = self.feasible[(r, c)];
                if !v.finite() {
                    return Err(Error::NonFinite {
                        level: None,
                        input: Input::Value,
                        row: r,
                        col: c,
                    });
                }
                if v != self.feasible[(c, r)] {
                    return bad("feasible", v, "a symmetric projector");
                }
            }
            let d = self.feasible[(c, c)];
            if !(d >= -T::lit(1e-9) && d <= T::one() + T::lit(1e-9)) {
                return bad("feasible", d, "a projector (its diagonal in [0, 1])");
            }
        }
        if !(self.weight >= T::zero() && self.weight.finite()) {
            return bad("weight", self.weight, "a finite, non-negative weight");
        }
        if !(self.hold >= T::zero() && self.hold <= T::one()) {
            return bad("hold", self.hold, "a hold factor in [0, 1]");
        }
        Ok(())
    }
}

/// The policy's default parameters: those of the built-in `cooperative_transport` scenario
/// (its `[cooperation.policy]`) and of `tpik-rt --agent`, tuned for a 10 Hz link with 0.2 s
/// of latency.
pub mod defaults {
    /// `μ₀` of the weights.
    pub const MU0: f64 = 0.01;
    /// The bell's height of `C^#`'s regularization.
    pub const LAMBDA: f64 = 1e-4;
    /// Its support.
    pub const THRESHOLD: f64 = 1e-2;
    /// A peer message older than this makes the agent hold (s).
    pub const STALE_AFTER: f64 = 2.0;
    /// The hold's ramp (s).
    pub const HOLD_TIME: f64 = 2.0;
    /// The cooperative velocity's first-order filter (s).
    pub const SMOOTHING: f64 = 0.3;
}

/// The policy's parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Policy<T> {
    /// `μ₀ > 0` of the weights.
    pub mu0: T,
    /// The regularization of `C^#` and of `Hᵢ`'s inverse.
    pub regularization: Regularization<T>,
    /// A peer message older than this (s) makes the agent hold.
    pub stale_after: T,
    /// How long the hold's ramp to zero, or back to one, takes (s).
    pub hold_time: T,
    /// The first-order filter's time constant on the cooperative velocity (s; 0 for none):
    /// it changes in steps, one per message received, which the filter smooths.
    pub smoothing: T,
}

impl<T: Real> Policy<T> {
    /// Checked parameters.
    pub fn new(
        mu0: T,
        regularization: Regularization<T>,
        stale_after: T,
        hold_time: T,
        smoothing: T,
    ) -> Result<Self> {
        let positive = |name, v: T, expected| {
            if v.finite() && v > T::zero() {
                Ok(v)
            } else {
                Err(Error::InvalidParameter {
                    name,
                    value: v.to_f64(),
                    expected,
                })
            }
        };
        let smoothing = finite_param("smoothing", smoothing, "a finite time constant ≥ 0")?;
        if smoothing < T::zero() {
            return Err(Error::InvalidParameter {
                name: "smoothing",
                value: smoothing.to_f64(),
                expected: "a finite time constant ≥ 0",
            });
        }
        Ok(Self {
            mu0: positive("mu0", mu0, "a positive weight")?,
            regularization,
            stale_after: positive("stale_after", stale_after, "a positive age (s)")?,
            hold_time: positive("hold_time", hold_time, "a positive ramp time (s)")?,
            smoothing,
        })
    }
}

/// What one agent's non-cooperative solve gives the policy.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Local<T> {
    /// `ẋ̄`: the object velocity its stack asks for.
    pub desired: Vector6<T>,
    /// `ẋᵢ = J_o ẏᵢ`.
    pub velocity: Vector6<T>,
    /// `Hᵢ` ([`feasible`]).
    pub feasible: Matrix6<T>,
}

/// What [`Cooperation::velocity`] decided.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Decision<T> {
    /// The object velocity to hold as the constraint, `x̃ᵢ` (smoothed, times `hold`).
    pub velocity: Vector6<T>,
    /// The hold factor applied (1: moving; 0: holding).
    pub hold: T,
    /// The age of the peer's newest message (s; infinite before the first).
    pub peer_age: T,
    /// Whether the pair used was of the same time (otherwise the peer's newest with the
    /// agent's own newest).
    pub paired: bool,
}

/// One agent's side of the policy: its own messages, the peer's newest, the hold ramp and
/// the smoothing filter. Preallocated, no heap.
#[derive(Clone, Debug)]
pub struct Cooperation<T> {
    policy: Policy<T>,
    agent: u8,
    seq: u32,
    own: [Option<Message<T>>; HISTORY],
    next: usize,
    peer: Option<Message<T>>,
    hold: T,
    hearing: bool,
    filtered: Vector6<T>,
    last: Option<T>,
}

impl<T: Real> Cooperation<T> {
    /// Agent `agent` (0 or 1) with `policy`; it holds until the first peer message.
    pub fn new(policy: Policy<T>, agent: u8) -> Result<Self> {
        if agent > 1 {
            return Err(Error::InvalidParameter {
                name: "agent",
                value: agent as f64,
                expected: "agent 0 or 1",
            });
        }
        Ok(Self {
            policy,
            agent,
            seq: 0,
            own: [None; HISTORY],
            next: 0,
            peer: None,
            hold: T::zero(),
            hearing: false,
            filtered: Vector6::zeros(),
            last: None,
        })
    }

    /// The parameters.
    pub fn policy(&self) -> &Policy<T> {
        &self.policy
    }

    /// The agent's message for its non-cooperative solve at `time`, kept to pair with the
    /// peer's of the same time: call it for each message that goes on the link.
    pub fn message(&mut self, local: &Local<T>, time: T) -> Message<T> {
        let m = self.own_message(local, time);
        self.seq = self.seq.wrapping_add(1);
        self.own[self.next] = Some(m);
        self.next = (self.next + 1) % HISTORY;
        m
    }

    /// This agent's message for `local` at `time`, numbered as the next one.
    fn own_message(&self, local: &Local<T>, time: T) -> Message<T> {
        Message {
            agent: self.agent,
            seq: self.seq,
            time,
            velocity: local.velocity,
            feasible: local.feasible,
            weight: weight(self.policy.mu0, &local.desired, &local.velocity),
            hold: self.hold,
            hearing: self.hearing,
        }
    }

    /// A message from the peer: checked, and kept if newer than the one kept. An old one (a
    /// late arrival) is ignored (`Ok(false)`).
    pub fn receive(&mut self, message: &Message<T>) -> Result<bool> {
        message.check()?;
        if message.agent == self.agent {
            return Err(Error::InvalidParameter {
                name: "agent",
                value: message.agent as f64,
                expected: "the peer's number, not this agent's",
            });
        }
        if self.peer.is_some_and(|p| !(message.time > p.time)) {
            return Ok(false);
        }
        self.peer = Some(*message);
        Ok(true)
    }

    /// The peer's newest message.
    pub fn peer(&self) -> Option<&Message<T>> {
        self.peer.as_ref()
    }

    /// The cooperative velocity at `now` for this agent, from the peer's newest message and
    /// its own of the same time (its current result if it kept none of that time),
    /// `local` its own current non-cooperative result.
    pub fn velocity(&mut self, local: &Local<T>, now: T) -> Result<Decision<T>> {
        finite_param("now", now, "a finite time")?;
        let dt = match self.last {
            Some(t) if now >= t => now - t,
            Some(_) => {
                return Err(Error::InvalidParameter {
                    name: "now",
                    value: now.to_f64(),
                    expected: "a time not before the last call's",
                });
            }
            None => T::zero(),
        };
        self.last = Some(now);
        let p = &self.policy;
        let (target, peer_age, paired, heard) = match self.peer {
            Some(peer) => {
                let age = now - peer.time;
                let (mine, paired) = match self.own.iter().flatten().find(|m| m.time == peer.time) {
                    Some(m) => (*m, true),
                    None => (self.own_message(local, now), false),
                };
                // the same arithmetic in the same order on both agents: agent 0's first
                let (a, b) = if self.agent == 0 {
                    (&mine, &peer)
                } else {
                    (&peer, &mine)
                };
                let x_hat = blend(&a.velocity, a.weight, &b.velocity, b.weight)?;
                let (x_a, x_b) = project(&a.feasible, &b.feasible, &x_hat, &p.regularization)?;
                let own = if self.agent == 0 { x_a } else { x_b };
                (own, age, paired, peer.hearing)
            }
            None => (Vector6::zeros(), T::lit(f64::INFINITY), false, false),
        };
        // the hold ramp: towards 0 while the peer is silent or does not hear this agent (a
        // one-way outage stops both), back to 1 when both hear each other
        let fresh = peer_age <= p.stale_after;
        self.hearing = fresh;
        let step = dt / p.hold_time;
        self.hold = if fresh && heard {
            (self.hold + step).min(T::one())
        } else {
            (self.hold - step).max(T::zero())
        };
        let hold = self.hold;
        // first-order smoothing of the steps the messages make
        if fresh {
            let k = if p.smoothing > T::zero() {
                T::one() - (-dt / p.smoothing).exp()
            } else {
                T::one()
            };
            self.filtered += (target - self.filtered) * k;
        }
        Ok(Decision {
            velocity: self.filtered * hold,
            hold,
            peer_age,
            paired,
        })
    }
}
