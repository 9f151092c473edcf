//! Properties of the recursion, each over hundreds of seeded random cases, in both forms.

mod common;

use common::*;
use nalgebra::SVector;
use tpik::core::{Params, Solver};

/// Negligible regularization: the bell acts only below eigenvalue 1e-10 (under the 1e-8 drop).
fn icat_exact(eta: f64) -> Params<f64> {
    Params::icat(1e-12, 1e-10, eta).unwrap()
}

fn paper_exact() -> Params<f64> {
    Params::paper(1e-12, 1e-10).unwrap()
}

fn split_rows(levels: &[Level]) -> Vec<Level> {
    levels
        .iter()
        .flat_map(|l| {
            (0..l.a.len()).map(move |i| Level {
                j: faer::Mat::from_fn(1, l.j.ncols(), |_, c| l.j[(i, c)]),
                a: vec![l.a[i]],
                x: vec![l.x[i]],
            })
        })
        .collect()
}

#[test]
fn binary_activations_give_the_lexicographic_least_squares_solution() {
    let w: Vec<f64> = (0..13).map(|i| if i < 7 { 0.2 } else { 1.0 }).collect();
    for seed in 0..300 {
        let mut r = rng(10_000 + seed);
        // at most 10 active rows on 13 DOF: every level feasible, full row rank
        let levels = random_levels(&mut r, 13, &[3, 1, 2, 4], true);
        let want = lexicographic(&levels, 13, Some(&w));
        for params in [icat_exact(1.0), icat_exact(10.0), paper_exact()] {
            let mut s = Solver::<f64, 13>::new(params);
            let got = tpik_solve(&mut s, &levels, &[false; 4], Some(&w)).unwrap();
            let err = rel_err(&got, &want);
            assert!(err < 1e-8, "seed {seed} {:?}: {err:e}", params.algorithm());
        }
    }
}

#[test]
fn infeasible_levels_give_least_squares_in_strict_order() {
    let w = vec![1.0; 13];
    for seed in 0..300 {
        let mut r = rng(11_000 + seed);
        // 16 rows on 13 DOF: the last level can only be met in least squares
        let levels = random_levels(&mut r, 13, &[7, 1, 2, 6], true);
        let mut s = Solver::<f64, 13>::new(icat_exact(1.0));
        let got = tpik_solve(&mut s, &levels, &[false; 4], Some(&w)).unwrap();
        let err = rel_err(&got, &lexicographic(&levels, 13, Some(&w)));
        assert!(err < 1e-8, "seed {seed} iCAT: {err:e}");
        // the paper's form gives every inequality row its own priority
        let mut s = Solver::<f64, 13>::new(paper_exact());
        let got = tpik_solve(&mut s, &levels, &[false; 4], Some(&w)).unwrap();
        let err = rel_err(&got, &lexicographic(&split_rows(&levels), 13, Some(&w)));
        assert!(err < 1e-8, "seed {seed} paper: {err:e}");
    }
}

#[test]
fn a_lower_level_never_changes_what_a_fully_active_feasible_level_achieved() {
    for seed in 0..300 {
        let mut r = rng(12_000 + seed);
        let mut levels = random_levels(&mut r, 13, &[3, 2, 4, 6, 5], false);
        levels[2].a = vec![1.0; 4]; // fully active, and feasible (at most 5 rows above it)
        for (params, eq) in [
            (Params::icat(1e-3, 1e-4, 1.0).unwrap(), [false; 5]),
            (
                Params::paper(1e-3, 1e-4).unwrap(),
                [false, false, true, false, false],
            ),
        ] {
            let mut s = Solver::<f64, 13>::new(params);
            s.reset();
            for (l, &e) in levels.iter().zip(&eq).take(3) {
                push(&mut s, l, e).unwrap();
            }
            let j = to_smatrix::<4, 13>(&levels[2].j);
            let achieved = j * s.y();
            for (l, &e) in levels.iter().zip(&eq).skip(3) {
                push(&mut s, l, e).unwrap();
            }
            s.least_priority(&SVector::repeat(1.0)).unwrap();
            let after = j * s.finish().unwrap();
            let drift = (after - achieved).norm() / achieved.norm().max(1e-3);
            assert!(
                drift < 1e-9,
                "seed {seed} {:?}: {drift:e} (level 2 report {:?})",
                params.algorithm(),
                s.reports()[2]
            );
        }
    }
}

