//! The ocean current: a constant mean plus a slow random variation (a first-order
//! Gauss-Markov process per axis), uniform in space.

use nalgebra::Vector3;

use crate::noise::Noise;

/// A current in the world frame (m/s).
#[derive(Clone, Debug)]
pub struct Current {
    mean: Vector3<f64>,
    sigma: f64,
    time_constant: f64,
    variation: Vector3<f64>,
    noise: Noise,
}

impl Current {
    /// A current of mean `mean` (world, m/s) whose variation about it has the stationary
    /// standard deviation `sigma` (m/s, per axis) and correlation time `time_constant` (s).
    /// The variation starts from its stationary distribution.
    pub fn new(mean: Vector3<f64>, sigma: f64, time_constant: f64, mut noise: Noise) -> Self {
        let variation = noise.vector3(sigma);
        Self {
            mean,
            sigma,
            time_constant,
            variation,
            noise,
        }
    }

    /// No current.
    pub fn still() -> Self {
        Self::new(Vector3::zeros(), 0.0, 1.0, Noise::new(0, 0))
    }

    /// The water velocity now (world, m/s).
    pub fn velocity(&self) -> Vector3<f64> {
        self.mean + self.variation
    }

    /// Its mean.
    pub fn mean(&self) -> Vector3<f64> {
        self.mean
    }

    /// Advances the variation by `dt` (exact discretization of dv = −v/T dt + σ√(2/T) dW).
    pub fn step(&mut self, dt: f64) {
        if self.sigma == 0.0 {
            return;
        }
        let a = (-dt / self.time_constant).exp();
        let s = self.sigma * (1.0 - a * a).sqrt();
        self.variation = self.variation * a + self.noise.vector3(s);
    }
}
