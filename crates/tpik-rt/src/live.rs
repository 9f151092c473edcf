//! `--live`: the loop's telemetry (timing, counters, activations, `y`) served to Foxglove on
//! the Foxglove SDK's WebSocket server, which runs on a thread of its own. The loop hands
//! each cycle's [`Telemetry`] over with [`Feed::offer`]: a push into a bounded wait-free ring
//! (rtrb), no lock, no allocation, never a wait; when the ring is full the value is dropped
//! and counted. The server thread drains it and publishes JSON messages (schemas in
//! jsonschema), one channel each:
//!
//! | topic                 | fields                                                     |
//! |-----------------------|------------------------------------------------------------|
//! | `/tpik_rt/timing`     | `cycle_ns`, `wake_ns`, `compute_ns`, `reason` (0: ok)       |
//! | `/tpik_rt/counters`   | every [`Counters`] field, `live_dropped`                    |
//! | `/tpik/activations`   | each task's largest activation, by task name               |
//! | `/tpik_rt/y`          | `y` by joint name, then `vx vy vz wx wy wz`                 |

use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use foxglove::{Context, PartialMetadata, RawChannel, Schema};
use serde_json::{Map, Value, json};
use tpik_core::controller::MAX_TASKS;

use crate::protocol::MAX_DOF;
use crate::report::Counters;
use crate::runtime::Runtime;

/// Cycles the ring holds: 4 s at 1 kHz.
const RING: usize = 4096;

/// One cycle's values, handed from the loop to the server by value.
#[derive(Debug, Clone, Copy)]
pub struct Telemetry {
    /// Seconds since the loop started.
    pub time: f64,
    /// The cycle, from its tick to its work done (ns).
    pub cycle_ns: u64,
    /// The wake-up latency (ns).
    pub wake_ns: u64,
    /// The controller's step (ns; 0 when it did not step).
    pub compute_ns: u64,
    /// Why the command was unsafe (its reason code; 0: ok).
    pub reason: u16,
    /// Everything counted since the start.
    pub counters: Counters,
    /// Each task's largest activation at the last step (the first `tasks`).
    pub activations: [f64; MAX_TASKS],
    /// How many tasks.
    pub tasks: usize,
    /// The command's `y` (the first `dof`).
    pub y: [f64; MAX_DOF],
    /// How many velocities.
    pub dof: usize,
}

impl Default for Telemetry {
    fn default() -> Self {
        Self {
            time: 0.0,
            cycle_ns: 0,
            wake_ns: 0,
            compute_ns: 0,
            reason: 0,
            counters: Counters::default(),
            activations: [0.0; MAX_TASKS],
            tasks: 0,
            y: [0.0; MAX_DOF],
            dof: 0,
        }
    }
}

/// The loop's end of the hand-off.
pub struct Feed {
    ring: rtrb::Producer<Telemetry>,
    dropped: Arc<AtomicU64>,
}

impl Feed {
    /// Hands `t` to the server if the ring has room (else drops it and counts it): wait-free,
    /// no allocation.
    pub fn offer(&mut self, t: &Telemetry) {
        if self.ring.push(*t).is_err() {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }
}

/// The server and its thread.
///
/// ```
/// use tpik_rt::live::{Server, Telemetry};
///
/// let tasks = ["level 1: joint_limits".to_string()];
/// let joints = ["shoulder".to_string()];
/// let (server, mut feed) = Server::start("127.0.0.1:0".parse()?, &tasks, &joints)?;
/// // in the loop, every cycle: a copy into the ring, never a wait
/// feed.offer(&Telemetry { time: 0.01, tasks: 1, dof: 7, ..Default::default() });
/// assert_ne!(server.address().port(), 0);
/// server.stop(); // publishes what is left, then closes
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub struct Server {
    address: SocketAddr,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    dropped: Arc<AtomicU64>,
}

/// Why the live server did not start.
#[derive(Debug)]
pub struct LiveError {
    /// The address asked for.
    pub address: SocketAddr,
    /// What failed.
    pub reason: String,
}

impl std::fmt::Display for LiveError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "--live {}: {}", self.address, self.reason)
    }
}

impl std::error::Error for LiveError {}

