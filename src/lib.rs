//! # tpik
//!
//! Task-priority control for floating manipulators: the facade over the project's crates.
//!
//! - [`core`] (`tpik-core`): the allocation-free, `no_std` task-priority engine.
#![warn(missing_docs)]

pub use tpik_core as core;
