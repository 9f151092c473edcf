//! The ROS 2 shell around [`Control`]: a participant (ros2-client on rustdds), the inputs'
//! subscriptions, the commands' and diagnostics' publishers, and the loop. Each pass of the
//! loop waits for a subscription's data or the next tick, takes every pending message into
//! the gate, and runs a cycle at each tick (`Trigger::Timer`) or at each accepted joint
//! state (`Trigger::JointStates`, with the tick as the watchdog when they stop).
//!
//! What allocates: rustdds decodes each message it hands over (`take`: the strings and
//! sequences of its fields) and encodes each one sent (`publish`: a buffer per message, the
//! writer's history), on this thread; its own threads do discovery and the network. The
//! gate and the control step between them allocate nothing ([`Summary::allocations`]
//! counts each phase when the counting allocator is installed).

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use mio::{Events, Interest, Poll, Token};
use ros2_client::{
    Context, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher, QosProfile,
    Subscription,
};
use serde::Serialize;
use serde::de::DeserializeOwned;

use tpik_core::config;
use tpik_core::dynamic;
use tpik_rt::alloc;
use tpik_rt::histogram::{Histogram, Stats};

use crate::control::{Control, Counters, Settings};
use crate::inputs::InputCounters;
use crate::msg::Typed;
use crate::msg::diagnostic_msgs::DiagnosticArray;
use crate::msg::geometry_msgs::{PoseStamped, TwistStamped};
use crate::msg::nav_msgs::Odometry;
use crate::msg::sensor_msgs::JointState;
use crate::msg::std_msgs::{Float64MultiArray, Text};
use crate::topics::{self, Topics};

/// Where the robot's URDF comes from.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum RobotSource {
    /// A file.
    File(PathBuf),
    /// The `robot_description` topic (transient local), waited for at start-up.
    Topic,
}

/// When a cycle runs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Trigger {
    /// At every tick of the rate.
    #[default]
    Timer,
    /// At every accepted joint state (the tick then only the watchdog: when they stop for
    /// longer than the input timeout, zero commands at the rate).
    JointStates,
}

/// Everything the node is configured with (the binary's flags).
#[derive(Clone, Debug, PartialEq)]
pub struct NodeConfig {
    /// The robot.
    pub robot: RobotSource,
    /// The stack of tasks (TOML).
    pub stack: PathBuf,
    /// The gate's and the watchdog's settings.
    pub settings: Settings,
    /// Cycles per second (ticks).
    pub rate: f64,
    /// When cycles run.
    pub trigger: Trigger,
    /// The DDS domain (ROS_DOMAIN_ID).
    pub domain_id: u16,
    /// The node's namespace (`/`: none).
    pub namespace: String,
    /// The node's name.
    pub name: String,
    /// The topics.
    pub topics: Topics,
    /// Stop after this long (else when the stop flag is set).
    pub duration: Option<Duration>,
    /// How long to wait for `robot_description`.
    pub description_timeout: Duration,
}

impl Default for NodeConfig {
    fn default() -> Self {
        Self {
            robot: RobotSource::File("urdf/trident.urdf".into()),
            stack: "config/trident.toml".into(),
            settings: Settings::default(),
            rate: 100.0,
            trigger: Trigger::Timer,
            domain_id: 0,
            namespace: "/".into(),
            name: "tpik".into(),
            topics: Topics::default(),
            duration: None,
            description_timeout: Duration::from_secs(30),
        }
    }
}

/// What a run did.
#[derive(Clone, Debug)]
pub struct Summary {
    /// The control step's counts.
    pub counters: Counters,
    /// Each input's (joint states, odometry, object pose).
    pub inputs: [InputCounters; 3],
    /// Action requests received.
    pub action_requests: u64,
    /// Messages that failed to decode (by rustdds), all inputs.
    pub decode_errors: u64,
    /// Messages that failed to send.
    pub publish_errors: u64,
    /// The control step's duration, ns (the gate excluded).
    pub step: Stats,
    /// A whole cycle (the step and the three publications), ns.
    pub cycle: Stats,
    /// Allocations per cycle on the loop's thread, by phase (take, step, publish), when
    /// the counting allocator is installed.
    pub allocations: Option<[f64; 3]>,
}

