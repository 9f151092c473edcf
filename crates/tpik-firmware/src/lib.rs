//! The TRIDENT stack without a file system: the model and controller of
//! `urdf/trident.urdf` + `config/trident.toml`, generated at build time (`build.rs`) as calls
//! to tpik-core's no_std API, and a fixed sequence of states of the kinematic mission.
//!
//! The same code runs on the firmware (`src/main.rs`, thumbv7em-none-eabihf) and on the host
//! (`tests/`), so both step the same controller through the same states in the same order.
#![no_std]
#![warn(missing_docs)]

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector6};
use tpik_core::controller::Input;
use tpik_core::{Real, Result};

/// The TRIDENT I-AUV (7-joint arm + vehicle) with the grasp stack (four levels + least
/// priority): `trident::controller::<f32>()`.
// the generated code carries the files' numbers as written (3.14159265359 is the URDF's)
#[allow(clippy::approx_constant)]
pub mod trident {
    include!(concat!(env!("OUT_DIR"), "/trident.rs"));
}

/// The dual-arm transport stack (`urdf/trident_dual.urdf`, `config/trident_dual.toml`):
/// generated too, so the host tests check the generator on a second stack (the closure).
#[cfg(not(target_os = "none"))]
#[allow(clippy::approx_constant)]
pub mod trident_dual {
    include!(concat!(env!("OUT_DIR"), "/trident_dual.rs"));
}

/// The embedded states of the kinematic mission.
pub mod states {
    include!(concat!(env!("OUT_DIR"), "/states.rs"));
}

/// What the generated code builds with: tpik-core's no_std API and the conversions its
/// loaders apply to the numbers of the files (`T::lit` of the `f64` read, then the same
/// constructors), so that the generated model and controller equal the loaded ones.
pub mod support {
    pub use nalgebra::{Isometry3, SVector, Translation3, UnitQuaternion, Vector3};
    pub use tpik_core::model::{JointKind, Limits, ManipulabilityRows, Model};
    pub use tpik_core::tasks::{
        Altitude, AnyTask, ArmPosture, CameraCentering, Closure, FrameOrientation, FramePosition,
        Goal, HeldObject, HorizontalDistance, JointLimits, ManipulabilityTask, Tilt,
        VehicleHeading,
    };
    pub use tpik_core::{Controller, Params, Real, Result};

    /// A joint's origin as `model::urdf::parse` makes it from `xyz` and `rpy`.
    pub fn origin<T: Real>(xyz: [f64; 3], rpy: [f64; 3]) -> Isometry3<T> {
        Isometry3::from_parts(
            Translation3::new(T::lit(xyz[0]), T::lit(xyz[1]), T::lit(xyz[2])),
            UnitQuaternion::from_euler_angles(T::lit(rpy[0]), T::lit(rpy[1]), T::lit(rpy[2])),
        )
    }

    /// A pose of the stack file (a goal, a closure's relative pose) as `config` makes it.
    pub fn pose<T: Real>(xyz: [f64; 3], rpy: [f64; 3]) -> Isometry3<T> {
        origin(xyz, rpy)
    }

    /// A joint axis as the loader passes it (`add_frame` normalizes it).
    pub fn vector<T: Real>(v: [f64; 3]) -> Vector3<T> {
        Vector3::new(T::lit(v[0]), T::lit(v[1]), T::lit(v[2]))
    }

    /// The limits the loader gives a fixed joint (unused by `add_frame`).
    pub fn free<T: Real>() -> Limits<T> {
        let inf = T::one() / T::zero();
        Limits {
            lower: -inf,
            upper: inf,
            velocity: inf,
        }
    }

    /// An actuated joint's limits (`±inf` where the URDF gives none).
    pub fn limits<T: Real>(lower: f64, upper: f64, velocity: f64) -> Limits<T> {
        Limits {
            lower: T::lit(lower),
            upper: T::lit(upper),
            velocity: T::lit(velocity),
        }
    }

    /// `[least_priority]`: `arm` on the joint rates, `vehicle` on the vehicle's velocities.
    pub fn least_priority<T: Real, const N: usize>(arm: f64, vehicle: f64) -> SVector<T, N> {
        let mut w = SVector::<T, N>::zeros();
        for i in 0..N {
            w[i] = T::lit(if i < N - 6 { arm } else { vehicle });
        }
        w
    }

