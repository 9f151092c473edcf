//! `tpik-ros2`: the task-priority controller as a ROS 2 node. Joint states, odometry and the
//! object's pose in; the arm's joint velocities, the vehicle's body velocity reference and
//! the diagnostics out, at the control rate. Exit code 0 when stopped (SIGINT, SIGTERM or
//! `--duration`), 2 on a bad flag or file, with a message naming it.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::Parser;
use tpik_ros2::node::{self, NodeConfig, RobotSource, Summary, Trigger};
use tpik_ros2::topics::Topics;
use tpik_ros2::{Frames, Settings};
use tpik_rt::{alloc, sys};

#[global_allocator]
static ALLOCATOR: alloc::Counting = alloc::Counting;

/// The task-priority controller as a ROS 2 node (no ROS installation needed).
#[derive(Parser, Debug)]
#[command(name = "tpik-ros2", version, allow_negative_numbers = true)]
struct Args {
    /// The robot (URDF file).
    #[arg(
        long,
        value_name = "URDF",
        default_value = "urdf/trident.urdf",
        conflicts_with = "robot_description"
    )]
    urdf: PathBuf,
    /// Take the robot from the `robot_description` topic (std_msgs/String, transient local,
    /// as robot_state_publisher publishes it) instead of a file.
    #[arg(long)]
    robot_description: bool,
    /// How long to wait for `robot_description` (s).
    #[arg(long, value_name = "SECONDS", default_value_t = 30.0, value_parser = positive)]
    description_timeout: f64,
    /// The stack of tasks (TOML).
    #[arg(long, value_name = "TOML", default_value = "config/trident.toml")]
    stack: PathBuf,
    /// Cycles per second.
    #[arg(long, value_name = "HZ", default_value_t = 100.0, value_parser = positive)]
    rate: f64,
    /// Run a cycle at each accepted joint state instead of at each tick (the tick then
    /// only zeroes the commands when joint states stop).
    #[arg(long)]
    on_joint_states: bool,
    /// The bus's frames: `enu` (ENU world, FLU body: REP 103, tpik's) or `ned` (NED world,
    /// FRD body: COLA2, Stonefish).
    #[arg(long, value_name = "FRAMES", default_value = "enu")]
    frames: Frames,
    /// The world frame's name (the odometry's and the object pose's `header.frame_id`).
    #[arg(long, value_name = "FRAME", default_value = "world")]
    world_frame: String,
    /// The vehicle's frame name (the odometry's `child_frame_id`; default: the URDF's root
    /// link).
    #[arg(long, value_name = "FRAME")]
    vehicle_frame: Option<String>,
    /// Zero commands when joint states or odometry arrived longer ago than this (s).
    #[arg(long, value_name = "SECONDS", default_value_t = 0.1, value_parser = positive)]
    input_timeout: f64,
    /// Zero commands when the object's pose is older than this (s; its stamp against the
    /// joint state's).
    #[arg(long, value_name = "SECONDS", default_value_t = 1.0, value_parser = positive)]
    max_object_age: f64,
    /// Ignore the odometry's twist (no arm-vehicle coordination).
    #[arg(long)]
    no_coordination: bool,
    /// The stack's action to switch to at the first step (later ones: publish its name on
    /// `tpik/action`).
    #[arg(long, value_name = "NAME")]
    action: Option<String>,
    /// Rename a topic, ROS-style: `FROM:=TO` (FROM a default name: joint_states, odometry,
    /// object_pose, robot_description, tpik/action, joint_velocity_commands,
    /// vehicle_velocity_command, tpik/diagnostics). Repeatable.
    #[arg(long = "remap", short = 'r', value_name = "FROM:=TO")]
    remap: Vec<String>,
    /// The DDS domain (default: ROS_DOMAIN_ID, else 0).
    #[arg(long, value_name = "ID")]
    domain_id: Option<u16>,
    /// The node's name.
    #[arg(long, value_name = "NAME", default_value = "tpik")]
    node_name: String,
    /// The node's namespace.
    #[arg(long, value_name = "NS", default_value = "/")]
    namespace: String,
    /// Stop after this long (s; else at SIGINT or SIGTERM).
    #[arg(long, value_name = "SECONDS", value_parser = positive)]
    duration: Option<f64>,
    /// Run under SCHED_FIFO at this priority (1-99), every page locked (an error if
    /// refused).
    #[arg(long, value_name = "PRIORITY", value_parser = clap::value_parser!(i32).range(1..=99))]
    realtime_priority: Option<i32>,
}

