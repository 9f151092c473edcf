//! The loop: start-up (load the robot and the stack, bind the socket, allocate everything),
//! then cycles at a fixed rate, each one reading every pending datagram, keeping the newest
//! valid state from the peer, stepping the controller on it, and sending one command to the
//! peer, with the watchdog deciding when that command must be the zero one. No heap after
//! start-up in the loop's thread.
//!
//! Sessions: the loop follows one session of the peer at a time (the states' session
//! field). A state of another session starts a new one if the current session is stale
//! (no state of it accepted for longer than the state timeout) and is not one the loop has
//! left; the new session begins with the watchdog re-armed, its own sequence numbers, a
//! fresh controller (as at start-up: `--action` fades in again at its first state, on its
//! clock) and the old session retired for good.

use std::fmt;
use std::io;
use std::net::{SocketAddr, UdpSocket};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use tpik_core::config::{self, ConfigError};
#[cfg(feature = "live")]
use tpik_core::controller::MAX_TASKS;
use tpik_core::dynamic::{self, AnyController, AnyError};

use crate::alloc;
use crate::coop::{self, CoopConfig};
use crate::histogram::Histogram;
use crate::protocol::{COMMAND_MAX, Command, MAX_DOF, Reason, STATE_MAX, State};
use crate::report::{Counters, Kind, Report};
use crate::spare::Spare;
use crate::sys::{self, Memory};
use crate::timing::Ticker;

/// The default address the loop binds: loopback.
pub const DEFAULT_BIND: &str = "127.0.0.1:47400";
/// The default peer (the robot): loopback.
pub const DEFAULT_PEER: &str = "127.0.0.1:47401";
/// The highest rate accepted (Hz).
pub const MAX_RATE: f64 = 10_000.0;

/// Everything the loop is configured with (the binary's flags).
#[derive(Clone, Debug, PartialEq)]
pub struct Config {
    /// The robot's URDF.
    pub model: PathBuf,
    /// The stack of tasks (TOML).
    pub stack: PathBuf,
    /// Cycles per second.
    pub rate: f64,
    /// The address to receive states on (and send commands from).
    pub bind: SocketAddr,
    /// The only address states are taken from, and where commands go.
    pub peer: SocketAddr,
    /// With no valid state for longer, commands are zero, flagged stale.
    pub state_timeout: Duration,
    /// With the object's pose older than this (its time stamp against the state's, plus
    /// the time the state has been held), commands are zero, flagged object-stale.
    pub max_object_age: Duration,
    /// Stop after this long (else at the stop flag: SIGINT or SIGTERM in the binary).
    pub duration: Option<Duration>,
    /// Report every so often (else only at the end).
    pub report_every: Option<Duration>,
    /// Spin (instead of sleeping) for this long before each tick.
    pub spin: Duration,
    /// Pass the state's vehicle velocity to the controller (arm-vehicle coordination).
    pub coordination: bool,
    /// The stack's action to switch to (fading its levels in) at the first state.
    pub action: Option<String>,
    /// One of two cooperating agents ([`crate::coop`]): the policy's two solves on each
    /// state, messages to and from the peer.
    pub cooperation: Option<CoopConfig>,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            model: "urdf/trident.urdf".into(),
            stack: "config/trident.toml".into(),
            rate: 100.0,
            bind: DEFAULT_BIND.parse().unwrap_or_else(|_| unreachable!()),
            peer: DEFAULT_PEER.parse().unwrap_or_else(|_| unreachable!()),
            state_timeout: Duration::from_millis(100),
            max_object_age: Duration::from_secs(1),
            duration: None,
            report_every: Some(Duration::from_secs(10)),
            spin: Duration::from_micros(100),
            coordination: true,
            action: None,
            cooperation: None,
        }
    }
}

impl Config {
    /// The period.
    pub fn period(&self) -> Duration {
        Duration::from_secs_f64(1.0 / self.rate)
    }
}

