//! The main job: the TRIDENT grasp, kinematically. The controller runs the stack of
//! `config/trident.toml` on `urdf/trident.urdf` at 100 Hz; its `y` is integrated as commanded;
//! the object is seen by a 2 Hz noisy vision. Prints the activations over time and whether
//! the end-effector reached the grasp pose.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use tpik::kinematic::{Mission, Run, run};

/// The kinematic TRIDENT grasp.
#[derive(Parser, Debug)]
#[command(version, about)]
struct Args {
    /// The robot model.
    #[arg(long, default_value = "urdf/trident.urdf")]
    model: PathBuf,
    /// The stack of tasks.
    #[arg(long, default_value = "config/trident.toml")]
    stack: PathBuf,
    /// Seed of the vision noise.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Longest run (s).
    #[arg(long, default_value_t = 60.0)]
    duration: f64,
    /// Print a line every this many seconds.
    #[arg(long, default_value_t = 1.0)]
    every: f64,
}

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
    let last = run.samples.last().expect("a run has samples");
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
    let max_step = run
        .samples
        .windows(2)
        .filter(|w| !w[1].vision_update)
        .map(|w| {
            w[0].y[..7]
                .iter()
                .zip(&w[1].y[..7])
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
        })
        .fold(0.0, f64::max);
    println!();
    match run.grasped_at {
        Some(t) => println!("grasp pose reached at t = {t:.2} s (within 1 cm and 2° for 1 s)"),
        None => println!(
            "grasp pose NOT reached in {:.1} s: error {:.3} m, {:.1}°",
            last.time,
            last.position_error,
            last.angle_error.to_degrees()
        ),
    }
    println!("smallest joint-limit margin: {margin:.3} rad");
    println!("smallest manipulability: {min_mu:.4}");
    println!(
        "largest step in a q̇ component between steps without a vision update: {max_step:.4} rad/s"
    );
}

fn main() -> ExitCode {
    let args = Args::parse();
    let mission = Mission {
        seed: args.seed,
        duration: args.duration,
        ..Mission::default()
    };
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
            ExitCode::FAILURE
        }
    }
}
