//! The water: its density, gravity, the ocean current, and the hydrodynamic forces on every
//! body (Fossen's model applied per body, [`hydrodynamics`]).

pub mod current;
pub mod hydrodynamics;

pub use current::Current;
pub use hydrodynamics::{Buoyancy, HydroFile, Hydrodynamics};

/// Sea water and gravity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Water {
    /// Density (kg/m³).
    pub density: f64,
    /// Gravity (m/s², along −z of the world, ENU).
    pub gravity: f64,
}

impl Default for Water {
    /// Sea water at 1025 kg/m³, g = 9.81 m/s².
    fn default() -> Self {
        Self {
            density: 1025.0,
            gravity: 9.81,
        }
    }
}
