//! Campaigns: the plan (sweeps, seeds, their errors), the rows (the same with one worker or
//! two, a diverging run a row with its error), stopping.

use std::sync::atomic::{AtomicBool, Ordering};

use tpik_sim::Scenario;
use tpik_sim::campaign::{self, CampaignError, Job, Options, Sweep};

fn float(v: f64) -> toml::Value {
    toml::Value::Float(v)
}

/// Short trident runs: 2 simulated seconds each.
fn short() -> Vec<(String, toml::Value)> {
    vec![("duration".into(), float(2.0))]
}

#[test]
fn a_range_sweep_has_its_count_of_evenly_spaced_values_both_ends_included() {
    let s = Sweep::parse("current.mean.0=0.0:0.3:4").unwrap();
    assert_eq!(s.key, "current.mean.0");
    let v: Vec<f64> = s.values.iter().map(|v| v.as_float().unwrap()).collect();
    assert_eq!(v.len(), 4);
    assert_eq!(v, [0.0, 0.1, 0.2, 0.3]);
    assert_eq!(v[3], 0.3, "the last value is STOP exactly");
    // the values a user reads: 0.1, not 0.09999999999999999
    let tenths = Sweep::parse("current.mean.0=0.0:0.6:7").unwrap();
    let v: Vec<f64> = tenths
        .values
        .iter()
        .map(|v| v.as_float().unwrap())
        .collect();
    assert_eq!(v, [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6]);
    let one = Sweep::parse("duration=5:9:1").unwrap();
    assert_eq!(one.values, vec![float(5.0)]);
    let list = Sweep::parse("vision.rate = 5, 10,20").unwrap();
    assert_eq!(list.key, "vision.rate");
    assert_eq!(
        list.values,
        vec![
            toml::Value::Integer(5),
            toml::Value::Integer(10),
            toml::Value::Integer(20)
        ]
    );
}

#[test]
fn a_bad_sweep_spec_is_an_error_naming_it_and_what_is_wrong() {
    for (spec, what) in [
        ("current.mean.0", "KEY=START"),
        ("=1,2", "dotted field path"),
        ("current..mean=1,2", "dotted field path"),
        ("duration=", "no values"),
        ("duration=1:2", "START:STOP:COUNT"),
        ("duration=1:x:3", "STOP `x`"),
        ("duration=1:2:0", "COUNT `0`"),
        ("duration=1:inf:3", "not a finite number"),
        ("duration=1,,2", "empty value"),
    ] {
        let e = Sweep::parse(spec).unwrap_err();
        let message = e.to_string();
        assert!(
            matches!(&e, CampaignError::Sweep { spec: s, .. } if s == spec)
                && message.contains(spec)
                && message.contains(what),
            "{spec}: {message}"
        );
    }
}

#[test]
fn seeds_are_read_as_ranges_or_one_seed() {
    assert_eq!(campaign::parse_seeds("0..200").unwrap(), 0..200);
    assert_eq!(campaign::parse_seeds("3..=5").unwrap(), 3..6);
    assert_eq!(campaign::parse_seeds("7").unwrap(), 7..8);
    for bad in ["5..5", "a..3", "", "1..-2", "3..1"] {
        let e = campaign::parse_seeds(bad).unwrap_err();
        assert!(e.to_string().contains(&format!("`{bad}`")), "{bad}: {e}");
    }
}

#[test]
fn the_plan_is_every_combination_seeds_fastest_and_checks_every_value_first() {
    let sweeps = [
        Sweep::parse("current.sigma=0,0.01").unwrap(),
        Sweep::parse("current.mean.0=0.0:0.2:3").unwrap(),
    ];
    let jobs = campaign::plan("trident", &[4, 5], &sweeps, &short()).unwrap();
    assert_eq!(jobs.len(), 2 * 3 * 2);
    let key = |j: &Job| {
        (
            j.overrides[1].1.to_string(),
            j.overrides[2].1.to_string(),
            j.seed,
        )
    };
    assert_eq!(key(&jobs[0]), ("0".into(), "0.0".into(), 4));
    assert_eq!(key(&jobs[1]), ("0".into(), "0.0".into(), 5));
    assert_eq!(key(&jobs[2]), ("0".into(), "0.1".into(), 4));
    assert_eq!(key(&jobs[11]), ("0.01".into(), "0.2".into(), 5));
    assert!(jobs.iter().all(|j| j.overrides[0].0 == "duration"));

    // a value the scenario refuses, named with its sweep before anything runs
    let refused = |spec: &str| {
        let sweep = [Sweep::parse(spec).unwrap()];
        campaign::plan("trident", &[0], &sweep, &[])
            .unwrap_err()
            .to_string()
    };
    for (spec, named) in [
        (
            "current.sigma=0.01,-1",
            &["sweep current.sigma = -1", "sigma >= 0"][..],
        ),
        ("current.speed=0:0.3:3", &["current.speed", "unknown field"]),
        ("current.mean.3=0,1", &["has 3 elements"]),
        ("seed=1,2", &["set by the campaign's seeds"]),
    ] {
        let message = refused(spec);
        assert!(
            named.iter().all(|n| message.contains(n)),
            "{spec}: {message}"
        );
    }
    assert!(matches!(
        campaign::plan("trident", &[], &[], &[]),
        Err(CampaignError::Seeds(_))
    ));
    assert!(matches!(
        campaign::plan("no_such_scenario", &[0], &[], &[]),
        Err(CampaignError::Scenario { value: None, .. })
    ));
}