#[test]
fn a_level_with_all_activations_zero_changes_nothing() {
    for seed in 0..300 {
        let mut r = rng(13_000 + seed);
        let levels = random_levels(&mut r, 9, &[3, 2, 4], false);
        let mut with_zero = levels.clone();
        let mut zero = random_levels(&mut r, 9, &[5], false).remove(0);
        zero.a = vec![0.0; 5];
        with_zero.insert(1 + (seed % 3) as usize, zero);
        let w = vec![1.0; 9];
        for params in [
            Params::icat(1e-3, 1e-4, 1.0).unwrap(),
            Params::paper(1e-3, 1e-4).unwrap(),
        ] {
            let mut s = Solver::<f64, 9>::new(params);
            let a = tpik_solve(&mut s, &levels, &[false; 3], Some(&w)).unwrap();
            let b = tpik_solve(&mut s, &with_zero, &[false; 4], Some(&w)).unwrap();
            assert_eq!(a, b, "seed {seed}");
            assert!(s.reports()[1 + (seed % 3) as usize].skipped());
        }
    }
}

#[test]
fn rows_with_zero_activation_are_exactly_inert() {
    for seed in 0..300 {
        let mut r = rng(14_000 + seed);
        let levels = random_levels(&mut r, 9, &[4, 3], false);
        // the same hierarchy with the zero-activation rows deleted
        let pruned: Vec<Level> = levels
            .iter()
            .filter_map(|l| {
                let idx: Vec<usize> = (0..l.a.len()).filter(|&i| l.a[i] > 0.0).collect();
                (!idx.is_empty()).then(|| Level {
                    j: faer::Mat::from_fn(idx.len(), 9, |i, c| l.j[(idx[i], c)]),
                    a: idx.iter().map(|&i| l.a[i]).collect(),
                    x: idx.iter().map(|&i| l.x[i]).collect(),
                })
            })
            .collect();
        let w = vec![1.0; 9];
        let mut s = Solver::<f64, 9>::new(Params::icat(1e-3, 1e-4, 1.0).unwrap());
        let a = tpik_solve(&mut s, &levels, &[false; 2], Some(&w)).unwrap();
        let b = tpik_solve(&mut s, &pruned, &vec![false; pruned.len()], Some(&w)).unwrap();
        assert!(rel_err(&a, &b) < 1e-14, "seed {seed}");
    }
}

/// The largest `‖y(α + h) - y(α)‖ / h` as activation `row` of level `level` sweeps 0 → 1.
fn sweep(params: Params<f64>, levels: &[Level], level: usize, row: usize, h: f64) -> f64 {
    let steps = (1.0 / h).round() as usize;
    let mut s = Solver::<f64, 9>::new(params);
    let mut levels = levels.to_vec();
    let mut prev: Option<Vec<f64>> = None;
    let mut worst: f64 = 0.0;
    for k in 0..=steps {
        levels[level].a[row] = k as f64 * h;
        let y = tpik_solve(&mut s, &levels, &[false; 3], Some(&[1.0; 9])).unwrap();
        if let Some(p) = &prev {
            let d: Vec<f64> = y.iter().zip(p).map(|(a, b)| a - b).collect();
            worst = worst.max(norm(&d) / h);
        }
        prev = Some(y);
    }
    worst
}

#[test]
fn y_is_continuous_in_every_activation() {
    for seed in 0..40 {
        let mut r = rng(15_000 + seed);
        let levels = random_levels(&mut r, 9, &[3, 2, 5], false);
        let (level, row) = ((seed % 3) as usize, 0);
        // bells with threshold² >= λ (the authors' MATLAB defaults among them); see
        // `Params::icat` on why threshold² << λ is continuous but steeper than any sampling
        for params in [
            Params::icat(1e-4, 1e-2, 10.0).unwrap(),
            Params::icat(1e-3, 5e-2, 1.0).unwrap(),
            Params::paper(1e-3, 1e-2).unwrap(),
        ] {
            let coarse = sweep(params, &levels, level, row, 1e-3);
            let fine = sweep(params, &levels, level, row, 1e-4);
            // a jump of size d shows as d/h: ten times larger at the finer step, where a
            // Lipschitz y gives the same slope
            assert!(
                fine < 1.5 * coarse + 1e-6 && fine < 1e3,
                "seed {seed} {:?}: slope {coarse} at h = 1e-3, {fine} at h = 1e-4",
                params.algorithm()
            );
        }
    }
}

