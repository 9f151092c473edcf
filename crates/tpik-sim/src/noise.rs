//! Seeded random numbers for the water and the sensors.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A seeded Gaussian source (Box-Muller over ChaCha8).
#[derive(Clone, Debug)]
pub struct Noise {
    rng: ChaCha8Rng,
}

impl Noise {
    /// A source for `seed` and `stream` (each user of the seed takes its own stream, so
    /// adding a sensor does not change the current's realization).
    pub fn new(seed: u64, stream: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(stream);
        Self { rng }
    }

    /// A standard normal sample.
    pub fn normal(&mut self) -> f64 {
        let u: f64 = self.rng.random_range(f64::EPSILON..1.0);
        let v: f64 = self.rng.random_range(0.0..1.0);
        (-2.0 * u.ln()).sqrt() * (core::f64::consts::TAU * v).cos()
    }

    /// A normal sample of standard deviation `sigma`.
    pub fn gaussian(&mut self, sigma: f64) -> f64 {
        if sigma == 0.0 {
            0.0
        } else {
            sigma * self.normal()
        }
    }

    /// A vector of independent normal samples of standard deviation `sigma`.
    pub fn vector3(&mut self, sigma: f64) -> nalgebra::Vector3<f64> {
        nalgebra::Vector3::new(
            self.gaussian(sigma),
            self.gaussian(sigma),
            self.gaussian(sigma),
        )
    }
}
