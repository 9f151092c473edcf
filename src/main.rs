//! The main job: the simulated TRIDENT mission. Runs a tpik-sim scenario (the built-in
//! `trident` by default) in closed loop, logs it to `<out>/<scenario>.mcap`, draws the
//! paper's Fig. 3-5 analogues into `<out>/` and prints a summary. Exit code 0 if the
//! scenario succeeded, 1 if it ran but failed, 2 on an error.
//!
//! `tpik --kinematic` is the earlier job: the grasp with `y` integrated as commanded.
//!
//! Each mode is a file of `modes/`: the mission (one robot), the cooperation (two agents),
//! the campaign, the kinematic grasp and the simulated robot on ROS 2; this file holds the
//! flags and what they share.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::Parser;

mod modes {
    pub mod campaign;
    pub mod cooperation;
    pub mod kinematic;
    pub mod mission;
    #[cfg(feature = "ros2")]
    pub mod ros2;
}
use indicatif::{ProgressBar, ProgressStyle};

use tpik::sim::log::{LogFormat, LogOptions};

/// The simulated TRIDENT mission (or, with --kinematic, the kinematic grasp; `campaign`:
/// many runs).
#[derive(Parser, Debug)]
#[command(version, about, args_conflicts_with_subcommands = true)]
struct Args {
    #[command(subcommand)]
    command: Option<Command>,
    /// A built-in scenario (trident, station_keeping, dual_arm_transport, cooperative_transport)
    /// or a scenario file.
    #[arg(long, default_value = "trident")]
    scenario: String,
    /// Seed of every random process, 0 to 2^63 - 1 (overrides the scenario's `seed`).
    #[arg(long, allow_negative_numbers = true, value_parser = seed_value)]
    seed: Option<u64>,
    /// Longest simulated time, s (overrides the scenario's `duration`).
    #[arg(long, allow_negative_numbers = true)]
    duration: Option<f64>,
    /// Folder of the log and the plots.
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// Write no log.
    #[arg(long)]
    no_log: bool,
    /// The log's format: `foxglove` (`<out>/<scenario>.mcap`, for Foxglove) or `ros2` (a
    /// rosbag2 folder `<out>/<scenario>/`, for `ros2 bag play`, RViz and PlotJuggler).
    #[arg(long, value_name = "FORMAT", default_value = "foxglove", value_parser = log_format)]
    log_format: tpik::sim::log::LogFormat,
    /// Show the run in Foxglove while it goes: serve the log's channels on a WebSocket at
    /// ADDR (default 127.0.0.1:8765) and run at real time (or --speed).
    #[arg(
        long,
        value_name = "ADDR",
        num_args = 0..=1,
        default_missing_value = "127.0.0.1:8765"
    )]
    live: Option<std::net::SocketAddr>,
    /// Simulated seconds per wall-clock second (default: as fast as it goes; 1 with --live).
    #[arg(long, value_name = "X", value_parser = speed_value)]
    speed: Option<f64>,
    /// Draw no plots.
    #[arg(long)]
    no_plots: bool,
    /// Override a scenario field by its dotted path, e.g. `current.mean=[0.2, 0, 0]`
    /// (the value is TOML, else a string); --seed and --duration apply after these.
    #[arg(long = "set", value_name = "KEY=VALUE", value_parser = parse_override)]
    set: Vec<(String, toml::Value)>,
    /// Hardware in the loop: take the velocity reference from the `tpik-rt` loop at this
    /// address (e.g. 127.0.0.1:47400, its default) instead of the in-process controller; start
    /// it with the scenario's model and stack (and `--action` if the stack has actions). A
    /// cooperative scenario takes it twice, one loop per agent (each `tpik-rt --agent`, with
    /// its stack from --agent-stacks and `--coop-peer` the --hil-link address).
    #[arg(long, value_name = "ADDR")]
    hil: Vec<std::net::SocketAddr>,
    /// Hardware in the loop: the local address, the loop's `--peer` (default 127.0.0.1:47401;
    /// cooperating, one per agent: 127.0.0.1:47401 and 127.0.0.1:47403).
    #[arg(long, value_name = "ADDR", requires = "hil")]
    hil_bind: Vec<std::net::SocketAddr>,
    /// Hardware in the loop, cooperating: the simulated acoustic link's address, both
    /// agents' `--coop-peer`.
    #[arg(
        long,
        value_name = "ADDR",
        default_value = "127.0.0.1:47420",
        requires = "hil"
    )]
    hil_link: std::net::SocketAddr,
    /// A cooperative scenario: write each agent's stack (its grasp and overrides applied)
    /// into DIR as a.toml and b.toml, to start its `tpik-rt --agent` loop with, and exit.
    #[arg(long, value_name = "DIR")]
    agent_stacks: Option<PathBuf>,
    /// Hardware in the loop: how long to wait for each answer of the loop (s) before the
    /// run stops with an error.
    #[arg(long, value_name = "SECONDS", default_value_t = 1.0, requires = "hil")]
    hil_timeout: f64,
    /// The simulated robot on ROS 2: its sensors published as its drivers would (joint
    /// states, odometry, the object's pose, /tf, /clock, robot_description) and its commands
    /// taken from `joint_velocity_commands` and `vehicle_velocity_command`, paced at real
    /// time (or --speed); the controller is whatever ROS 2 node commands it (tpik-ros2, say).
    #[cfg(feature = "ros2")]
    #[arg(long, conflicts_with_all = ["hil", "agent_stacks"])]
    ros2: bool,
    /// ROS 2: the DDS domain (default: ROS_DOMAIN_ID, else 0).
    #[cfg(feature = "ros2")]
    #[arg(long, value_name = "ID", requires = "ros2")]
    domain_id: Option<u16>,
    /// ROS 2: the bus's frames, `enu` (ENU world, FLU body) or `ned` (NED world, FRD body).
    #[cfg(feature = "ros2")]
    #[arg(long, value_name = "FRAMES", default_value = "enu", requires = "ros2")]
    frames: tpik_ros2::Frames,
    /// ROS 2: the world frame's name.
    #[cfg(feature = "ros2")]
    #[arg(long, value_name = "FRAME", default_value = "world", requires = "ros2")]
    world_frame: String,
    /// ROS 2: wait this long for a controller (a publisher on each command topic, a
    /// subscriber of the joint states) before the run starts; 0: start at once.
    #[cfg(feature = "ros2")]
    #[arg(
        long,
        value_name = "SECONDS",
        default_value_t = 30.0,
        requires = "ros2",
        allow_negative_numbers = true
    )]
    ros2_wait: f64,
    /// ROS 2: zero the commands when none came for this long (simulated s).
    #[cfg(feature = "ros2")]
    #[arg(
        long,
        value_name = "SECONDS",
        default_value_t = 0.5,
        requires = "ros2",
        allow_negative_numbers = true
    )]
    command_timeout: f64,
    /// Run the kinematic grasp instead (no dynamics) and print its activation table.
    #[arg(long, conflicts_with_all = ["scenario", "out", "no_log", "no_plots", "set", "hil", "agent_stacks"])]
    kinematic: bool,
    /// Kinematic grasp: the robot model.
    #[arg(long, default_value = "urdf/trident.urdf", requires = "kinematic")]
    model: PathBuf,
    /// Kinematic grasp: the stack of tasks.
    #[arg(long, default_value = "config/trident.toml", requires = "kinematic")]
    stack: PathBuf,
    /// Kinematic grasp: print a line every this many seconds.
    #[arg(long, default_value_t = 1.0, requires = "kinematic")]
    every: f64,
}

