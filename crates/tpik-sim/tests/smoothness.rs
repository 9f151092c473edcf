//! The closed loop's joint velocity reference against the kinematic run's (`y` integrated as
//! commanded, no dynamics, the same stack, start and 2 Hz vision: `tpik --kinematic`), over
//! the `trident` grasp for a few seeds: with the navigation a filter's output (smooth,
//! slowly drifting errors) the reference steps at the vision updates and is nearly as smooth
//! as the kinematic run's between them.
//!
//! Measured over seeds 0-9: the RMS of the reference's step-to-step change between vision
//! updates is 1.12-1.27 times the kinematic run's (0.0042-0.0044 rad/s); with an error-free
//! navigation, or a fibre-optic gyro, 0.91-1.06 times. What the closed loop adds is the
//! MEMS AHRS gyros' white noise, which the arm-vehicle coordination passes to the arm
//! (mostly the forearm and wrist rolls turning against each other). The bound is 2: with the
//! stack's safety levels at full strength from the first step (a change being made as this
//! was measured) the ratio is 1.35-1.54 (1.16-1.32 error-free), 30 % under the bound; the
//! earlier navigation, white noise on the pose and velocity at 50 Hz, gives 2.64-3.11.
//!
//! The largest step between vision updates is not below the largest at them, in closed loop
//! (0.06-0.12 rad/s against 0.03-0.05) nor kinematically (0.05-0.06 against 0.04-0.08): these
//! are steep continuous changes, e.g. in seed 0 the elbow's reference reversing at t = 1.7 s
//! at 0.05 rad/s per step for ten steps (5 rad/s²; the kinematic run's at t = 1.9 s, the same
//! size), there with an error-free navigation too. A discontinuity is a step that differs
//! from its neighbours': here a step's difference from the mean of the steps before and after
//! it (half the third difference of the series), which a steep continuous change keeps
//! small. With the default MEMS AHRS (Xsens MTi-300-like, 1.23 mrad/s of white noise per
//! sample) the gyros' noise alone makes jumps between updates of the size of the vision's
//! (0.68-1.24 times the largest at updates over seeds 0-9; the white-noise navigation:
//! 0.88-2.53); with a fibre-optic gyro (KVH 1750: angle random walk 0.012 °/√h, 25 µrad/s
//! per sample at 100 Hz) they are 0.50-0.70 times it (error-free: 0.50-0.55; the kinematic
//! run: 0.50-0.61, and 1.03 for seed 7), and the test below asks for at most 0.8 (seeds 0-3:
//! 0.51-0.55; 0.52-0.64 with the safety levels at full strength from the start).

use nalgebra::{Translation3, UnitQuaternion, Vector3};

use tpik_sim::noise::Noise;
use tpik_sim::{Run, Scenario, Simulation};

const SEEDS: [u64; 4] = [0, 1, 2, 3];

/// The trident grasp in closed loop.
fn closed_loop(seed: u64, overrides: &[(String, toml::Value)]) -> Run {
    let mut all = vec![("seed".to_string(), toml::Value::Integer(seed as i64))];
    all.extend_from_slice(overrides);
    let scenario = Scenario::load("trident", &all).unwrap();
    Simulation::new(scenario)
        .unwrap()
        .run(None, &mut |_| {})
        .map_err(|(e, _)| e)
        .unwrap()
}

/// Per controller step: whether a vision estimate arrived, and the joint velocity reference.
type Series = Vec<(bool, Vec<f64>)>;

fn series(run: &Run) -> Series {
    run.samples
        .iter()
        .map(|s| (s.vision_update, s.qdot_reference.clone()))
        .collect()
}

/// The kinematic grasp of `tpik --kinematic` (src/kinematic.rs) on the scenario's model,
/// stack, start and object: `y` integrated as commanded at 100 Hz, the object seen at 2 Hz
/// with 5 mm and 0.005 rad of noise (in the world) and no latency, stopped a second after the
/// end-effector is within 1 cm and 2° of the grasp pose.
fn kinematic(seed: u64) -> Series {
    let s = Scenario::load("trident", &[]).unwrap();
    let (urdf, file) = s.read(&s.model).unwrap();
    let (robot, names) = tpik_sim::core::dynamic::parse(&urdf, &file).unwrap();
    let (text, file) = s.read(&s.stack).unwrap();
    let stack = tpik_sim::core::config::parse(&text, &file).unwrap();
    let mut controller = robot.controller(&stack, &names, &file).unwrap();
    let ee = names.frame(&s.goal.frame).unwrap();
    let goal = s.goal_pose();
    let n = robot.n();
    let mut q = s.start.q.clone();
    let mut vehicle = s.start.vehicle.isometry();
    let object = s.object_pose();
    let mut seen = object;
    // the kinematic job's noise: ChaCha8 seeded with the seed, stream 0, position then angle
    let mut noise = Noise::new(seed, 0);
    let (dt, vision_every) = (0.01, 50);
    let mut y = vec![0.0; n];
    let mut out = Vec::new();
    let mut within_since: Option<f64> = None;
    for k in 0..6000 {
        let t = k as f64 * dt;
        let update = k % vision_every == 0;
        if update {
            let dp = noise.vector3(0.005);
            let dr = noise.vector3(0.005);
            seen = nalgebra::Isometry3::from_parts(
                Translation3::from(object.translation.vector + dp),
                UnitQuaternion::from_scaled_axis(dr) * object.rotation,
            );
        }
        controller.step(&q, vehicle, seen, None, t, &mut y).unwrap();
        out.push((update, y[..n - 6].to_vec()));
        let p = robot.pose(ee, &q, &vehicle).unwrap();
        let position = (goal.translation.vector - p.translation.vector).norm();
        let angle = (goal.rotation * p.rotation.inverse()).angle();
        if position < 0.01 && angle < 2f64.to_radians() {
            if t - *within_since.get_or_insert(t) >= 1.0 {
                break;
            }
        } else {
            within_since = None;
        }
        for j in 0..n - 6 {
            q[j] += y[j] * dt;
        }
        let lin = Vector3::new(y[n - 6], y[n - 5], y[n - 4]);
        let ang = Vector3::new(y[n - 3], y[n - 2], y[n - 1]);
        vehicle.translation.vector += vehicle.rotation * (lin * dt);
        vehicle.rotation *= UnitQuaternion::from_scaled_axis(ang * dt);
    }
    out
}

