//! Bad input: every public function answers random, extreme (1e±150) and non-finite input
//! with a result or a typed error, never a panic, a hang, or a NaN in an output.

use nalgebra::{SMatrix, SVector};
use proptest::prelude::*;
use tpik::core::{
    Bell, Error, Inequality, Input, Params, Regularization, Solver, pinv, transition,
};

/// Finite values over 300 orders of magnitude, zeros, and the non-finite ones.
fn wild() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -1.0..1.0f64,
        2 => (-150.0..150.0f64, any::<bool>()).prop_map(|(e, s)| if s { 10f64.powf(e) } else { -(10f64.powf(e)) }),
        1 => Just(0.0),
        1 => Just(1e150),
        1 => Just(-1e-150),
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
    ]
}

/// Finite values only, over 300 orders of magnitude.
fn extreme() -> impl Strategy<Value = f64> {
    prop_oneof![
        3 => -1.0..1.0f64,
        3 => (-150.0..150.0f64, any::<bool>()).prop_map(|(e, s)| if s { 10f64.powf(e) } else { -(10f64.powf(e)) }),
        1 => Just(0.0),
    ]
}

fn activation() -> impl Strategy<Value = f64> {
    prop_oneof![2 => 0.0..=1.0f64, 1 => Just(0.0), 1 => Just(1.0), 1 => Just(1e-150)]
}

fn finite_vec<const K: usize>(v: &SVector<f64, K>) -> bool {
    v.iter().all(|x| x.is_finite())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn solver_never_panics_nor_returns_nan(
        j1 in prop::array::uniform32(wild()),
        a1 in prop::array::uniform4(wild()),
        x1 in prop::array::uniform4(wild()),
        j2 in prop::array::uniform16(wild()),
        x2 in prop::array::uniform2(wild()),
        alpha in wild(),
        w in prop::array::uniform8(wild()),
        paper in any::<bool>(),
    ) {
        let params = if paper { Params::paper(1e-3, 1e-4) } else { Params::icat(1e-3, 1e-4, 1.0) };
        let mut s = Solver::<f64, 8>::new(params.unwrap());
        s.reset();
        let r1 = s.level(&SMatrix::<f64, 4, 8>::from_row_slice(&j1), &SVector::from(a1), &SVector::from(x1));
        let r2 = s.equality(&SMatrix::<f64, 2, 8>::from_row_slice(&j2), &SVector::from(x2), alpha);
        let r3 = s.least_priority(&SVector::from(w));
        let y = s.finish();
        prop_assert!(finite_vec(s.y()));
        match y {
            Ok(y) => {
                prop_assert!(finite_vec(&y));
                prop_assert!(r1.is_ok() && r2.is_ok() && r3.is_ok());
            }
            Err(_) => {
                prop_assert!(r1.is_err() || r2.is_err() || r3.is_err());
                prop_assert!(s.y().iter().all(|v| *v == 0.0));
            }
        }
    }

    #[test]
    fn extreme_finite_input_gives_finite_y_or_an_overflow_error(
        j1 in prop::array::uniform32(extreme()),
        a1 in prop::array::uniform4(activation()),
        x1 in prop::array::uniform4(extreme()),
        j2 in prop::array::uniform16(extreme()),
        x2 in prop::array::uniform2(extreme()),
        alpha in activation(),
        w in prop::array::uniform8(extreme()),
        paper in any::<bool>(),
    ) {
        let params = if paper { Params::paper(1e-3, 1e-4) } else { Params::icat(1e-3, 1e-4, 1.0) };
        let mut s = Solver::<f64, 8>::new(params.unwrap());
        s.reset();
        let r1 = s.level(&SMatrix::<f64, 4, 8>::from_row_slice(&j1), &SVector::from(a1), &SVector::from(x1));
        let r2 = s.equality(&SMatrix::<f64, 2, 8>::from_row_slice(&j2), &SVector::from(x2), alpha);
        let r3 = s.least_priority(&SVector::from(w));
        for r in [r1, r2, r3] {
            if let Err(e) = r {
                prop_assert!(matches!(e, Error::Overflow { .. }), "{e}");
            }
        }
        match s.finish() {
            Ok(y) => prop_assert!(finite_vec(&y)),
            Err(e) => prop_assert!(matches!(e, Error::Overflow { .. }), "{e}"),
        }
    }

    #[test]
    fn parameters_are_validated(l in wild(), th in wild(), eta in wild()) {
        let reg = l.is_finite() && l >= 0.0 && th.is_finite() && th > 0.0;
        prop_assert_eq!(Params::icat(l, th, eta).is_ok(), reg && eta.is_finite() && eta >= 0.0);
        prop_assert_eq!(Params::paper(l, th).is_ok(), reg && l > 0.0);
        prop_assert_eq!(Regularization::new(l, th).is_ok(), reg);
    }

    #[test]
    fn activations_are_finite_or_errors(x in wild(), a in wild(), b in wild(), g in wild()) {
        if let Ok(bell) = Bell::new(a, b) {
            for v in [bell.increasing(x), bell.decreasing(x)] {
                match v {
                    Ok(v) => prop_assert!((0.0..=1.0).contains(&v)),
                    Err(e) => prop_assert!(!x.is_finite(), "{e}"),
                }
            }
        }
        let windows = [Inequality::at_most(a, b), Inequality::at_least(a, b), Inequality::between(a, g, b)];
        for ineq in windows.into_iter().flatten() {
            if let Ok(v) = ineq.activation(x) {
                prop_assert!((0.0..=1.0).contains(&v));
            }
            if let Ok(v) = ineq.reference_rate(x, g) {
                prop_assert!(v.is_finite());
            }
            if let Ok(v) = ineq.target(x) {
                prop_assert!(v.is_finite());
            }
        }
        if let Ok(v) = tpik::core::activation::equality_rate(x, a, g) {
            prop_assert!(v.is_finite());
        }
        match transition::ramp(a > 0.0, b > 0.0, x, g) {
            Ok(r) => prop_assert!((0.0..=1.0).contains(&r)),
            Err(_) => prop_assert!(!x.is_finite() || !g.is_finite() || g <= 0.0),
        }
    }

    #[test]
    fn pseudo_inverses_are_finite_or_errors(h in prop::array::uniform6(wild()), alpha in wild(), m in prop::array::uniform9(wild())) {
        let reg = Regularization::new(1e-3, 1e-4).unwrap();
        if let Ok(g) = pinv::row(&SMatrix::<f64, 1, 6>::from_row_slice(&h), alpha, &reg) {
            prop_assert!(finite_vec(&g));
        }
        let m = SMatrix::<f64, 3, 3>::from_row_slice(&m);
        let sym = m + m.transpose();
        for mat in [m, sym] {
            if let Ok(p) = pinv::symmetric(&mat, &reg) {
                prop_assert!(p.iter().all(|x| x.is_finite()));
            }
        }
    }

    #[test]
    fn bounds_are_validated(lo in prop::array::uniform3(wild()), hi in prop::array::uniform3(wild()), floor in wild()) {
        let mut s = Solver::<f64, 3>::new(Params::icat(1e-3, 1e-4, 1.0).unwrap());
        let ok = lo.iter().all(|l| *l <= 0.0) && hi.iter().all(|h| *h >= 0.0) && (0.0..=1.0).contains(&floor);
        prop_assert_eq!(s.set_bounds(&SVector::from(lo), &SVector::from(hi), floor).is_ok(), ok);
    }
}