/// Why the node could not start or went on no further.
#[derive(Debug)]
pub enum NodeError {
    /// A setting out of range, or a file; the message names it.
    Config(String),
    /// The middleware.
    Ros(String),
}

impl std::fmt::Display for NodeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Config(m) => f.write_str(m),
            Self::Ros(m) => write!(f, "ROS 2: {m}"),
        }
    }
}

impl std::error::Error for NodeError {}

fn ros(what: &str) -> impl Fn(&dyn std::fmt::Debug) -> NodeError + '_ {
    move |e| NodeError::Ros(format!("{what}: {e:?}"))
}

/// A message published without copying it: the outgoing messages live in the control step,
/// which rewrites them in place, and rustdds encodes what it is given before `publish`
/// returns (so the control step's `Arc` is unique again by the next cycle).
pub struct Shared<T>(pub Arc<T>);

impl<T: Serialize> Serialize for Shared<T> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        self.0.serialize(s)
    }
}

/// A participant and its node, its spinner on a thread of its own (which ends when the node
/// is dropped: the node holds the sender of the spinner's stop channel).
pub struct Participant {
    /// The node (create topics, publishers, subscriptions on it).
    pub node: Node,
    _context: Context,
}

impl Participant {
    /// Joins domain `domain_id` as node `namespace`/`name`.
    pub fn join(domain_id: u16, namespace: &str, name: &str) -> Result<Self, NodeError> {
        let context =
            Context::with_options(ros2_client::ContextOptions::new().domain_id(domain_id))
                .map_err(|e| ros("context")(&e))?;
        let node_name = NodeName::new(namespace, name)
            .map_err(|e| NodeError::Config(format!("node name {namespace:?}/{name:?}: {e:?}")))?;
        let mut node = context
            .new_node(node_name, NodeOptions::new().enable_rosout(false))
            .map_err(|e| ros("node")(&e))?;
        let spinner = node.spinner().map_err(|e| ros("spinner")(&e))?;
        std::thread::Builder::new()
            .name("ros2-spinner".into())
            .spawn(move || {
                let _ = futures::executor::block_on(spinner.spin());
            })
            .map_err(|e| NodeError::Ros(format!("the spinner's thread: {e}")))?;
        Ok(Self {
            node,
            _context: context,
        })
    }

    fn topic<M: Typed>(
        &mut self,
        name: &str,
        qos: &QosProfile,
    ) -> Result<ros2_client::dds::rustdds::Topic, NodeError> {
        let full = resolve(self.node.namespace(), name);
        let parsed = Name::parse(&full)
            .map_err(|e| NodeError::Config(format!("topic name {name:?}: {e:?}")))?;
        let (package, type_name) = M::TYPE;
        self.node
            .create_topic(&parsed, MessageTypeName::new(package, type_name), qos)
            .map_err(|e| ros(name)(&e))
    }

    /// A subscription to `name` of type `M`.
    pub fn subscribe<M: Typed + DeserializeOwned + 'static>(
        &mut self,
        name: &str,
        qos: QosProfile,
    ) -> Result<Subscription<M>, NodeError> {
        let topic = self.topic::<M>(name, &qos)?;
        self.node
            .create_subscription::<M>(&topic, Some(qos))
            .map_err(|e| ros(name)(&e))
    }

    /// A publisher of `M` on `name`, publishing `P` (`M` itself, or [`Shared<M>`]).
    pub fn publisher<M: Typed, P: Serialize>(
        &mut self,
        name: &str,
        qos: QosProfile,
    ) -> Result<Publisher<P>, NodeError> {
        let topic = self.topic::<M>(name, &qos)?;
        self.node
            .create_publisher::<P>(&topic, Some(qos))
            .map_err(|e| ros(name)(&e))
    }
}

/// The DDS domain: `flag` if given, else ROS_DOMAIN_ID as ROS reads it (ros2-client does
/// not), else 0.
pub fn domain_id(flag: Option<u16>) -> Result<u16, String> {
    domain_from(flag, std::env::var("ROS_DOMAIN_ID").ok().as_deref())
}