impl Server {
    /// Starts the server at `address` (port 0: a free one) with one field per task of
    /// `tasks` and per velocity of `joints` then the vehicle's six; returns it and the
    /// loop's [`Feed`].
    pub fn start(
        address: SocketAddr,
        tasks: &[String],
        joints: &[String],
    ) -> Result<(Server, Feed), LiveError> {
        let error = |e: foxglove::FoxgloveError| LiveError {
            address,
            reason: e.to_string(),
        };
        let context = Context::new();
        let handle = context
            .websocket_server()
            .name("tpik-rt")
            .bind(address.ip().to_string(), address.port())
            .start_blocking()
            .map_err(error)?;
        let bound = SocketAddr::new(address.ip(), handle.port());
        let y: Vec<String> = joints
            .iter()
            .cloned()
            .chain(["vx", "vy", "vz", "wx", "wy", "wz"].map(String::from))
            .collect();
        let counters: Vec<String> = Counters::default()
            .fields()
            .iter()
            .map(|(name, _)| name.to_string())
            .chain(["live_dropped".into()])
            .collect();
        let timing: Vec<String> = ["cycle_ns", "wake_ns", "compute_ns", "reason"]
            .map(String::from)
            .to_vec();
        let mut channels = Vec::new();
        for (topic, schema, fields) in [
            ("/tpik_rt/timing", "tpik_rt.Timing", &timing),
            ("/tpik_rt/counters", "tpik_rt.Counters", &counters),
            ("/tpik/activations", "tpik.Activations", &tasks.to_vec()),
            ("/tpik_rt/y", "tpik_rt.Y", &y),
        ] {
            channels.push((
                channel(&context, topic, schema, fields).map_err(error)?,
                fields.clone(),
            ));
        }
        let (producer, mut consumer) = rtrb::RingBuffer::new(RING);
        let stop = Arc::new(AtomicBool::new(false));
        let dropped = Arc::new(AtomicU64::new(0));
        let thread = {
            let (stop, dropped) = (stop.clone(), dropped.clone());
            std::thread::Builder::new()
                .name("tpik-rt live".into())
                .spawn(move || {
                    // the channels live as long as their context
                    let _context = context;
                    loop {
                        let finished = stop.load(Ordering::Acquire);
                        while let Ok(t) = consumer.pop() {
                            publish(&channels, &t, dropped.load(Ordering::Relaxed));
                        }
                        if finished {
                            break;
                        }
                        std::thread::sleep(Duration::from_millis(5));
                    }
                    handle.stop().wait_blocking();
                })
                .map_err(|e| LiveError {
                    address,
                    reason: e.to_string(),
                })?
        };
        Ok((
            Server {
                address: bound,
                stop,
                thread: Some(thread),
                dropped: dropped.clone(),
            },
            Feed {
                ring: producer,
                dropped,
            },
        ))
    }

    /// [`start`](Self::start) with `runtime`'s task and joint names, its feed handed to
    /// `runtime` ([`Runtime::serve`]).
    pub fn attach(runtime: &mut Runtime, address: SocketAddr) -> Result<Server, LiveError> {
        let (server, feed) = Server::start(address, runtime.task_names(), runtime.joint_names())?;
        runtime.serve(feed);
        Ok(server)
    }

    /// The address it listens on.
    pub fn address(&self) -> SocketAddr {
        self.address
    }

    /// Values dropped because the ring was full.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// Publishes what is left in the ring, then stops the server.
    pub fn stop(mut self) {
        self.finish();
    }

    fn finish(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.finish();
    }
}

/// A JSON channel whose messages have a timestamp and one number per field.
fn channel(
    context: &Arc<Context>,
    topic: &str,
    name: &str,
    fields: &[String],
) -> Result<Arc<RawChannel>, foxglove::FoxgloveError> {
    let mut properties = Map::new();
    properties.insert(
        "timestamp".into(),
        json!({"type": "object", "properties": {
            "sec": {"type": "integer", "minimum": 0},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}}}),
    );
    for f in fields {
        properties.insert(f.clone(), json!({"type": "number"}));
    }
    let schema = json!({"title": name, "type": "object", "properties": properties});
    context
        .channel_builder(topic)
        .message_encoding("json")
        .schema(Schema::new(
            name,
            "jsonschema",
            schema.to_string().into_bytes(),
        ))
        .build_raw()
}

