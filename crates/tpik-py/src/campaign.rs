//! `tpik.sim`'s campaign functions: the plan and the runs of `tpik_sim::campaign`, and the
//! wait for long work that Ctrl-C can interrupt.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::Duration;

use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::{PyAny, PyDict, PyList};

use tpik_sim::campaign::{self, Job, Options, Sweep};

use crate::errors::value;
use crate::sim::{override_fields, scenario_name, toml_value};

/// Runs `work` on a thread of its own while this one, the GIL released, waits for it and
/// checks for signals every 50 ms: on Ctrl-C (or any signal handler raising) `stop` is set,
/// the work is waited for (it stops at its next physics step) and the handler's exception
/// (`KeyboardInterrupt`) raised. An interrupt pending before the call, or arriving as the
/// work finishes, is raised too: whenever it came during the call, the call raises it.
pub(crate) fn interruptible<R: Send>(
    py: Python<'_>,
    work: impl FnOnce(&AtomicBool) -> R + Send,
) -> PyResult<R> {
    py.check_signals()?;
    let stop = AtomicBool::new(false);
    std::thread::scope(|s| {
        let (tx, rx) = mpsc::channel();
        let stop = &stop;
        s.spawn(move || {
            let _ = tx.send(work(stop));
        });
        let mut rx = rx;
        loop {
            // the receiver is Send, not Sync: it goes into the GIL-free closure and back
            let (got, back) = py.detach(move || (rx.recv_timeout(Duration::from_millis(50)), rx));
            rx = back;
            match got {
                Ok(r) => return py.check_signals().map(|()| r),
                Err(mpsc::RecvTimeoutError::Disconnected) => {
                    return Err(PyRuntimeError::new_err("the simulation thread panicked"));
                }
                Err(mpsc::RecvTimeoutError::Timeout) => {
                    if let Err(e) = py.check_signals() {
                        stop.store(true, Ordering::Relaxed);
                        let _ = py.detach(move || rx.recv());
                        return Err(e);
                    }
                }
            }
        }
    })
}

/// For the tests of [`interruptible`]: simulates Ctrl-C (`PyErr_SetInterrupt`, what
/// `_thread.interrupt_main` calls) at ``at`` = ``"before"`` the work starts, ``"during"`` it
/// (from its thread, which then waits for its stop flag) or ``"after"`` it (from its thread,
/// as it finishes). Returns ``(raised, started, saw_stop)``: the name of the exception the
/// call raised (or ``None``), whether the work ran, whether it saw its stop flag. Work that
/// waits for a stop that never comes gives up after 60 s (a hang, not a result).
#[pyfunction]
fn _interrupt_probe(py: Python<'_>, at: &str) -> PyResult<(Option<String>, bool, bool)> {
    let interrupt = || unsafe { pyo3::ffi::PyErr_SetInterrupt() };
    let started = AtomicBool::new(false);
    let saw_stop = AtomicBool::new(false);
    let wait_for_stop = |stop: &AtomicBool| {
        started.store(true, Ordering::Relaxed);
        let start = std::time::Instant::now();
        while !stop.load(Ordering::Relaxed) {
            if start.elapsed() > Duration::from_secs(60) {
                return;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        saw_stop.store(true, Ordering::Relaxed);
    };
    let result = match at {
        "before" => {
            interrupt();
            interruptible(py, wait_for_stop)
        }
        "during" => interruptible(py, |stop| {
            interrupt();
            wait_for_stop(stop)
        }),
        "after" => interruptible(py, |stop| {
            started.store(true, Ordering::Relaxed);
            interrupt();
            saw_stop.store(stop.load(Ordering::Relaxed), Ordering::Relaxed);
        }),
        other => {
            return Err(crate::errors::value(format!(
                "`at` {other:?}: expected 'before', 'during' or 'after'"
            )));
        }
    };
    let raised = match result {
        Ok(()) => None,
        Err(e) => Some(e.get_type(py).name()?.to_string()),
    };
    Ok((
        raised,
        started.load(Ordering::Relaxed),
        saw_stop.load(Ordering::Relaxed),
    ))
}

/// A job as Python holds it: its seed and its overrides.
type PyJob<'py> = (u64, Vec<(String, Bound<'py, PyAny>)>);

/// A TOML value as the Python value it came from.
fn py_value<'py>(py: Python<'py>, v: &toml::Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        toml::Value::Boolean(b) => b.into_pyobject(py)?.to_owned().into_any(),
        toml::Value::Integer(i) => i.into_pyobject(py)?.into_any(),
        toml::Value::Float(f) => f.into_pyobject(py)?.into_any(),
        toml::Value::Array(a) => {
            let items = a
                .iter()
                .map(|x| py_value(py, x))
                .collect::<PyResult<Vec<_>>>()?;
            PyList::new(py, items)?.into_any()
        }
        other => other.to_string().into_pyobject(py)?.into_any(),
    })
}

