//! Prints y of the demo hierarchy (both cases, iCAT with λ = 1e-3, threshold = 1e-4, η = 1)
//! to 10 significant digits, for comparison with other implementations.
use tpik::core::{Params, Solver};
use tpik::demo::{DOF, Demo};

fn main() {
    for (name, demo) in [
        ("approach", Demo::<f64>::new()),
        ("transitional", Demo::<f64>::transitional()),
    ] {
        let mut s = Solver::<f64, DOF>::new(Params::icat(1e-3, 1e-4, 1.0).unwrap());
        let y = demo.solve(&mut s).unwrap();
        let v: Vec<String> = y.iter().map(|v| format!("{v:.10}")).collect();
        println!("{name}: [{}]", v.join(", "));
    }
}
