//! The vehicle's velocity controller: `τ = D(ν_ref) ν_ref + M (ω e + ω²/4 ∫e)`, `e = ν_ref − ν`,
//! body frame, about the vehicle's origin. The feedforward is the hydrodynamic model's drag
//! at the reference (the current unknown to it); `M` is the inertia the thrusters move (the
//! vehicle's with its added mass, and the arm's as carried).

use nalgebra::Vector6;
use serde::Deserialize;

use crate::error::{SimError, ensure};
use crate::water::Hydrodynamics;

/// Gains of the vehicle's velocity loop.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VehicleGains {
    /// Controller updates per second.
    pub rate: f64,
    /// Bandwidth of the linear velocity loops (rad/s).
    pub linear_bandwidth: f64,
    /// Bandwidth of the angular velocity loops (rad/s).
    pub angular_bandwidth: f64,
}

impl Default for VehicleGains {
    /// 100 Hz; 1 rad/s on the linear axes, 2 rad/s on the angular ones (below the
    /// thrusters' 5 rad/s lag; the attitude must reject the arm's reaction torques).
    fn default() -> Self {
        Self {
            rate: 100.0,
            linear_bandwidth: 1.0,
            angular_bandwidth: 2.0,
        }
    }
}

impl VehicleGains {
    pub(crate) fn check(&self) -> Result<(), SimError> {
        for (v, name) in [
            (self.rate, "rate"),
            (self.linear_bandwidth, "linear_bandwidth"),
            (self.angular_bandwidth, "angular_bandwidth"),
        ] {
            ensure(
                v.is_finite() && v > 0.0,
                format!("dcl.vehicle.{name}"),
                "must be finite and > 0",
            )?;
        }
        Ok(())
    }
}

/// The controller's state.
#[derive(Clone, Debug)]
pub struct VehicleController {
    gains: VehicleGains,
    inertia: Vector6<f64>,
    model: Hydrodynamics,
    integral: Vector6<f64>,
}

impl VehicleController {
    /// A controller for a vehicle of per-axis inertia `inertia` (kg, kg m²: rigid body, added
    /// mass and carried arm) and drag model `model`.
    pub fn new(
        gains: VehicleGains,
        inertia: Vector6<f64>,
        model: Hydrodynamics,
    ) -> Result<Self, SimError> {
        gains.check()?;
        ensure(
            inertia.iter().all(|v| v.is_finite() && *v > 0.0),
            "dcl.vehicle inertia",
            "must be finite and > 0 on every axis",
        )?;
        Ok(Self {
            gains,
            inertia,
            model,
            integral: Vector6::zeros(),
        })
    }

    /// Its gains.
    pub fn gains(&self) -> &VehicleGains {
        &self.gains
    }

    /// The wrench (vehicle frame) for reference `reference` and measured `measured` body
    /// velocities, `dt` after the last update. `saturated`: whether the last wrench had to be
    /// scaled down by the thrusters (the integral then holds).
    pub fn update(
        &mut self,
        reference: &Vector6<f64>,
        measured: &Vector6<f64>,
        dt: f64,
        saturated: bool,
    ) -> Vector6<f64> {
        let e = reference - measured;
        if !saturated {
            self.integral += e * dt;
        }
        let feedforward = -self.model.drag(reference);
        Vector6::from_fn(|i, _| {
            let w = if i < 3 {
                self.gains.linear_bandwidth
            } else {
                self.gains.angular_bandwidth
            };
            feedforward[i] + self.inertia[i] * (w * e[i] + w * w / 4.0 * self.integral[i])
        })
    }

    /// Starts the integral action at the state where, at rest, it gives `wrench` (vehicle
    /// frame: a load already held when the run begins).
    pub fn preload(&mut self, wrench: &Vector6<f64>) {
        for i in 0..6 {
            let w = if i < 3 {
                self.gains.linear_bandwidth
            } else {
                self.gains.angular_bandwidth
            };
            self.integral[i] = wrench[i] / (self.inertia[i] * w * w / 4.0);
        }
    }

    /// Forgets the integral.
    pub fn reset(&mut self) {
        self.integral = Vector6::zeros();
    }
}
