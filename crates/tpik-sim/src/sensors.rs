//! What the controllers see: the object's pose from a stereo camera ("vision") at a low rate,
//! with noise and latency; the vehicle's navigation (pose and body velocity, the output of
//! its navigation filter); the joint encoders (quantized positions, velocities from their
//! differences). The kinematic and dynamic control layers read only these.
//!
//! # The navigation
//!
//! A real I-AUV's controllers read a navigation filter, not raw sensors: the Girona 500
//! (Ribas et al., "Girona 500 AUV: From Survey to Intervention", IEEE/ASME Trans.
//! Mechatronics 17(1), 2012) carries a DVL, an AHRS, a pressure sensor and a USBL, which its
//! COLA2 navigator fuses in an EKF: position and velocity estimated, the attitude and
//! angular velocity taken from the AHRS. Its output is smooth, with errors that drift slowly,
//! at the AHRS's rate. [`Navigation`] models that output: the true pose and velocity plus
//! errors of the filter's spectrum, each a first-order Gauss-Markov process (exact
//! discretization, [`GaussMarkov`]) of stationary standard deviation `σ` and correlation
//! time `τ`; the gyros' noise is white.
//!
//! The defaults ([`NavigationConfig::default`]) follow from the sensors. A filter fusing a
//! random walk of intensity `D` (m²/s: dead reckoning on a velocity sensor of white noise
//! `σ_v` at `f_v` Hz, `D = σ_v² / f_v`) with position fixes of noise `σ_m` at `f_m` Hz
//! (`R = σ_m² / f_m`, m² s) has, in steady state, an error that is exactly a first-order
//! Gauss-Markov process: `σ = (D R)^¼`, `τ = √(R / D)` (the continuous Kalman filter: gain
//! `K = √(D / R) = 1 / τ`, variance `√(D R)`).
//!
//! - Position, horizontal: DVL velocity 3 mm/s per ping at 5 Hz (Teledyne RDI ExplorerDVL,
//!   the Girona 500's: a few mm/s at hovering speeds) and USBL fixes of 0.1 m at 1 Hz
//!   (Evologics S2CR USBL: 0.1° bearing, cm in range, decimetres at tens of metres):
//!   `σ = 11.6 mm`, `τ = 74.5 s`.
//! - Depth: the same DVL and a pressure sensor of 2 cm at 10 Hz (Valeport, 0.01 % of full
//!   scale): `σ = 2.9 mm`, `τ = 4.7 s`.
//! - Linear velocity: the DVL with the IMU's accelerations between its pings (accelerometer
//!   noise 60 µg/√Hz, Xsens MTi-300; the filter is taken to estimate the accelerometers'
//!   bias, gravity leaking through the tilt error included): `D = (60 µg)²`,
//!   `σ = 0.89 mm/s`, `τ = 2.3 s`. (A filter with a constant-velocity model, as COLA2's,
//!   holds its velocity between pings instead: steps at 5 Hz.)
//! - Attitude, the AHRS's own output (a MEMS AHRS, as the TRIDENT-era Girona 500's Tritech
//!   iGC, which COLA2's drivers name; the numbers of an Xsens MTi-300: roll and pitch 0.2°,
//!   heading 1° RMS, gyro noise density `N = 0.01 °/s/√Hz`): `σ` those accuracies, about the
//!   world's x and y (tilt) and z (heading); `τ = 2σ²/N²`, so that over short times the
//!   error diffuses as the gyros' angle random walk does (800 s in tilt, 20 000 s in
//!   heading).
//! - Angular velocity: the gyros, white, `N √(f/2)` per sample at `f` = 100 Hz: 1.23 mrad/s.
//!   The arm-vehicle coordination passes it to the arm (a fine jitter in the joint velocity
//!   reference, `tests/smoothness.rs`); a fibre-optic gyro (KVH 1750: 0.012 °/√h) is
//!   `rate_noise = 2.5e-5`.
//!
//! Not modelled: the USBL's and pressure sensor's correction steps (the Kalman gain times the
//! innovation: `σ_m Δt / τ` per fix, about 1.3 mm and 0.4 mm), constant biases (a DVL's
//! long-term bias, a heading offset: they move the whole estimate, which the vision seen
//! through the same estimate cancels), the USBL's latency.

use std::collections::VecDeque;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector6};

use crate::noise::{GaussMarkov, Noise};

/// The stereo camera's detection of the object.
#[derive(Clone, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VisionConfig {
    /// The camera's frame (a URDF link).
    pub camera: String,
    /// Detections per second.
    pub rate: f64,
    /// Delay from the image to the estimate (s).
    pub latency: f64,
    /// Standard deviation of the position error, per axis (m).
    pub position_noise: f64,
    /// Standard deviation of the orientation error, per axis (rad).
    pub angle_noise: f64,
}

impl Default for VisionConfig {
    /// TRIDENT's: the frame `camera`, 2 Hz, 0.1 s latency, 5 mm and 0.005 rad.
    fn default() -> Self {
        Self {
            camera: "camera".into(),
            rate: 2.0,
            latency: 0.1,
            position_noise: 0.005,
            angle_noise: 0.005,
        }
    }
}

