//! The sensors against their configurations: the vision's rate, latency and noise; the
//! navigation's rate and the spectrum of its errors (standard deviation and correlation time
//! per axis); the encoders' quantization and velocity filter.
//!
//! The statistics are seeded (deterministic) and their tolerances are a few standard errors
//! of the estimators, with sample sizes chosen so that a value 10 % off fails: for white
//! samples the standard deviation's estimate has a relative standard error of `1/√(2n)`;
//! for a first-order Gauss-Markov process of correlation time `τ` observed over `T ≫ τ` it is
//! `√(τ / 2T)` (the sample variance's variance is `2σ⁴τ/T`), the mean's standard error is
//! `σ √(2τ/T)`, and the autocorrelation at lag `τ` (ideally `e⁻¹`) has a standard error
//! `√((1 − 3e⁻²) τ / T)` (Bartlett's formula for an AR(1) process). A correlation time 10 %
//! off moves that autocorrelation by 0.035.

use std::collections::VecDeque;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector6};

use tpik_sim::noise::Noise;
use tpik_sim::sensors::{
    EncoderConfig, Encoders, Navigation, NavigationConfig, Vision, VisionConfig,
};

/// Running statistics of one series: mean, standard deviation and the autocorrelation at
/// one lag.
struct Series {
    lag: usize,
    history: VecDeque<f64>,
    n: usize,
    sum: f64,
    sum_sq: f64,
    lagged: f64,
    pairs: usize,
}

impl Series {
    fn new(lag: usize) -> Self {
        Self {
            lag,
            history: VecDeque::with_capacity(lag + 1),
            n: 0,
            sum: 0.0,
            sum_sq: 0.0,
            lagged: 0.0,
            pairs: 0,
        }
    }

    fn push(&mut self, x: f64) {
        self.n += 1;
        self.sum += x;
        self.sum_sq += x * x;
        self.history.push_back(x);
        if self.history.len() > self.lag {
            let old = self.history.pop_front().unwrap();
            self.lagged += old * x;
            self.pairs += 1;
        }
    }

    fn mean(&self) -> f64 {
        self.sum / self.n as f64
    }

    fn std(&self) -> f64 {
        let m = self.mean();
        (self.sum_sq / self.n as f64 - m * m).sqrt()
    }

    /// The autocorrelation at the lag.
    fn autocorrelation(&self) -> f64 {
        let m = self.mean();
        (self.lagged / self.pairs as f64 - m * m) / (self.std() * self.std())
    }
}

fn pose(xyz: [f64; 3], rpy: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    )
}

// --- vision ---------------------------------------------------------------------------

/// Steps a vision at 1 kHz for `duration` s; returns (delivery time, image time) of every
/// estimate delivered.
fn deliveries(config: VisionConfig, duration: f64) -> Vec<(f64, f64)> {
    let mut vision = Vision::new(config, Noise::new(1, 2));
    let camera = pose([0.0, 0.0, 2.0], [3.1, 0.0, 0.0]);
    let object = pose([0.3, 0.1, 0.0], [0.0, 0.0, 0.5]);
    let mut out = Vec::new();
    for k in 0..=(duration * 1000.0).round() as u64 {
        let t = k as f64 * 1e-3;
        if vision.update(t, &camera, &object, &camera) {
            out.push((t, vision.estimate_time().unwrap()));
        } else if out.is_empty() {
            assert!(
                vision.estimate().is_none(),
                "an estimate before the first image arrived"
            );
        }
    }
    assert_eq!(vision.updates(), out.len());
    out
}