#[derive(clap::Subcommand, Debug)]
enum Command {
    /// Many runs of a scenario (seeds × swept fields) on every core: a CSV table, a JSON
    /// summary and plots in --out.
    Campaign(modes::campaign::CampaignArgs),
}

/// `KEY=VALUE`, the value read as TOML if it is TOML, else as a string.
fn parse_override(s: &str) -> Result<(String, toml::Value), String> {
    let (key, value) = s
        .split_once('=')
        .ok_or_else(|| format!("`{s}` is not KEY=VALUE"))?;
    let key = key.trim();
    if key.is_empty() {
        return Err(format!("`{s}` has no key"));
    }
    let value = value.trim();
    let value = value
        .parse::<toml::Value>()
        .unwrap_or_else(|_| toml::Value::String(value.to_string()));
    Ok((key.to_string(), value))
}

/// A seed: a whole number from 0 to the largest a scenario file holds (2^63 - 1).
fn seed_value(text: &str) -> Result<u64, String> {
    text.trim()
        .parse::<u64>()
        .ok()
        .filter(|s| i64::try_from(*s).is_ok())
        .ok_or_else(|| {
            format!(
                "a seed is a whole number from 0 to {}, got {text}",
                i64::MAX
            )
        })
}

fn log_format(text: &str) -> Result<LogFormat, String> {
    text.parse()
}

