//! The main job: the simulated TRIDENT mission. Runs a tpik-sim scenario (the built-in
//! `trident` by default) in closed loop, logs it to `<out>/<scenario>.mcap`, draws the
//! paper's Fig. 3-5 analogues into `<out>/` and prints a summary. Exit code 0 if the
//! scenario succeeded, 1 if it ran but failed, 2 on an error.
//!
//! `tpik --kinematic` is the earlier job: the grasp with `y` integrated as commanded.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

use clap::Parser;
use indicatif::{ProgressBar, ProgressStyle};

use tpik::plots;
use tpik::sim::log::{LogFormat, LogOptions};
use tpik::sim::remote::Remote;
use tpik::sim::scenario::GoalKind;
use tpik::sim::{Run, Scenario, Simulation};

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
    Campaign(campaign_job::CampaignArgs),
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

/// The smallest distance of any joint to its limits, and that joint.
fn min_margin(run: &Run) -> Option<(f64, &str)> {
    let mut best: Option<(f64, &str)> = None;
    for s in &run.samples {
        for ((q, (lo, hi, _)), name) in s.q.iter().zip(&run.limits).zip(&run.joint_names) {
            let m = (q - lo).min(hi - q);
            if best.is_none_or(|(b, _)| m < b) {
                best = Some((m, name));
            }
        }
    }
    best
}

fn summary(run: &Run, scenario: &Scenario) {
    let s = &run.summary;
    println!(
        "\nsimulated {:.2} s in {:.2} s ({} samples)",
        run.simulated,
        run.wall_time,
        run.samples.len()
    );
    match scenario.goal.kind {
        GoalKind::Reach => match s.grasped_at {
            Some(t) => println!(
                "grasped:                    yes, at t = {t:.2} s (within {} m of the grasp pose for {} s)",
                scenario.goal.tolerance, scenario.goal.hold
            ),
            None => println!(
                "grasped:                    NO (not within {} m of the grasp pose for {} s)",
                scenario.goal.tolerance, scenario.goal.hold
            ),
        },
        GoalKind::Hold => println!(
            "held:                       {} (RMS error {:.4} m after {} s, tolerance {} m)",
            if s.success { "yes" } else { "NO" },
            s.rms_error,
            scenario.goal.settle,
            scenario.goal.tolerance
        ),
        GoalKind::Transport => transport_summary(run, scenario),
    }
    match min_margin(run) {
        Some((m, joint)) => println!(
            "min joint-limit margin:     {m:.4} rad (joint {joint}){}",
            if m < 0.0 { ": LIMIT EXCEEDED" } else { "" }
        ),
        None => println!("min joint-limit margin:     {:.4} rad", s.min_joint_margin),
    }
    let mu = s.min_manipulability;
    let after = format!("after t = {} s", tpik::sim::run::TRANSIENT);
    match (run.manipulability_bound, mu.is_finite()) {
        (Some(bound), true) => println!(
            "min manipulability μ:       {mu:.4} {after}, bound μ_min = {bound}: {}",
            if mu >= bound { "above it" } else { "BELOW IT" }
        ),
        (Some(bound), false) => {
            println!("min manipulability μ:       no samples {after} (bound μ_min = {bound})")
        }
        (None, _) => println!("min manipulability μ:       the stack has no manipulability task"),
    }
    let steps = plots::qdot_steps(run);
    println!(
        "max step in q̇ reference:    {:.4} rad/s ({:.4} rad/s at vision updates, {:.4} rad/s between them)",
        s.max_qdot_step, steps.max_at_vision, steps.max_between
    );
    println!(
        "RMS step in q̇ reference:    {:.4} rad/s between vision updates ({:.4} rad/s at them)",
        steps.rms_between, steps.rms_at_vision
    );
    println!(
        "end-effector error:         final {:.4} m, RMS {:.4} m (after t = {} s)",
        s.final_error, s.rms_error, scenario.goal.settle
    );
    println!("real-time factor:           {:.1}x", s.real_time_factor);
}