/// The vehicle's navigation: the output of its navigation filter, as an error model (see the
/// module's documentation for the model and where its defaults come from).
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NavigationConfig {
    /// Estimates per second (the filter publishes at its AHRS's rate).
    pub rate: f64,
    /// Stationary standard deviation of the position error along the world's x, y, z (m).
    pub position_error: [f64; 3],
    /// Correlation time of the position error, per world axis (s).
    pub position_time_constant: [f64; 3],
    /// Stationary standard deviation of the attitude error, a rotation about the world's x,
    /// y (tilt) and z (heading) axes (rad).
    pub attitude_error: [f64; 3],
    /// Correlation time of the attitude error, per world axis (s).
    pub attitude_time_constant: [f64; 3],
    /// Stationary standard deviation of the linear velocity error, per vehicle axis (m/s).
    pub velocity_error: f64,
    /// Correlation time of the linear velocity error (s).
    pub velocity_time_constant: f64,
    /// Standard deviation of the angular velocity's white noise, per axis and estimate
    /// (rad/s): the AHRS's gyros.
    pub rate_noise: f64,
}

impl Default for NavigationConfig {
    /// A Girona 500-like navigation (module documentation): 100 Hz; position 11.6 mm
    /// horizontally with 74.5 s correlation, 2.9 mm in depth with 4.7 s; attitude 0.2° in
    /// tilt (800 s) and 1° in heading (20 000 s); velocity 0.89 mm/s (2.3 s); gyros 1.23
    /// mrad/s white.
    fn default() -> Self {
        Self {
            rate: 100.0,
            position_error: [0.0116, 0.0116, 0.0029],
            position_time_constant: [74.5, 74.5, 4.7],
            attitude_error: [0.00349, 0.00349, 0.01745],
            attitude_time_constant: [800.0, 800.0, 20_000.0],
            velocity_error: 0.00089,
            velocity_time_constant: 2.3,
            rate_noise: 0.00123,
        }
    }
}

/// The joint encoders.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EncoderConfig {
    /// Counts per turn (revolute) or per metre (prismatic).
    pub counts_per_turn: f64,
    /// Time constant of the velocity estimate's low-pass filter (s).
    pub velocity_filter: f64,
}

impl Default for EncoderConfig {
    /// 20-bit absolute encoders; velocities filtered at 5 ms.
    fn default() -> Self {
        Self {
            counts_per_turn: 1_048_576.0,
            velocity_filter: 0.005,
        }
    }
}

/// A pose with a Gaussian error applied in its own frame.
fn perturbed(p: &Isometry3<f64>, noise: &mut Noise, position: f64, angle: f64) -> Isometry3<f64> {
    let dp = noise.vector3(position);
    let dr = noise.vector3(angle);
    p * Isometry3::from_parts(Translation3::from(dp), UnitQuaternion::from_scaled_axis(dr))
}

/// The vision: samples the object's pose in the camera frame every `1 / rate` s and delivers
/// it `latency` s later, expressed in the world through the navigation estimate of the
/// sampling time (what an I-AUV's perception does).
#[derive(Clone, Debug)]
pub struct Vision {
    config: VisionConfig,
    noise: Noise,
    /// Images taken so far (the next is due at `taken / rate`: counted, not summed, so
    /// that no rounding accumulates over a long run).
    taken: u64,
    /// Images taken: (when ready, when taken, the pose seen).
    queue: VecDeque<(f64, f64, Isometry3<f64>)>,
    /// The latest estimate and when its image was taken.
    estimate: Option<(Isometry3<f64>, f64)>,
    updates: usize,
}

impl Vision {
    /// A vision; its first image is at time 0.
    pub fn new(config: VisionConfig, noise: Noise) -> Self {
        Self {
            config,
            noise,
            taken: 0,
            queue: VecDeque::new(),
            estimate: None,
            updates: 0,
        }
    }

    /// At time `t`: takes an image if one is due (`camera` the camera's true pose, `object`
    /// the object's, `camera_estimate` where the navigation puts the camera), delivers what
    /// is ready. Returns whether the estimate changed.
    pub fn update(
        &mut self,
        t: f64,
        camera: &Isometry3<f64>,
        object: &Isometry3<f64>,
        camera_estimate: &Isometry3<f64>,
    ) -> bool {
        if t + 1e-9 >= self.taken as f64 / self.config.rate {
            let seen = perturbed(
                &(camera.inverse() * object),
                &mut self.noise,
                self.config.position_noise,
                self.config.angle_noise,
            );
            self.queue
                .push_back((t + self.config.latency, t, camera_estimate * seen));
            self.taken += 1;
        }
        let mut changed = false;
        while let Some(&(ready, taken, pose)) = self.queue.front() {
            if ready > t + 1e-9 {
                break;
            }
            self.queue.pop_front();
            self.estimate = Some((pose, taken));
            self.updates += 1;
            changed = true;
        }
        changed
    }

