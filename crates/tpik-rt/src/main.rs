//! `tpik-rt`: the configured stack at a fixed rate behind UDP (see the crate's README
//! section and PROTOCOL.md). Reports go to stderr as text and to stdout as one JSON object
//! per line. Exit code 0 when stopped (SIGINT, SIGTERM or `--duration`), 2 on a bad flag
//! or file, with a message naming it.

use std::error::Error;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::Parser;
use tpik_core::coop::Policy;
use tpik_rt::live::Server;
use tpik_rt::report::{self, Kind, Printer};
use tpik_rt::runtime::{DEFAULT_BIND, DEFAULT_PEER};
use tpik_rt::{Config, CoopConfig, Report, Runtime, alloc, sys};

#[global_allocator]
static ALLOCATOR: alloc::Counting = alloc::Counting;

/// Runs the task-priority controller at a fixed rate: robot states in, velocity references
/// out, over UDP (PROTOCOL.md), with a watchdog that answers anything wrong with a zero
/// command flagged unsafe.
#[derive(Parser, Debug)]
#[command(name = "tpik-rt", version, allow_negative_numbers = true)]
struct Args {
    /// The robot (URDF).
    #[arg(long, value_name = "URDF", default_value = "urdf/trident.urdf")]
    model: PathBuf,
    /// The stack of tasks (TOML).
    #[arg(long, value_name = "TOML", default_value = "config/trident.toml")]
    stack: PathBuf,
    /// Cycles per second (above 0, at most 10000).
    #[arg(long, value_name = "HZ", default_value_t = 100.0, value_parser = positive)]
    rate: f64,
    /// The address to receive states on (loopback unless told otherwise).
    #[arg(long, value_name = "ADDR", default_value = DEFAULT_BIND)]
    bind: SocketAddr,
    /// The robot's address: the only one states are taken from, where commands go.
    #[arg(long, value_name = "ADDR", default_value = DEFAULT_PEER)]
    peer: SocketAddr,
    /// Zero commands (flagged stale) when no valid state came for this long; a robot that
    /// restarted (a new session) is taken on once the old session has been silent so long.
    #[arg(long, value_name = "SECONDS", default_value_t = 0.1, value_parser = positive)]
    state_timeout: f64,
    /// Zero commands (flagged object_stale) when the object's pose is older than this.
    #[arg(long, value_name = "SECONDS", default_value_t = 1.0, value_parser = positive)]
    max_object_age: f64,
    /// Stop after this long (else at SIGINT or SIGTERM).
    #[arg(long, value_name = "SECONDS", value_parser = positive)]
    duration: Option<f64>,
    /// Report every so often (0: only at the end).
    #[arg(long, value_name = "SECONDS", default_value_t = 10.0, value_parser = non_negative)]
    report: f64,
    /// Spin instead of sleeping for the last microseconds before each tick.
    #[arg(long, value_name = "US", default_value_t = 100)]
    spin_us: u64,
    /// Ignore the states' vehicle velocity (no arm-vehicle coordination).
    #[arg(long)]
    no_coordination: bool,
    /// The stack's action to switch to at the first state (its levels fade in).
    #[arg(long, value_name = "NAME")]
    action: Option<String>,
    /// Run under SCHED_FIFO at this priority (1-99) with every page locked in memory
    /// (needs CAP_SYS_NICE and CAP_IPC_LOCK; an error if refused).
    #[arg(long, value_name = "PRIORITY", value_parser = clap::value_parser!(i32).range(1..=99))]
    realtime_priority: Option<i32>,
    /// Cooperate as this agent of two carrying one object (`a` or `b`): each state is
    /// answered with the policy's two solves, coordination messages going to --coop-peer
    /// (PROTOCOL.md, Coordination). The stack needs a level named --object-level.
    #[arg(long, value_name = "AGENT", value_parser = agent_value)]
    agent: Option<u8>,
    /// Cooperating: the address coordination messages come in on.
    #[arg(long, value_name = "ADDR", requires = "agent")]
    coop_bind: Option<SocketAddr>,
    /// Cooperating: where they go, and the only address they are taken from (the peer's
    /// --coop-bind, or the acoustic modem's).
    #[arg(long, value_name = "ADDR", requires = "agent")]
    coop_peer: Option<SocketAddr>,
    /// Cooperating: coordination messages per second (of the states' clock).
    #[arg(long, value_name = "HZ", default_value_t = 10.0, value_parser = positive, requires = "agent")]
    coop_rate: f64,
    /// Cooperating: the stack's level of the object's velocity.
    #[arg(
        long,
        value_name = "NAME",
        default_value = "object",
        requires = "agent"
    )]
    object_level: String,
    /// Cooperating: hold once the peer's newest message is older than this (s).
    #[arg(long, value_name = "SECONDS", value_parser = positive, requires = "agent")]
    stale_after: Option<f64>,
    /// Cooperating: the hold's ramp to zero, or back (s).
    #[arg(long, value_name = "SECONDS", value_parser = positive, requires = "agent")]
    hold_time: Option<f64>,
    /// Serve the loop's timing, counters, activations and y to Foxglove on a WebSocket at
    /// ADDR (default 127.0.0.1:8766), from a thread beside the loop.
    #[arg(
        long,
        value_name = "ADDR",
        num_args = 0..=1,
        default_missing_value = "127.0.0.1:8766"
    )]
    live: Option<SocketAddr>,
}

