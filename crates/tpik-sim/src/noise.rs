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

    /// A uniform sample in `[0, 1)`.
    pub fn uniform(&mut self) -> f64 {
        self.rng.random_range(0.0..1.0)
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

/// Three independent first-order Gauss-Markov (Ornstein-Uhlenbeck) processes, one per axis:
/// `dx = −x/τ dt + σ √(2/τ) dW`, of stationary standard deviation `σ` and autocorrelation
/// `e^(−|lag|/τ)`. Stepped by its exact discretization, so any step length gives the same
/// statistics; it starts from its stationary distribution.
#[derive(Clone, Debug, PartialEq)]
pub struct GaussMarkov {
    sigma: nalgebra::Vector3<f64>,
    time_constant: nalgebra::Vector3<f64>,
    value: nalgebra::Vector3<f64>,
}

impl GaussMarkov {
    /// Per axis: stationary standard deviation `sigma` and correlation time `time_constant`
    /// (> 0); its first value is drawn from `noise`.
    pub fn new(sigma: [f64; 3], time_constant: [f64; 3], noise: &mut Noise) -> Self {
        let sigma = nalgebra::Vector3::from(sigma);
        let value = sigma.map(|s| noise.gaussian(s));
        Self {
            sigma,
            time_constant: nalgebra::Vector3::from(time_constant),
            value,
        }
    }

    /// Advances it by `dt` (s).
    pub fn step(&mut self, dt: f64, noise: &mut Noise) {
        for i in 0..3 {
            let a = (-dt / self.time_constant[i]).exp();
            let s = self.sigma[i] * (1.0 - a * a).sqrt();
            self.value[i] = a * self.value[i] + noise.gaussian(s);
        }
    }

    /// Its value now.
    pub fn value(&self) -> nalgebra::Vector3<f64> {
        self.value
    }
}
