//! The native module `tpik._tpik` behind the Python package `tpik`.
//!
//! Sizes are type parameters in the core; Python gives them at run time, so every class
//! dispatches to the core's instantiation for its size (`dispatch.rs`).

mod arrays;
mod campaign;
mod controller;
mod coop;
mod dispatch;
mod errors;
mod hierarchy;
mod robot;
mod sim;
mod tasks;

use pyo3::prelude::*;

/// Task-priority control for floating manipulators (the native part of `tpik`).
#[pymodule]
fn _tpik(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<hierarchy::Hierarchy>()?;
    m.add_class::<hierarchy::LevelReport>()?;
    m.add_class::<robot::Robot>()?;
    m.add_class::<tasks::Task>()?;
    m.add_class::<controller::Controller>()?;
    m.add_class::<controller::TaskState>()?;
    sim::register(m)?;
    coop::register(m)?;
    m.add("MAX_DOF", dispatch::MAX_DOF)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