#[test]
fn vision_delivers_an_image_every_period_its_latency_after_it_was_taken() {
    // 2 Hz and 0.1 s (TRIDENT's); 5 Hz with a latency longer than the period (images queue)
    for (rate, latency) in [(2.0, 0.1), (5.0, 0.35)] {
        let config = VisionConfig {
            rate,
            latency,
            ..VisionConfig::default()
        };
        let duration = 20.0;
        let got = deliveries(config, duration);
        let expected = ((duration - latency) * rate).floor() as usize + 1;
        assert_eq!(got.len(), expected, "{rate} Hz, {latency} s: deliveries");
        for (k, &(delivered, taken)) in got.iter().enumerate() {
            // images at k / rate, delivered on the first 1 ms step at or after taken + latency
            assert!(
                (taken - k as f64 / rate).abs() < 1e-9,
                "{rate} Hz: image {k} taken at {taken}"
            );
            let late = delivered - (taken + latency);
            assert!(
                (-1e-9..1e-3).contains(&late),
                "{rate} Hz, {latency} s: image {k} taken at {taken} delivered at {delivered}"
            );
        }
    }
}

#[test]
fn vision_noise_has_the_configured_standard_deviation_per_axis() {
    // White: n = 20 000 images give the standard deviations to 0.5 % (1/√(2n)) and the
    // means to 0.7 % of σ (1/√n); tolerances 3 % and 3.5 % of σ (6 and 5 standard errors)
    // fail a σ 10 % off. Position and angle noises differ, so swapping them fails too.
    let config = VisionConfig {
        rate: 2.0,
        latency: 0.0,
        position_noise: 0.004,
        angle_noise: 0.007,
        ..VisionConfig::default()
    };
    let mut vision = Vision::new(config.clone(), Noise::new(3, 2));
    let camera = pose([-0.5, 0.2, 2.0], [3.0, 0.2, 0.4]);
    let object = pose([0.3, 0.1, 0.15], [0.0, 0.0, 0.5]);
    let n = 20_000;
    let mut stats: Vec<Series> = (0..6).map(|_| Series::new(1)).collect();
    for k in 0..n {
        let t = k as f64 / config.rate;
        assert!(vision.update(t, &camera, &object, &camera), "image {k}");
        // the error, in the object's frame
        let e = object.inverse() * vision.estimate().unwrap();
        let r = e.rotation.scaled_axis();
        for i in 0..3 {
            stats[i].push(e.translation.vector[i]);
            stats[3 + i].push(r[i]);
        }
    }
    for (i, s) in stats.iter().enumerate() {
        let sigma = if i < 3 {
            config.position_noise
        } else {
            config.angle_noise
        };
        assert!(
            (s.std() / sigma - 1.0).abs() < 0.03,
            "component {i}: std {} for σ = {sigma}",
            s.std()
        );
        assert!(
            s.mean().abs() < 0.035 * sigma,
            "component {i}: mean {} for σ = {sigma}",
            s.mean()
        );
        // independent images: no correlation from one to the next (standard error 1/√n)
        assert!(
            s.autocorrelation().abs() < 0.03,
            "component {i}: correlated images ({})",
            s.autocorrelation()
        );
    }
}

#[test]
fn vision_sees_the_object_through_the_navigations_estimate_of_the_camera() {
    let config = VisionConfig {
        latency: 0.0,
        position_noise: 0.0,
        angle_noise: 0.0,
        ..VisionConfig::default()
    };
    let mut vision = Vision::new(config, Noise::new(0, 2));
    let camera = pose([-0.5, 0.2, 2.0], [3.0, 0.2, 0.4]);
    let object = pose([0.3, 0.1, 0.15], [0.0, 0.0, 0.5]);
    // the navigation puts the camera 1 m further along x and turned 0.1 rad about z
    let offset = pose([1.0, 0.0, 0.0], [0.0, 0.0, 0.1]);
    let estimate = offset * camera;
    assert!(vision.update(0.0, &camera, &object, &estimate));
    let seen = vision.estimate().unwrap();
    let expected = offset * object;
    assert!(
        (seen.translation.vector - expected.translation.vector).norm() < 1e-12
            && seen.rotation.angle_to(&expected.rotation) < 1e-12,
        "seen {seen}, expected {expected}"
    );
}

// --- navigation -------------------------------------------------------------------------

