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

#[cfg(test)]
mod tests {
    use super::*;

    /// The process by its definition, written out here, on the same draws (a second
    /// generator with the same seed): the mean plus the variation, the variation decaying
    /// by `a` and driven by the new draw. Its law alone (tests/current.rs) cannot tell a
    /// variation of the other sign, nor a draw subtracted, from the right one.
    #[test]
    fn the_current_is_its_mean_plus_a_gauss_markov_variation_on_its_draws() {
        let (mean, sigma, tau, dt) = (Vector3::new(0.2, -0.1, 0.05), 0.03, 40.0, 0.01);
        let mut current = Current::new(mean, sigma, tau, Noise::new(7, 3));
        let mut draws = Noise::new(7, 3);
        let mut v = draws.vector3(sigma);
        let a = (-dt / tau).exp();
        let s = sigma * (1.0 - a * a).sqrt();
        for _ in 0..1000 {
            assert_eq!(current.velocity(), mean + v);
            current.step(dt);
            v = a * v + draws.vector3(s);
        }
        // the variation is not negligible beside the mean (the check above sees its sign)
        assert!(v.norm() > 1e-3, "{v}");
    }
}
