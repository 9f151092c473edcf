use std::hint::black_box;
use std::time::Instant;
use tpik::core::{Params, Solver};
use tpik::demo::{DOF, Demo};
fn main() {
    let d = Demo::<f64>::new();
    let mut s = Solver::<f64, DOF>::new(Params::icat(1e-3, 1e-4, 1.0).unwrap());
    let n = 100_000;
    let mut t = [0u128; 6];
    for _ in 0..n {
        let t0 = Instant::now();
        s.reset();
        let t1 = Instant::now();
        let (j, a, x) = &d.joint_limits;
        black_box(s.level(j, a, x).unwrap());
        let t2 = Instant::now();
        let (j, a, x) = &d.manipulability;
        black_box(s.level(j, a, x).unwrap());
        let t3 = Instant::now();
        let (j, a, x) = &d.camera;
        black_box(s.level(j, a, x).unwrap());
        let t4 = Instant::now();
        let (j, a, x) = &d.pose;
        black_box(s.equality(j, x, a[0]).unwrap());
        let t5 = Instant::now();
        black_box(s.least_priority(&d.least_priority).unwrap());
        let t6 = Instant::now();
        for (k, (a, b)) in [(t0, t1), (t1, t2), (t2, t3), (t3, t4), (t4, t5), (t5, t6)]
            .iter()
            .enumerate()
        {
            t[k] += (*b - *a).as_nanos();
        }
    }
    for (k, name) in ["reset", "JL(7)", "manip(1)", "camera(2)", "pose(6)", "LP"]
        .iter()
        .enumerate()
    {
        println!("{name}: {} ns", t[k] / n as u128);
    }
}