/// The RMS, over steps into samples without a new vision estimate and over components, of
/// the reference's step-to-step change (rad/s).
fn rms_step_between(s: &Series) -> f64 {
    let (mut sum, mut n) = (0.0, 0);
    for w in s.windows(2) {
        if !w[1].0 {
            for (a, b) in w[1].1.iter().zip(&w[0].1) {
                sum += (a - b).powi(2);
                n += 1;
            }
        }
    }
    (sum / n as f64).sqrt()
}

/// The largest discontinuity (a step's difference from the mean of the steps before and
/// after it, any component) into a sample with a new vision estimate, and into one without.
fn largest_jumps(s: &Series) -> (f64, f64) {
    let step = |k: usize, j: usize| s[k].1[j] - s[k - 1].1[j];
    let (mut at, mut between) = (0.0f64, 0.0f64);
    for k in 2..s.len() - 1 {
        for j in 0..s[k].1.len() {
            let jump = (step(k, j) - 0.5 * (step(k - 1, j) + step(k + 1, j))).abs();
            if s[k].0 {
                at = at.max(jump);
            } else {
                between = between.max(jump);
            }
        }
    }
    (at, between)
}

/// Runs `f` for every seed, on two threads.
fn per_seed<T: Send>(f: impl Fn(u64) -> T + Sync) -> Vec<T> {
    std::thread::scope(|scope| {
        let f = &f;
        let handles: Vec<_> = SEEDS
            .chunks(SEEDS.len().div_ceil(2))
            .map(|chunk| scope.spawn(move || chunk.iter().map(|&s| f(s)).collect::<Vec<_>>()))
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap())
            .collect()
    })
}

#[test]
fn between_vision_updates_the_closed_loop_steps_within_twice_the_kinematic_runs_rms() {
    let results = per_seed(|seed| {
        let run = closed_loop(seed, &[]);
        assert!(run.summary.success, "seed {seed}: not grasped");
        (
            seed,
            rms_step_between(&series(&run)),
            rms_step_between(&kinematic(seed)),
        )
    });
    for (seed, closed, kinematic) in results {
        println!(
            "seed {seed}: RMS step between vision updates {closed:.4} rad/s closed loop, \
             {kinematic:.4} rad/s kinematic ({:.2} times)",
            closed / kinematic
        );
        assert!(
            closed <= 2.0 * kinematic,
            "seed {seed}: RMS step between vision updates {closed:.4} rad/s, {:.2} times the \
             kinematic run's {kinematic:.4}",
            closed / kinematic
        );
    }
}

#[test]
fn with_a_fibre_optic_gyro_the_reference_is_discontinuous_only_at_vision_updates() {
    // KVH 1750: 0.012 °/√h = 2e-4 °/s/√Hz, at 100 Hz 2e-4 · √50 °/s per sample
    let fog = 0.012f64.to_radians() / 60.0 * 50f64.sqrt();
    let overrides = [("navigation.rate_noise".to_string(), toml::Value::Float(fog))];
    let results = per_seed(|seed| {
        let run = closed_loop(seed, &overrides);
        assert!(run.summary.success, "seed {seed}: not grasped");
        let updates = run.samples.iter().filter(|s| s.vision_update).count();
        assert!(
            updates as f64 >= 1.9 * run.simulated,
            "seed {seed}: {updates} updates"
        );
        (seed, largest_jumps(&series(&run)))
    });
    for (seed, (at, between)) in results {
        println!(
            "seed {seed}: largest discontinuity {at:.4} rad/s at vision updates, {between:.4} \
             rad/s between them ({:.2} times)",
            between / at
        );
        assert!(
            between <= 0.8 * at,
            "seed {seed}: a discontinuity of {between:.4} rad/s between vision updates, {:.2} \
             times the largest at them ({at:.4})",
            between / at
        );
    }
}
