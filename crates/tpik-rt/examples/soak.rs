//! The loopback soak: the loop (a thread, as the binary runs it) against a closed-loop
//! kinematic TRIDENT client (the main thread) on 127.0.0.1, both at fixed rates, for
//! `--duration` seconds (then the client waits for the answer to its last state and stops
//! the loop). Prints the loop's figures (cycle p50/p99/max, overruns), the client's round
//! trip, resident memory at the start, after the first report and at the end, and the
//! allocations of each thread, then one JSON line; exits 1 if a check fails:
//!
//! - no allocation by the loop's thread, the client's, or the process, after start-up;
//! - no growth of anonymous resident memory after the first report;
//! - no rejected state, no controller error;
//! - every state answered: the loop accepted every state sent, and its commands saw the
//!   last one;
//! - timing: overruns at most 1 % of the cycles (the cycle p99 within the period). The
//!   machine's load decides this one, not the code: `--no-timing-bounds` reports the timing
//!   without checking it (CI, on shared machines, runs it so); the others hold on any
//!   machine, however loaded.
//!
//! `crates/tpik-rt/soak.sh SECONDS [--no-timing-bounds]` runs it in release mode.

use std::error::Error;
use std::io::Write;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use clap::Parser;
use tpik_core::dynamic;
use tpik_rt::alloc::{self, Counting};
use tpik_rt::histogram::Histogram;
use tpik_rt::live::Server;
use tpik_rt::plant::Kinematic;
use tpik_rt::protocol::Reason;
use tpik_rt::report::{Kind, Printer};
use tpik_rt::sys::{self, Memory, Rss};
use tpik_rt::timing::Ticker;
use tpik_rt::{Client, Command, Config, Report, Runtime};

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// The loopback soak of tpik-rt.
#[derive(Parser, Debug)]
struct Args {
    /// Seconds to run.
    #[arg(long, default_value_t = 30.0)]
    duration: f64,
    /// The loop's rate (Hz).
    #[arg(long, default_value_t = 1000.0)]
    rate: f64,
    /// The client's rate (Hz).
    #[arg(long, default_value_t = 1000.0)]
    client_rate: f64,
    /// Seconds between the loop's reports (the first one is the warm memory sample).
    #[arg(long, default_value_t = 10.0)]
    report: f64,
    /// The loop's spin before each tick (µs).
    #[arg(long, default_value_t = 100)]
    spin_us: u64,
    /// Run the loop's thread under SCHED_FIFO at this priority (needs privileges).
    #[arg(long)]
    realtime_priority: Option<i32>,
    /// Report the timing (cycle p99, overruns) without failing on it: for a loaded or
    /// shared machine, where other processes decide it (CI). The other checks stay.
    #[arg(long)]
    no_timing_bounds: bool,
    /// Serve the loop's telemetry on the live WebSocket server at this address while it
    /// runs (port 0: any). The server's threads allocate, so the whole-process check gives
    /// way to the loop's and the client's, which stay.
    #[arg(long, value_name = "ADDR")]
    live: Option<std::net::SocketAddr>,
}

fn kib(r: Rss) -> (u64, u64) {
    (r.resident / 1024, r.anonymous / 1024)
}

fn main() -> ExitCode {
    match soak(Args::parse()) {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(1),
        Err(e) => {
            eprintln!("soak: error: {e}");
            ExitCode::from(2)
        }
    }
}

/// A command received: its round trip (if it answers a state), the highest state seen, the
/// newest command.
fn take(
    c: Command,
    newest: &mut Option<Command>,
    seen: &mut u64,
    rtt: &mut Histogram,
    sent_at: &[Instant],
) {
    if c.fresh && c.answers > 0 {
        let at = sent_at[(c.answers % 4096) as usize];
        rtt.record(u64::try_from(Instant::now().duration_since(at).as_nanos()).unwrap_or(u64::MAX));
    }
    *seen = (*seen).max(c.received);
    if newest.is_none_or(|n| c.sequence > n.sequence) {
        *newest = Some(c);
    }
}

