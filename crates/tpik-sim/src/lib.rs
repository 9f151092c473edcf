//! tpik-sim: the floating manipulator in water, and the dynamic control layer that tracks the
//! kinematic controller's velocity reference.
//!
//! - [`multibody`]: the vehicle and its arm(s) as one rapier multibody, from the URDF;
//! - [`water`]: density, current, and the hydrodynamics of every body (drag, buoyancy,
//!   added mass);
//! - [`plant`]: the physical system, one step of every force and of rapier;
//! - [`thrusters`]: the vehicle's thrusters, their allocation, saturation and lag;
//! - [`cooperative`]: two I-AUVs carrying one object over a slow, lossy acoustic link;
//! - [`log`]: MCAP logs with Foxglove's schemas;
//! - [`bridge`]: a controller over a bus (the ROS 2 robot of `tpik --ros2`), fed the
//!   sensors' readings as they update;
//! - [`campaign`]: many runs (seeds × swept fields) on every core, one row each;
//! - `remote` (feature `hil`): hardware in the loop, the controller in a `tpik-rt` process.

#![warn(missing_docs)]

pub use tpik_core as core;

pub mod bridge;
pub mod campaign;
pub mod convert;
pub mod cooperative;
pub mod dcl;
pub mod error;
pub mod log;
pub mod multibody;
pub mod noise;
pub mod plant;
mod record;
#[cfg(feature = "hil")]
pub mod remote;
pub mod run;
pub mod scenario;
pub mod sensors;
pub mod simulation;
pub mod thrusters;
pub mod water;

pub use error::SimError;
pub use run::{Run, Sample, Summary};
pub use scenario::Scenario;
pub use simulation::{KclInput, Simulation};