/// [`domain_id`] given the variable's value.
fn domain_from(flag: Option<u16>, variable: Option<&str>) -> Result<u16, String> {
    if let Some(d) = flag {
        return Ok(d);
    }
    match variable.map(str::trim) {
        Some(v) if !v.is_empty() => v
            .parse::<u16>()
            .ok()
            .filter(|d| *d <= 232)
            .ok_or_else(|| format!("ROS_DOMAIN_ID={v:?}: expected a domain from 0 to 232")),
        _ => Ok(0),
    }
}

/// A topic name resolved against the node's namespace, as rcl does: an absolute name as it
/// is, a relative one under the namespace (ros2-client would give `//name` under `/`).
pub fn resolve(namespace: &str, name: &str) -> String {
    if name.starts_with('/') {
        return name.to_owned();
    }
    let ns = namespace.trim_end_matches('/');
    format!("{ns}/{name}")
}

/// Every pending message of `sub`, oldest first, into `f`; decode errors counted.
pub fn drain<M: DeserializeOwned + 'static>(
    sub: &Subscription<M>,
    errors: &mut u64,
    mut f: impl FnMut(M),
) {
    loop {
        match sub.take() {
            Ok(Some((m, _))) => f(m),
            Ok(None) => break,
            Err(_) => *errors += 1,
        }
    }
}

const JOINTS: Token = Token(0);
const ODOMETRY: Token = Token(1);
const OBJECT: Token = Token(2);
const ACTION: Token = Token(3);

/// The URDF text from `robot_description` (transient local: robot_state_publisher's last
/// one reaches a late subscriber), waited for at most `timeout`.
fn robot_description(
    participant: &mut Participant,
    topic: &str,
    timeout: Duration,
    stop: &AtomicBool,
) -> Result<String, NodeError> {
    let mut sub = participant.subscribe::<Text>(topic, topics::latched())?;
    let mut poll = Poll::new().map_err(|e| NodeError::Ros(e.to_string()))?;
    poll.registry()
        .register(&mut sub, Token(9), Interest::READABLE)
        .map_err(|e| NodeError::Ros(e.to_string()))?;
    let mut events = Events::with_capacity(4);
    let deadline = Instant::now() + timeout;
    let mut errors = 0;
    loop {
        let mut got = None;
        drain(&sub, &mut errors, |m: Text| got = Some(m.data));
        if let Some(text) = got {
            return Ok(text);
        }
        let now = Instant::now();
        if stop.load(Ordering::Relaxed) {
            return Err(NodeError::Config(format!(
                "--robot-description: stopped before anything came on {topic:?}"
            )));
        }
        if now >= deadline {
            return Err(NodeError::Config(format!(
                "--robot-description: nothing on {topic:?} within {:.1} s{}",
                timeout.as_secs_f64(),
                if errors > 0 {
                    format!(" ({errors} messages that did not decode)")
                } else {
                    String::new()
                }
            )));
        }
        let wait = (deadline - now).min(Duration::from_millis(100));
        let _ = poll.poll(&mut events, Some(wait));
    }
}

/// The tick after the one due at `tick`, seen at `now` (`now >= tick`): a period on, or,
/// when that is already past (late by more than a period), a period from now: the schedule
/// restarts rather than catch up in a burst of cycles.
fn following_tick(tick: Instant, now: Instant, period: Duration) -> Instant {
    let next = tick + period;
    if next < now { now + period } else { next }
}

