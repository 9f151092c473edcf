//! Conformance: the solver reproduces independent dense implementations of iCAT (as the
//! authors' code computes it, REFERENCE §1.2) and of the paper's form, to 1e-9 relative.

mod common;

use common::*;
use tpik::core::{Params, Solver};

const PARAMS: [(f64, f64, f64); 4] = [
    (1e-3, 1e-4, 1.0),
    (1e-4, 1e-2, 10.0),
    (1e-2, 1e-2, 1.0),
    (1e-3, 1e-3, 0.0),
];

/// Relative error against the reference, and how many levels needed the eigen fallback.
fn icat_case<const N: usize>(seed: u64, sizes: &[usize], with_lp: bool) -> (f64, usize) {
    let mut r = rng(seed);
    let (lambda, th, eta) = PARAMS[(seed % 4) as usize];
    let levels = random_levels(&mut r, N, sizes, false);
    let w: Vec<f64> = (0..N).map(|i| if i < N / 2 { 0.1 } else { 1.0 }).collect();
    let lp = with_lp.then_some(&w[..]);
    let want = icat_solve(&levels, N, lambda, th, eta, lp);
    let mut s = Solver::<f64, N>::new(Params::icat(lambda, th, eta).unwrap());
    let got = tpik_solve(&mut s, &levels, &vec![false; levels.len()], lp).unwrap();
    let err = rel_err(&got, &want);
    assert!(
        err < 1e-9,
        "seed {seed}: relative error {err:e}\n got {got:?}\nwant {want:?}"
    );
    (err, s.reports().iter().filter(|r| r.eigen_fallback).count())
}

#[test]
fn icat_matches_the_reference_on_the_authors_shape() {
    let mut worst: f64 = 0.0;
    let mut fallbacks = 0;
    for seed in 0..300 {
        let (err, eig) = icat_case::<13>(seed, &[7, 1, 2, 6], true);
        worst = worst.max(err);
        fallbacks += eig;
    }
    eprintln!(
        "worst relative error over 300 cases: {worst:e}; {fallbacks} of 1500 levels fell back to eigen"
    );
    // both the Cholesky-certified path and the regularized eigen path were exercised
    assert!(fallbacks > 30 && fallbacks < 1470, "{fallbacks}");
}

#[test]
fn icat_matches_the_reference_on_other_shapes() {
    for seed in 0..200 {
        icat_case::<6>(1000 + seed, &[2, 3], seed % 2 == 0);
        icat_case::<4>(2000 + seed, &[1, 1, 1, 1, 1], true);
        icat_case::<7>(3000 + seed, &[4, 4, 3], true);
        icat_case::<9>(4000 + seed, &[12], true);
    }
}

#[test]
fn icat_matches_the_reference_with_identity_least_priority() {
    for seed in 0..200 {
        let mut r = rng(5000 + seed);
        let levels = random_levels(&mut r, 13, &[7, 1, 2, 6], false);
        let w = vec![1.0; 13];
        let want = icat_solve(&levels, 13, 1e-3, 1e-4, 1.0, Some(&w));
        let mut s = Solver::<f64, 13>::new(Params::icat(1e-3, 1e-4, 1.0).unwrap());
        let got = tpik_solve(&mut s, &levels, &[false; 4], Some(&w)).unwrap();
        assert!(rel_err(&got, &want) < 1e-9, "seed {seed}");
    }
}

#[test]
fn icat_matches_the_reference_near_singular_and_with_small_activations() {
    for seed in 0..200 {
        let mut r = rng(6000 + seed);
        let mut levels = random_levels(&mut r, 8, &[3, 2, 4], false);
        // a nearly rank-deficient level and activations deep in the bell
        let row0: Vec<f64> = (0..8).map(|c| levels[1].j[(0, c)]).collect();
        for (c, v) in row0.iter().enumerate() {
            levels[1].j[(1, c)] = v + 1e-3 * levels[1].j[(1, c)];
        }
        for a in levels[0].a.iter_mut() {
            *a *= 1e-2;
        }
        let w = vec![1.0; 8];
        let want = icat_solve(&levels, 8, 1e-3, 1e-2, 1.0, Some(&w));
        let mut s = Solver::<f64, 8>::new(Params::icat(1e-3, 1e-2, 1.0).unwrap());
        let got = tpik_solve(&mut s, &levels, &[false; 3], Some(&w)).unwrap();
        let err = rel_err(&got, &want);
        assert!(err < 1e-9, "seed {seed}: {err:e}");
    }
}

