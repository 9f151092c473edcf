//! Criterion benchmarks of one solve of the authors' shape of hierarchy (13 DOF, levels of
//! 7, 1, 2 and 6 rows plus the least-priority level; see `tpik::demo`):
//! (a) iCAT, (b) the paper's form on the same rows, each mid-approach and with every
//! activation in its transition band (every regularization active: the slowest path).

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use tpik::core::{Params, Solver};
use tpik::demo::{DOF, Demo};

fn solve(c: &mut Criterion) {
    let mut g = c.benchmark_group("solve_13dof_7-1-2-6");
    for (name, params) in [
        ("icat", Params::icat(1e-3, 1e-4, 1.0).unwrap()),
        ("paper", Params::paper(1e-3, 1e-4).unwrap()),
    ] {
        for (case, demo) in [
            ("approach", Demo::<f64>::new()),
            ("transitional", Demo::<f64>::transitional()),
        ] {
            let mut s = Solver::<f64, DOF>::new(params);
            g.bench_function(format!("{name}/{case}"), |b| {
                b.iter(|| black_box(demo.solve(&mut s).unwrap()))
            });
        }
    }
    let mut s = Solver::<f32, DOF>::new(Params::icat(1e-3, 1e-4, 1.0).unwrap());
    let demo = Demo::<f32>::new();
    g.bench_function("icat-f32/approach", |b| {
        b.iter(|| black_box(demo.solve(&mut s).unwrap()))
    });
    g.finish();
}

criterion_group!(benches, solve);
criterion_main!(benches);