fn positive(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("`{s}` must be a number above 0")),
    }
}

fn seconds(s: f64) -> Duration {
    Duration::try_from_secs_f64(s).unwrap_or(Duration::MAX)
}

fn config(args: Args) -> Result<NodeConfig, String> {
    let mut topics = Topics::default();
    for rule in &args.remap {
        topics.remap(rule)?;
    }
    Ok(NodeConfig {
        robot: if args.robot_description {
            RobotSource::Topic
        } else {
            RobotSource::File(args.urdf)
        },
        stack: args.stack,
        settings: Settings {
            frames: args.frames,
            world_frame: args.world_frame,
            vehicle_frame: args.vehicle_frame,
            input_timeout: seconds(args.input_timeout),
            max_object_age: args.max_object_age,
            coordination: !args.no_coordination,
            action: args.action,
            hardware_id: args.node_name.clone(),
        },
        rate: args.rate,
        trigger: if args.on_joint_states {
            Trigger::JointStates
        } else {
            Trigger::Timer
        },
        domain_id: tpik_ros2::node::domain_id(args.domain_id)?,
        namespace: args.namespace,
        name: args.node_name,
        topics,
        duration: args.duration.map(seconds),
        description_timeout: seconds(args.description_timeout),
    })
}

fn print(summary: &Summary) {
    let c = &summary.counters;
    let us = |ns: u64| ns as f64 / 1e3;
    let counts: Vec<String> = c.fields().iter().map(|(k, v)| format!("{k} {v}")).collect();
    eprintln!("tpik-ros2: {}", counts.join(", "));
    for (name, k) in ["joint_states", "odometry", "object_pose"]
        .iter()
        .zip(&summary.inputs)
    {
        eprintln!(
            "tpik-ros2: {name}: {} received, {} accepted, {} refused",
            k.received,
            k.accepted,
            k.rejected_total()
        );
    }
    eprintln!(
        "tpik-ros2: step p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs; cycle p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs",
        us(summary.step.p50),
        us(summary.step.p99),
        us(summary.step.max),
        us(summary.cycle.p50),
        us(summary.cycle.p99),
        us(summary.cycle.max)
    );
    if let Some([take, step, publish]) = summary.allocations {
        eprintln!(
            "tpik-ros2: allocations per cycle: {take:.1} taking messages (rustdds), {step:.1} in the step, {publish:.1} publishing (rustdds)"
        );
    }
    println!(
        "{{\"tpik_ros2\":\"summary\",\"cycles\":{},\"steps\":{},\"zero\":{},\"step_p50_ns\":{},\"step_max_ns\":{},\"cycle_p50_ns\":{},\"cycle_max_ns\":{},\"allocations_step\":{}}}",
        c.cycles,
        c.steps,
        c.zero,
        summary.step.p50,
        summary.step.max,
        summary.cycle.p50,
        summary.cycle.max,
        summary
            .allocations
            .map_or("null".into(), |a| format!("{}", a[1]))
    );
}

fn main() -> ExitCode {
    let args = Args::parse();
    let priority = args.realtime_priority;
    let result = (|| -> Result<Summary, String> {
        let stop = sys::stop_on_signals().map_err(|e| format!("signal handlers: {e}"))?;
        let config = config(args)?;
        // the loop's thread under SCHED_FIFO once the middleware's threads exist (they must
        // not inherit it)
        node::run(&config, stop, &mut |line| {
            eprintln!("{line}");
            if let Some(p) = priority
                && let Err(e) = sys::realtime(p)
            {
                eprintln!("tpik-ros2: --realtime-priority: {e}");
            }
        })
        .map_err(|e| e.to_string())
    })();
    match result {
        Ok(summary) => {
            print(&summary);
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("tpik-ros2: error: {e}");
            ExitCode::from(2)
        }
    }
}
