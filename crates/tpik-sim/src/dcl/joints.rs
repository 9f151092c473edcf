//! The joints' velocity controllers: `τᵢ = Iᵢ (ω eᵢ + ω²/4 ∫eᵢ)`, `eᵢ = q̇ᵢ,ref − q̇ᵢ`, clamped
//! to the actuator's effort; `Iᵢ` is the inertia joint `i` moves about its axis (its subtree,
//! with added mass) in the configuration the controller was built in.

use serde::Deserialize;

use crate::error::{SimError, ensure};

/// Gains of the joint velocity loops.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct JointGains {
    /// Controller updates per second.
    pub rate: f64,
    /// Bandwidth (rad/s).
    pub bandwidth: f64,
}

impl Default for JointGains {
    /// 500 Hz, 10 rad/s: fast against the kinematic layer's 100 Hz, gentle enough that the
    /// arm's reaction torques at the vision's 2 Hz steps do not shake the vehicle.
    fn default() -> Self {
        Self {
            rate: 500.0,
            bandwidth: 10.0,
        }
    }
}

impl JointGains {
    pub(crate) fn check(&self) -> Result<(), SimError> {
        ensure(
            self.rate.is_finite() && self.rate > 0.0,
            "dcl.joints.rate",
            "must be finite and > 0",
        )?;
        ensure(
            self.bandwidth.is_finite() && self.bandwidth > 0.0 && self.bandwidth < self.rate / 4.0,
            "dcl.joints.bandwidth",
            "must be finite, > 0 and below a quarter of the rate",
        )
    }
}

/// The controllers' state.
#[derive(Clone, Debug)]
pub struct JointController {
    gains: JointGains,
    inertia: Vec<f64>,
    effort: Vec<f64>,
    integral: Vec<f64>,
    torque: Vec<f64>,
}

impl JointController {
    /// Controllers for joints of inertia `inertia` about their axes and limits `effort`.
    pub fn new(gains: JointGains, inertia: Vec<f64>, effort: Vec<f64>) -> Result<Self, SimError> {
        gains.check()?;
        ensure(
            inertia.len() == effort.len(),
            "dcl.joints",
            "one inertia and one effort per joint",
        )?;
        for (i, (m, e)) in inertia.iter().zip(&effort).enumerate() {
            ensure(
                m.is_finite() && *m > 0.0,
                format!("dcl.joints inertia of joint {i}"),
                "must be finite and > 0",
            )?;
            ensure(
                *e > 0.0,
                format!("dcl.joints effort of joint {i}"),
                "must be > 0",
            )?;
        }
        let n = inertia.len();
        Ok(Self {
            gains,
            inertia,
            effort,
            integral: vec![0.0; n],
            torque: vec![0.0; n],
        })
    }

    /// Its gains.
    pub fn gains(&self) -> &JointGains {
        &self.gains
    }

    /// The torques for references `reference` and measured `measured` joint velocities,
    /// `dt` after the last update.
    pub fn update(&mut self, reference: &[f64], measured: &[f64], dt: f64) -> &[f64] {
        let w = self.gains.bandwidth;
        for i in 0..self.torque.len() {
            let e = reference[i] - measured[i];
            let held = self.torque[i].abs() >= self.effort[i] && self.integral[i] * e > 0.0;
            if !held {
                self.integral[i] += e * dt;
            }
            let t = self.inertia[i] * (w * e + w * w / 4.0 * self.integral[i]);
            self.torque[i] = t.clamp(-self.effort[i], self.effort[i]);
        }
        &self.torque
    }

    /// Starts the integral action at the state where it gives `torques` (a load already held
    /// when the run begins), each within its joint's effort.
    pub fn preload(&mut self, torques: &[f64]) {
        let w = self.gains.bandwidth;
        for (i, t) in torques.iter().enumerate().take(self.integral.len()) {
            let t = t.clamp(-self.effort[i], self.effort[i]);
            self.integral[i] = t / (self.inertia[i] * w * w / 4.0);
            self.torque[i] = t;
        }
    }

    /// The inertias the gains are scaled by.
    pub fn inertia(&self) -> &[f64] {
        &self.inertia
    }
}