/// The payload's figures: where it ended, the closure violation, the joint torques.
fn transport_summary(run: &Run, scenario: &Scenario) {
    let s = &run.summary;
    let g = &scenario.goal;
    let deg = g.angle_tolerance.unwrap_or(f64::NAN).to_degrees();
    match s.grasped_at {
        Some(t) => println!(
            "transported:                yes, at t = {t:.2} s (payload within {} m and {deg:.1}° of the target for {} s)",
            g.tolerance, g.hold
        ),
        None => println!(
            "transported:                NO (payload not within {} m and {deg:.1}° of the target for {} s)",
            g.tolerance, g.hold
        ),
    }
    println!(
        "payload error:              final {:.4} m, {:.2}°",
        s.final_error,
        s.final_angle_error.to_degrees()
    );
    println!(
        "closure violation:          max {:.2} mm, {:.3}° (hands' relative pose; tolerance {} mm){}; payload joints max {:.2} mm, {:.3}°",
        s.max_closure_position.unwrap_or(0.0) * 1e3,
        s.max_closure_angle.unwrap_or(0.0).to_degrees(),
        g.closure_tolerance * 1e3,
        if s.max_closure_position
            .is_some_and(|c| c <= g.closure_tolerance)
        {
            ""
        } else {
            ": EXCEEDED"
        },
        s.max_grip_position.unwrap_or(0.0) * 1e3,
        s.max_grip_angle.unwrap_or(0.0).to_degrees()
    );
    let peaks: Vec<String> = run
        .peak_torques()
        .iter()
        .map(|t| format!("{t:.1}"))
        .collect();
    println!(
        "peak joint torque:          {:.1} N m (joint {}); per joint [{}] N m",
        s.peak_torque.0,
        run.joint_names
            .get(s.peak_torque.1)
            .map_or("?", String::as_str),
        peaks.join(", ")
    );
}

