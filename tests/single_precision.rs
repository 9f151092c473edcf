//! The core is generic over the scalar: in f32 it agrees with tests/common's dense f64
//! references (faer, an independent implementation) to single precision on
//! well-conditioned hierarchies, in both forms; the demo hierarchy, which has no
//! reference there, is compared with the core's own f64 solve (a self-comparison).

mod common;

use common::*;
use nalgebra::{SMatrix, SVector};
use tpik::core::{Params, Solver};
use tpik::demo::{DOF, Demo};

fn solve_f32(params: Params<f32>, levels: &[Level], lp: &[f64]) -> Vec<f64> {
    let mut s = Solver::<f32, 9>::new(params);
    s.reset();
    for l in levels {
        macro_rules! go {
            ($k:literal) => {{
                let j = SMatrix::<f32, $k, 9>::from_fn(|r, c| l.j[(r, c)] as f32);
                let a = SVector::<f32, $k>::from_fn(|r, _| l.a[r] as f32);
                let x = SVector::<f32, $k>::from_fn(|r, _| l.x[r] as f32);
                s.level(&j, &a, &x).unwrap();
            }};
        }
        match l.a.len() {
            2 => go!(2),
            3 => go!(3),
            _ => unreachable!(),
        }
    }
    s.least_priority(&SVector::<f32, 9>::from_fn(|i, _| lp[i] as f32))
        .unwrap();
    s.finish().unwrap().iter().map(|v| *v as f64).collect()
}

/// The bound on the f32 solve's relative error: 2⁻²⁴ ≈ 6e-8 per rounding, amplified by the
/// hierarchies' conditioning (random 9-column levels of 2-3 rows: condition numbers up to
/// a few hundred); measured at most 2.8e-6 over these cases.
const F32: f64 = 1e-5;

/// The demo hierarchy's, with activations inside their bells (the regularization's steep
/// part amplifies rounding): measured 4.2e-5.
const F32_DEMO: f64 = 1e-4;

#[test]
fn f32_agrees_with_the_f64_references() {
    let lp = vec![1.0; 9];
    let mut worst = [0.0f64; 2];
    for seed in 0..200 {
        let mut r = rng(20_000 + seed);
        let levels = random_levels(&mut r, 9, &[3, 2, 3], true);
        let icat = icat_solve(&levels, 9, 1e-2, 1e-3, 1.0, Some(&lp));
        let paper = paper_solve(&levels, &[true; 3], 9, 1e-2, 1e-3, Some(&lp));
        for (k, (p32, want)) in [
            (Params::<f32>::icat(1e-2, 1e-3, 1.0).unwrap(), icat),
            (Params::<f32>::paper(1e-2, 1e-3).unwrap(), paper),
        ]
        .into_iter()
        .enumerate()
        {
            let got = solve_f32(p32, &levels, &lp);
            let err = rel_err(&got, &want);
            worst[k] = worst[k].max(err);
            assert!(err < F32, "seed {seed} {:?}: {err:e}", p32.algorithm());
        }
    }
    println!(
        "worst relative error in f32: {:.1e} (iCAT), {:.1e} (paper)",
        worst[0], worst[1]
    );
}

#[test]
fn the_demo_hierarchy_agrees_in_f32() {
    for (p32, p64) in [
        (
            Params::<f32>::icat(1e-3, 1e-4, 1.0).unwrap(),
            Params::<f64>::icat(1e-3, 1e-4, 1.0).unwrap(),
        ),
        (
            Params::<f32>::paper(1e-3, 1e-4).unwrap(),
            Params::<f64>::paper(1e-3, 1e-4).unwrap(),
        ),
    ] {
        let y32 = Demo::<f32>::new()
            .solve(&mut Solver::<f32, DOF>::new(p32))
            .unwrap();
        let y64 = Demo::<f64>::new()
            .solve(&mut Solver::<f64, DOF>::new(p64))
            .unwrap();
        let got: Vec<f64> = y32.iter().map(|v| *v as f64).collect();
        let want: Vec<f64> = y64.iter().copied().collect();
        let err = rel_err(&got, &want);
        println!(
            "demo hierarchy, {:?}: f32 within {err:.1e} of f64",
            p64.algorithm()
        );
        assert!(err < F32_DEMO, "{got:?} vs {want:?}");
    }
}
