//! The dynamic control layer (the paper's DCL, section 3.5): it makes the vehicle and the
//! joints track the kinematic layer's velocity reference `y`, each at its own rate.
//!
//! - [`vehicle`]: the vehicle's body-velocity controller (hydrodynamic feedforward + PI) to a
//!   wrench, allocated to the thrusters;
//! - [`joints`]: one velocity PI per joint to a torque, within the actuator's effort.
//!
//! Both are PI loops of bandwidth `ω` scaled by the inertia they move, `u = M (ω e + ω²/4 ∫e)`,
//! with conditional integration (the integral stops while the output saturates).

pub mod joints;
pub mod vehicle;

pub use joints::{JointController, JointGains};
pub use vehicle::{VehicleController, VehicleGains};