/// Draws the plots unless told not to; reports what was written.
fn plot(run: &Run, args: &Args) -> Result<(), String> {
    if args.no_plots {
        return Ok(());
    }
    let written = plots::write_all(run, &args.out).map_err(|e| format!("plots: {e}"))?;
    for p in written {
        println!("plot: {}", p.display());
    }
    Ok(())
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

/// Two agents carrying one object: the run, its summary and its log (Foxglove MCAP).
fn cooperate(args: &Args, scenario: Scenario) -> ExitCode {
    let error = |message: &dyn std::fmt::Display| {
        eprintln!("tpik: {message}");
        ExitCode::from(2)
    };
    let mut sim = match tpik::sim::cooperative::CooperativeSimulation::new(scenario.clone()) {
        Ok(s) => s,
        Err(e) => return error(&e),
    };
    if let Some(dir) = &args.agent_stacks {
        let written = std::fs::create_dir_all(dir).and_then(|()| {
            for (k, name) in ["a", "b"].iter().enumerate() {
                let path = dir.join(format!("{name}.toml"));
                let text = sim.agent_stack(k).unwrap_or_default();
                std::fs::write(
                    &path,
                    format!(
                        "# agent {name} of scenario {}: its stack, written by tpik --agent-stacks\n{text}",
                        scenario.name
                    ),
                )?;
                println!("agent {name}: {}", path.display());
            }
            Ok(())
        });
        return match written {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => error(&format!("--agent-stacks {}: {e}", dir.display())),
        };
    }
    if !args.hil.is_empty() {
        match remote_agents(args) {
            Ok((agents, relay)) => sim.drive_remotely(agents, relay),
            Err(e) => return error(&e),
        }
        println!(
            "tpik: the agents' controllers are the tpik-rt loops at {} and {}, their link \
             the relay at {} (hardware in the loop)",
            args.hil[0], args.hil[1], args.hil_link
        );
    }
    println!(
        "tpik: scenario {} (seed {}, at most {} s): {}",
        scenario.name, scenario.seed, scenario.duration, scenario.description
    );
    let log = log_path(args, &scenario.name);
    sim.log_with(log_options(args));
    if args.speed.is_some() {
        sim.pace(args.speed);
    }
    announce_live(args, "docs/foxglove/tpik_coop.json");
    if log.is_some()
        && let Err(e) = std::fs::create_dir_all(&args.out)
    {
        return error(&format!("{}: {e}", args.out.display()));
    }
    let bar = progress_bar(scenario.duration);
    let result = sim.run_until(
        log.as_deref(),
        &mut |t| {
            bar.set_message(format!("t = {t:.0} / {} s", scenario.duration));
            bar.set_position((t * 10.0) as u64);
        },
        &std::sync::atomic::AtomicBool::new(false),
    );
    bar.finish_and_clear();
    let (run, failed) = match result {
        Ok(r) => (r, None),
        Err((e, r)) => (*r, Some(e)),
    };
    let g = &scenario.goal;
    match (run.arrived_at, run.last()) {
        (Some(t), Some(l)) => println!(
            "arrived: t = {t:.2} s (within {} m and {:.1}° for {} s); at the end {:.1} mm, {:.2}°",
            g.tolerance,
            g.angle_tolerance.unwrap_or(0.0).to_degrees(),
            g.hold,
            l.position_error * 1e3,
            l.angle_error.to_degrees()
        ),
        (None, Some(l)) => println!(
            "not arrived: at the end {:.1} mm, {:.2}° from the goal",
            l.position_error * 1e3,
            l.angle_error.to_degrees()
        ),
        _ => {}
    }
    let (f, m) = run.internal_rms(0.0);
    println!(
        "internal wrench (RMS): {f:.2} N, {m:.2} N m; least joint margin {:.3} rad; largest \
         torque {:.0} % of its effort",
        run.min_joint_margin(),
        run.max_torque_ratio() * 100.0
    );
    let l = run.link;
    println!(
        "link: {} messages sent, {} lost, {} delivered",
        l.sent, l.lost, l.delivered
    );
    if let Some(p) = log.as_deref().filter(|p| p.exists()) {
        println!("log: {}", p.display());
    }
    if let Some(e) = failed {
        return error(&format!("the run failed: {e}"));
    }
    if run.arrived_at.is_some() {
        println!("result: success");
        ExitCode::SUCCESS
    } else {
        println!("result: FAILED");
        ExitCode::FAILURE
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

/// Hardware in the loop for two agents: a client of each loop, and the link's relay.
fn remote_agents(
    args: &Args,
) -> Result<([Remote; 2], tpik::sim::remote::Relay), Box<dyn std::error::Error>> {
    let wait = hil_timeout(args)?;
    let [a, b] = args.hil[..] else {
        return Err("--hil: a cooperative scenario takes two loops (--hil A --hil B)".into());
    };
    let binds = match args.hil_bind[..] {
        [] => DEFAULT_HIL_BIND,
        [x, y] => [x, y],
        _ => return Err("--hil-bind: one per agent (two), or none for the defaults".into()),
    };
    let agents = [
        Remote::connect(binds[0], a, wait)?,
        Remote::connect(binds[1], b, wait)?,
    ];
    Ok((agents, tpik::sim::remote::Relay::bind(args.hil_link)?))
}

fn simulate(args: &Args) -> ExitCode {
    let error = |message: &dyn std::fmt::Display| {
        eprintln!("tpik: {message}");
        ExitCode::from(2)
    };
    let overrides = match overrides(args) {
        Ok(o) => o,
        Err(e) => return error(&e),
    };
    let scenario = match Scenario::load(&args.scenario, &overrides) {
        Ok(s) => s,
        Err(e) => return error(&e),
    };
    if scenario.cooperation.is_some() {
        return cooperate(args, scenario);
    }
    let mut sim = match Simulation::new(scenario.clone()) {
        Ok(s) => s,
        Err(e) => return error(&e),
    };
    if args.agent_stacks.is_some() {
        return error(&"--agent-stacks: the scenario is not a cooperative one");
    }
    if let Some(&server) = args.hil.first() {
        if args.hil.len() > 1 || args.hil_bind.len() > 1 {
            return error(&"--hil: one loop for a scenario of one robot");
        }
        let wait = match hil_timeout(args) {
            Ok(w) => w,
            Err(e) => return error(&e),
        };
        let bind = args
            .hil_bind
            .first()
            .copied()
            .unwrap_or(DEFAULT_HIL_BIND[0]);
        match Remote::connect(bind, server, wait) {
            Ok(r) => sim.drive_remotely(r),
            Err(e) => return error(&e),
        }
        println!("tpik: the controller is the tpik-rt loop at {server} (hardware in the loop)");
    }
    println!(
        "tpik: scenario {} (seed {}, at most {} s): {}",
        scenario.name, scenario.seed, scenario.duration, scenario.description
    );
    let log = log_path(args, &scenario.name);
    sim.log_with(log_options(args));
    if args.speed.is_some() {
        sim.pace(args.speed);
    }
    announce_live(args, "docs/foxglove/tpik.json");
    if (log.is_some() || !args.no_plots)
        && let Err(e) = std::fs::create_dir_all(&args.out)
    {
        return error(&format!("{}: {e}", args.out.display()));
    }
    let bar = progress_bar(scenario.duration);
    let result = sim.run(log.as_deref(), &mut |t| {
        bar.set_message(format!("t = {t:.0} / {} s", scenario.duration));
        bar.set_position((t * 10.0) as u64);
    });
    bar.finish_and_clear();
    let written = log.as_deref().filter(|p| p.exists()).map(Path::display);
    match result {
        Ok(run) => {
            summary(&run, &scenario);
            if let Some(p) = written {
                println!("log: {p}");
            }
            if let Err(e) = plot(&run, args) {
                return error(&e);
            }
            if run.summary.success {
                println!("result: success");
                ExitCode::SUCCESS
            } else {
                println!("result: FAILED");
                ExitCode::FAILURE
            }
        }
        Err((e, run)) => {
            eprintln!("tpik: the run failed at t = {:.3} s: {e}", run.simulated);
            match written {
                Some(p) if !run.samples.is_empty() => {
                    eprintln!(
                        "tpik: the partial log (to t = {:.3} s) has been written to {p}",
                        run.simulated
                    )
                }
                _ => {}
            }
            if !run.samples.is_empty()
                && let Err(e) = plot(&run, args)
            {
                eprintln!("tpik: {e}");
            }
            ExitCode::from(2)
        }
    }
}

/// `tpik campaign`: many runs on every core, their table, summary and figures.
mod campaign_job {
    use std::path::PathBuf;
    use std::process::ExitCode;
    use std::time::Instant;

    use indicatif::{ProgressBar, ProgressStyle};
    use tpik::sim::campaign::{self, Options, Sweep};

    #[derive(clap::Args, Debug)]
    pub struct CampaignArgs {
        /// A built-in scenario (trident, station_keeping, dual_arm_transport) or a scenario file.
        #[arg(long, default_value = "trident")]
        scenario: String,
        /// The seeds: A..B (B excluded), A..=B, or one seed.
        #[arg(long, default_value = "0..10")]
        seeds: String,
        /// A swept field, KEY=START:STOP:COUNT (evenly spaced, both ends included) or
        /// KEY=V1,V2,...; repeat for more (every combination runs), e.g.
        /// `current.mean.0=0.0:0.3:7` (an array's element by its index).
        #[arg(long = "sweep", value_name = "SPEC")]
        sweep: Vec<String>,
        /// Override a scenario field in every run, as for the mission (`KEY=VALUE`).
        #[arg(long = "set", value_name = "KEY=VALUE", value_parser = super::parse_override)]
        set: Vec<(String, toml::Value)>,
        /// Longest simulated time of each run, s (overrides the scenario's `duration`).
        #[arg(long, allow_negative_numbers = true)]
        duration: Option<f64>,
        /// Worker threads (0: every core).
        #[arg(long, default_value_t = 0)]
        jobs: usize,
        /// Folder of the table (campaign.csv), the summary (campaign.json) and the plots.
        #[arg(long, default_value = "out/campaign")]
        out: PathBuf,
        /// Draw no plots.
        #[arg(long)]
        no_plots: bool,
    }

    /// 0 if every run succeeded, 1 if some did not, 2 on an error before or after the runs,
    /// 130 when stopped by Ctrl-C (the table then holds the runs that finished).
    pub fn main(args: &CampaignArgs) -> ExitCode {
        let error = |message: &dyn std::fmt::Display| {
            eprintln!("tpik campaign: {message}");
            ExitCode::from(2)
        };
        let sweeps: Vec<Sweep> = match args.sweep.iter().map(|s| Sweep::parse(s)).collect() {
            Ok(s) => s,
            Err(e) => return error(&e),
        };
        let seeds = match campaign::parse_seeds(&args.seeds) {
            Ok(s) => s,
            Err(e) => return error(&e),
        };
        let mut overrides = args.set.clone();
        if let Some(d) = args.duration {
            overrides.push(("duration".into(), toml::Value::Float(d)));
        }
        let seeds: Vec<u64> = seeds.collect();
        let jobs = match campaign::plan(&args.scenario, &seeds, &sweeps, &overrides) {
            Ok(j) => j,
            Err(e) => return error(&e),
        };
        if let Err(e) = std::fs::create_dir_all(&args.out) {
            return error(&format!("{}: {e}", args.out.display()));
        }
        let workers = campaign::workers(args.jobs);
        println!(
            "tpik campaign: scenario {}, {} runs on {} worker{}",
            args.scenario,
            jobs.len(),
            workers,
            if workers == 1 { "" } else { "s" }
        );
        let bar = ProgressBar::new(jobs.len() as u64);
        let style = ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] [{bar:40.cyan/blue}] {pos}/{len} runs, {msg} (eta {eta})",
        )
        .map(|s| s.progress_chars("=> "))
        .unwrap_or_else(|_| ProgressStyle::default_bar());
        bar.set_style(style);
        let ok = std::sync::atomic::AtomicUsize::new(0);
        // Ctrl-C: the runs under way stop at their next step, and what finished is written
        static STOP: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);
        let handler = ctrlc::set_handler(|| STOP.store(true, std::sync::atomic::Ordering::Relaxed));
        if let Err(e) = handler {
            eprintln!("tpik campaign: no Ctrl-C handler ({e}); Ctrl-C will lose the table");
        }
        let started = Instant::now();
        let rows = campaign::run(
            &jobs,
            &Options {
                workers,
                stop: Some(&STOP),
            },
            &|row, done, _| {
                let n = ok.fetch_add(
                    usize::from(row.success),
                    std::sync::atomic::Ordering::Relaxed,
                ) + usize::from(row.success);
                bar.set_message(format!("{n} succeeded"));
                bar.set_position(done as u64);
            },
        );
        bar.finish_and_clear();
        let wall = started.elapsed().as_secs_f64();
        let swept: Vec<String> = sweeps.iter().map(|s| s.key.clone()).collect();
        let csv = args.out.join("campaign.csv");
        if let Err(e) = std::fs::write(&csv, campaign::to_csv(&rows)) {
            return error(&format!("{}: {e}", csv.display()));
        }
        let summary = campaign::summary_json(&rows, &swept, wall);
        let json = args.out.join("campaign.json");
        let text = serde_json::to_string_pretty(&summary).unwrap_or_default();
        if let Err(e) = std::fs::write(&json, text + "\n") {
            return error(&format!("{}: {e}", json.display()));
        }
        let stopped = STOP.load(std::sync::atomic::Ordering::Relaxed);
        if stopped {
            println!(
                "stopped by Ctrl-C: {} of {} runs in the table (those under way with their error)",
                rows.len(),
                jobs.len()
            );
        }
        let succeeded = rows.iter().filter(|r| r.success).count();
        let failed = rows.iter().filter(|r| r.error.is_some()).count();
        println!(
            "{succeeded} of {} runs succeeded ({:.1} %), {failed} failed to simulate; {wall:.1} s, {:.1} runs per minute",
            rows.len(),
            100.0 * succeeded as f64 / rows.len().max(1) as f64,
            rows.len() as f64 * 60.0 / wall.max(1e-9)
        );
        for key in &swept {
            let rates: Vec<String> = campaign::success_by(&rows, key)
                .iter()
                .map(|(v, s, n)| format!("{v}: {s}/{n}"))
                .collect();
            println!("success by {key}: {}", rates.join(", "));
        }
        for r in rows.iter().filter(|r| r.error.is_some()) {
            println!(
                "run {} (seed {}): {}",
                r.index,
                r.seed,
                r.error.as_deref().unwrap_or("")
            );
        }
        println!("table: {}\nsummary: {}", csv.display(), json.display());
        if !args.no_plots {
            match tpik::plots::campaign(&rows, &swept, &args.out) {
                Ok(paths) => {
                    for p in paths {
                        println!("plot: {}", p.display());
                    }
                }
                Err(e) => return error(&format!("plots: {e}")),
            }
        }
        if stopped {
            ExitCode::from(130)
        } else if succeeded == rows.len() {
            ExitCode::SUCCESS
        } else {
            ExitCode::FAILURE
        }
    }
}