#[test]
fn near_singular_and_rank_deficient_jacobians_give_y_bounded_by_the_regularization() {
    // level 0: two rows 3e-4 apart; level 1: two nearly dependent rows; level 2: rank 1 of
    // 6 rows plus 3e-4 of noise. The small singular values (squares ~1e-8..1e-6) lie above
    // the hard 1e-8 drop and inside the bell (threshold 1e-4): only λ bounds y there
    let (mut worst_reg, mut worst_plain) = ([0.0f64; 2], [0.0f64; 2]);
    let mut blown = [0; 2];
    for seed in 0..300 {
        let mut r = rng(16_000 + seed);
        let mut levels = random_levels(&mut r, 9, &[4, 3, 6], false);
        let noise = random_vec(&mut r, 9 + 9 + 54, 3e-4);
        for c in 0..9 {
            levels[0].j[(1, c)] = levels[0].j[(0, c)] + noise[c];
            levels[1].j[(2, c)] = levels[1].j[(1, c)] + noise[9 + c];
        }
        let u = random_vec(&mut r, 6, 1.0);
        let v = random_vec(&mut r, 9, 1.0);
        levels[2].j = faer::Mat::from_fn(6, 9, |i, c| u[i] * v[c] + noise[18 + 9 * i + c]);
        for l in levels.iter_mut() {
            l.a.fill(1.0);
        }
        let w = vec![1.0; 9];
        let solve = |params: Params<f64>| {
            let mut s = Solver::<f64, 9>::new(params);
            let y = tpik_solve(&mut s, &levels, &[false; 3], Some(&w)).unwrap();
            assert!(y.iter().all(|v| v.is_finite()), "seed {seed}");
            norm(&y)
        };
        for (k, (reg, plain)) in [
            (Params::icat(1e-3, 1e-4, 1.0), Params::icat(0.0, 1e-4, 1.0)),
            (Params::paper(1e-3, 1e-4), Params::paper(1e-15, 1e-4)),
        ]
        .into_iter()
        .enumerate()
        {
            let (bounded, unbounded) = (solve(reg.unwrap()), solve(plain.unwrap()));
            // the largest gain of a regularized inverse is 1/√threshold = 100, at the bell's
            // edge; the paper's form compounds it over its rows one after the other
            let bound = [1e2, 1e3][k];
            assert!(bounded < bound, "seed {seed}, form {k}: |y| = {bounded}");
            worst_reg[k] = worst_reg[k].max(bounded);
            worst_plain[k] = worst_plain[k].max(unbounded);
            blown[k] += (unbounded > bound) as usize;
        }
    }
    println!(
        "|y| at most {:.1} (iCAT) and {:.1} (paper) regularized; {:.1e} and {:.1e} without \
         ({blown:?} of 300 above the bounds)",
        worst_reg[0], worst_reg[1], worst_plain[0], worst_plain[1]
    );
    // the same hierarchies without λ: y is not bounded, so the bound above is λ's doing
    assert!(
        blown.iter().all(|&b| b > 200),
        "{blown:?} of 300 cases blow up without λ"
    );
}

#[test]
fn the_bound_on_y_comes_from_the_regularization() {
    // one near-singular 2-row level: its small singular value is about 3e-4 (its square above
    // the 1e-8 drop, below the bell's threshold)
    let mut worst_unreg: f64 = 0.0;
    for seed in 0..50 {
        let mut r = rng(17_000 + seed);
        let mut l = random_levels(&mut r, 9, &[2], false).remove(0);
        for c in 0..9 {
            l.j[(1, c)] = l.j[(0, c)] + 5e-4 * l.j[(1, c)];
        }
        l.a = vec![1.0, 1.0];
        l.x = vec![1.0, -1.0];
        let regularized = tpik_solve(
            &mut Solver::<f64, 9>::new(Params::icat(1e-3, 1e-4, 1.0).unwrap()),
            std::slice::from_ref(&l),
            &[false],
            None,
        )
        .unwrap();
        let plain = tpik_solve(
            &mut Solver::<f64, 9>::new(Params::icat(0.0, 1e-4, 1.0).unwrap()),
            std::slice::from_ref(&l),
            &[false],
            None,
        )
        .unwrap();
        assert!(
            norm(&regularized) < 1e2,
            "seed {seed}: {}",
            norm(&regularized)
        );
        worst_unreg = worst_unreg.max(norm(&plain));
    }
    assert!(
        worst_unreg > 1e3,
        "without λ the same cases blow up: {worst_unreg}"
    );
}

#[test]
fn the_least_priority_level_runs_and_minimizes_the_vehicle_velocity() {
    // y = [q̇ (7); v (6)]: with w = [0; 1] the vehicle moves only when it must (eq. 24)
    let w: Vec<f64> = (0..13).map(|i| if i < 7 { 0.0 } else { 1.0 }).collect();
    for seed in 0..200 {
        let mut r = rng(18_000 + seed);
        let mut levels = random_levels(&mut r, 13, &[3, 2], true);
        for l in levels.iter_mut() {
            l.a.fill(1.0);
        }
        for params in [icat_exact(1.0), paper_exact()] {
            let mut s = Solver::<f64, 13>::new(params);
            let without = tpik_solve(&mut s, &levels, &[false; 2], None).unwrap();
            let with = tpik_solve(&mut s, &levels, &[false; 2], Some(&w)).unwrap();
            let v = |y: &[f64]| norm(&y[7..]);
            // 5 rows on 7 arm joints: the arm alone can do it, so the vehicle stays still
            assert!(
                v(&with) < 1e-8 && v(&without) > 1e-3,
                "seed {seed}: {} -> {}",
                v(&without),
                v(&with)
            );
            assert!(rel_err(&with, &lexicographic(&levels, 13, Some(&w))) < 1e-8);
        }
    }
}