    /// The latest estimate of the object's pose (world), once one has arrived.
    pub fn estimate(&self) -> Option<Isometry3<f64>> {
        self.estimate.map(|(pose, _)| pose)
    }

    /// When the image of the latest estimate was taken (s), once one has arrived.
    pub fn estimate_time(&self) -> Option<f64> {
        self.estimate.map(|(_, taken)| taken)
    }

    /// Estimates delivered so far.
    pub fn updates(&self) -> usize {
        self.updates
    }
}

/// The navigation: the vehicle's pose and body velocity as its navigation filter estimates
/// them, at the filter's rate: the true values with slowly varying errors (first-order
/// Gauss-Markov processes: position in the world, attitude about the world's axes, linear
/// velocity in the vehicle's frame) and the gyros' white noise on the angular velocity.
#[derive(Clone, Debug)]
pub struct Navigation {
    config: NavigationConfig,
    noise: Noise,
    /// Reports so far (the next is due at `reports / rate`: counted, not summed).
    reports: u64,
    /// When it last reported (the errors are advanced by the time since).
    last: Option<f64>,
    position_error: GaussMarkov,
    attitude_error: GaussMarkov,
    velocity_error: GaussMarkov,
    pose: Isometry3<f64>,
    velocity: Vector6<f64>,
}

impl Navigation {
    /// A navigation that first reports at time 0; its errors start from their stationary
    /// distributions.
    pub fn new(config: NavigationConfig, mut noise: Noise) -> Self {
        let c = &config;
        let position_error =
            GaussMarkov::new(c.position_error, c.position_time_constant, &mut noise);
        let attitude_error =
            GaussMarkov::new(c.attitude_error, c.attitude_time_constant, &mut noise);
        let velocity_error = GaussMarkov::new(
            [c.velocity_error; 3],
            [c.velocity_time_constant; 3],
            &mut noise,
        );
        Self {
            config,
            noise,
            reports: 0,
            last: None,
            position_error,
            attitude_error,
            velocity_error,
            pose: Isometry3::identity(),
            velocity: Vector6::zeros(),
        }
    }

    /// At time `t`, from the true pose and body velocity; returns whether it reported.
    pub fn update(&mut self, t: f64, pose: &Isometry3<f64>, velocity: &Vector6<f64>) -> bool {
        if t + 1e-9 < self.reports as f64 / self.config.rate {
            return false;
        }
        self.reports += 1;
        if let Some(last) = self.last {
            let dt = t - last;
            self.position_error.step(dt, &mut self.noise);
            self.attitude_error.step(dt, &mut self.noise);
            self.velocity_error.step(dt, &mut self.noise);
        }
        self.last = Some(t);
        let dp = self.position_error.value();
        let dr = UnitQuaternion::from_scaled_axis(self.attitude_error.value());
        self.pose = Isometry3::from_parts(
            Translation3::from(pose.translation.vector + dp),
            dr * pose.rotation,
        );
        let dv = self.velocity_error.value();
        let dw = self.noise.vector3(self.config.rate_noise);
        self.velocity = velocity + Vector6::new(dv.x, dv.y, dv.z, dw.x, dw.y, dw.z);
        true
    }

    /// The estimated vehicle pose (world).
    pub fn pose(&self) -> Isometry3<f64> {
        self.pose
    }

    /// The estimated vehicle velocity (vehicle frame, `[v; ω]`).
    pub fn velocity(&self) -> Vector6<f64> {
        self.velocity
    }
}

/// The joint encoders: quantized positions, velocities as filtered differences.
#[derive(Clone, Debug)]
pub struct Encoders {
    resolution: Vec<f64>,
    filter: f64,
    q: Vec<f64>,
    qdot: Vec<f64>,
    started: bool,
}

impl Encoders {
    /// Encoders for joints whose kind is revolute (`true`) or prismatic.
    pub fn new(config: EncoderConfig, revolute: &[bool]) -> Self {
        let resolution = revolute
            .iter()
            .map(|&r| {
                if r {
                    core::f64::consts::TAU / config.counts_per_turn
                } else {
                    1.0 / config.counts_per_turn
                }
            })
            .collect();
        Self {
            resolution,
            filter: config.velocity_filter,
            q: vec![0.0; revolute.len()],
            qdot: vec![0.0; revolute.len()],
            started: false,
        }
    }

    /// Reads the true positions `q`, `dt` after the last reading.
    pub fn update(&mut self, q: &[f64], dt: f64) {
        let a = if self.filter > 0.0 {
            1.0 - (-dt / self.filter).exp()
        } else {
            1.0
        };
        for i in 0..self.q.len() {
            let read = (q[i] / self.resolution[i]).round() * self.resolution[i];
            if self.started && dt > 0.0 {
                let raw = (read - self.q[i]) / dt;
                self.qdot[i] += a * (raw - self.qdot[i]);
            }
            self.q[i] = read;
        }
        self.started = true;
    }

    /// The positions read.
    pub fn q(&self) -> &[f64] {
        &self.q
    }

    /// The velocities estimated.
    pub fn qdot(&self) -> &[f64] {
        &self.qdot
    }
}