/// Why the loop could not start.
#[derive(Debug)]
pub enum StartError {
    /// A setting out of range; the message names the flag.
    Invalid(String),
    /// The model.
    Model(AnyError),
    /// The stack file.
    Stack(ConfigError),
    /// The stack on this model.
    Controller(AnyError),
    /// `--action` names no action of the stack.
    UnknownAction {
        /// The name asked.
        name: String,
        /// The stack's actions.
        available: Vec<String>,
    },
    /// The socket.
    Socket {
        /// The address.
        addr: SocketAddr,
        /// What failed.
        error: io::Error,
    },
    /// `/proc/self/statm`.
    Memory(io::Error),
    /// A thread of the loop's (the spare controller's).
    Thread(io::Error),
    /// The cooperation: the object's level, the policy, the coordination socket.
    Cooperation(String),
}

impl fmt::Display for StartError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Invalid(m) => f.write_str(m),
            Self::Model(e) => write!(f, "--model: {e}"),
            Self::Stack(e) => write!(f, "--stack: {e}"),
            Self::Controller(e) => write!(f, "--stack on --model: {e}"),
            Self::UnknownAction { name, available } => write!(
                f,
                "--action {name:?}: the stack has no such action (it has: {})",
                if available.is_empty() {
                    "none".to_string()
                } else {
                    available.join(", ")
                }
            ),
            Self::Socket { addr, error } => write!(f, "--bind {addr}: {error}"),
            Self::Memory(e) => write!(f, "/proc/self/statm: {e}"),
            Self::Thread(e) => write!(f, "a thread: {e}"),
            Self::Cooperation(m) => f.write_str(m),
        }
    }
}

impl std::error::Error for StartError {}

/// The receive buffer: larger than any valid state, so an oversize datagram shows its size
/// (the kernel cuts what does not fit, and what is left is still too long).
const RX_BUFFER: usize = 2 * STATE_MAX;

/// How many of the sessions the loop has left it remembers (their states are refused).
pub const RETIRED_SESSIONS: usize = 16;

struct Windowed {
    total: Histogram,
    window: Histogram,
}

impl Windowed {
    fn record(&mut self, ns: u64) {
        self.total.record(ns);
        self.window.record(ns);
    }
}

struct Histograms {
    cycle: Windowed,
    wake: Windowed,
    compute: Windowed,
}

impl Histograms {
    fn boxed() -> Box<Self> {
        let w = || Windowed {
            total: Histogram::new(),
            window: Histogram::new(),
        };
        let mut h = Box::new(Self {
            cycle: w(),
            wake: w(),
            compute: w(),
        });
        for w in [&mut h.cycle, &mut h.wake, &mut h.compute] {
            w.total.clear();
            w.window.clear();
        }
        h
    }
}

fn ns(d: Duration) -> u64 {
    u64::try_from(d.as_nanos()).unwrap_or(u64::MAX)
}

/// The loop, started up: the controller built, the socket bound, every buffer allocated.
pub struct Runtime {
    config: Config,
    controller: Box<dyn AnyController>,
    socket: UdpSocket,
    dof: usize,
    action: Option<usize>,
    memory: Memory,
    histograms: Box<Histograms>,
    spare: Spare,
    /// The controller has stepped or switched actions since it was built.
    used: bool,
    /// The agent's side of the cooperation, if the loop cooperates.
    agent: Option<coop::Agent>,
    /// The stack's task names and the model's joint names, for telemetry.
    task_names: Vec<String>,
    joint_names: Vec<String>,
    /// Where each cycle's telemetry goes (`--live`).
    #[cfg(feature = "live")]
    live: Option<crate::live::Feed>,
}