#[test]
fn an_array_element_is_overridden_by_its_index() {
    let s = Scenario::load("trident", &[("current.mean.1".into(), float(-0.25))]).unwrap();
    let plain = Scenario::load("trident", &[]).unwrap();
    assert_eq!(s.current.mean[1], -0.25);
    assert_eq!(s.current.mean[0], plain.current.mean[0]);
    assert_eq!(s.current.mean[2], plain.current.mean[2]);
    let e = Scenario::load("trident", &[("current.mean.x".into(), float(1.0))]).unwrap_err();
    assert!(e.to_string().contains("`x` in `current.mean.x`"), "{e}");
    let e = Scenario::load("trident", &[("current.mean.0.a".into(), float(1.0))]).unwrap_err();
    assert!(e.to_string().contains("is a value, not a table"), "{e}");
}

#[test]
fn the_rows_are_the_same_with_one_worker_or_two_and_a_diverging_run_is_a_row_with_its_error() {
    // a current of 1e300 m/s makes the drag not a number: that run diverges at once
    let sweeps = [Sweep::parse("current.mean.0=0.1,1e300").unwrap()];
    let jobs = campaign::plan("trident", &[0, 1, 2], &sweeps, &short()).unwrap();
    let calls = std::sync::atomic::AtomicUsize::new(0);
    let count = |_: &campaign::Row, _: usize, total: usize| {
        assert_eq!(total, 6);
        calls.fetch_add(1, Ordering::Relaxed);
    };
    let one = campaign::run(
        &jobs,
        &Options {
            workers: 1,
            stop: None,
        },
        &count,
    );
    let two = campaign::run(
        &jobs,
        &Options {
            workers: 2,
            stop: None,
        },
        &count,
    );
    assert_eq!(calls.load(Ordering::Relaxed), 12);
    assert_eq!(one.len(), 6);
    let strip = |rows: &[campaign::Row]| -> Vec<campaign::Row> {
        rows.iter().map(campaign::Row::without_timing).collect()
    };
    assert_eq!(strip(&one), strip(&two));
    for (i, r) in one.iter().enumerate() {
        assert_eq!(r.index, i);
        assert_eq!(r.seed, [0, 1, 2][i % 3]);
        assert!(r.wall_time > 0.0);
        if i < 3 {
            assert_eq!(r.error, None, "run {i}");
            assert!((r.simulated - 2.0).abs() < 1e-9, "{}", r.simulated);
            assert!(r.final_error.is_finite() && r.min_joint_margin.is_finite());
            assert_eq!(r.overrides[1], ("current.mean.0".into(), "0.1".into()));
        } else {
            let e = r.error.as_deref().unwrap_or("");
            assert!(e.contains("diverged"), "run {i}: {e}");
            assert!(!r.success);
        }
    }
    // the seeds make different runs: the navigation noise differs
    assert_ne!(one[0].final_error, one[1].final_error);
    let csv = campaign::to_csv(&one);
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 7);
    assert!(
        lines[0].starts_with("index,scenario,seed,duration,current.mean.0,success,"),
        "{}",
        lines[0]
    );
    assert!(
        lines[4].contains("1e300") && lines[4].contains("diverged"),
        "{}",
        lines[4]
    );
    let summary = campaign::summary_json(&one, &["current.mean.0".into()], 1.0);
    assert_eq!(summary["runs"], 6);
    assert_eq!(summary["failed_to_simulate"].as_array().unwrap().len(), 3);
    assert_eq!(summary["success_by"]["current.mean.0"][1]["successes"], 0);
}