#[test]
fn navigation_reports_at_its_rate_and_holds_its_estimate_in_between() {
    for rate in [100.0, 50.0, 30.0] {
        let config = NavigationConfig {
            rate,
            ..NavigationConfig::default()
        };
        let mut nav = Navigation::new(config, Noise::new(0, 3));
        let duration: f64 = 10.0;
        let mut reports = Vec::new();
        let mut last = None;
        for k in 0..(duration * 1000.0).round() as u64 {
            let t = k as f64 * 1e-3;
            // a vehicle moving at 0.3 m/s: a held estimate is visibly held
            let truth = pose([0.3 * t, 0.0, 2.0], [0.0, 0.0, 0.2 * t]);
            let reported = nav.update(t, &truth, &Vector6::new(0.3, 0.0, 0.0, 0.0, 0.0, 0.2));
            let p = nav.pose();
            if reported {
                reports.push(t);
                // fresh: within a few error standard deviations of the truth
                assert!((p.translation.vector - truth.translation.vector).norm() < 0.1);
            } else if let Some(held) = last {
                assert_eq!(
                    p, held,
                    "{rate} Hz: the estimate changed between reports at {t}"
                );
            }
            last = Some(p);
        }
        let expected = (duration * rate).ceil() as usize;
        assert_eq!(
            reports.len(),
            expected,
            "{rate} Hz: {} reports",
            reports.len()
        );
        for w in reports.windows(2) {
            let gap = w[1] - w[0];
            assert!(
                (gap - 1.0 / rate).abs() <= 1e-3 + 1e-9,
                "{rate} Hz: reports {} s apart",
                gap
            );
        }
    }
}

/// The navigation's errors over `duration` s at `config.rate`, the truth fixed at a pose
/// and velocity: per component (position x y z, attitude x y z, velocity x y z, angular
/// velocity x y z), their statistics with the autocorrelation at `lags[i]` reports.
fn navigation_errors(config: NavigationConfig, duration: f64, lags: [usize; 12]) -> Vec<Series> {
    let mut nav = Navigation::new(config, Noise::new(11, 3));
    let truth = pose([-2.6, 1.5, 3.0], [0.05, -0.03, -0.52]);
    let velocity = Vector6::new(0.2, -0.1, 0.05, 0.01, 0.02, -0.03);
    let mut stats: Vec<Series> = lags.iter().map(|&l| Series::new(l)).collect();
    let n = (duration * config.rate).round() as u64;
    for k in 0..n {
        let t = k as f64 / config.rate;
        assert!(nav.update(t, &truth, &velocity));
        let p = nav.pose();
        let dp = p.translation.vector - truth.translation.vector;
        // the attitude error is a rotation about the world's axes: estimate = error * truth
        let dr = (p.rotation * truth.rotation.inverse()).scaled_axis();
        let dv = nav.velocity() - velocity;
        let e = [
            dp.x, dp.y, dp.z, dr.x, dr.y, dr.z, dv[0], dv[1], dv[2], dv[3], dv[4], dv[5],
        ];
        for (s, x) in stats.iter_mut().zip(e) {
            s.push(x);
        }
    }
    stats
}