fn number(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a number"))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!("`{s}` is not finite"))
    }
}

fn positive(s: &str) -> Result<f64, String> {
    let v = number(s)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(format!("`{s}` must be above 0"))
    }
}

fn non_negative(s: &str) -> Result<f64, String> {
    let v = number(s)?;
    if v >= 0.0 {
        Ok(v)
    } else {
        Err(format!("`{s}` must not be negative"))
    }
}

fn agent_value(s: &str) -> Result<u8, String> {
    match s.trim() {
        "a" | "0" => Ok(0),
        "b" | "1" => Ok(1),
        _ => Err(format!("`{s}`: an agent is `a` or `b`")),
    }
}

/// `--agent` and its flags, checked.
fn cooperation(args: &Args) -> Result<Option<CoopConfig>, Box<dyn Error>> {
    let Some(agent) = args.agent else {
        return Ok(None);
    };
    let (Some(bind), Some(peer)) = (args.coop_bind, args.coop_peer) else {
        return Err("--agent needs --coop-bind and --coop-peer".into());
    };
    let mut c = CoopConfig::new(agent, bind, peer)?;
    c.rate = args.coop_rate;
    c.object_level = args.object_level.clone();
    let p = c.policy;
    c.policy = Policy::new(
        p.mu0,
        p.regularization,
        args.stale_after.unwrap_or(p.stale_after),
        args.hold_time.unwrap_or(p.hold_time),
        p.smoothing,
    )?;
    Ok(Some(c))
}

fn seconds(s: f64) -> Duration {
    Duration::try_from_secs_f64(s).unwrap_or(Duration::MAX)
}

fn run(args: Args) -> Result<(), Box<dyn Error>> {
    let stop = sys::stop_on_signals().map_err(|e| format!("signal handlers: {e}"))?;
    let cooperation = cooperation(&args)?;
    let config = Config {
        model: args.model,
        stack: args.stack,
        rate: args.rate,
        bind: args.bind,
        peer: args.peer,
        state_timeout: seconds(args.state_timeout),
        max_object_age: seconds(args.max_object_age),
        duration: args.duration.map(seconds),
        report_every: (args.report > 0.0).then(|| seconds(args.report)),
        spin: Duration::from_micros(args.spin_us),
        coordination: !args.no_coordination,
        action: args.action,
        cooperation,
    };
    let mut runtime = Runtime::new(config)?;
    let cfg = runtime.config();
    let bound = runtime.local_addr()?;
    eprintln!(
        "tpik-rt: {} ({} velocities) with {}, {} Hz, listening on {bound}, peer {}",
        cfg.model.display(),
        runtime.dof(),
        cfg.stack.display(),
        cfg.rate,
        cfg.peer
    );
    let agent = match (runtime.coop_addr(), &cfg.cooperation) {
        (Some(addr), Some(c)) => {
            let addr = addr?;
            eprintln!(
                "tpik-rt: agent {} of two, coordination on {addr}, peer {}, {} Hz",
                ["a", "b"][usize::from(c.agent)],
                c.peer,
                c.rate
            );
            format!(
                ",\"agent\":\"{}\",\"coop_bind\":\"{addr}\",\"coop_peer\":\"{}\"",
                ["a", "b"][usize::from(c.agent)],
                c.peer
            )
        }
        _ => String::new(),
    };
    // the first line also sets stdout's buffer up, before the loop
    println!(
        "{{\"tpik_rt\":\"start\",\"rate_hz\":{},\"dof\":{},\"bind\":\"{bound}\",\"peer\":\"{}\"{agent}}}",
        cfg.rate,
        runtime.dof(),
        cfg.peer
    );
    // reports are printed by a thread of their own: a slow terminal or a full pipe must
    // never stall the loop
    let printer = Printer::spawn(report::print_stdio)?;
    // the live server too (spawned before SCHED_FIFO, which it must not inherit)
    let live = match args.live {
        Some(address) => Some(Server::attach(&mut runtime, address)?),
        None => None,
    };
    if let Some(server) = &live {
        eprintln!("tpik-rt: live at ws://{}", server.address());
    }
    // after the printer's spawn: it must not inherit SCHED_FIFO
    if let Some(p) = args.realtime_priority {
        sys::realtime(p).map_err(|e| format!("--realtime-priority: {e}"))?;
    }
    let summary = runtime.run(stop, &mut |r: &Report| {
        if r.kind == Kind::Interval {
            printer.offer(r);
        }
    });
    printer.finish();
    if let Some(server) = live {
        server.stop();
    }
    report::print_stdio(&summary);
    Ok(())
}

fn main() -> ExitCode {
    let args = Args::parse();
    match run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("tpik-rt: error: {e}");
            ExitCode::from(2)
        }
    }
}