impl Runtime {
    /// Validates the configuration, loads the model and the stack, builds the controller
    /// and binds the socket (non-blocking).
    pub fn new(config: Config) -> Result<Self, StartError> {
        let invalid = |m: String| Err(StartError::Invalid(m));
        if !(config.rate > 0.0 && config.rate <= MAX_RATE) {
            return invalid(format!(
                "--rate {}: must be above 0 and at most {MAX_RATE} Hz",
                config.rate
            ));
        }
        if config.peer.ip().is_unspecified() || config.peer.port() == 0 {
            return invalid(format!(
                "--peer {}: must be one address and port (the robot's)",
                config.peer
            ));
        }
        if config.state_timeout.is_zero() {
            return invalid("--state-timeout: must be above 0".into());
        }
        if config.max_object_age.is_zero() {
            return invalid("--max-object-age: must be above 0".into());
        }
        if config.report_every.is_some_and(|r| r.is_zero()) {
            return invalid("--report: must be above 0".into());
        }
        if config.spin >= config.period() {
            return invalid(format!(
                "--spin-us {}: must be below the period ({} µs)",
                config.spin.as_micros(),
                config.period().as_micros()
            ));
        }
        let (robot, names) = dynamic::load(&config.model).map_err(StartError::Model)?;
        let stack = config::load(&config.stack).map_err(StartError::Stack)?;
        let action = match &config.action {
            None => None,
            Some(name) => Some(
                stack
                    .actions
                    .iter()
                    .position(|a| &a.name == name)
                    .ok_or_else(|| StartError::UnknownAction {
                        name: name.clone(),
                        available: stack.actions.iter().map(|a| a.name.clone()).collect(),
                    })?,
            ),
        };
        let agent = match &config.cooperation {
            None => None,
            Some(cfg) => {
                let level = stack
                    .levels
                    .iter()
                    .position(|l| l.name.as_deref() == Some(cfg.object_level.as_str()))
                    .ok_or_else(|| {
                        StartError::Cooperation(format!(
                            "--object-level {:?}: the stack has no level of that name",
                            cfg.object_level
                        ))
                    })?;
                Some(coop::Agent::new(cfg, level).map_err(StartError::Cooperation)?)
            }
        };
        let file = config.stack.display().to_string();
        let task_names = stack.task_names();
        let joint_names = names.joints.clone();
        let controller = robot
            .controller(&stack, &names, &file)
            .map_err(StartError::Controller)?;
        // the next session's controller, and the thread that builds the one after
        let first = robot
            .controller(&stack, &names, &file)
            .map_err(StartError::Controller)?;
        let spare = Spare::spawn(first, move || robot.controller(&stack, &names, &file).ok())
            .map_err(StartError::Thread)?;
        let dof = controller.n();
        if dof > MAX_DOF {
            return invalid(format!(
                "--model: {dof} velocities, the protocol carries at most {MAX_DOF}"
            ));
        }
        let socket = UdpSocket::bind(config.bind)
            .and_then(|s| s.set_nonblocking(true).map(|()| s))
            .map_err(|error| StartError::Socket {
                addr: config.bind,
                error,
            })?;
        let memory = Memory::open().map_err(StartError::Memory)?;
        Ok(Self {
            config,
            controller,
            socket,
            dof,
            action,
            memory,
            histograms: Histograms::boxed(),
            spare,
            used: false,
            agent,
            task_names,
            joint_names,
            #[cfg(feature = "live")]
            live: None,
        })
    }

    /// The stack's task names, in the controller's order.
    pub fn task_names(&self) -> &[String] {
        &self.task_names
    }

    /// The model's joint names, in `q` order.
    pub fn joint_names(&self) -> &[String] {
        &self.joint_names
    }

    /// Hands every cycle's telemetry to `feed` from now on (a wait-free push; see
    /// [`crate::live`]).
    #[cfg(feature = "live")]
    pub fn serve(&mut self, feed: crate::live::Feed) {
        self.live = Some(feed);
    }

