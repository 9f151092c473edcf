//! The measurement behind `dual_arm_transport`'s `rapier.solver_iterations`: the scenario
//! run with 1, 2, 4 and 8 solver iterations, each with the closure violation (the drift of
//! the two grasp frames' relative pose), the payload joints' error, the peak joint torque and
//! the cost (wall-clock per simulated second, real-time factor: the fastest of three runs, the
//! machine being shared).
//!
//! `cargo run --release -p tpik-sim --example solver_iterations [-- SEED CURRENT_X CURRENT_Y]`

use tpik_sim::{Scenario, Simulation};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |i: usize, default: f64| {
        args.get(i)
            .and_then(|a| a.parse::<f64>().ok())
            .unwrap_or(default)
    };
    let seed = arg(1, 0.0) as i64;
    let current = [arg(2, 0.07), arg(3, 0.07)];
    println!(
        "dual_arm_transport, seed {seed}, current [{}, {}] m/s",
        current[0], current[1]
    );
    println!(
        "{:>10} {:>8} {:>13} {:>11} {:>12} {:>11} {:>10} {:>12} {:>8} {:>7}",
        "iterations",
        "success",
        "closure [mm]",
        "closure [°]",
        "joints [mm]",
        "joints [°]",
        "final [mm]",
        "peak τ [N m]",
        "ms / s",
        "RTF"
    );
    for iterations in [1i64, 2, 4, 8] {
        let overrides = vec![
            (
                "rapier.solver_iterations".to_string(),
                toml::Value::Integer(iterations),
            ),
            ("seed".to_string(), toml::Value::Integer(seed)),
            (
                "current.mean".to_string(),
                toml::Value::Array(vec![
                    toml::Value::Float(current[0]),
                    toml::Value::Float(current[1]),
                    toml::Value::Float(0.0),
                ]),
            ),
        ];
        let once = || {
            let scenario = Scenario::load("dual_arm_transport", &overrides).expect("the scenario");
            let sim = Simulation::new(scenario).expect("the simulation");
            sim.run(None, &mut |_| {})
        };
        let mut best = once();
        for _ in 0..2 {
            if let (Ok(run), Ok(b)) = (once(), best.as_ref())
                && run.wall_time < b.wall_time
            {
                best = Ok(run);
            }
        }
        match best {
            Ok(run) => {
                let s = &run.summary;
                println!(
                    "{:>10} {:>8} {:>13.3} {:>11.4} {:>12.4} {:>11.4} {:>10.2} {:>12.1} {:>8.1} {:>7.1}",
                    iterations,
                    s.success,
                    s.max_closure_position.unwrap_or(f64::NAN) * 1e3,
                    s.max_closure_angle.unwrap_or(f64::NAN).to_degrees(),
                    s.max_grip_position.unwrap_or(f64::NAN) * 1e3,
                    s.max_grip_angle.unwrap_or(f64::NAN).to_degrees(),
                    s.final_error * 1e3,
                    s.peak_torque.0,
                    run.wall_time / run.simulated * 1e3,
                    s.real_time_factor
                );
            }
            Err((e, run)) => println!("{iterations:>10} failed at t = {:.2} s: {e}", run.simulated),
        }
    }
}