/// Joins the bus, loads the robot and the stack, and runs until `stop` is set or the
/// configured duration has passed; `ready` is told once the node's entities exist.
pub fn run(
    config: &NodeConfig,
    stop: &AtomicBool,
    ready: &mut dyn FnMut(&str),
) -> Result<Summary, NodeError> {
    if !(config.rate > 0.0 && config.rate <= tpik_rt::runtime::MAX_RATE) {
        return Err(NodeError::Config(format!(
            "--rate {}: must be above 0 and at most {} Hz",
            config.rate,
            tpik_rt::runtime::MAX_RATE
        )));
    }
    let stack =
        config::load(&config.stack).map_err(|e| NodeError::Config(format!("--stack: {e}")))?;
    let mut p = Participant::join(config.domain_id, &config.namespace, &config.name)?;
    let t = &config.topics;
    let (robot, names, source) = match &config.robot {
        RobotSource::File(path) => {
            let (r, n) =
                dynamic::load(path).map_err(|e| NodeError::Config(format!("--urdf: {e}")))?;
            (r, n, path.display().to_string())
        }
        RobotSource::Topic => {
            let xml = robot_description(
                &mut p,
                &t.robot_description,
                config.description_timeout,
                stop,
            )?;
            let (r, n) = dynamic::parse(&xml, &t.robot_description)
                .map_err(|e| NodeError::Config(format!("--robot-description: {e}")))?;
            (r, n, format!("topic {}", t.robot_description))
        }
    };
    let file = config.stack.display().to_string();
    let mut control = Control::new(&*robot, &names, &stack, &file, config.settings.clone())
        .map_err(NodeError::Config)?;

    let mut joints = p.subscribe::<JointState>(&t.joint_states, topics::sensor())?;
    let mut odometry = p.subscribe::<Odometry>(&t.odometry, topics::sensor())?;
    let mut object = p.subscribe::<PoseStamped>(&t.object_pose, topics::sensor())?;
    let mut action = p.subscribe::<Text>(&t.action, topics::command())?;
    let joint_out = p.publisher::<Float64MultiArray, Shared<Float64MultiArray>>(
        &t.joint_commands,
        topics::command(),
    )?;
    let vehicle_out =
        p.publisher::<TwistStamped, Shared<TwistStamped>>(&t.vehicle_command, topics::command())?;
    let diagnostics_out =
        p.publisher::<DiagnosticArray, Shared<DiagnosticArray>>(&t.diagnostics, topics::command())?;

    let mut poll = Poll::new().map_err(|e| NodeError::Ros(e.to_string()))?;
    let reg = poll.registry();
    let register = |r: std::io::Result<()>| r.map_err(|e| NodeError::Ros(format!("poll: {e}")));
    register(reg.register(&mut joints, JOINTS, Interest::READABLE))?;
    register(reg.register(&mut odometry, ODOMETRY, Interest::READABLE))?;
    register(reg.register(&mut object, OBJECT, Interest::READABLE))?;
    register(reg.register(&mut action, ACTION, Interest::READABLE))?;
    let mut events = Events::with_capacity(16);

    ready(&format!(
        "tpik-ros2: {source} ({} joints) with {file}, {} Hz ({}), frames {}, domain {}; in {} {} {}, out {} {} {}",
        names.joints.len(),
        config.rate,
        match config.trigger {
            Trigger::Timer => "timer",
            Trigger::JointStates => "at each joint state",
        },
        config.settings.frames,
        config.domain_id,
        t.joint_states,
        t.odometry,
        t.object_pose,
        t.joint_commands,
        t.vehicle_command,
        t.diagnostics,
    ));

    let period = Duration::from_secs_f64(1.0 / config.rate);
    let start = Instant::now();
    let mut next_tick = start;
    let mut last_cycle: Option<Instant> = None;
    let mut decode_errors = 0u64;
    let mut publish_errors = 0u64;
    let mut action_requests = 0u64;
    let mut step_h = Box::new(Histogram::new());
    let mut cycle_h = Box::new(Histogram::new());
    step_h.clear();
    cycle_h.clear();
    let counting = alloc::installed();
    let mut phase_allocations = [0u64; 3];
    let mut cycles = 0u64;
    loop {
        let now = Instant::now();
        if stop.load(Ordering::Relaxed) || config.duration.is_some_and(|d| now - start >= d) {
            break;
        }
        // a slow rate still sees the stop flag within a tenth of a second
        let wait = next_tick
            .saturating_duration_since(now)
            .min(Duration::from_millis(100));
        if !wait.is_zero() {
            let _ = poll.poll(&mut events, Some(wait));
        }
        let a0 = alloc::thread();
        let now = Instant::now();
        let mut joint_news = false;
        drain(&joints, &mut decode_errors, |m| {
            joint_news |= control.joint_state(&m, now).is_ok();
        });
        drain(&odometry, &mut decode_errors, |m| {
            let _ = control.odometry(&m, now);
        });
        drain(&object, &mut decode_errors, |m| {
            let _ = control.object_pose(&m, now);
        });
        drain(&action, &mut decode_errors, |m: Text| {
            action_requests += 1;
            let _ = control.request_action(&m.data);
        });
        let a1 = alloc::thread();
        let ticked = now >= next_tick;
        if ticked {
            next_tick = following_tick(next_tick, now, period);
        }
        let run_cycle = match config.trigger {
            Trigger::Timer => ticked,
            Trigger::JointStates => {
                joint_news
                    || (ticked
                        && last_cycle.is_none_or(|t| now - t > config.settings.input_timeout))
            }
        };
        if !run_cycle {
            continue;
        }
        let steps = control.counters().steps;
        let c = control.cycle(now);
        let a2 = alloc::thread();
        let sent = [
            joint_out.publish(Shared(Arc::clone(&c.joints))).is_ok(),
            vehicle_out.publish(Shared(Arc::clone(&c.vehicle))).is_ok(),
            diagnostics_out
                .publish(Shared(Arc::clone(&c.diagnostics)))
                .is_ok(),
        ];
        publish_errors += sent.iter().filter(|ok| !**ok).count() as u64;
        let a3 = alloc::thread();
        let done = Instant::now();
        if control.counters().steps > steps {
            step_h.record(control.compute_ns());
        }
        cycle_h.record(u64::try_from((done - now).as_nanos()).unwrap_or(u64::MAX));
        phase_allocations[0] += a1 - a0;
        phase_allocations[1] += a2 - a1;
        phase_allocations[2] += a3 - a2;
        cycles += 1;
        last_cycle = Some(now);
    }
    let per = |x: u64| x as f64 / cycles.max(1) as f64;
    Ok(Summary {
        counters: *control.counters(),
        inputs: control.gate().book.counters,
        action_requests,
        decode_errors,
        publish_errors,
        step: step_h.stats(),
        cycle: cycle_h.stats(),
        allocations: counting.then(|| phase_allocations.map(per)),
    })
}

