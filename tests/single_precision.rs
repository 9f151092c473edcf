//! The core is generic over the scalar: in f32 it agrees with f64 to single precision on
//! well-conditioned hierarchies, in both forms.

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

#[test]
fn f32_agrees_with_f64() {
    let lp = vec![1.0; 9];
    for seed in 0..200 {
        let mut r = rng(20_000 + seed);
        let levels = random_levels(&mut r, 9, &[3, 2, 3], true);
        for (p32, p64) in [
            (
                Params::<f32>::icat(1e-2, 1e-3, 1.0).unwrap(),
                Params::<f64>::icat(1e-2, 1e-3, 1.0).unwrap(),
            ),
            (
                Params::<f32>::paper(1e-2, 1e-3).unwrap(),
                Params::<f64>::paper(1e-2, 1e-3).unwrap(),
            ),
        ] {
            let want = tpik_solve(
                &mut Solver::<f64, 9>::new(p64),
                &levels,
                &[false; 3],
                Some(&lp),
            )
            .unwrap();
            let got = solve_f32(p32, &levels, &lp);
            let err = rel_err(&got, &want);
            assert!(err < 1e-3, "seed {seed} {:?}: {err:e}", p64.algorithm());
        }
    }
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
        assert!(rel_err(&got, &want) < 1e-3, "{got:?} vs {want:?}");
    }
}
