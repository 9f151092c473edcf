//! # tpik-core
//!
//! The kinematic control layer of tpik: task-priority inverse kinematics with smooth
//! inequality objectives, as in Simetti, Casalino et al. (2014), "Underwater floating
//! manipulation for robotic interventions", and its generalization iCAT.
//!
//! `no_std`, no heap, fixed-size nalgebra, generic over `f32`/`f64`.
//!
//! - [`activation`]: the bells and inequality windows of section 3.3, the reference rate of
//!   eq. (10);
//! - [`regularization`] and [`pinv`]: the regularized pseudo-inverses (eqs. 15-17 and iCAT's);
//! - [`hierarchy`]: the priority recursion, in the paper's form or iCAT's, with saturation
//!   and per-level diagnostics;
//! - [`transition`]: action transitions (time ramps on levels entering or leaving an action);
//! - [`model`]: the vehicle-manipulator kinematic model (frames, Jacobians, manipulability);
//! - [`tasks`]: the task library (section 3.1 and generic objectives);
//! - [`controller`]: the kinematic control layer: a stack of tasks solved from the state.
//! - [`coop`]: two agents carrying one object over a slow, lossy link (the paper's next step).
//! - `dynamic` (feature `config`): robots and controllers whose size is chosen at run time.
#![no_std]
#![warn(missing_docs)]

pub mod activation;
#[cfg(feature = "config")]
pub mod config;
pub mod controller;
pub mod coop;
#[cfg(feature = "config")]
pub mod dynamic;
pub mod error;
pub mod hierarchy;
pub(crate) mod linalg;
pub mod model;
pub mod pinv;
pub mod regularization;
pub mod scalar;
pub mod tasks;
pub mod transition;

pub use activation::{Bell, Inequality};
pub use controller::{Controller, Input as ControlInput, Output as ControlOutput};
pub use error::{Error, Input, Result};
pub use hierarchy::{Algorithm, LevelKind, LevelReport, LevelRows, Params, Solver};
pub use regularization::Regularization;
pub use scalar::Real;
pub use transition::Actions;