#[test]
fn navigation_errors_have_the_configured_spectrum_per_axis() {
    // Distinct values on every axis (a swap fails), correlation times of 0.5-1.5 s observed
    // for T = 40 000 s (4 million reports at 100 Hz): for τ ≤ 1.5 s the standard deviation is
    // known to 0.43 % (√(τ/2T)), the mean to 0.87 % of σ (√(2τ/T)) and the autocorrelation at
    // lag τ to 0.0047 (√(0.594 τ/T)). Tolerances: 2.5 % of σ (5.8 standard errors; 10 % off
    // fails), 4 % of σ for the mean, 0.02 for e⁻¹ (4.2 standard errors; τ 10 % off moves it
    // by 0.035 and fails). The gyros' noise is white: its lag-one autocorrelation within
    // 0.005 (10 standard errors of 1/√n) of 0, its standard deviation within 1 %.
    let config = NavigationConfig {
        rate: 100.0,
        position_error: [0.010, 0.020, 0.004],
        position_time_constant: [1.0, 1.5, 0.5],
        attitude_error: [0.003, 0.005, 0.010],
        attitude_time_constant: [1.5, 0.8, 1.2],
        velocity_error: 0.002,
        velocity_time_constant: 0.7,
        rate_noise: 0.0015,
    };
    let c = &config;
    let taus = [
        c.position_time_constant[0],
        c.position_time_constant[1],
        c.position_time_constant[2],
        c.attitude_time_constant[0],
        c.attitude_time_constant[1],
        c.attitude_time_constant[2],
        c.velocity_time_constant,
        c.velocity_time_constant,
        c.velocity_time_constant,
    ];
    let sigmas = [
        c.position_error[0],
        c.position_error[1],
        c.position_error[2],
        c.attitude_error[0],
        c.attitude_error[1],
        c.attitude_error[2],
        c.velocity_error,
        c.velocity_error,
        c.velocity_error,
    ];
    let mut lags = [1usize; 12];
    for (l, tau) in lags.iter_mut().zip(taus) {
        *l = (tau * c.rate).round() as usize;
    }
    let stats = navigation_errors(config, 40_000.0, lags);
    let names = [
        "position x",
        "position y",
        "position z",
        "attitude x",
        "attitude y",
        "attitude z",
        "velocity x",
        "velocity y",
        "velocity z",
        "angular velocity x",
        "angular velocity y",
        "angular velocity z",
    ];
    for i in 0..9 {
        let s = &stats[i];
        let (sigma, tau) = (sigmas[i], taus[i]);
        assert!(
            (s.std() / sigma - 1.0).abs() < 0.025,
            "{}: std {} for σ = {sigma}",
            names[i],
            s.std()
        );
        assert!(
            s.mean().abs() < 0.04 * sigma,
            "{}: mean {} for σ = {sigma}",
            names[i],
            s.mean()
        );
        let r = s.autocorrelation();
        assert!(
            (r - (-1.0f64).exp()).abs() < 0.02,
            "{}: autocorrelation {r} at τ = {tau} s (e⁻¹ = 0.368)",
            names[i]
        );
    }
    for i in 9..12 {
        let s = &stats[i];
        assert!(
            (s.std() / c.rate_noise - 1.0).abs() < 0.01,
            "{}: std {} for {}",
            names[i],
            s.std(),
            c.rate_noise
        );
        assert!(
            s.autocorrelation().abs() < 0.005,
            "{}: not white ({})",
            names[i],
            s.autocorrelation()
        );
    }
}

#[test]
fn the_default_navigation_follows_from_the_documented_sensors() {
    // The module's derivation: a random walk of intensity D fused with fixes of intensity R
    // has σ = (D R)^¼, τ = √(R / D); the attitude's τ = 2σ²/N²; the gyros' white noise N√(f/2).
    let d = 0.003f64.powi(2) / 5.0; // DVL: 3 mm/s at 5 Hz
    let usbl = 0.1f64.powi(2) / 1.0; // USBL: 0.1 m at 1 Hz
    let depth = 0.02f64.powi(2) / 10.0; // pressure: 2 cm at 10 Hz
    let accel = (60e-6f64 * 9.80665).powi(2); // accelerometers: 60 µg/√Hz
    let gyro = 0.01f64.to_radians(); // 0.01 °/s/√Hz
    let c = NavigationConfig::default();
    let close = |got: f64, want: f64, what: &str| {
        assert!(
            (got / want - 1.0).abs() < 0.01,
            "{what}: {got}, the derivation gives {want}"
        )
    };
    for i in 0..2 {
        close(c.position_error[i], (d * usbl).powf(0.25), "horizontal σ");
        close(
            c.position_time_constant[i],
            (usbl / d).sqrt(),
            "horizontal τ",
        );
    }
    close(c.position_error[2], (d * depth).powf(0.25), "depth σ");
    close(c.position_time_constant[2], (depth / d).sqrt(), "depth τ");
    close(c.velocity_error, (accel * d).powf(0.25), "velocity σ");
    close(c.velocity_time_constant, (d / accel).sqrt(), "velocity τ");
    for (i, deg) in [0.2f64, 0.2, 1.0].into_iter().enumerate() {
        close(c.attitude_error[i], deg.to_radians(), "attitude σ");
        close(
            c.attitude_time_constant[i],
            2.0 * (deg.to_radians() / gyro).powi(2),
            "attitude τ",
        );
    }
    close(c.rate_noise, gyro * (c.rate / 2.0).sqrt(), "gyro noise");
}