/// Bounds of random widths per component, asymmetric, some of them infinite.
fn random_bounds(r: &mut rand_chacha::ChaCha8Rng, n: usize) -> (Vec<f64>, Vec<f64>) {
    let w = random_vec(r, 2 * n, 1.0);
    let lower = (0..n)
        .map(|i| {
            if i % 5 == 4 {
                f64::NEG_INFINITY
            } else {
                -0.1 - 0.5 * w[i].abs()
            }
        })
        .collect();
    let upper = (0..n)
        .map(|i| {
            if i % 7 == 5 {
                f64::INFINITY
            } else {
                0.1 + 0.5 * w[n + i].abs()
            }
        })
        .collect();
    (lower, upper)
}

#[test]
fn the_velocity_budget_is_the_authors_scheme() {
    // the budget of every level against tests/common's own implementation of the authors'
    // saturation (REFERENCE §1.2) over the dense reference recursions, in both forms
    let n = 9;
    let (mut bound, mut floored) = (0, 0);
    for seed in 0..300 {
        let mut r = rng(19_000 + seed);
        let mut levels = random_levels(&mut r, n, &[2, 3, 2], false);
        for l in levels.iter_mut() {
            for x in l.x.iter_mut() {
                *x *= 10.0;
            }
        }
        let (lower, upper) = random_bounds(&mut r, n);
        let floor = [0.0, 0.1, 0.5][(seed % 3) as usize];
        let w: Vec<f64> = (0..n).map(|i| if i < 4 { 0.3 } else { 1.0 }).collect();
        let (lambda, th, eta) = (1e-3, 1e-4, 1.0);
        for paper in [false, true] {
            let params = if paper {
                Params::paper(lambda, th).unwrap()
            } else {
                Params::icat(lambda, th, eta).unwrap()
            };
            let mut s = Solver::<f64, 9>::new(params);
            s.set_bounds(&to_svector(&lower), &to_svector(&upper), floor)
                .unwrap();
            let got = tpik_solve(&mut s, &levels, &[false; 3], Some(&w)).unwrap();
            let mut budget = Budget::new(&lower, &upper, floor);
            let kinds = [true; 3];
            let want = bounded_solve(
                &levels,
                paper.then_some(&kinds[..]),
                n,
                (lambda, th, eta),
                Some(&w),
                &mut budget,
            );
            let err = rel_err(&got, &want);
            assert!(
                err < 1e-9,
                "seed {seed}, paper {paper}: {err:e}\n{got:?}\n{want:?}"
            );
            assert!(
                (0..n).all(|i| got[i] >= lower[i] - 1e-12 && got[i] <= upper[i] + 1e-12),
                "seed {seed}: {got:?} leaves the bounds"
            );
            // the reports give the smallest factor a level's increments were scaled by: one
            // increment a level in iCAT, one an active row in the paper's form (every level
            // here is rows; the least-priority level one increment)
            let spends: Vec<usize> = levels
                .iter()
                .map(|l| {
                    let active = l.a.iter().filter(|&&a| a > 0.0).count();
                    if paper { active } else { active.min(1) }
                })
                .chain([1])
                .collect();
            assert_eq!(s.reports().len(), spends.len());
            let mut k = 0;
            for (rep, &c) in s.reports().iter().zip(&spends) {
                if c == 0 {
                    continue;
                }
                let want = budget.factors[k..k + c]
                    .iter()
                    .fold(1.0, |m: f64, &f| m.min(f));
                assert!(
                    (rep.saturation - want).abs() < 1e-9,
                    "seed {seed}, paper {paper}: {} against {want}",
                    rep.saturation
                );
                k += c;
            }
            assert_eq!(k, budget.factors.len());
            if !paper {
                bound += budget.factors.iter().any(|f| *f < 1.0) as usize;
                floored +=
                    (floor > 0.0 && budget.factors.iter().skip(1).any(|f| *f < 1.0)) as usize;
            }
        }
    }
    // the bounds bind in most cases, below the first level too: the test can fail
    assert!(
        bound > 250 && floored > 100,
        "{bound} bound, {floored} with a floor"
    );
}

