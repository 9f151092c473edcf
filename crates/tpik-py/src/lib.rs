//! tpik-py: the Python package `tpik` (pyo3 + maturin).
//!
//! Reserved for the Python issue; it currently only re-exports the core so the workspace
//! layout is the one the project keeps.

pub use tpik_core as core;
