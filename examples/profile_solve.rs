//! Runs one solve of the demo hierarchy in a loop, for profilers:
//! `cargo run --release --example profile_solve -- [icat|paper] [approach|transitional] [N]`.
use std::hint::black_box;
use tpik::core::{Params, Solver};
use tpik::demo::{DOF, Demo};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let params = match args.get(1).map(String::as_str) {
        Some("paper") => Params::paper(1e-3, 1e-4).unwrap(),
        _ => Params::icat(1e-3, 1e-4, 1.0).unwrap(),
    };
    let demo = match args.get(2).map(String::as_str) {
        Some("transitional") => Demo::<f64>::transitional(),
        _ => Demo::<f64>::new(),
    };
    let n: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(200_000);
    let mut s = Solver::<f64, DOF>::new(params);
    let mut acc = 0.0;
    for _ in 0..n {
        acc += black_box(demo.solve(&mut s).unwrap())[0];
    }
    println!("{acc}");
}