#[test]
fn a_level_the_budget_suffices_for_keeps_what_it_achieved() {
    // level 0 fully active, feasible, its increment inside the bounds: the saturated lower
    // levels spend only what it left, in its null space, so its achieved rate is the
    // unbounded solve's; the lower levels get less than unbounded
    let n = 9;
    let mut cut = 0;
    for seed in 0..300 {
        let mut r = rng(19_500 + seed);
        let mut levels = random_levels(&mut r, n, &[2, 3, 3], true);
        levels[0].a = vec![1.0; 2];
        for x in levels[0].x.iter_mut() {
            *x *= 0.1;
        }
        for l in levels.iter_mut().skip(1) {
            for x in l.x.iter_mut() {
                *x *= 20.0;
            }
        }
        let bound = SVector::<f64, 9>::repeat(0.5);
        for params in [icat_exact(1.0), paper_exact()] {
            let mut s = Solver::<f64, 9>::new(params);
            let free = tpik_solve(&mut s, &levels, &[false; 3], Some(&[1.0; 9])).unwrap();
            s.set_bounds(&-bound, &bound, 0.0).unwrap();
            let got = tpik_solve(&mut s, &levels, &[false; 3], Some(&[1.0; 9])).unwrap();
            if s.reports()[0].saturation < 1.0 {
                continue; // the budget does not suffice for level 0 itself
            }
            let j0 = to_smatrix::<2, 9>(&levels[0].j);
            let (a, b) = (j0 * to_svector::<9>(&got), j0 * to_svector::<9>(&free));
            assert!(
                (a - b).norm() < 1e-9 * b.norm().max(1e-3),
                "seed {seed}: {a} vs {b}"
            );
            assert!(
                got.iter().all(|v| v.abs() <= 0.5 + 1e-12),
                "seed {seed}: {got:?}"
            );
            if s.reports()[1].saturation < 0.99 {
                // level 1's increment was cut: it achieves strictly less than unbounded
                let active: Vec<usize> = (0..3).filter(|&i| levels[1].a[i] > 0.0).collect();
                let err = |y: &[f64]| {
                    let jy = to_smatrix::<3, 9>(&levels[1].j) * to_svector::<9>(y);
                    active
                        .iter()
                        .map(|&i| (levels[1].x[i] - jy[i]).powi(2))
                        .sum::<f64>()
                        .sqrt()
                };
                assert!(err(&got) > err(&free) + 1e-6, "seed {seed}");
                cut += 1;
            }
        }
    }
    assert!(cut > 200, "level 1 was cut in {cut} of 600 cases");
}

#[test]
fn the_budget_floor_keeps_authority_for_lower_levels() {
    // worked by hand: level 0 asks far along (1, 1, 0) and takes the whole budget of y₀ and
    // y₁ (0.5 each); level 1 asks far along y₀, possible only along (1, -1, 0), the null
    // space of level 0. Its increment t(1, -1, 0) fits the floor f·0.5 left of y₀'s budget:
    // t = f/2; then y = (0.5 + f/2, 0.5 - f/2, 0) is scaled into the bounds by 1/(1 + f).
    let bound = SVector::<f64, 3>::repeat(0.5);
    let j0 = nalgebra::SMatrix::<f64, 1, 3>::new(1.0, 1.0, 0.0) / 2f64.sqrt();
    let j1 = nalgebra::SMatrix::<f64, 1, 3>::new(1.0, 0.0, 0.0);
    for floor in [0.0, 0.1, 0.5, 1.0] {
        for params in [icat_exact(1.0), paper_exact()] {
            let mut s = Solver::<f64, 3>::new(params);
            s.set_bounds(&-bound, &bound, floor).unwrap();
            s.reset();
            s.equality(&j0, &SVector::<f64, 1>::new(100.0), 1.0)
                .unwrap();
            s.equality(&j1, &SVector::<f64, 1>::new(100.0), 1.0)
                .unwrap();
            let y = s.finish().unwrap();
            let t = floor / 2.0;
            let want = nalgebra::Vector3::new(0.5 + t, 0.5 - t, 0.0) / (1.0 + floor);
            assert!(
                (y - want).norm() < 1e-9,
                "floor {floor} {:?}: {y} vs {want}",
                params.algorithm()
            );
            let rep = s.reports();
            assert!((rep[0].saturation - 0.5 * 2f64.sqrt() / 100.0).abs() < 1e-12);
        }
    }
}

#[test]
fn clearing_the_bounds_restores_the_unbounded_solve() {
    // the same levels with bounds, then with the bounds cleared: the second solve is the
    // never-bounded solver's to rounding, and it leaves the bounds
    let n = 9;
    for seed in 0..20 {
        let mut r = rng(19_900 + seed);
        let mut levels = random_levels(&mut r, n, &[2, 3], true);
        for l in levels.iter_mut() {
            for x in l.x.iter_mut() {
                *x *= 20.0;
            }
        }
        let bound = SVector::<f64, 9>::repeat(0.1);
        for params in [icat_exact(1.0), paper_exact()] {
            let mut free = Solver::<f64, 9>::new(params);
            let want = tpik_solve(&mut free, &levels, &[false; 2], Some(&[1.0; 9])).unwrap();
            let mut s = Solver::<f64, 9>::new(params);
            s.set_bounds(&-bound, &bound, 0.1).unwrap();
            let bounded = tpik_solve(&mut s, &levels, &[false; 2], Some(&[1.0; 9])).unwrap();
            assert!(
                bounded.iter().all(|v| v.abs() <= 0.1 + 1e-12),
                "seed {seed}"
            );
            s.clear_bounds();
            let got = tpik_solve(&mut s, &levels, &[false; 2], Some(&[1.0; 9])).unwrap();
            assert!(
                rel_err(&got, &want) < 1e-12,
                "seed {seed}: {got:?} vs {want:?}"
            );
            assert!(got.iter().any(|v| v.abs() > 0.1), "seed {seed}: {got:?}");
        }
    }
}

