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
use tpik_rt::protocol::{Object, Pose, State};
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
        let fail = |message: String| SimError::Remote { time, message };
        self.sequence += 1;
        let mut state = State::new(self.sequence, time, q, Pose::from_isometry(vehicle))
            .map_err(|e| fail(e.to_string()))?;
        state.velocity = velocity;
        state.object = Some(Object {
            pose: Pose::from_isometry(object),
            timestamp: seen_at,
        });
        let command = self
            .client
            .exchange(&state, self.timeout)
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
