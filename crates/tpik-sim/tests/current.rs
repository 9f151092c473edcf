//! The ocean current against its configuration: its mean, the stationary standard deviation
//! of its Gauss-Markov variation and its correlation time (autocorrelation e⁻¹ at a lag of
//! one time constant), per axis; the variation starting from its stationary distribution.
//!
//! Seeded and deterministic. Over `T` seconds of a first-order Gauss-Markov process of
//! correlation time `τ`, the mean is known to `σ √(2τ/T)`, the standard deviation to
//! `√(τ/2T)` of itself and the autocorrelation at lag `τ` to `√((1 − 3e⁻²) τ/T)` (Bartlett);
//! tolerances are a few of those, sample sizes such that a value 10 % off fails.

use nalgebra::Vector3;

use tpik_sim::noise::Noise;
use tpik_sim::water::Current;

#[test]
fn the_current_has_its_mean_stationary_deviation_and_correlation_time_per_axis() {
    // T = 40 000 s stepped at 20 ms (2 million steps) for τ = 2 s: the mean to 0.01 σ =
    // 0.3 mm/s, the standard deviation to 0.5 %, the autocorrelation at τ to 0.0054.
    // Tolerances: the mean within 1.2 mm/s (4 standard errors; the smallest component, 20
    // mm/s, 10 % off by 2 mm/s fails), σ within 2.5 % (5 standard errors), e⁻¹ within 0.02
    // (3.7 standard errors; τ 10 % off moves it by 0.035).
    let mean = Vector3::new(0.1, -0.05, 0.02);
    let (sigma, tau, dt) = (0.03, 2.0, 0.02);
    let mut current = Current::new(mean, sigma, tau, Noise::new(7, 1));
    assert_eq!(current.mean(), mean);
    let steps = (40_000.0 / dt) as usize;
    let lag = (tau / dt).round() as usize;
    let mut values = Vec::with_capacity(steps);
    for _ in 0..steps {
        values.push(current.velocity());
        current.step(dt);
    }
    for axis in 0..3 {
        let x: Vec<f64> = values.iter().map(|v| v[axis]).collect();
        let n = x.len() as f64;
        let m = x.iter().sum::<f64>() / n;
        let var = x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / n;
        let lagged = x
            .iter()
            .zip(&x[lag..])
            .map(|(a, b)| (a - m) * (b - m))
            .sum::<f64>()
            / (n - lag as f64);
        let r = lagged / var;
        assert!(
            (m - mean[axis]).abs() < 1.2e-3,
            "axis {axis}: mean {m}, configured {}",
            mean[axis]
        );
        assert!(
            (var.sqrt() / sigma - 1.0).abs() < 0.025,
            "axis {axis}: std {}, configured {sigma}",
            var.sqrt()
        );
        assert!(
            (r - (-1.0f64).exp()).abs() < 0.02,
            "axis {axis}: autocorrelation {r} at τ = {tau} s (e⁻¹ = 0.368)"
        );
    }
}

#[test]
fn the_current_variation_starts_from_its_stationary_distribution() {
    // The first value over 5000 seeds: its standard deviation is σ to 1 % (1/√(2n));
    // within 5 % (a start at the mean, or at a tenth of σ off, fails).
    let sigma = 0.04;
    let n = 5000;
    let sum_sq: f64 = (0..n)
        .map(|seed| {
            let c = Current::new(Vector3::zeros(), sigma, 60.0, Noise::new(seed, 1));
            c.velocity().norm_squared()
        })
        .sum();
    let std = (sum_sq / (3 * n) as f64).sqrt();
    assert!(
        (std / sigma - 1.0).abs() < 0.05,
        "first values' std {std}, σ = {sigma}"
    );
}
