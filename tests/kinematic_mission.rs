//! The kinematic TRIDENT grasp (the main job): the paper's section 3.1 objectives hold along
//! the way and the end-effector converges to the grasp pose.

use std::path::Path;

use tpik::kinematic::{Mission, Run, run};

fn mission(seed: u64, dt: f64) -> Run {
    let m = Mission {
        seed,
        dt,
        ..Mission::default()
    };
    run(
        Path::new("urdf/trident.urdf"),
        Path::new("config/trident.toml"),
        &m,
    )
    .unwrap()
}

fn task(run: &Run, kind: &str) -> usize {
    run.tasks.iter().position(|t| t.ends_with(kind)).unwrap()
}

/// Once `ok(σ)` holds, it holds to the end.
fn holds_once_satisfied(run: &Run, kind: &str, ok: impl Fn(f64) -> bool) {
    let i = task(run, kind);
    let mut satisfied = false;
    for s in &run.samples {
        let v = s.values[i];
        if satisfied {
            assert!(ok(v), "{kind} violated at t = {:.2}: σ = {v}", s.time);
        }
        satisfied |= ok(v);
    }
    assert!(satisfied, "{kind} never satisfied");
}

#[test]
fn the_grasp_respects_every_objective_and_converges() {
    for seed in 0..3 {
        let r = mission(seed, 0.01);
        let t = r
            .grasped_at
            .unwrap_or_else(|| panic!("seed {seed}: grasp pose not reached"));
        assert!(t < 40.0, "seed {seed}: {t}");
        for s in &r.samples {
            for (q, (lo, hi)) in s.q.iter().zip(&r.limits) {
                assert!(
                    q >= lo && q <= hi,
                    "seed {seed}: joint at {q} outside [{lo}, {hi}] at t = {}",
                    s.time
                );
            }
            if s.time > 5.0 {
                assert!(
                    s.manipulability >= 0.015,
                    "seed {seed}: μ = {} at t = {}",
                    s.manipulability,
                    s.time
                );
            }
        }
        holds_once_satisfied(&r, "camera_centering", |v| v <= 0.35);
        holds_once_satisfied(&r, "horizontal_distance", |v| v <= 1.2);
        holds_once_satisfied(&r, "altitude", |v| (0.6..=2.5).contains(&v));
        holds_once_satisfied(&r, "tilt", |v| v <= 0.2);
        let last = r.samples.last().unwrap();
        assert!(last.position_error < 0.01 && last.angle_error < 2f64.to_radians());
    }
}

/// The largest change of `y` between consecutive steps, without and with a vision update.
fn largest_steps(r: &Run) -> (f64, f64) {
    let mut worst = (0.0f64, 0.0f64);
    for w in r.samples.windows(2) {
        let d = w[0]
            .y
            .iter()
            .zip(&w[1].y)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        if w[1].vision_update {
            worst.1 = worst.1.max(d);
        } else {
            worst.0 = worst.0.max(d);
        }
    }
    worst
}

#[test]
fn y_jumps_only_where_vision_updates_land() {
    // continuous: the steps between vision updates shrink with the control period
    let (coarse, coarse_vision) = largest_steps(&mission(0, 0.01));
    let (fine, fine_vision) = largest_steps(&mission(0, 0.005));
    eprintln!("largest steps: {coarse} / {coarse_vision} at 10 ms, {fine} / {fine_vision} at 5 ms");
    assert!(
        fine < 0.7 * coarse,
        "steps without vision updates: {coarse} at 10 ms, {fine} at 5 ms"
    );
    // the vision updates' steps do not (they are jumps of the object estimate)
    assert!(
        fine_vision > 0.5 * coarse_vision,
        "{coarse_vision} vs {fine_vision}"
    );
}