fn soak(args: Args) -> Result<bool, Box<dyn Error>> {
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let period = Duration::from_secs_f64(1.0 / args.client_rate);
    let mut client = Client::bind("127.0.0.1:0".parse()?, "127.0.0.1:9".parse()?)?;
    let config = Config {
        model: root.join("urdf/trident.urdf"),
        stack: root.join("config/trident.toml"),
        rate: args.rate,
        bind: "127.0.0.1:0".parse()?,
        peer: client.local_addr()?,
        // stopped by the client once its last state is answered
        duration: None,
        report_every: Some(Duration::from_secs_f64(args.report)),
        spin: Duration::from_micros(args.spin_us),
        ..Config::default()
    };
    let mut runtime = Runtime::new(config)?;
    client.set_server(runtime.local_addr()?);
    let live = match args.live {
        Some(address) => Some(Server::attach(&mut runtime, address)?),
        None => None,
    };
    if let Some(server) = &live {
        eprintln!("soak: live at ws://{}", server.address());
    }
    let (robot, names) = dynamic::load(root.join("urdf/trident.urdf"))?;
    let ee = names.frame("end_effector").ok_or("no end_effector")?;
    let memory = Memory::open()?;
    let done = Arc::new(AtomicBool::new(false));
    let stop = Arc::new(AtomicBool::new(false));
    let warm_resident = Arc::new(AtomicU64::new(0));
    let warm_anonymous = Arc::new(AtomicU64::new(0));
    // the process's allocation count when the loop starts and when it ends
    let started = Arc::new(AtomicBool::new(false));
    let process_at_end = Arc::new(AtomicU64::new(0));
    eprintln!(
        "soak: loop at {} Hz, client at {} Hz, {} s, on {} <- {}",
        args.rate,
        args.client_rate,
        args.duration,
        runtime.local_addr()?,
        client.local_addr()?
    );

    let loop_thread = {
        let (done, stop) = (done.clone(), stop.clone());
        let (started, at_end) = (started.clone(), process_at_end.clone());
        let (wr, wa) = (warm_resident.clone(), warm_anonymous.clone());
        let priority = args.realtime_priority;
        std::thread::Builder::new()
            .name("tpik-rt loop".into())
            .spawn(move || -> Result<(Report, u64), String> {
                // as the binary does it: the reports printed by a thread of their own,
                // spawned first (it must not inherit SCHED_FIFO)
                let printer = Printer::spawn(|r: &Report| {
                    let mut buf = [0u8; 4096];
                    let _ = std::io::stderr().write_all(r.human_line(&mut buf));
                })
                .map_err(|e| e.to_string())?;
                if let Some(p) = priority {
                    sys::realtime(p).map_err(|e| e.to_string())?;
                }
                let before = alloc::thread();
                started.store(true, Ordering::SeqCst);
                let summary = runtime.run(&stop, &mut |r: &Report| {
                    if r.kind == Kind::Interval {
                        printer.offer(r);
                    }
                    if r.kind == Kind::Interval && wr.load(Ordering::Relaxed) == 0 {
                        wr.store(r.rss.resident, Ordering::Relaxed);
                        wa.store(r.rss.anonymous, Ordering::Relaxed);
                    }
                });
                let allocations = alloc::thread() - before;
                at_end.store(alloc::process(), Ordering::SeqCst);
                done.store(true, Ordering::SeqCst);
                printer.finish();
                let mut buf = [0u8; 4096];
                let _ = std::io::stderr().write_all(summary.human_line(&mut buf));
                Ok((summary, allocations))
            })?
    };

    // the robot: fixed rate; between ticks it waits for commands and stamps their arrival
    let mut k = Kinematic::trident();
    let mut rtt = Box::new(Histogram::new());
    rtt.clear();
    let mut sent_at = vec![Instant::now(); 4096];
    // tick half a period after the loop (both on the monotonic clock, at the same rate, so
    // the phase holds): each state lands in the middle of a loop period, one per cycle
    let first = client
        .recv(Duration::from_secs(10))?
        .ok_or("no command from the loop")?;
    let arrival = Instant::now() - Duration::from_micros(20);
    let mut newest = Some(first);
    let mut ticker = Ticker::starting_at(arrival + period / 2, period, Duration::ZERO);
    let mut seq = 0u64;
    while !started.load(Ordering::SeqCst) {
        std::hint::spin_loop();
    }
    let process_before = alloc::process();
    let client_before = alloc::thread();
    let rss_start = memory.rss();
    let dt = period.as_secs_f64();
    let until = Instant::now() + Duration::from_secs_f64(args.duration);
    // the highest state number the loop's commands said they had seen
    let mut seen = 0u64;
    while !done.load(Ordering::SeqCst) && Instant::now() < until {
        // commands until this tick
        loop {
            let now = Instant::now();
            let tick = ticker.tick();
            if now >= tick {
                break;
            }
            if let Some(c) = client.recv(tick - now)? {
                take(c, &mut newest, &mut seen, &mut rtt, &sent_at);
            }
        }
        k.advance(newest.as_ref(), dt);
        seq += 1;
        let s = k.state(seq);
        sent_at[(seq % 4096) as usize] = Instant::now();
        client.send(&s)?;
        ticker.advance(Instant::now());
    }
    // the answer to the last state (however long a loaded machine takes), then stop
    let last_wait = Instant::now() + Duration::from_secs(10);
    let mut last_answered = false;
    while !done.load(Ordering::SeqCst) && Instant::now() < last_wait {
        if let Some(c) = client.recv(Duration::from_millis(10))? {
            last_answered |= c.received >= seq && c.answers == seq;
            take(c, &mut newest, &mut seen, &mut rtt, &sent_at);
            if last_answered {
                break;
            }
        }
    }
    stop.store(true, Ordering::SeqCst);
    let client_allocations = alloc::thread() - client_before;
    let (summary, loop_allocations) = loop_thread.join().map_err(|_| "the loop panicked")??;
    let process_allocations = process_at_end.load(Ordering::SeqCst) - process_before;
    let dropped = live.map(|server| {
        let dropped = server.dropped();
        server.stop();
        dropped
    });
    let rss_end = memory.rss();
    let warm = Rss {
        resident: warm_resident.load(Ordering::Relaxed),
        anonymous: warm_anonymous.load(Ordering::Relaxed),
    };

    let grasp = k.grasp();
    let p = robot.pose(ee, k.q(), &k.vehicle)?;
    let ee_error = (p.translation.vector - grasp.translation.vector).norm();
    let r = rtt.stats();
    let c = summary.counters;
    let us = |ns: u64| ns as f64 / 1000.0;
    let period_us = 1e6 / args.rate;
    let (rs, as_) = kib(rss_start);
    let (rw, aw) = kib(warm);
    let (re, ae) = kib(rss_end);
    let overrun_share = c.overruns as f64 / summary.cycles.max(1) as f64;
    let timing_ok = overrun_share <= 0.01 && us(summary.cycle.p99) <= period_us;
    let timing = "overruns within the p99 (at most 1 % of the cycles)";
    let checks = [
        ("no allocation in the loop", loop_allocations == 0),
        ("no allocation in the client", client_allocations == 0),
        (
            "no allocation in the process (not checked with --live)",
            dropped.is_some() || process_allocations == 0,
        ),
        (
            "every cycle's telemetry handed to the live server (with --live)",
            dropped.is_none_or(|d| d == 0),
        ),
        (
            "no growth of anonymous memory after warm-up (64 KiB allowed)",
            warm.anonymous == 0 || ae <= aw + 64,
        ),
        ("no rejected state", c.rejected() == 0 && c.foreign == 0),
        ("no controller error", c.controller_errors == 0),
        (
            "every state answered (all accepted, the last one's command received)",
            seq > 0 && c.accepted == seq && seen == seq && last_answered,
        ),
        (timing, args.no_timing_bounds || timing_ok),
    ];
    let scheduling = args
        .realtime_priority
        .map_or("SCHED_OTHER".to_string(), |p| format!("SCHED_FIFO {p}"));
    println!();
    println!(
        "soak: {:.0} s, loop {} Hz ({scheduling}): {} cycles, {} controller steps, {} commands",
        summary.elapsed, args.rate, summary.cycles, c.steps, c.commands
    );
    println!(
        "  cycle      p50 {:.1} µs, p99 {:.1} µs, p99.9 {:.1} µs, max {:.1} µs (period {period_us:.0} µs)",
        us(summary.cycle.p50),
        us(summary.cycle.p99),
        us(summary.cycle.p999),
        us(summary.cycle.max)
    );
    println!(
        "  wake-up    p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs",
        us(summary.wake.p50),
        us(summary.wake.p99),
        us(summary.wake.max)
    );
    println!(
        "  step       p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs",
        us(summary.compute.p50),
        us(summary.compute.p99),
        us(summary.compute.max)
    );
    println!(
        "  overruns   {} ({:.3} %), skipped ticks {}",
        c.overruns,
        100.0 * overrun_share,
        c.skipped
    );
    println!(
        "  round trip p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs (state sent to its command back, {} samples)",
        us(r.p50),
        us(r.p99),
        us(r.max),
        r.count
    );
    println!(
        "  states     {} sent, {} accepted, {} rejected; unsafe commands {} ({})",
        seq,
        c.accepted,
        c.rejected(),
        c.unsafe_commands(),
        Reason::ALL
            .iter()
            .skip(1)
            .filter(|r| c.unsafe_by_reason[r.code() as usize] > 0)
            .map(|r| format!("{} {}", r.name(), c.unsafe_by_reason[r.code() as usize]))
            .collect::<Vec<_>>()
            .join(", ")
    );
    println!(
        "  memory     resident {rs} / {rw} / {re} KiB, anonymous {as_} / {aw} / {ae} KiB (start / after the first report / end)"
    );
    println!(
        "  allocations loop {loop_allocations}, client {client_allocations}, process {process_allocations} (after start-up)"
    );
    println!("  end-effector {ee_error:.3} m from the grasp pose of the drifting box at the end");
    for (what, ok) in &checks {
        if *what == timing && args.no_timing_bounds {
            println!(
                "  [{}] {what}: not checked (--no-timing-bounds)",
                if timing_ok { "ok" } else { "over" }
            );
        } else {
            println!("  [{}] {what}", if *ok { "ok" } else { "FAILED" });
        }
    }
    println!(
        "{{\"soak\":{{\"duration_s\":{:.3},\"rate_hz\":{},\"client_rate_hz\":{},\"scheduling\":\"{scheduling}\",\"cycles\":{},\"steps\":{},\
         \"cycle_us\":{{\"p50\":{:.3},\"p99\":{:.3},\"p999\":{:.3},\"max\":{:.3}}},\
         \"wake_us\":{{\"p50\":{:.3},\"p99\":{:.3},\"max\":{:.3}}},\
         \"compute_us\":{{\"p50\":{:.3},\"p99\":{:.3},\"max\":{:.3}}},\
         \"overruns\":{},\"skipped\":{},\"rtt_us\":{{\"p50\":{:.3},\"p99\":{:.3},\"max\":{:.3}}},\
         \"states_sent\":{seq},\"accepted\":{},\"rejected\":{},\"unsafe\":{},\
         \"rss_kib\":{{\"start\":{rs},\"warm\":{rw},\"end\":{re},\"anonymous_start\":{as_},\"anonymous_warm\":{aw},\"anonymous_end\":{ae}}},\
         \"allocations\":{{\"loop\":{loop_allocations},\"client\":{client_allocations},\"process\":{process_allocations}}},\
         \"ee_error_m\":{ee_error:.4},\"timing_checked\":{},\"timing_within_bounds\":{timing_ok},\"passed\":{}}}}}",
        summary.elapsed,
        args.rate,
        args.client_rate,
        summary.cycles,
        c.steps,
        us(summary.cycle.p50),
        us(summary.cycle.p99),
        us(summary.cycle.p999),
        us(summary.cycle.max),
        us(summary.wake.p50),
        us(summary.wake.p99),
        us(summary.wake.max),
        us(summary.compute.p50),
        us(summary.compute.p99),
        us(summary.compute.max),
        c.overruns,
        c.skipped,
        us(r.p50),
        us(r.p99),
        us(r.max),
        c.accepted,
        c.rejected(),
        c.unsafe_commands(),
        !args.no_timing_bounds,
        checks.iter().all(|c| c.1),
    );
    Ok(checks.iter().all(|c| c.1))
}