#[test]
fn errors_name_what_is_wrong() {
    let mut s = Solver::<f64, 3>::new(Params::icat(1e-3, 1e-4, 1.0).unwrap());
    s.reset();
    let mut j = SMatrix::<f64, 2, 3>::zeros();
    j[(1, 2)] = f64::NAN;
    let e = s
        .level(&j, &SVector::repeat(1.0), &SVector::zeros())
        .unwrap_err();
    assert_eq!(
        e,
        Error::NonFinite {
            level: Some(0),
            input: Input::Jacobian,
            row: 1,
            col: 2
        }
    );
    assert_eq!(e.to_string(), "level 0: jacobian[1, 2] is NaN or infinite");
    // the solve stays failed, with a zero (safe) y, until reset
    assert_eq!(s.finish().unwrap_err(), e);
    assert_eq!(*s.y(), SVector::<f64, 3>::zeros());
    s.reset();
    s.level(
        &SMatrix::<f64, 1, 3>::new(1.0, 0.0, 0.0),
        &nalgebra::Vector1::new(1.0),
        &nalgebra::Vector1::new(1.0),
    )
    .unwrap();
    let e = s
        .level(
            &SMatrix::<f64, 1, 3>::new(0.0, 1.0, 0.0),
            &nalgebra::Vector1::new(1.5),
            &nalgebra::Vector1::new(1.0),
        )
        .unwrap_err();
    assert_eq!(
        e,
        Error::ActivationOutOfRange {
            level: 1,
            row: 0,
            value: 1.5
        }
    );
    assert!(e.to_string().contains("activation[0] = 1.5"));
    s.reset();
    s.least_priority(&SVector::repeat(1.0)).unwrap();
    let e = s
        .equality(
            &SMatrix::<f64, 1, 3>::zeros(),
            &nalgebra::Vector1::new(0.0),
            1.0,
        )
        .unwrap_err();
    assert_eq!(e, Error::LevelAfterLeastPriority { level: 1 });
    let e = Params::icat(1e-3, 0.0, 1.0).unwrap_err();
    assert!(e.to_string().contains("threshold"), "{e}");
    let e = Params::icat(1e-3, 1e-4, -1.0).unwrap_err();
    assert!(e.to_string().contains("eta"), "{e}");
}

