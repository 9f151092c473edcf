//! `tpik.coop`: the cooperation policy of two agents carrying one object (tpik-core's
//! `coop`), on numpy arrays.

use nalgebra::{Matrix6, SMatrix, Vector6};
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyAny;

use crate::arrays::{matrix_any, matrix_into, vector};
use crate::dispatch::dispatch;
use crate::errors::{core, value};

/// Two (6,) arrays.
type Pair<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

fn regularization(lam: f64, threshold: f64) -> PyResult<tpik_core::Regularization<f64>> {
    tpik_core::Regularization::new(lam, threshold).map_err(core)
}

fn vector6(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vector6<f64>> {
    Ok(Vector6::from_column_slice(&vector(obj, name, Some(6))?))
}

fn matrix(obj: &Bound<'_, PyAny>, name: &str, rows: usize, cols: usize) -> PyResult<Vec<f64>> {
    let mut out = Vec::new();
    let r = matrix_into(obj, name, cols, &mut out)?;
    if r != rows {
        return Err(value(format!(
            "`{name}` must have shape ({rows}, {cols}), got ({r}, {cols})"
        )));
    }
    Ok(out)
}

fn matrix6(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Matrix6<f64>> {
    let m = matrix(obj, name, 6, 6)?;
    Ok(Matrix6::from_fn(|i, j| m[i * 6 + j]))
}

fn array6<'py>(py: Python<'py>, m: &Matrix6<f64>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let rows: Vec<Vec<f64>> = (0..6)
        .map(|i| (0..6).map(|j| m[(i, j)]).collect())
        .collect();
    PyArray2::from_vec2(py, &rows).map_err(|e| value(e.to_string()))
}

/// The projector onto the object velocities an agent can produce with its higher-priority
/// levels respected, H = (J_o Q)(J_o Q)^# (iCAT's regularized inverse with the bell of
/// height `lam` on [0, `threshold`]): `j_o` (6, n), `q` (n, n), the result (6, 6).
#[pyfunction]
#[pyo3(signature = (j_o, q, lam = 1e-4, threshold = 1e-2))]
fn feasible<'py>(
    py: Python<'py>,
    j_o: &Bound<'py, PyAny>,
    q: &Bound<'py, PyAny>,
    lam: f64,
    threshold: f64,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let mut j = Vec::new();
    let (rows, n) = matrix_any(j_o, "j_o", &mut j)?;
    if rows != 6 {
        return Err(value(format!(
            "`j_o` must have shape (6, n), got ({rows}, {n})"
        )));
    }
    let qm = matrix(q, "q", n, n)?;
    let reg = regularization(lam, threshold)?;
    let h = dispatch!(n, N => {
        let jm = SMatrix::<f64, 6, N>::from_fn(|r, c| j[r * N + c]);
        let qn = SMatrix::<f64, N, N>::from_fn(|r, c| qm[r * N + c]);
        tpik_core::coop::feasible(&jm, &qn, &reg).map_err(core)
    })
    .unwrap_or_else(|| {
        Err(value(format!(
            "`j_o` has {n} columns; tpik handles 1 to {}",
            crate::dispatch::MAX_DOF
        )))
    })?;
    array6(py, &h)
}

/// The weight μ = μ₀ + ‖ẋ̄ − ẋ‖ of an agent whose non-cooperative solve gives the object
/// velocity `own` where `desired` is asked for.
#[pyfunction]
fn weight(mu0: f64, desired: &Bound<'_, PyAny>, own: &Bound<'_, PyAny>) -> PyResult<f64> {
    Ok(tpik_core::coop::weight(
        mu0,
        &vector6(desired, "desired")?,
        &vector6(own, "own")?,
    ))
}

/// The weighted velocity x̂ = (μ_a ẋ_a + μ_b ẋ_b)/(μ_a + μ_b), (6,).
#[pyfunction]
fn blend<'py>(
    py: Python<'py>,
    x_a: &Bound<'py, PyAny>,
    mu_a: f64,
    x_b: &Bound<'py, PyAny>,
    mu_b: f64,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let x = tpik_core::coop::blend(&vector6(x_a, "x_a")?, mu_a, &vector6(x_b, "x_b")?, mu_b)
        .map_err(core)?;
    Ok(PyArray1::from_slice(py, x.as_slice()))
}

/// The cooperative velocities (x̃_a, x̃_b) = blkdiag(H_a, H_b)(I − C^#C)[x̂; x̂], C = [H_a −H_b],
/// C^# iCAT's regularized pseudo-inverse (bell of height `lam` on [0, `threshold`]).
#[pyfunction]
#[pyo3(signature = (h_a, h_b, x_hat, lam = 1e-4, threshold = 1e-2))]
fn project<'py>(
    py: Python<'py>,
    h_a: &Bound<'py, PyAny>,
    h_b: &Bound<'py, PyAny>,
    x_hat: &Bound<'py, PyAny>,
    lam: f64,
    threshold: f64,
) -> PyResult<Pair<'py>> {
    let (a, b) = tpik_core::coop::project(
        &matrix6(h_a, "h_a")?,
        &matrix6(h_b, "h_b")?,
        &vector6(x_hat, "x_hat")?,
        &regularization(lam, threshold)?,
    )
    .map_err(core)?;
    Ok((
        PyArray1::from_slice(py, a.as_slice()),
        PyArray1::from_slice(py, b.as_slice()),
    ))
}

pub(crate) fn register(parent: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = parent.py();
    let m = PyModule::new(py, "coop")?;
    m.add(
        "__doc__",
        "Two agents carrying one object: the cooperation policy's functions on numpy arrays.",
    )?;
    m.add_function(wrap_pyfunction!(feasible, &m)?)?;
    m.add_function(wrap_pyfunction!(weight, &m)?)?;
    m.add_function(wrap_pyfunction!(blend, &m)?)?;
    m.add_function(wrap_pyfunction!(project, &m)?)?;
    parent.add_submodule(&m)?;
    py.import("sys")?
        .getattr("modules")?
        .set_item("tpik._tpik.coop", &m)?;
    Ok(())
}