/// The loop's time (s) as the messages' log time and stamp (ns; before the start, 0).
fn nanos(time: f64) -> u64 {
    (time.max(0.0) * 1e9) as u64
}

/// Publishes one cycle's values on the channels a viewer subscribes to.
fn publish(channels: &[(Arc<RawChannel>, Vec<String>)], t: &Telemetry, dropped: u64) {
    if !channels.iter().any(|(raw, _)| raw.has_sinks()) {
        return; // no viewer subscribed: nothing to build
    }
    let nanos = nanos(t.time);
    let mut counters: Vec<f64> = t.counters.fields().iter().map(|(_, v)| *v as f64).collect();
    counters.push(dropped as f64);
    let timing = [
        t.cycle_ns as f64,
        t.wake_ns as f64,
        t.compute_ns as f64,
        f64::from(t.reason),
    ];
    let values: [&[f64]; 4] = [&timing, &counters, &t.activations[..t.tasks], &t.y[..t.dof]];
    for ((raw, fields), values) in channels.iter().zip(values) {
        if !raw.has_sinks() {
            continue;
        }
        let mut message = Map::new();
        message.insert(
            "timestamp".into(),
            json!({"sec": nanos / 1_000_000_000, "nsec": nanos % 1_000_000_000}),
        );
        for (f, v) in fields.iter().zip(values) {
            message.insert(f.clone(), json!(v));
        }
        raw.log_with_meta(
            Value::Object(message).to_string().as_bytes(),
            PartialMetadata::with_log_time(nanos),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_full_ring_drops_and_counts_what_does_not_fit_and_keeps_what_does() {
        let (ring, mut consumer) = rtrb::RingBuffer::new(4);
        let mut feed = Feed {
            ring,
            dropped: Arc::new(AtomicU64::new(0)),
        };
        for k in 0..10 {
            feed.offer(&Telemetry {
                time: f64::from(k),
                ..Default::default()
            });
        }
        assert_eq!(feed.dropped.load(Ordering::Relaxed), 6);
        let kept: Vec<f64> = std::iter::from_fn(|| consumer.pop().ok())
            .map(|t| t.time)
            .collect();
        assert_eq!(kept, [0.0, 1.0, 2.0, 3.0]);
        // room again: taken, nothing more dropped
        feed.offer(&Telemetry::default());
        assert_eq!(feed.dropped.load(Ordering::Relaxed), 6);
        assert!(consumer.pop().is_ok());
    }

    #[test]
    fn the_stamps_are_the_loop_s_time_in_nanoseconds() {
        assert_eq!(nanos(1.5), 1_500_000_000);
        assert_eq!(nanos(2e-9), 2);
        assert_eq!(nanos(-1.0), 0);
    }

    #[test]
    fn the_server_reports_its_feed_s_drops_and_an_address_in_use_is_named() {
        let names = |n: &[&str]| n.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        let (tasks, joints) = (names(&["ee"]), names(&["q1", "q2"]));
        let (server, feed) =
            Server::start("127.0.0.1:0".parse().unwrap(), &tasks, &joints).expect("a free port");
        feed.dropped.fetch_add(3, Ordering::Relaxed);
        assert_eq!(server.dropped(), 3);
        let taken = Server::start(server.address(), &tasks, &joints)
            .err()
            .expect("the port is taken");
        let message = taken.to_string();
        assert!(
            message.starts_with(&format!("--live {}: ", server.address()))
                && !taken.reason.is_empty(),
            "{message}"
        );
        // stopped, or dropped, it lets its port go (the SDK closes it on its own runtime:
        // waited for, a bound that only catches a port kept)
        let free = |address| {
            let until = std::time::Instant::now() + Duration::from_secs(10);
            loop {
                match Server::start(address, &tasks, &joints) {
                    Ok(s) => return s,
                    Err(e) => assert!(std::time::Instant::now() < until, "{e}"),
                }
                std::thread::sleep(Duration::from_millis(10));
            }
        };
        let address = server.address();
        server.stop();
        let (again, _feed) = free(address);
        drop(again);
        let _ = free(address);
    }
}
