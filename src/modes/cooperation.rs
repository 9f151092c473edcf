//! Two agents carrying one object (a scenario with `[cooperation]`): in process, or each
//! agent's controller a `tpik-rt --agent` loop (hardware in the loop).

use std::process::ExitCode;

use tpik::sim::Scenario;
use tpik::sim::remote::Remote;

use crate::{
    Args, DEFAULT_HIL_BIND, announce_live, hil_timeout, log_options, log_path, progress_bar,
};

/// Two agents carrying one object: the run, its summary and its log (Foxglove MCAP).
pub fn main(args: &Args, scenario: Scenario) -> ExitCode {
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