    /// The address the coordination socket is bound to, if the loop cooperates.
    pub fn coop_addr(&self) -> Option<io::Result<SocketAddr>> {
        self.agent.as_ref().map(coop::Agent::local_addr)
    }

    /// The address the socket is bound to (its port when `bind` asked for port 0).
    pub fn local_addr(&self) -> io::Result<SocketAddr> {
        self.socket.local_addr()
    }

    /// `y`'s dimension.
    pub fn dof(&self) -> usize {
        self.dof
    }

    /// The configuration.
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// Runs until `stop` is set or the configured duration has passed. `sink` receives
    /// every report (periodic ones, then the summary, which is also returned). Allocates
    /// nothing.
    pub fn run(&mut self, stop: &AtomicBool, sink: &mut dyn FnMut(&Report)) -> Report {
        sys::tight_timer_slack();
        let cfg = &self.config;
        let period = cfg.period();
        let joints = self.dof - 6;
        let timeout = cfg.state_timeout;
        let max_age = cfg.max_object_age.as_secs_f64();
        let counting = alloc::installed();
        let thread_allocations = alloc::thread();
        let process_allocations = alloc::process();
        let rss_start = self.memory.rss();

        let mut c = Counters::default();
        let mut cmd = Command::zero(self.dof, Reason::NoState)
            .unwrap_or_else(|_| unreachable!("dof checked at start-up"));
        // the peer's current session, its last accepted sequence number, the sessions left
        let mut session: Option<u32> = None;
        let mut retired = [0u32; RETIRED_SESSIONS];
        let mut retiring = 0usize;
        let mut last_sequence = 0u64;
        let mut received = 0u64;
        let mut last_accept: Option<Instant> = None;
        let mut object_age = 0.0;
        let mut action = self.action;
        let mut rx = [0u8; RX_BUFFER];
        let mut tx = [0u8; COMMAND_MAX];
        let mut y = [0.0; MAX_DOF];
        let mut window_overruns = 0;
        let mut window_skipped = 0;
        let mut cycles = 0u64;

        let mut ticker = Ticker::new(period, cfg.spin);
        let start = ticker.start();
        let mut last_report = start;
        let h = &mut self.histograms;
        for w in [&mut h.cycle, &mut h.wake, &mut h.compute] {
            w.total.clear();
            w.window.clear();
        }

        let report = |kind: Kind,
                      h: &Histograms,
                      now: Instant,
                      c: &Counters,
                      cycles: u64,
                      overruns: u64,
                      skipped: u64,
                      memory: &Memory| {
            let pick = |w: &Windowed| match kind {
                Kind::Interval => w.window.stats(),
                Kind::Summary => w.total.stats(),
            };
            Report {
                kind,
                elapsed: now.duration_since(start).as_secs_f64(),
                rate: cfg.rate,
                cycles,
                cycle: pick(&h.cycle),
                wake: pick(&h.wake),
                compute: pick(&h.compute),
                overruns,
                skipped,
                counters: *c,
                rss_start,
                rss: memory.rss(),
                allocations: counting.then(|| alloc::thread() - thread_allocations),
                process_allocations: counting.then(|| alloc::process() - process_allocations),
            }
        };

        loop {
            let tick = ticker.tick();
            let woke = ticker.wait();
            if stop.load(Ordering::Relaxed)
                || cfg
                    .duration
                    .is_some_and(|d| woke.duration_since(start) >= d)
            {
                break;
            }
            if let Some(every) = cfg.report_every
                && woke.duration_since(last_report) >= every
            {
                let r = report(
                    Kind::Interval,
                    h,
                    woke,
                    &c,
                    cycles,
                    window_overruns,
                    window_skipped,
                    &self.memory,
                );
                sink(&r);
                for w in [&mut h.cycle, &mut h.wake, &mut h.compute] {
                    w.window.clear();
                }
                window_overruns = 0;
                window_skipped = 0;
                last_report = woke;
            }
            let now = woke.duration_since(start).as_secs_f64();

            // every pending datagram; the newest valid state from the peer wins
            let mut fresh: Option<State> = None;
            let mut rejected: Option<Reason> = None;
            // the current session is live: a state of it accepted within the timeout (or
            // in this cycle); another session cannot take over a live one
            let mut live = last_accept.is_some_and(|t| woke.duration_since(t) <= timeout);
            let mut new_session = false;
            loop {
                match self.socket.recv_from(&mut rx) {
                    Ok((len, from)) => {
                        c.datagrams += 1;
                        if from != cfg.peer {
                            c.foreign += 1;
                            continue;
                        }
                        match State::decode(&rx[..len.min(RX_BUFFER)]) {
                            Ok(s) => {
                                let current = session == Some(s.session);
                                if current {
                                    received = received.max(s.sequence);
                                }
                                if s.joints() != joints {
                                    c.malformed += 1;
                                    rejected = Some(Reason::Malformed);
                                } else if current {
                                    if s.sequence <= last_sequence {
                                        if s.sequence == last_sequence {
                                            c.replayed += 1;
                                        } else {
                                            c.out_of_order += 1;
                                        }
                                        rejected = Some(Reason::Sequence);
                                    } else {
                                        last_sequence = s.sequence;
                                        c.accepted += 1;
                                        live = true;
                                        fresh = Some(s);
                                    }
                                } else if live || retired.contains(&s.session) {
                                    c.session += 1;
                                    rejected = Some(Reason::Session);
                                } else {
                                    // a new session: the old one is left for good
                                    if let Some(old) = session {
                                        retired[retiring % RETIRED_SESSIONS] = old;
                                        retiring += 1;
                                    }
                                    session = Some(s.session);
                                    last_sequence = s.sequence;
                                    received = s.sequence;
                                    c.sessions += 1;
                                    c.accepted += 1;
                                    live = true;
                                    new_session = true;
                                    fresh = Some(s);
                                }
                            }
                            Err(e) => {
                                if let Some(s) = e.sequence
                                    && e.session.is_some()
                                    && e.session == session
                                {
                                    received = received.max(s);
                                }
                                let reason = e.reason();
                                match reason {
                                    Reason::Truncated => c.truncated += 1,
                                    Reason::WrongVersion => c.wrong_version += 1,
                                    Reason::NonFinite => c.non_finite += 1,
                                    _ => c.malformed += 1,
                                }
                                rejected = Some(reason);
                            }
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

            // a new session starts from a controller as it was at start-up (a spare swapped
            // in; failing that, this one with the action armed again on the new clock)
            if new_session {
                if self.used && self.spare.swap(&mut self.controller) {
                    self.used = false;
                }
                action = self.action;
                if let Some(agent) = self.agent.as_mut() {
                    agent.reset();
                }
            }

            // the command: from a new state, or zero for a rejected one, or held
            let mut compute_ns = 0;
            if let Some(s) = fresh {
                last_accept = Some(woke);
                cmd.session = s.session;
                cmd.answers = s.sequence;
                cmd.state_timestamp = s.timestamp;
                match s.object {
                    None => {
                        c.no_object += 1;
                        cmd.make_unsafe(Reason::NoObject);
                    }
                    Some(o) if s.timestamp - o.timestamp > max_age => {
                        object_age = s.timestamp - o.timestamp;
                        c.object_stale += 1;
                        cmd.make_unsafe(Reason::ObjectStale);
                    }
                    Some(o) => {
                        object_age = (s.timestamp - o.timestamp).max(0.0);
                        let mut ok = true;
                        // the controller's clock is the sender's: action transitions
                        // follow the robot's time, whatever the loop's phase
                        if let Some(a) = action.take() {
                            ok = self.controller.set_action(a, s.timestamp).is_ok();
                        }
                        self.used = true;
                        let velocity = if cfg.coordination { s.velocity } else { None };
                        let t0 = Instant::now();
                        let r = ok
                            .then(|| match self.agent.as_mut() {
                                Some(agent) => agent.step(
                                    &mut *self.controller,
                                    s.q(),
                                    s.vehicle.to_isometry(),
                                    o.pose.to_isometry(),
                                    velocity,
                                    s.timestamp,
                                    &mut y[..self.dof],
                                    &mut c,
                                ),
                                None => self.controller.step(
                                    s.q(),
                                    s.vehicle.to_isometry(),
                                    o.pose.to_isometry(),
                                    velocity,
                                    s.timestamp,
                                    &mut y[..self.dof],
                                ),
                            })
                            .and_then(Result::ok)
                            .filter(|_| y[..self.dof].iter().all(|v| v.is_finite()));
                        let dt = ns(t0.elapsed());
                        h.compute.record(dt);
                        compute_ns = u32::try_from(dt).unwrap_or(u32::MAX);
                        c.steps += 1;
                        match r {
                            Some(info) => {
                                cmd.reason = Reason::Ok;
                                cmd.fresh = true;
                                cmd.coordinated = info.coordinated;
                                cmd.vehicle_reference = info.vehicle_reference;
                                cmd.y_mut().copy_from_slice(&y[..self.dof]);
                            }
                            None => {
                                c.controller_errors += 1;
                                cmd.make_unsafe(Reason::ControllerError);
                            }
                        }
                    }
                }
            } else if let Some(r) = rejected {
                cmd.make_unsafe(r);
            } else {
                cmd.fresh = false;
            }

            // the watchdog: the held state must be recent, its object too
            if let Some(t) = last_accept {
                let since = woke.duration_since(t);
                if since > timeout {
                    if cmd.reason != Reason::Stale {
                        c.stale += 1;
                    }
                    cmd.make_unsafe(Reason::Stale);
                } else if cmd.is_ok() && object_age + since.as_secs_f64() > max_age {
                    c.object_stale += 1;
                    cmd.make_unsafe(Reason::ObjectStale);
                }
            }

            cmd.sequence += 1;
            cmd.received = received;
            cmd.compute_ns = compute_ns;
            cmd.time = now;
            let n = cmd.encode(&mut tx).unwrap_or(0);
            match self.socket.send_to(&tx[..n], cfg.peer) {
                Ok(_) => c.commands += 1,
                Err(_) => c.send_errors += 1,
            }
            if !cmd.is_ok() {
                c.unsafe_by_reason[usize::from(cmd.reason.code())] += 1;
            }

            let done = Instant::now();
            h.wake.record(ns(woke.duration_since(tick)));
            h.cycle.record(ns(done.duration_since(tick)));
            if done > ticker.deadline() {
                c.overruns += 1;
                window_overruns += 1;
            }
            let skipped = ticker.advance(done);
            c.skipped += skipped;
            window_skipped += skipped;
            cycles += 1;
            #[cfg(feature = "live")]
            if let Some(feed) = self.live.as_mut() {
                let mut t = crate::live::Telemetry {
                    time: now,
                    cycle_ns: ns(done.duration_since(tick)),
                    wake_ns: ns(woke.duration_since(tick)),
                    compute_ns: u64::from(compute_ns),
                    reason: cmd.reason.code(),
                    counters: c,
                    tasks: self.controller.task_count().min(MAX_TASKS),
                    dof: self.dof,
                    ..Default::default()
                };
                for (i, a) in t.activations[..t.tasks].iter_mut().enumerate() {
                    *a = self.controller.task_state(i).map_or(0.0, |s| s.1);
                }
                t.y[..self.dof].copy_from_slice(cmd.y());
                feed.offer(&t);
            }
        }

        let summary = report(
            Kind::Summary,
            h,
            Instant::now(),
            &c,
            cycles,
            c.overruns,
            c.skipped,
            &self.memory,
        );
        sink(&summary);
        summary
    }
}