/// The campaign's runs: every combination of the sweeps' values (the first varies slowest)
/// for every seed, as ``(seed, [(key, value), ...])``; every value is checked against the
/// scenario first (``ValueError`` naming the sweep and value).
#[pyfunction]
#[pyo3(signature = (scenario, seeds, sweeps, overrides = None))]
fn campaign_plan<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyAny>,
    seeds: Vec<u64>,
    sweeps: Vec<(String, Bound<'py, PyAny>)>,
    overrides: Option<&Bound<'py, PyDict>>,
) -> PyResult<Vec<PyJob<'py>>> {
    let scenario = scenario_name(scenario)?;
    let mut parsed = Vec::with_capacity(sweeps.len());
    for (given, values) in &sweeps {
        let key = given.replace("__", ".");
        let sweep = if let Ok(spec) = values.extract::<String>() {
            Sweep::parse(&format!("{key}={spec}")).map_err(|e| value(e.to_string()))?
        } else {
            let values = values
                .try_iter()
                .map_err(|_| {
                    value(format!(
                        "sweep `{key}`: expected a list of values or a \"START:STOP:COUNT\" string"
                    ))
                })?
                .map(|v| toml_value(&v?, given))
                .collect::<PyResult<Vec<_>>>()?;
            Sweep { key, values }
        };
        parsed.push(sweep);
    }
    let fixed = override_fields(overrides)?;
    let jobs = py
        .detach(|| campaign::plan(&scenario, &seeds, &parsed, &fixed))
        .map_err(|e| value(e.to_string()))?;
    jobs.iter()
        .map(|j| {
            let o = j
                .overrides
                .iter()
                .map(|(k, v)| Ok((k.clone(), py_value(py, v)?)))
                .collect::<PyResult<Vec<_>>>()?;
            Ok((j.seed, o))
        })
        .collect()
}

/// Runs the jobs of :func:`campaign_plan` (``first`` is the first one's place in the whole
/// plan) on ``workers`` threads (0: every core), the GIL released; returns one dict per run
/// in order. Ctrl-C stops the runs and raises ``KeyboardInterrupt``.
#[pyfunction]
#[pyo3(signature = (scenario, jobs, first = 0, workers = 0))]
fn campaign_run<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyAny>,
    jobs: Vec<PyJob<'py>>,
    first: usize,
    workers: usize,
) -> PyResult<Vec<Bound<'py, PyDict>>> {
    let scenario = scenario_name(scenario)?;
    let jobs: Vec<Job> = jobs
        .iter()
        .map(|(seed, o)| {
            Ok(Job {
                scenario: scenario.clone(),
                seed: *seed,
                overrides: o
                    .iter()
                    .map(|(k, v)| Ok((k.clone(), toml_value(v, k)?)))
                    .collect::<PyResult<_>>()?,
            })
        })
        .collect::<PyResult<_>>()?;
    let rows = interruptible(py, |stop| {
        campaign::run(
            &jobs,
            &Options {
                workers,
                stop: Some(stop),
            },
            &|_, _, _| {},
        )
    })?;
    rows.iter()
        .map(|r| {
            let d = PyDict::new(py);
            d.set_item("index", first + r.index)?;
            d.set_item("scenario", &r.scenario)?;
            d.set_item("seed", r.seed)?;
            for (k, v) in &jobs[r.index].overrides {
                d.set_item(k, py_value(py, v)?)?;
            }
            d.set_item("success", r.success)?;
            d.set_item("goal_time", r.goal_time)?;
            d.set_item("min_joint_margin", r.min_joint_margin)?;
            d.set_item("min_manipulability", r.min_manipulability)?;
            d.set_item("max_qdot_step", r.max_qdot_step)?;
            d.set_item("final_error", r.final_error)?;
            d.set_item("max_closure", r.max_closure)?;
            d.set_item("simulated", r.simulated)?;
            d.set_item("wall_time", r.wall_time)?;
            d.set_item("error", r.error.as_deref())?;
            Ok(d)
        })
        .collect()
}

/// Adds the campaign functions to `tpik._tpik.sim`.
pub(crate) fn add(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(campaign_plan, m)?)?;
    m.add_function(wrap_pyfunction!(campaign_run, m)?)?;
    m.add_function(wrap_pyfunction!(_interrupt_probe, m)?)?;
    Ok(())
}