#[test]
fn overflowing_levels_are_reported_not_propagated() {
    let mut s = Solver::<f64, 3>::new(Params::icat(1e-3, 1e-4, 1.0).unwrap());
    s.reset();
    let j = SMatrix::<f64, 2, 3>::new(1e200, 0.0, 0.0, 0.0, 1e200, 0.0);
    let e = s
        .level(&j, &SVector::repeat(1.0), &SVector::repeat(1.0))
        .unwrap_err();
    assert_eq!(e, Error::Overflow { level: 0 });
    // tiny Jacobians are below the drop: they give y = 0, not NaN
    s.reset();
    let j = SMatrix::<f64, 2, 3>::new(1e-150, 0.0, 0.0, 0.0, 1e-150, 0.0);
    s.level(&j, &SVector::repeat(1.0), &SVector::repeat(1e150))
        .unwrap();
    assert!(s.finish().unwrap().iter().all(|v| v.is_finite()));
}

#[test]
fn too_many_levels_is_an_error() {
    let mut s = Solver::<f64, 2, 2>::new(Params::icat(1e-3, 1e-4, 1.0).unwrap());
    s.reset();
    let j = SMatrix::<f64, 1, 2>::new(1.0, 0.0);
    let (a, x) = (nalgebra::Vector1::new(1.0), nalgebra::Vector1::new(1.0));
    s.level(&j, &a, &x).unwrap();
    s.level(&j, &a, &x).unwrap();
    assert_eq!(
        s.level(&j, &a, &x).unwrap_err(),
        Error::TooManyLevels { capacity: 2 }
    );
}

#[test]
fn every_non_finite_input_is_named_by_every_entry_point() {
    // a NaN or infinity in each input of each way to give a level: the error names the level,
    // the input and its row and column (a later overflow check would only say "overflow")
    use tpik::core::LevelRows;
    let nonfinite = |level, input, row, col| Error::NonFinite {
        level: Some(level),
        input,
        row,
        col,
    };
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        for params in [
            Params::icat(1e-3, 1e-4, 1.0).unwrap(),
            Params::paper(1e-3, 1e-4).unwrap(),
        ] {
            let mut s = Solver::<f64, 3>::new(params);
            let first = SMatrix::<f64, 1, 3>::new(1.0, 0.0, 0.0);
            let one = nalgebra::Vector1::new(1.0);
            let start = |s: &mut Solver<f64, 3>| {
                s.reset();
                s.equality(&first, &one, 1.0).unwrap();
            };
            let j = SMatrix::<f64, 2, 3>::new(0.0, 1.0, 0.0, 0.0, 0.0, 1.0);
            let mut x = SVector::<f64, 2>::repeat(0.5);
            x[1] = bad;
            start(&mut s);
            let e = s.level(&j, &SVector::repeat(1.0), &x).unwrap_err();
            assert_eq!(e, nonfinite(1, Input::Reference, 1, 0));
            start(&mut s);
            let e = s.equality(&j, &x, 1.0).unwrap_err();
            assert_eq!(e, nonfinite(1, Input::Reference, 1, 0));
            let mut jb = j;
            jb[(0, 2)] = bad;
            start(&mut s);
            let e = s.equality(&jb, &SVector::repeat(0.5), 1.0).unwrap_err();
            assert_eq!(e, nonfinite(1, Input::Jacobian, 0, 2));
            // run-time rows: the bad value in row 1's Jacobian, then in its reference
            for (second, x, want) in [
                ([0.0, 0.0, bad], 0.5, nonfinite(1, Input::Jacobian, 1, 2)),
                ([0.0, 0.0, 1.0], bad, nonfinite(1, Input::Reference, 1, 0)),
            ] {
                let mut rows = LevelRows::<f64, 3, 4>::new();
                rows.push(&SVector::from([0.0, 1.0, 0.0]), 1.0, 0.5)
                    .unwrap();
                rows.push(&SVector::from(second), 1.0, x).unwrap();
                start(&mut s);
                assert_eq!(s.level_rows(&rows).unwrap_err(), want);
                start(&mut s);
                assert_eq!(s.equality_rows(&rows, 1.0).unwrap_err(), want);
            }
            let mut w = SVector::<f64, 3>::repeat(1.0);
            w[2] = bad;
            start(&mut s);
            assert_eq!(
                s.least_priority(&w).unwrap_err(),
                nonfinite(1, Input::Weights, 2, 0)
            );
            start(&mut s);
            let e = s.equality(&j, &SVector::repeat(0.5), bad).unwrap_err();
            assert_eq!(e, nonfinite(1, Input::Activation, 0, 0));
            // and the solve stays failed with a safe y
            assert_eq!(s.finish().unwrap_err(), e);
            assert_eq!(*s.y(), SVector::<f64, 3>::zeros());
        }
    }
}
