//! The main job: a single robot's scenario in closed loop (the simulated TRIDENT mission by
//! default), its summary, log and plots.

use std::path::Path;
use std::process::ExitCode;

use tpik::plots;
use tpik::sim::remote::Remote;
use tpik::sim::scenario::GoalKind;
use tpik::sim::{Run, Scenario, Simulation};

use crate::{
    Args, DEFAULT_HIL_BIND, announce_live, hil_timeout, log_options, log_path, overrides,
    progress_bar,
};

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

/// Runs the scenario of `args`: 0 if it succeeded, 1 if it ran but failed, 2 on an error.
pub fn main(args: &Args) -> ExitCode {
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
        #[cfg(feature = "ros2")]
        if args.ros2 {
            return error(&"--ros2: a scenario of one robot (this one has two agents)");
        }
        return crate::modes::cooperation::main(args, scenario);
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
    #[cfg(feature = "ros2")]
    let ros2 = if args.ros2 {
        match crate::modes::ros2::attach(&mut sim, args) {
            Ok(counts) => Some(counts),
            Err(e) => return error(&e),
        }
    } else {
        None
    };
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
            #[cfg(feature = "ros2")]
            if let Some(counts) = &ros2 {
                crate::modes::ros2::report(counts);
            }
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