#[test]
fn a_stopped_campaign_returns_the_rows_it_finished_and_starts_no_more() {
    let jobs = campaign::plan("trident", &[0, 1, 2, 3], &[], &short()).unwrap();
    let stop = AtomicBool::new(false);
    let rows = campaign::run(
        &jobs,
        &Options {
            workers: 1,
            stop: Some(&stop),
        },
        &|_, _, _| stop.store(true, Ordering::Relaxed),
    );
    assert_eq!(rows.len(), 1);
    assert_eq!(rows[0].error, None);
    // set before a run: the run stops at its first step, with its error
    let row = campaign::run_one(0, &jobs[0], &stop);
    let e = row.error.unwrap_or_default();
    assert!(e.contains("stopped at t = 0.000 s"), "{e}");
}

#[test]
fn successful_runs_are_counted_timed_and_summarized_as_defined() {
    // 8 s cannot grasp (the grasp comes near 14 s); 30 s can, for every seed
    let sweeps = [Sweep::parse("duration=8,30").unwrap()];
    let jobs = campaign::plan("trident", &[0, 1, 2], &sweeps, &[]).unwrap();
    let rows = campaign::run(
        &jobs,
        &Options {
            workers: 2,
            stop: None,
        },
        &|_, _, _| {},
    );
    assert_eq!(rows.len(), 6);
    let tolerance = Scenario::load("trident", &[]).unwrap().goal.tolerance;
    for r in &rows[..3] {
        assert!(
            !r.success && r.goal_time.is_none() && r.error.is_none(),
            "{r:?}"
        );
        assert!(r.final_error > tolerance, "{r:?}");
    }
    let mut times = Vec::new();
    for r in &rows[3..] {
        assert!(r.success && r.error.is_none(), "{r:?}");
        let t = r.goal_time.expect("a successful run's goal time");
        assert!(t > 8.0 && t < 29.0, "{r:?}");
        // success as the scenario defines it, read from the row's own figures: at the goal
        // at the end, the joints inside their limits
        assert!(
            r.final_error < tolerance && r.min_joint_margin > 0.0,
            "{r:?}"
        );
        times.push(t);
    }
    // the seeds give different runs
    assert!(times[0] != times[1] || times[1] != times[2], "{times:?}");
    let s = campaign::summary_json(&rows, &["duration".into()], 6.0);
    assert_eq!(
        (s["runs"].as_u64(), s["successes"].as_u64()),
        (Some(6), Some(3))
    );
    assert_eq!(s["success_rate"].as_f64(), Some(0.5));
    assert_eq!(s["failed_to_simulate"].as_array().map(Vec::len), Some(0));
    let by = s["success_by"]["duration"].as_array().unwrap();
    let by: Vec<(f64, u64, u64, f64)> = by
        .iter()
        .map(|b| {
            (
                b["value"].as_str().unwrap().parse().unwrap(),
                b["runs"].as_u64().unwrap(),
                b["successes"].as_u64().unwrap(),
                b["success_rate"].as_f64().unwrap(),
            )
        })
        .collect();
    assert_eq!(by, [(8.0, 3, 0, 0.0), (30.0, 3, 3, 1.0)]);
    // the quantiles of three goal times: the smallest, the middle one, the nearest rank of
    // 90 % (the third of three), the largest
    let mut sorted = times.clone();
    sorted.sort_by(f64::total_cmp);
    let g = &s["goal_time"];
    assert_eq!(
        ["min", "median", "p90", "max"].map(|q| g[q].as_f64()),
        [sorted[0], sorted[1], sorted[2], sorted[2]].map(Some)
    );
    // the worst of every run, failed ones included
    let worst = |f: fn(&campaign::Row) -> f64| rows.iter().map(f).fold(f64::INFINITY, f64::min);
    assert_eq!(
        s["min_joint_margin"].as_f64(),
        Some(worst(|r| r.min_joint_margin))
    );
    assert_eq!(
        s["min_manipulability"].as_f64(),
        Some(worst(|r| r.min_manipulability))
    );
    let most = rows.iter().map(|r| r.max_qdot_step).fold(0.0, f64::max);
    assert_eq!(s["max_qdot_step"].as_f64(), Some(most));
    assert_eq!(s["runs_per_minute"].as_f64(), Some(60.0));
}