    /// `[velocity_limits]`: each joint's URDF velocity (if `joints_from_urdf`), the vehicle's
    /// linear and angular bounds, the budget floor.
    pub fn velocity_limits<
        T: Real,
        const N: usize,
        const F: usize,
        const L: usize,
        const R: usize,
        const S: usize,
    >(
        c: &mut Controller<T, N, F, L, R, S>,
        model: &Model<T, N, F>,
        joints_from_urdf: bool,
        linear: f64,
        angular: f64,
        floor: f64,
    ) -> Result<()> {
        let mut upper = SVector::<T, N>::repeat(T::one() / T::zero());
        for j in 0..N - 6 {
            if joints_from_urdf {
                upper[j] = model.limits(j).map_or(upper[j], |l| l.velocity);
            }
        }
        for i in 0..3 {
            upper[N - 6 + i] = T::lit(linear);
            upper[N - 3 + i] = T::lit(angular);
        }
        c.set_bounds(&-upper, &upper, T::lit(floor))
    }
}

/// A pose as embedded: translation, then the unit quaternion `[w, i, j, k]`.
pub type Pose = ([f64; 3], [f64; 4]);

/// One embedded state of the mission (in `f64`, as the host computed it).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct State {
    /// The mission's step (10 ms each).
    pub step: usize,
    /// Time (s).
    pub time: f64,
    /// The arm's joint positions.
    pub q: [f64; trident::N - 6],
    /// The vehicle's pose in the world.
    pub vehicle: Pose,
    /// The object's pose in the world.
    pub object: Pose,
    /// The vehicle's velocity (its frame) at the step before: the measured velocity of the
    /// coordinated pass.
    pub vehicle_velocity: [f64; 6],
}

/// The two passes over the states: the plain step (one solve), then the step with the
/// arm-vehicle coordination (the measured vehicle velocity given: two solves).
pub const PASSES: [Pass; 2] = [Pass::Plain, Pass::Coordinated];

/// A pass over the states.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Pass {
    /// `vehicle_velocity: None`.
    Plain,
    /// `vehicle_velocity: Some(measured)`.
    Coordinated,
}

impl Pass {
    /// Its name in the firmware's output.
    pub const fn name(self) -> &'static str {
        match self {
            Pass::Plain => "plain",
            Pass::Coordinated => "coordinated",
        }
    }
}

/// A state converted to the controller's scalar.
#[derive(Clone, Copy, Debug)]
pub struct Measured<T: Real> {
    q: [T; trident::N - 6],
    vehicle: Isometry3<T>,
    object: Isometry3<T>,
    velocity: Vector6<T>,
    time: T,
}

fn pose<T: Real>(p: &Pose) -> Isometry3<T> {
    let (t, r) = p;
    Isometry3::from_parts(
        Translation3::new(T::lit(t[0]), T::lit(t[1]), T::lit(t[2])),
        UnitQuaternion::new_normalize(Quaternion::new(
            T::lit(r[0]),
            T::lit(r[1]),
            T::lit(r[2]),
            T::lit(r[3]),
        )),
    )
}

impl<T: Real> Measured<T> {
    /// `s` in `T` (quaternions renormalized after rounding).
    pub fn new(s: &State) -> Self {
        Self {
            q: s.q.map(T::lit),
            vehicle: pose(&s.vehicle),
            object: pose(&s.object),
            velocity: Vector6::from_fn(|i, _| T::lit(s.vehicle_velocity[i])),
            time: T::lit(s.time),
        }
    }

    /// The controller's input for `pass`.
    pub fn input(&self, pass: Pass) -> Input<'_, T> {
        Input {
            q: &self.q,
            vehicle: self.vehicle,
            object: self.object,
            vehicle_velocity: (pass == Pass::Coordinated).then_some(self.velocity),
            time: self.time,
        }
    }
}

/// Builds the TRIDENT controller and steps it through every pass and state, in the firmware's
/// order, calling `each(pass, k, y)` (the host's side of the comparison; the firmware runs
/// the same loop with its timer around each step).
pub fn run<T: Real>(
    mut each: impl FnMut(Pass, usize, &nalgebra::SVector<T, { trident::N }>),
) -> Result<()> {
    let mut c = trident::controller::<T>()?;
    for pass in PASSES {
        for (k, s) in states::STATES.iter().enumerate() {
            let m = Measured::<T>::new(s);
            let out = c.step(&m.input(pass))?;
            each(pass, k, &out.y);
        }
    }
    Ok(())
}