// --- encoders -------------------------------------------------------------------------

#[test]
fn encoders_read_a_whole_number_of_counts_within_half_a_count() {
    // 12-bit encoders: a count is 1.5 mrad (revolute) or 0.24 mm (prismatic)
    let config = EncoderConfig {
        counts_per_turn: 4096.0,
        velocity_filter: 0.0,
    };
    let kinds = [true, false, true];
    let resolution = [
        std::f64::consts::TAU / 4096.0,
        1.0 / 4096.0,
        std::f64::consts::TAU / 4096.0,
    ];
    let mut encoders = Encoders::new(config, &kinds);
    let mut noise = Noise::new(5, 9);
    let mut worst = [0.0f64; 3];
    for _ in 0..20_000 {
        let q: Vec<f64> = (0..3).map(|_| 2.0 * noise.normal()).collect();
        encoders.update(&q, 0.002);
        for j in 0..3 {
            let counts = encoders.q()[j] / resolution[j];
            assert!(
                (counts - counts.round()).abs() < 1e-6,
                "joint {j}: {} is not a whole number of counts",
                encoders.q()[j]
            );
            let error = (encoders.q()[j] - q[j]).abs();
            assert!(
                error <= 0.5 * resolution[j] * (1.0 + 1e-9),
                "joint {j}: read {} for {}, {} counts off",
                encoders.q()[j],
                q[j],
                error / resolution[j]
            );
            worst[j] = worst[j].max(error / resolution[j]);
        }
    }
    // the error does reach half a count: the counts are that coarse, not finer
    for (j, w) in worst.iter().enumerate() {
        assert!(*w > 0.49, "joint {j}: largest error {w} counts");
    }
}

#[test]
fn encoder_velocity_is_the_difference_low_passed_with_its_time_constant() {
    // A joint starting to move at 1 rad/s at t = 0, read at 500 Hz by 20-bit encoders: the
    // estimate rises as v (1 − e^(−t/τ)) (to 1 % of v; a count over a 2 ms step is 3 mrad/s
    // of raw velocity), so at t = τ it is at 63 %; a time constant
    // taken twice as long would give 39 %.
    for tau in [0.005, 0.05] {
        let config = EncoderConfig {
            counts_per_turn: 1_048_576.0,
            velocity_filter: tau,
        };
        let mut encoders = Encoders::new(config, &[true]);
        let (v, dt) = (1.0, 0.002);
        for n in 0..200u32 {
            let t = f64::from(n) * dt;
            encoders.update(&[v * t], dt);
            let expected = v * (1.0 - (-t / tau).exp());
            let got = encoders.qdot()[0];
            assert!(
                (got - expected).abs() < 0.01 * v,
                "τ = {tau}: at t = {t} the estimate is {got}, expected {expected}"
            );
        }
    }
    // no filter: the raw difference
    let config = EncoderConfig {
        counts_per_turn: 1_048_576.0,
        velocity_filter: 0.0,
    };
    let mut encoders = Encoders::new(config, &[true]);
    encoders.update(&[0.0], 0.002);
    encoders.update(&[0.001], 0.002);
    let res = std::f64::consts::TAU / 1_048_576.0;
    assert!((encoders.qdot()[0] - 0.5).abs() <= res / 0.002);
}