/// `I - Σ vₖvₖᵀ` over the right singular vectors of `rows` whose singular value is above
/// `tol(σ_max)` (faer's SVD): the exact projector onto what `rows` leave free.
fn free_projector(rows: &faer::Mat<f64>, tol: impl Fn(f64) -> f64) -> faer::Mat<f64> {
    let n = rows.ncols();
    let svd = rows.svd().unwrap();
    let (s, v) = (svd.S().column_vector(), svd.V());
    let tol = tol(if s.nrows() > 0 { s[0] } else { 0.0 });
    let mut q = faer::Mat::<f64>::identity(n, n);
    for k in 0..s.nrows() {
        if s[k] > tol {
            q -= v.col(k) * v.col(k).transpose();
        }
    }
    q
}

/// The numerical rank of `diag(w) Q` (zero-weight rows dropped), `Q` the projector onto the
/// null space of the active rows of `levels`, by faer's SVDs.
fn projected_weight_rank(levels: &[Level], w: &[f64]) -> usize {
    let n = w.len();
    let rows: Vec<Vec<f64>> = levels
        .iter()
        .flat_map(|l| {
            (0..l.a.len())
                .filter(|&i| l.a[i] > 0.0)
                .map(|i| (0..l.j.ncols()).map(|c| l.j[(i, c)]).collect::<Vec<f64>>())
                .collect::<Vec<_>>()
        })
        .collect();
    let q = if rows.is_empty() {
        faer::Mat::<f64>::identity(n, n)
    } else {
        free_projector(
            &faer::Mat::from_fn(rows.len(), n, |r, c| rows[r][c]),
            |_| 1e-9,
        )
    };
    let kept: Vec<usize> = (0..n).filter(|&i| w[i] != 0.0).collect();
    if kept.is_empty() {
        return 0;
    }
    let wq = faer::Mat::from_fn(kept.len(), n, |r, c| w[kept[r]] * q[(kept[r], c)]);
    let s = wq.singular_values().unwrap();
    s.iter().filter(|&&v| v > 1e-9).count()
}

#[test]
fn the_least_priority_level_reports_the_rank_of_its_projected_rows() {
    // uniform weights (the J = c·I fast path, whose free directions add to the rank), weights
    // on a few components with the first non-zero or zero, and no weight at all
    let n = 9;
    let mut checked = 0;
    for seed in 0..40 {
        let mut r = rng(20_100 + seed);
        let levels = random_levels(&mut r, n, &[2, 2], true);
        let mut few = [0.0; 9];
        for (i, w) in few
            .iter_mut()
            .enumerate()
            .skip((seed % 2) as usize)
            .step_by(3)
        {
            *w = 0.5 + i as f64 * 0.1;
        }
        for w in [[1.0; 9], [0.3; 9], few, [0.0; 9]] {
            let want = projected_weight_rank(&levels, &w);
            for params in [icat_exact(1.0), paper_exact()] {
                let mut s = Solver::<f64, 9>::new(params);
                tpik_solve(&mut s, &levels, &[false; 2], Some(&w)).unwrap();
                let got = s.reports()[2].rank;
                assert_eq!(
                    got,
                    want,
                    "seed {seed} {:?} weights {w:?}",
                    params.algorithm()
                );
                checked += 1;
            }
        }
    }
    assert_eq!(checked, 320);
}

/// The rank of `rows · Q`, `Q` the exact projector onto what `above` leaves free, counted
/// relative to the largest singular value of `rows` itself (faer's SVDs).
fn projected_rank(above: &faer::Mat<f64>, rows: &faer::Mat<f64>) -> usize {
    let q = free_projector(above, |top| 1e-9 * top);
    let top = rows.singular_values().unwrap()[0];
    let projected = rows * &q;
    let sv = projected.singular_values().unwrap();
    sv.iter().filter(|&&v| v > 1e-11 * top).count()
}

