//! `tpik --kinematic`: the kinematic grasp, as the main job was before the simulator.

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
pub fn main(args: &crate::Args) -> ExitCode {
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
