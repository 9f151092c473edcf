//! What the controllers see: the object's pose from a stereo camera ("vision") at a low rate,
//! with noise and latency; the vehicle's navigation (pose and body velocity) with noise; the
//! joint encoders (quantized positions, velocities from their differences). The kinematic
//! and dynamic control layers read only these.

use std::collections::VecDeque;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector6};

use crate::noise::Noise;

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

/// The vehicle's navigation (USBL/DVL/IMU fusion): pose and body velocity.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NavigationConfig {
    /// Estimates per second.
    pub rate: f64,
    /// Standard deviation of the position error, per axis (m).
    pub position_noise: f64,
    /// Standard deviation of the attitude error, per axis (rad).
    pub angle_noise: f64,
    /// Standard deviation of the linear velocity error, per axis (m/s).
    pub velocity_noise: f64,
    /// Standard deviation of the angular velocity error, per axis (rad/s).
    pub rate_noise: f64,
}

impl Default for NavigationConfig {
    /// 50 Hz; 2 mm, 0.002 rad, 5 mm/s, 0.002 rad/s.
    fn default() -> Self {
        Self {
            rate: 50.0,
            position_noise: 0.002,
            angle_noise: 0.002,
            velocity_noise: 0.005,
            rate_noise: 0.002,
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
    next: f64,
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
            next: 0.0,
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
        if t + 1e-9 >= self.next {
            let seen = perturbed(
                &(camera.inverse() * object),
                &mut self.noise,
                self.config.position_noise,
                self.config.angle_noise,
            );
            self.queue
                .push_back((t + self.config.latency, t, camera_estimate * seen));
            self.next += 1.0 / self.config.rate;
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

/// The navigation: the vehicle's pose and body velocity with noise, at its rate.
#[derive(Clone, Debug)]
pub struct Navigation {
    config: NavigationConfig,
    noise: Noise,
    next: f64,
    pose: Isometry3<f64>,
    velocity: Vector6<f64>,
}

impl Navigation {
    /// A navigation that first reports at time 0.
    pub fn new(config: NavigationConfig, noise: Noise) -> Self {
        Self {
            config,
            noise,
            next: 0.0,
            pose: Isometry3::identity(),
            velocity: Vector6::zeros(),
        }
    }

    /// At time `t`, from the true pose and body velocity; returns whether it reported.
    pub fn update(&mut self, t: f64, pose: &Isometry3<f64>, velocity: &Vector6<f64>) -> bool {
        if t + 1e-9 < self.next {
            return false;
        }
        self.next += 1.0 / self.config.rate;
        let c = &self.config;
        self.pose = perturbed(pose, &mut self.noise, c.position_noise, c.angle_noise);
        let dv = self.noise.vector3(c.velocity_noise);
        let dw = self.noise.vector3(c.rate_noise);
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