fn speed_value(text: &str) -> Result<f64, String> {
    text.trim()
        .parse::<f64>()
        .ok()
        .filter(|s| s.is_finite() && *s > 0.0)
        .ok_or_else(|| {
            format!("a speed is a positive number of simulated seconds per second, got {text}")
        })
}

/// The scenario overrides: every --set, then --seed and --duration.
fn overrides(args: &Args) -> Result<Vec<(String, toml::Value)>, String> {
    let mut all = args.set.clone();
    if let Some(seed) = args.seed {
        let seed =
            i64::try_from(seed).map_err(|_| format!("--seed {seed} is above {}", i64::MAX))?;
        all.push(("seed".into(), toml::Value::Integer(seed)));
    }
    if let Some(duration) = args.duration {
        all.push(("duration".into(), toml::Value::Float(duration)));
    }
    Ok(all)
}

/// A file name from a scenario name.
fn file_stem(name: &str) -> String {
    let stem: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "-_.".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect();
    if stem.is_empty() { "run".into() } else { stem }
}

/// A progress bar over simulated time (hidden when stderr is not a terminal).
fn progress_bar(duration: f64) -> ProgressBar {
    let bar = ProgressBar::new((duration * 10.0).ceil().max(1.0) as u64);
    let style = ProgressStyle::with_template(
        "{spinner} [{elapsed_precise}] [{bar:40.cyan/blue}] {msg} (eta {eta})",
    )
    .map(|s| s.progress_chars("=> "))
    .unwrap_or_else(|_| ProgressStyle::default_bar());
    bar.set_style(style);
    bar
}

/// Where a run of `scenario` logs, unless told not to: `<out>/<stem>.mcap`, or the ROS 2
/// bag's folder `<out>/<stem>/`.
fn log_path(args: &Args, scenario: &str) -> Option<PathBuf> {
    let stem = file_stem(scenario);
    (!args.no_log).then(|| match args.log_format {
        LogFormat::Foxglove => args.out.join(format!("{stem}.mcap")),
        LogFormat::Ros2 => args.out.join(&stem),
    })
}

/// The log's format and live server, as the flags ask.
fn log_options(args: &Args) -> LogOptions {
    LogOptions {
        format: args.log_format,
        live: args.live,
    }
}

/// Says where the live view is, with the Foxglove layout for it.
fn announce_live(args: &Args, layout: &str) {
    if let Some(address) = args.live {
        println!(
            "tpik: live at ws://{address}: in Foxglove, Open connection > Foxglove WebSocket \
             (layout: {layout})"
        );
    }
}

/// The simulator's addresses in hardware in the loop, by default: agent a's (alone) and b's.
const DEFAULT_HIL_BIND: [std::net::SocketAddr; 2] = [
    std::net::SocketAddr::new(std::net::IpAddr::V4(std::net::Ipv4Addr::LOCALHOST), 47401),
    std::net::SocketAddr::new(std::net::IpAddr::V4(std::net::Ipv4Addr::LOCALHOST), 47403),
];

fn hil_timeout(args: &Args) -> Result<Duration, String> {
    match Duration::try_from_secs_f64(args.hil_timeout) {
        Ok(d) if !d.is_zero() => Ok(d),
        _ => Err(format!(
            "--hil-timeout {}: expected a positive number of seconds",
            args.hil_timeout
        )),
    }
}

fn main() -> ExitCode {
    let args = Args::parse();
    if let Some(Command::Campaign(c)) = &args.command {
        modes::campaign::main(c)
    } else if args.kinematic {
        modes::kinematic::main(&args)
    } else {
        modes::mission::main(&args)
    }
}
