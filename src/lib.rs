//! # tpik
//!
//! Task-priority control for floating manipulators: the facade over the project's crates.
//!
//! - [`core`] (`tpik-core`): the allocation-free, `no_std` task-priority engine;
//! - [`sim`] (`tpik-sim`): the simulator of the vehicle and arm in water, with the dynamic
//!   control layer, its scenarios and MCAP logs;
//! - [`plots`]: PNG figures of a simulated run (the paper's Fig. 3-5);
//! - [`demo`]: a representative hierarchy of the authors' shape (benchmarks, tests);
//! - [`kinematic`]: the kinematic TRIDENT grasp (`tpik --kinematic`).
#![warn(missing_docs)]

pub use tpik_core as core;
/// The simulator (`tpik-sim`): scenarios, the closed loop, runs and their logs.
pub use tpik_sim as sim;

pub mod demo;
pub mod kinematic;
pub mod plots;
