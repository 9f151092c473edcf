//! Runs solves of the demo hierarchy in a loop, for profilers:
//! `cargo run --release --example profile_solve -- [icat|paper] [approach|transitional] [N] [LEVELS]`
//! where LEVELS (0-5, default 5) stops each solve after that many levels, so that a profiler
//! such as `valgrind --tool=callgrind` gives the cost of each level by difference.
use std::hint::black_box;
use tpik::core::{Params, Solver};
use tpik::demo::{DOF, Demo};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let params = match args.get(1).map(String::as_str) {
        Some("paper") => Params::paper(1e-3, 1e-4).unwrap(),
        _ => Params::icat(1e-3, 1e-4, 1.0).unwrap(),
    };
    let d = match args.get(2).map(String::as_str) {
        Some("transitional") => Demo::<f64>::transitional(),
        _ => Demo::<f64>::new(),
    };
    let n: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(200_000);
    let levels: usize = args.get(4).and_then(|s| s.parse().ok()).unwrap_or(5);
    let mut s = Solver::<f64, DOF>::new(params);
    let mut acc = 0.0;
    for _ in 0..n {
        s.reset();
        if levels > 0 {
            let (j, a, x) = &d.joint_limits;
            s.level(j, a, x).unwrap();
        }
        if levels > 1 {
            let (j, a, x) = &d.manipulability;
            s.level(j, a, x).unwrap();
        }
        if levels > 2 {
            let (j, a, x) = &d.camera;
            s.level(j, a, x).unwrap();
        }
        if levels > 3 {
            let (j, a, x) = &d.pose;
            s.equality(j, x, a[0]).unwrap();
        }
        if levels > 4 {
            s.least_priority(&d.least_priority).unwrap();
        }
        acc += black_box(s.finish().unwrap())[0];
    }
    println!("{acc}");
}
