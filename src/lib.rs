//! # tpik
//!
//! Task-priority control for floating manipulators: the facade over the project's crates.
//!
//! - [`core`] (`tpik-core`): the allocation-free, `no_std` task-priority engine;
//! - [`demo`]: a representative hierarchy of the authors' shape (benchmarks, tests);
//! - [`kinematic`]: the kinematic TRIDENT grasp (the main job until the simulator).
#![warn(missing_docs)]

pub use tpik_core as core;

pub mod demo;
pub mod kinematic;
