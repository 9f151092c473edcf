//! The acoustic link between two agents: a message each way per period, each delayed by the
//! latency plus Gaussian jitter (never below zero), lost with a probability, and nothing at
//! all after `silent_after`.

use tpik_core::coop::Message;

use crate::noise::Noise;
use crate::scenario::LinkSpec;

/// A message on its way: when it arrives, to whom.
#[derive(Clone, Copy, Debug)]
struct InFlight {
    arrival: f64,
    to: usize,
    message: Message<f64>,
}

/// What the link did so far.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LinkCounts {
    /// Messages given to the link.
    pub sent: u64,
    /// Lost ones (the drop probability, or the silence).
    pub lost: u64,
    /// Delivered ones.
    pub delivered: u64,
}

/// The link.
#[derive(Clone, Debug)]
pub struct Link {
    spec: LinkSpec,
    noise: Noise,
    in_flight: Vec<InFlight>,
    counts: LinkCounts,
}

impl Link {
    /// A link of `spec`, its losses and delays drawn from `noise`.
    pub fn new(spec: LinkSpec, noise: Noise) -> Self {
        Self {
            spec,
            noise,
            in_flight: Vec::new(),
            counts: LinkCounts::default(),
        }
    }

    /// Its parameters.
    pub fn spec(&self) -> &LinkSpec {
        &self.spec
    }

    /// Sends `message` to agent `to` at time `t`.
    pub fn send(&mut self, t: f64, to: usize, message: Message<f64>) {
        self.counts.sent += 1;
        let lost = self.noise.uniform() < self.spec.drop;
        let delay = (self.spec.latency + self.noise.gaussian(self.spec.jitter)).max(0.0);
        if lost || self.spec.silent_after.is_some_and(|s| t >= s) {
            self.counts.lost += 1;
            return;
        }
        self.in_flight.push(InFlight {
            arrival: t + delay,
            to,
            message,
        });
    }

    /// The messages arrived by time `t`, in order of arrival, as (recipient, message).
    pub fn deliver(&mut self, t: f64, out: &mut Vec<(usize, Message<f64>)>) {
        out.clear();
        self.in_flight
            .sort_by(|a, b| a.arrival.total_cmp(&b.arrival));
        let n = self.in_flight.partition_point(|m| m.arrival <= t);
        out.extend(self.in_flight.drain(..n).map(|m| (m.to, m.message)));
        self.counts.delivered += out.len() as u64;
    }

    /// What it did so far.
    pub fn counts(&self) -> LinkCounts {
        self.counts
    }
}