/// The kinematic grasp, as the main job was before the simulator.
mod kinematic_job {
    use std::process::ExitCode;

    use tpik::kinematic::{Mission, Run, run};

    fn short(name: &str) -> String {
        let kind = name.rsplit(": ").next().unwrap_or(name);
        kind.split('_')
            .map(|w| &w[..w.len().min(4)])
            .collect::<Vec<_>>()
            .join("_")
    }

    fn report(run: &Run, every: f64, dt: f64) {
        print!("{:>6} ", "t [s]");
        for t in &run.tasks {
            print!("{:>10}", short(t));
        }
        println!("{:>10} {:>9} {:>7}", "|Δp| [m]", "|Δθ| [°]", "μ");
        let stride = (every / dt).round().max(1.0) as usize;
        for s in run.samples.iter().step_by(stride) {
            print!("{:>6.1} ", s.time);
            for a in &s.activations {
                print!("{a:>10.3}");
            }
            println!(
                "{:>10.4} {:>9.2} {:>7.4}",
                s.position_error,
                s.angle_error.to_degrees(),
                s.manipulability
            );
        }
    }

    fn summary(run: &Run) {
        let margin = run
            .samples
            .iter()
            .flat_map(|s| {
                s.q.iter()
                    .zip(&run.limits)
                    .map(|(q, (lo, hi))| (q - lo).min(hi - q))
            })
            .fold(f64::INFINITY, f64::min);
        let min_mu = run
            .samples
            .iter()
            .map(|s| s.manipulability)
            .fold(f64::INFINITY, f64::min);
        let steps = tpik::plots::Steps::of(
            run.samples
                .iter()
                .map(|s| (s.vision_update, &s.y[..tpik::kinematic::DOF - 6])),
        );
        println!();
        match (run.grasped_at, run.samples.last()) {
            (Some(t), _) => {
                println!("grasp pose reached at t = {t:.2} s (within 1 cm and 2° for 1 s)")
            }
            (None, Some(last)) => println!(
                "grasp pose NOT reached in {:.1} s: error {:.3} m, {:.1}°",
                last.time,
                last.position_error,
                last.angle_error.to_degrees()
            ),
            (None, None) => println!("grasp pose NOT reached: the run has no samples"),
        }
        println!("smallest joint-limit margin: {margin:.3} rad");
        println!("smallest manipulability: {min_mu:.4}");
        println!(
            "largest step in a q̇ component: {:.4} rad/s at vision updates, {:.4} rad/s between them",
            steps.max_at_vision, steps.max_between
        );
        println!(
            "RMS step in q̇: {:.4} rad/s between vision updates ({:.4} rad/s at them)",
            steps.rms_between, steps.rms_at_vision
        );
    }

    /// Runs it: 0 if the grasp pose was reached, 1 if not, 2 on an error.
    pub fn main(args: &super::Args) -> ExitCode {
        let mut mission = Mission {
            seed: args.seed.unwrap_or(0),
            ..Mission::default()
        };
        if let Some(d) = args.duration {
            mission.duration = d;
        }
        println!(
            "tpik: kinematic TRIDENT grasp, {} with {} ({} Hz control, {} Hz vision)\n",
            args.model.display(),
            args.stack.display(),
            1.0 / mission.dt,
            mission.vision_rate
        );
        match run(&args.model, &args.stack, &mission) {
            Ok(run) => {
                report(&run, args.every, mission.dt);
                summary(&run);
                if run.grasped_at.is_some() {
                    ExitCode::SUCCESS
                } else {
                    ExitCode::FAILURE
                }
            }
            Err(e) => {
                eprintln!("tpik: {e}");
                ExitCode::from(2)
            }
        }
    }
}

fn main() -> ExitCode {
    let args = Args::parse();
    if let Some(Command::Campaign(c)) = &args.command {
        campaign_job::main(c)
    } else if args.kinematic {
        kinematic_job::main(&args)
    } else {
        simulate(&args)
    }
}