#[test]
fn a_level_almost_inside_the_span_above_keeps_its_rank_at_every_scale() {
    // level 2's rows are combinations of level 1's plus δ·(random rows): for δ = 0 they add no
    // direction (rank 0: what is left after the projection is rounding noise), for δ = 3e-8
    // they add 2, tiny but far above rounding. The count must not depend on the level's
    // scale (1e-8 to 1e6) or activation (1 or 1e-7), in either form.
    let n = 9;
    let mut checked = 0;
    for seed in 0..20 {
        let mut r = rng(20_200 + seed);
        let above = random_mat(&mut r, 2, n);
        let (c, e) = (random_mat(&mut r, 2, 2), random_mat(&mut r, 2, n));
        for (delta, want) in [(0.0, 0), (3e-8, 2)] {
            for (scale, act) in [1e-8, 1.0, 1e6]
                .into_iter()
                .flat_map(|s| [(s, 1.0), (s, 1e-7)])
            {
                let rows = (&c * &above + &e * faer::Scale(delta)) * faer::Scale(scale);
                assert_eq!(projected_rank(&above, &rows), want, "seed {seed} δ {delta}");
                let levels = [
                    Level {
                        j: above.clone(),
                        a: vec![1.0; 2],
                        x: random_vec(&mut r, 2, 1.0),
                    },
                    Level {
                        j: rows,
                        a: vec![act; 2],
                        x: random_vec(&mut r, 2, scale),
                    },
                ];
                for params in [icat_exact(1.0), paper_exact()] {
                    let mut s = Solver::<f64, 9>::new(params);
                    tpik_solve(&mut s, &levels, &[false; 2], None).unwrap();
                    let ctx = format!(
                        "seed {seed} δ {delta} scale {scale} activation {act} {:?}",
                        params.algorithm()
                    );
                    assert_eq!(s.reports()[0].rank, 2, "{ctx}");
                    assert_eq!(s.reports()[1].rank, want, "{ctx}");
                    checked += 1;
                }
            }
        }
    }
    assert_eq!(checked, 480);
}

#[test]
fn a_zero_row_adds_no_rank() {
    // a task at its singularity writes a zero row (the camera looking straight at the object):
    // active, but no direction, in either form, alone or beside a real row
    for params in [icat_exact(1.0), paper_exact()] {
        let mut r = rng(20_250);
        let row = random_mat(&mut r, 1, 9);
        for (j, want) in [
            (faer::Mat::<f64>::zeros(1, 9), 0),
            (
                faer::Mat::from_fn(2, 9, |i, c| if i == 0 { 0.0 } else { row[(0, c)] }),
                1,
            ),
        ] {
            let m = j.nrows();
            let level = Level {
                j,
                a: vec![0.8; m],
                x: vec![0.5; m],
            };
            let mut s = Solver::<f64, 9>::new(params);
            tpik_solve(&mut s, &[level], &[false], None).unwrap();
            assert_eq!(
                s.reports()[0].rank,
                want,
                "{:?}, {m} rows",
                params.algorithm()
            );
        }
    }
}

/// Counts and the largest penalty of the values `s` in the bell; iCAT drops `s <= 1e-8`.
fn bell_count(values: &[f64], icat: bool, th: f64, lambda: f64) -> (usize, f64) {
    let (mut n, mut most) = (0, 0.0f64);
    for &s in values {
        let p = raised_cosine(s, th, lambda);
        if p > 0.0 && !(icat && s <= 1e-8) {
            n += 1;
            most = most.max(p);
        }
    }
    (n, most)
}

/// What each level's bell regularized, from the dense recursions of tests/common: iCAT's
/// eigenvalues of `XᵀAX` (X#I) and, below the first constraining level, of
/// `XᵀAX + η(I-Q)ᵀ(I-Q)` (X#Q); the paper's form each row's `α²‖hQ‖²` and an equality level's
/// `α²·eig(XXᵀ)`.
fn bell_reference(
    levels: &[Level],
    eq: &[bool],
    icat: bool,
    bell: (f64, f64, f64),
) -> Vec<(usize, f64)> {
    let (lambda, th, eta) = bell;
    let n = levels[0].j.ncols();
    let eye = faer::Mat::<f64>::identity(n, n);
    let (mut q, mut rho) = (eye.clone(), faer::Mat::<f64>::zeros(n, 1));
    let mut constrained = false;
    let mut out = vec![];
    for (l, &eq) in levels.iter().zip(eq) {
        if l.a.iter().all(|&a| a == 0.0) {
            out.push((0, 0.0)); // skipped: nothing factorized
            continue;
        }
        let x = &l.j * &q;
        let mut values = vec![];
        if icat {
            let a = diag(&l.a);
            let m1 = x.transpose() * &a * &x;
            values.extend(m1.singular_values().unwrap());
            if constrained {
                let iq = &eye - &q;
                let m2 = &m1 + iq.transpose() * &iq * faer::Scale(eta);
                values.extend(m2.singular_values().unwrap());
            }
            icat_level(l, &mut q, &mut rho, lambda, th, eta);
        } else if eq {
            let alpha2 = l.a[0] * l.a[0];
            let sv = (&x * x.transpose()).singular_values().unwrap();
            values.extend(sv.iter().map(|v| alpha2 * v));
            paper_level(l, false, &mut q, &mut rho, lambda, th);
        } else {
            for row in split_rows(std::slice::from_ref(l)) {
                if row.a[0] > 0.0 {
                    values.push(row.a[0] * row.a[0] * (&row.j * &q).squared_norm_l2());
                }
                paper_level(&row, true, &mut q, &mut rho, lambda, th);
            }
        }
        constrained = true;
        out.push(bell_count(&values, icat, th, lambda));
    }
    out
}

