use tpik::core::{Params, Solver};
use tpik::demo::{DOF, Demo};
fn main() {
    for demo in [Demo::<f64>::new(), Demo::<f64>::transitional()] {
        for p in [Params::icat(1e-3, 1e-4, 1.0).unwrap(), Params::paper(1e-3, 1e-4).unwrap()] {
            let mut s = Solver::<f64, DOF>::new(p);
            let y = demo.solve(&mut s).unwrap();
            println!("{:?} y={:.4}", p.algorithm(), y.transpose());
            for r in s.reports() { println!("  {r:?}"); }
        }
    }
}