#[cfg(test)]
mod tests {
    use super::{following_tick, resolve};
    use std::time::{Duration, Instant};

    #[test]
    fn the_domain_is_the_flags_else_ros_domain_ids_else_0() {
        use super::{domain_from, domain_id};
        assert_eq!(domain_id(Some(17)), Ok(17));
        assert_eq!(domain_from(Some(7), Some("9")), Ok(7));
        assert_eq!(domain_from(None, Some(" 9 ")), Ok(9));
        assert_eq!(domain_from(None, Some("232")), Ok(232));
        assert_eq!(domain_from(None, Some("")), Ok(0));
        assert_eq!(domain_from(None, None), Ok(0));
        for bad in ["233", "-1", "x"] {
            let e = domain_from(None, Some(bad)).unwrap_err();
            assert!(e.contains(&format!("ROS_DOMAIN_ID=\"{bad}\"")), "{e}");
        }
    }

    #[test]
    fn the_schedule_keeps_its_grid_and_restarts_from_now_when_late_by_more_than_a_period() {
        let (t0, p) = (Instant::now(), Duration::from_millis(10));
        let ms = Duration::from_millis;
        // on time, a little late, exactly a period late: the next grid point
        assert_eq!(following_tick(t0, t0, p), t0 + p);
        assert_eq!(following_tick(t0, t0 + ms(4), p), t0 + p);
        assert_eq!(following_tick(t0, t0 + p, p), t0 + p);
        // later than that: a period from now, not the grid points already past
        assert_eq!(following_tick(t0, t0 + ms(25), p), t0 + ms(35));
    }

    #[test]
    fn names_resolve_as_rcl_resolves_them() {
        assert_eq!(resolve("/", "joint_states"), "/joint_states");
        assert_eq!(resolve("/", "tpik/diagnostics"), "/tpik/diagnostics");
        assert_eq!(resolve("/auv", "joint_states"), "/auv/joint_states");
        assert_eq!(resolve("/auv", "/odometry"), "/odometry");
    }
}