#[test]
fn every_level_reports_the_directions_its_bell_regularized() {
    // a wide bell (eigenvalues up to 0.5 regularized), random activations, an equality level
    // every other seed (full row rank: 3 + 2 + 4 rows on 9 DOF), against bell_reference
    let bell = (0.01, 0.5, 1.0);
    let (mut counted, mut levels_in_bell) = (0, 0);
    for seed in 0..60 {
        let mut r = rng(20_400 + seed);
        let mut levels = random_levels(&mut r, 9, &[3, 2, 4], false);
        let eq = [false, seed % 2 == 0, false];
        if eq[1] {
            levels[1].a = vec![0.4 + 0.1 * (seed % 5) as f64; 2];
        }
        for icat in [true, false] {
            let params = if icat {
                Params::icat(bell.0, bell.1, bell.2).unwrap()
            } else {
                Params::paper(bell.0, bell.1).unwrap()
            };
            let mut s = Solver::<f64, 9>::new(params);
            tpik_solve(&mut s, &levels, &eq, None).unwrap();
            for (k, (want, most)) in bell_reference(&levels, &eq, icat, bell)
                .into_iter()
                .enumerate()
            {
                let rep = s.reports()[k];
                let ctx = format!("seed {seed} iCAT {icat} level {k}: {rep:?}");
                assert_eq!(rep.regularized, want, "{ctx}");
                assert!(
                    (rep.max_penalty - most).abs() <= 1e-9 * bell.0,
                    "{ctx}: want {most}"
                );
                counted += want;
                levels_in_bell += usize::from(want > 0);
            }
        }
    }
    assert!(
        counted > 400 && levels_in_bell > 200,
        "{counted} directions, {levels_in_bell} levels"
    );
}

#[test]
fn every_level_reports_what_it_asked_for_and_achieved() {
    // the report's rates against the level's data and `y` as it stands after the level, in
    // plain f64 (requested ‖A ẋ‖, achieved ‖A J y‖, residual ‖A (ẋ - J y)‖), and its counts
    use tpik::core::LevelKind;
    let n = 9;
    let mut nonzero = 0;
    for seed in 0..60 {
        let mut r = rng(20_300 + seed);
        let mut levels = random_levels(&mut r, n, &[3, 2, 4], seed % 2 == 0);
        let eq = [false, seed % 3 == 0, false];
        if eq[1] {
            levels[1].a = vec![0.7; 2];
        }
        for params in [icat_exact(1.0), paper_exact()] {
            let mut s = Solver::<f64, 9>::new(params);
            s.reset();
            for (k, l) in levels.iter().enumerate() {
                let rep = push(&mut s, l, eq[k]).unwrap();
                let y = s.y();
                let (mut req, mut ach, mut res, mut amax) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
                for i in 0..l.a.len() {
                    let jy: f64 = (0..n).map(|c| l.j[(i, c)] * y[c]).sum();
                    let a = l.a[i];
                    req += (a * l.x[i]).powi(2);
                    ach += (a * jy).powi(2);
                    res += (a * (l.x[i] - jy)).powi(2);
                    amax = amax.max(a);
                }
                let close = |got: f64, want: f64| (got - want).abs() <= 1e-12 * want.max(1.0);
                let ctx = format!("seed {seed} {:?} level {k}: {rep:?}", params.algorithm());
                assert!(close(rep.requested, req.sqrt()), "{ctx}");
                assert!(close(rep.achieved, ach.sqrt()), "{ctx}");
                assert!(close(rep.residual, res.sqrt()), "{ctx}");
                assert_eq!(rep.max_activation, amax, "{ctx}");
                assert_eq!(rep.index, k, "{ctx}");
                assert_eq!(rep.rows, l.a.len(), "{ctx}");
                let active = l.a.iter().filter(|&&a| a > 0.0).count();
                assert_eq!(rep.active_rows, active, "{ctx}");
                assert_eq!(rep.skipped(), active == 0, "{ctx}");
                let kind = if eq[k] {
                    LevelKind::Equality
                } else {
                    LevelKind::Inequality
                };
                assert_eq!(rep.kind, kind, "{ctx}");
                assert_eq!(s.reports()[k], rep, "{ctx}");
                if res > 1e-6 && ach > 1e-6 {
                    nonzero += 1;
                }
            }
            let lp = s.least_priority(&SVector::repeat(1.0)).unwrap();
            assert_eq!(lp.kind, LevelKind::LeastPriority);
            assert_eq!((lp.index, lp.rows, lp.max_activation), (3, 9, 1.0));
            assert_eq!(s.reports().len(), 4);
        }
    }
    assert!(nonzero > 150, "{nonzero} levels with both rates non-zero");
}