#[test]
fn paper_form_matches_its_reference() {
    for seed in 0..300 {
        let mut r = rng(7000 + seed);
        let mut levels = random_levels(&mut r, 13, &[7, 1, 2, 6], false);
        // the 6-row level is an equality, with a transition ramp on some seeds
        let alpha = if seed % 3 == 0 { r_alpha(seed) } else { 1.0 };
        levels[3].a = vec![alpha; 6];
        let kinds = [true, true, true, false];
        let w: Vec<f64> = (0..13).map(|i| if i < 7 { 0.0 } else { 1.0 }).collect();
        let (lambda, th) = [(1e-3, 1e-4), (1e-2, 1e-2), (1e-4, 1e-3)][(seed % 3) as usize];
        let want = paper_solve(&levels, &kinds, 13, lambda, th, Some(&w));
        let mut s = Solver::<f64, 13>::new(Params::paper(lambda, th).unwrap());
        let got = tpik_solve(&mut s, &levels, &[false, false, false, true], Some(&w)).unwrap();
        let err = rel_err(&got, &want);
        assert!(
            err < 1e-9,
            "seed {seed}: {err:e}\n got {got:?}\nwant {want:?}"
        );
    }
}

fn r_alpha(seed: u64) -> f64 {
    0.05 + 0.9 * ((seed * 7919) % 1000) as f64 / 1000.0
}

#[test]
fn run_time_levels_equal_typed_levels() {
    use nalgebra::SVector;
    use tpik::core::LevelRows;
    for seed in 0..100 {
        let mut r = rng(8000 + seed);
        let levels = random_levels(&mut r, 9, &[3, 2, 4], false);
        for params in [
            Params::icat(1e-3, 1e-4, 1.0).unwrap(),
            Params::paper(1e-3, 1e-4).unwrap(),
        ] {
            let mut s = Solver::<f64, 9>::new(params);
            let typed =
                tpik_solve(&mut s, &levels, &[false, true, false], Some(&[1.0; 9])).unwrap();
            s.reset();
            for (k, l) in levels.iter().enumerate() {
                let mut rows = LevelRows::<f64, 9, 8>::new();
                for i in 0..l.a.len() {
                    let j = SVector::<f64, 9>::from_fn(|c, _| l.j[(i, c)]);
                    rows.push(&j, l.a[i], l.x[i]).unwrap();
                }
                if k == 1 {
                    s.equality_rows(&rows, l.a[0]).unwrap();
                } else {
                    s.level_rows(&rows).unwrap();
                }
            }
            s.least_priority(&SVector::repeat(1.0)).unwrap();
            let run_time: Vec<f64> = s.finish().unwrap().iter().copied().collect();
            assert_eq!(typed, run_time, "seed {seed}");
        }
    }
    let mut full = LevelRows::<f64, 3, 1>::new();
    full.push(&SVector::zeros(), 1.0, 0.0).unwrap();
    assert!(full.push(&SVector::zeros(), 1.0, 0.0).is_err());
}

/// A solver reused over solves goes to the spectral path at once where a level needed it
/// last time (its per-level memory); the result must be what a fresh solver gives, whether
/// the memory is right (the same hierarchy again) or stale (a hierarchy whose levels certify
/// their inverse, after one whose levels did not). Compares the solver with itself on
/// purpose: the fresh solve is checked against the references above.
#[test]
fn a_reused_solver_gives_what_a_fresh_one_gives() {
    use tpik::demo::Demo;
    let (calm, busy) = (Demo::<f64>::new(), Demo::<f64>::transitional());
    for (lambda, threshold, eta) in PARAMS {
        let params = Params::icat(lambda, threshold, eta).unwrap();
        let mut reused = Solver::<f64, 13>::new(params);
        for demo in [&busy, &busy, &calm, &busy, &calm, &calm] {
            let mut fresh = Solver::<f64, 13>::new(params);
            let want = demo.solve(&mut fresh).unwrap();
            let got = demo.solve(&mut reused).unwrap();
            let scale = want.amax().max(1e-12);
            assert!((got - want).amax() <= 1e-12 * scale, "{got} vs {want}");
            for (a, b) in reused.reports().iter().zip(fresh.reports()) {
                assert_eq!((a.rank, a.regularized), (b.rank, b.regularized));
            }
        }
    }
}
