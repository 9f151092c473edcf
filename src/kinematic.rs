//! The kinematic TRIDENT grasp: the controller's `y` integrated exactly as commanded (no
//! dynamics), the object seen through a 2 Hz "vision" with noise, held between updates.

use std::error::Error;
use std::path::Path;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3, Vector6};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::core::config;
use crate::core::controller::{Controller, Input};
use crate::core::model::urdf;
use crate::core::model::{ManipulabilityRows, Model};
use crate::core::tasks::Goal;

/// Degrees of freedom of the TRIDENT I-AUV: 7 arm joints and the vehicle.
pub const DOF: usize = 13;
/// Frame capacity used for the shipped models.
pub const FRAMES: usize = 32;

/// The controller type of the TRIDENT stack.
pub type TridentController = Controller<f64, DOF, FRAMES, 12, 16>;

/// Degrees of freedom of the dual-arm I-AUV (urdf/trident_dual.urdf): 14 arm joints and
/// the vehicle.
pub const DUAL_DOF: usize = 20;

/// The controller type of the dual-arm transport stack (config/trident_dual.toml).
pub type DualController = Controller<f64, DUAL_DOF, FRAMES, 12, 16>;

/// The dual-arm joint positions (left arm, then right) with both hands on the object, at
/// the grasp config/trident_dual.toml's closure holds (inverse kinematics, 3e-5 residual).
pub const DUAL_GRASP: [f64; 14] = [
    -0.007, 0.204, 0.1, 1.13, -0.433, -1.319, 0.015, 0.007, 0.204, -0.1, 1.13, 0.433, -1.319,
    -0.015,
];

/// The dual-arm transport stack on the dual-arm model.
pub fn dual_controller(model: &Path, stack: &Path) -> Result<DualController, Box<dyn Error>> {
    let (m, names): (Model<f64, DUAL_DOF, FRAMES>, _) = urdf::load(model)?;
    let c = config::load(stack)?.build::<f64, DUAL_DOF, FRAMES, 12, 16>(
        m,
        &names,
        &stack.display().to_string(),
    )?;
    Ok(c)
}

/// The scenario of a kinematic run.
#[derive(Clone, Debug)]
pub struct Mission {
    /// Control period (s).
    pub dt: f64,
    /// Longest run (s).
    pub duration: f64,
    /// Vision updates per second.
    pub vision_rate: f64,
    /// Standard deviation of the vision's position noise (m).
    pub vision_position_noise: f64,
    /// Standard deviation of the vision's orientation noise (rad, per axis).
    pub vision_angle_noise: f64,
    /// Seed of the noise.
    pub seed: u64,
    /// The black box on the sea floor (world, z up).
    pub object: Isometry3<f64>,
    /// The vehicle's initial pose.
    pub vehicle: Isometry3<f64>,
    /// The arm's initial joint positions.
    pub q: Vec<f64>,
    /// The grasp pose of the end-effector in the object's frame.
    pub grasp: Isometry3<f64>,
}

impl Default for Mission {
    /// The paper's first trial: start about 3 m from the box and above it, then approach and
    /// reach the grasp pose.
    fn default() -> Self {
        let object = Isometry3::from_parts(
            Translation3::new(0.0, 0.0, 0.15),
            UnitQuaternion::from_euler_angles(0.0, 0.0, 0.5),
        );
        let start = Vector3::<f64>::new(-2.6, 1.5, 3.0);
        let yaw = (-start.y).atan2(-start.x);
        Self {
            dt: 0.01,
            duration: 60.0,
            vision_rate: 2.0,
            vision_position_noise: 0.005,
            vision_angle_noise: 0.005,
            seed: 0,
            object,
            vehicle: Isometry3::from_parts(
                Translation3::from(start),
                UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
            ),
            q: vec![0.0, 0.5, 0.0, 1.2, 0.0, -0.6, 0.0],
            grasp: Isometry3::from_parts(
                Translation3::new(0.0, 0.0, 0.25),
                UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0),
            ),
        }
    }
}

/// One control step of a run.
#[derive(Clone, Debug)]
pub struct Sample {
    /// Time (s).
    pub time: f64,
    /// Joint positions.
    pub q: [f64; DOF - 6],
    /// The vehicle's pose.
    pub vehicle: Isometry3<f64>,
    /// The velocity reference.
    pub y: [f64; DOF],
    /// Activation of each task.
    pub activations: Vec<f64>,
    /// Each task's variable (σ, or the norm of its error).
    pub values: Vec<f64>,
    /// Manipulability of the arm.
    pub manipulability: f64,
    /// End-effector position error to the true grasp pose (m).
    pub position_error: f64,
    /// End-effector orientation error to the true grasp pose (rad).
    pub angle_error: f64,
    /// A vision update arrived at this step.
    pub vision_update: bool,
}

/// A whole run.
#[derive(Clone, Debug)]
pub struct Run {
    /// Task names, `level name: type`.
    pub tasks: Vec<String>,
    /// Every step.
    pub samples: Vec<Sample>,
    /// Joint limits (lower, upper).
    pub limits: Vec<(f64, f64)>,
    /// The first time the end-effector stayed within 1 cm and 2° of the grasp pose for a
    /// second, if it did.
    pub grasped_at: Option<f64>,
}

fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let u: f64 = rng.random_range(f64::EPSILON..1.0);
    let v: f64 = rng.random_range(0.0..1.0);
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

/// Loads the model and the stack.
pub fn controller(
    model: &Path,
    stack: &Path,
) -> Result<(TridentController, Vec<String>), Box<dyn Error>> {
    let (m, names): (Model<f64, DOF, FRAMES>, _) = urdf::load(model)?;
    let cfg = config::load(stack)?;
    let c = cfg.build::<f64, DOF, FRAMES, 12, 16>(m, &names, &stack.display().to_string())?;
    let tasks = cfg
        .levels
        .iter()
        .flat_map(|l| {
            l.tasks
                .iter()
                .map(move |t| format!("{}: {}", l.name.clone().unwrap_or_default(), t.kind()))
        })
        .collect();
    Ok((c, tasks))
}

/// Runs the mission with the model and stack files, stopping one second after the grasp.
pub fn run(model: &Path, stack: &Path, mission: &Mission) -> Result<Run, Box<dyn Error>> {
    let (mut c, tasks) = controller(model, stack)?;
    let (_, names) = urdf::load::<f64, DOF, FRAMES>(model)?;
    let ee = names
        .frame("end_effector")
        .ok_or("the model has no end_effector link")?;
    if mission.q.len() != DOF - 6 {
        return Err(format!(
            "the mission gives {} joint positions, the model has {}",
            mission.q.len(),
            DOF - 6
        )
        .into());
    }
    let limits = (0..DOF - 6)
        .map(|j| {
            c.model()
                .limits(j)
                .map_or((f64::NEG_INFINITY, f64::INFINITY), |l| (l.lower, l.upper))
        })
        .collect();
    let mut rng = ChaCha8Rng::seed_from_u64(mission.seed);
    let mut q = mission.q.clone();
    let mut vehicle = mission.vehicle;
    let mut seen = mission.object;
    let steps = (mission.duration / mission.dt).round() as usize;
    let vision_every = (1.0 / (mission.vision_rate * mission.dt)).round().max(1.0) as usize;
    let goal = Goal::Object(mission.grasp).resolve(&mission.object);
    let mut samples = Vec::with_capacity(steps);
    let mut grasped_at = None;
    let mut within_since: Option<f64> = None;
    for k in 0..steps {
        let time = k as f64 * mission.dt;
        let vision_update = k % vision_every == 0;
        if vision_update {
            let dp = Vector3::from_fn(|_, _| normal(&mut rng) * mission.vision_position_noise);
            let dr = Vector3::from_fn(|_, _| normal(&mut rng) * mission.vision_angle_noise);
            seen = Isometry3::from_parts(
                Translation3::from(mission.object.translation.vector + dp),
                UnitQuaternion::from_scaled_axis(dr) * mission.object.rotation,
            );
        }
        let out = *c.step(&Input {
            q: &q,
            vehicle,
            object: seen,
            vehicle_velocity: None,
            time,
        })?;
        let kin = c.kinematics();
        let p = kin.pose(ee);
        let position_error = (goal.translation.vector - p.translation.vector).norm();
        let angle_error = (goal.rotation * p.rotation.inverse()).angle();
        let manipulability = kin
            .manipulability(c.model(), ee, ManipulabilityRows::Full)?
            .value;
        let mut sample = Sample {
            time,
            q: [0.0; DOF - 6],
            vehicle,
            y: [0.0; DOF],
            activations: (0..c.task_count())
                .map(|i| c.task_state(i).map_or(0.0, |s| s.activation))
                .collect(),
            values: (0..c.task_count())
                .map(|i| c.task_state(i).map_or(0.0, |s| s.value))
                .collect(),
            manipulability,
            position_error,
            angle_error,
            vision_update,
        };
        sample.q.copy_from_slice(&q);
        sample.y.copy_from_slice(out.y.as_slice());
        samples.push(sample);
        if position_error < 0.01 && angle_error < 2f64.to_radians() {
            let since = *within_since.get_or_insert(time);
            if time - since >= 1.0 && grasped_at.is_none() {
                grasped_at = Some(since);
                break;
            }
        } else {
            within_since = None;
        }
        // integrate y: joints, then the vehicle's body twist
        for j in 0..DOF - 6 {
            q[j] += out.y[j] * mission.dt;
        }
        let v = Vector6::from_fn(|i, _| out.y[DOF - 6 + i]);
        let lin = Vector3::new(v[0], v[1], v[2]);
        let ang = Vector3::new(v[3], v[4], v[5]);
        vehicle.translation.vector += vehicle.rotation * (lin * mission.dt);
        vehicle.rotation *= UnitQuaternion::from_scaled_axis(ang * mission.dt);
    }
    Ok(Run {
        tasks,
        samples,
        limits,
        grasped_at,
    })
}
