//! Runs a scenario and prints its summary: `cargo run --release -p tpik-sim --example scenario -- trident [log.mcap]`.

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let name = args.get(1).map_or("trident", String::as_str);
    let log = args
        .get(2)
        .filter(|a| !a.is_empty() && *a != "-")
        .map(std::path::PathBuf::from);
    let overrides: Vec<(String, toml::Value)> = args
        .iter()
        .skip(3)
        .filter_map(|a| a.split_once('='))
        .map(|(k, v)| {
            (
                k.to_string(),
                v.parse::<toml::Value>()
                    .unwrap_or(toml::Value::String(v.into())),
            )
        })
        .collect();
    let scenario = match tpik_sim::Scenario::load(name, &overrides) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(1);
        }
    };
    let sim = match tpik_sim::Simulation::new(scenario) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(1);
        }
    };
    match sim.run(log.as_deref(), &mut |_| {}) {
        Ok(run) => {
            println!("{:#?}", run.summary);
            let last = run.samples.last().unwrap();
            println!(
                "t={} err={} q={:?}",
                last.time, last.ee_position_error, last.q
            );
            println!("vehicle {:?}", last.vehicle_pose);
            for s in run.samples.iter().step_by(200) {
                println!(
                    "t={:5.1} err={:.3} ang={:.3} closure={:.2e}/{:.2e} grip={:.2e} tau={:.0?} mu={:.4} vref={:.3?} v={:.3?} act={:.2?}",
                    s.time,
                    s.ee_position_error,
                    s.ee_angle_error,
                    s.closure_position_error,
                    s.closure_angle_error,
                    s.grip_position_error,
                    s.torques,
                    s.manipulability,
                    s.vehicle_reference.as_slice(),
                    s.vehicle_velocity.as_slice(),
                    s.activations
                );
            }
        }
        Err((e, run)) => {
            eprintln!("{e} after {} samples", run.samples.len());
            std::process::exit(1);
        }
    }
}
