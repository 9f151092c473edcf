//! tpik-sim: the simulator of the floating manipulator in water and its dynamic control layer.
//!
//! Reserved for the simulator issue; it currently only re-exports the core so the workspace
//! layout is the one the project keeps.

pub use tpik_core as core;
