//! The book's Rust example (docs/src/rust.md): one hierarchy solved with fixed sizes.
//! `cargo run --release --example solver`.
use nalgebra::{SMatrix, SVector};
use tpik::core::{Params, Solver};

fn main() -> Result<(), tpik::core::Error> {
    // iCAT with the bell height λ, its threshold and the control-direction weight η
    let mut solver = Solver::<f64, 13>::new(Params::icat(1e-3, 1e-4, 1.0)?);
    let j_limits = SMatrix::<f64, 7, 13>::identity(); // the arm's joint rates: 7 rows of y
    let a_limits = SVector::<f64, 7>::repeat(0.5); // each row's activation, in [0, 1]
    let xdot_limits = SVector::<f64, 7>::repeat(-0.1); // each row's reference rate
    let j_pose = SMatrix::<f64, 6, 13>::from_fn(|r, c| ((13 * r + c) as f64).sin());
    let xdot_pose = SVector::<f64, 6>::new(0.1, 0.0, -0.1, 0.0, 0.0, 0.05);
    let weights = SVector::<f64, 13>::from_fn(|i, _| if i < 7 { 0.0 } else { 1.0 });
    solver.reset();
    solver.level(&j_limits, &a_limits, &xdot_limits)?; // row counts are type parameters
    solver.equality(&j_pose, &xdot_pose, 1.0)?; // activation 1 (or a transition ramp)
    solver.least_priority(&weights)?; // min ‖diag(w) y‖², eq. (24): the vehicle's only
    let y = solver.finish()?; // SVector<f64, 13>
    for report in solver.reports() {
        println!("{report:?}"); // activations, requested/achieved rates, regularization
    }
    println!("y = {:.3?}", y.as_slice());
    Ok(())
}
