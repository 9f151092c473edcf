//! Reading numpy arguments, with errors that name the argument and what was expected.

use numpy::{PyArrayDescrMethods, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyAny;

use crate::errors::{type_error, value};

fn float_array<'py>(obj: &Bound<'py, PyAny>, name: &str, ndim: usize) -> PyResult<()> {
    let Ok(arr) = obj.cast::<numpy::PyUntypedArray>() else {
        return Err(type_error(format!(
            "`{name}` must be a numpy array of float64 with {ndim} dimension(s), got {}",
            obj.get_type().name()?
        )));
    };
    if !arr.dtype().is_equiv_to(&numpy::dtype::<f64>(obj.py())) {
        return Err(type_error(format!(
            "`{name}` must have dtype float64, got {}",
            arr.dtype()
        )));
    }
    if arr.ndim() != ndim {
        return Err(value(format!(
            "`{name}` must have {ndim} dimension(s), got shape {:?}",
            arr.shape()
        )));
    }
    Ok(())
}

/// A float64 vector of length `len` (any length when `None`).
pub(crate) fn vector(obj: &Bound<'_, PyAny>, name: &str, len: Option<usize>) -> PyResult<Vec<f64>> {
    float_array(obj, name, 1)?;
    let a: PyReadonlyArray1<f64> = obj.extract()?;
    let v: Vec<f64> = a.as_array().iter().copied().collect();
    if let Some(n) = len
        && v.len() != n
    {
        return Err(value(format!(
            "`{name}` must have shape ({n},), got ({},)",
            v.len()
        )));
    }
    Ok(v)
}

/// A float64 matrix with `cols` columns, row-major, and its row count.
pub(crate) fn matrix(
    obj: &Bound<'_, PyAny>,
    name: &str,
    cols: usize,
) -> PyResult<(Vec<f64>, usize)> {
    float_array(obj, name, 2)?;
    let a: PyReadonlyArray2<f64> = obj.extract()?;
    let view = a.as_array();
    let (r, c) = view.dim();
    if c != cols {
        return Err(value(format!(
            "`{name}` must have shape (m, {cols}), got ({r}, {c})"
        )));
    }
    Ok((view.iter().copied().collect(), r))
}

/// A 4×4 homogeneous transform as an isometry (its rotation block must be a rotation).
pub(crate) fn pose(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<nalgebra::Isometry3<f64>> {
    float_array(obj, name, 2)?;
    let a: PyReadonlyArray2<f64> = obj.extract()?;
    let m = a.as_array();
    if m.dim() != (4, 4) {
        return Err(value(format!(
            "`{name}` must be a 4×4 transform, got shape {:?}",
            m.dim()
        )));
    }
    if m.iter().any(|v| !v.is_finite()) {
        return Err(value(format!("`{name}` holds NaN or infinite entries")));
    }
    let r = nalgebra::Matrix3::from_fn(|i, j| m[[i, j]]);
    if (r.transpose() * r - nalgebra::Matrix3::identity()).norm() > 1e-6 || r.determinant() < 0.0 {
        return Err(value(format!(
            "`{name}`'s top-left 3×3 block must be a rotation"
        )));
    }
    let rot = nalgebra::Rotation3::from_matrix_unchecked(r);
    Ok(nalgebra::Isometry3::from_parts(
        nalgebra::Translation3::new(m[[0, 3]], m[[1, 3]], m[[2, 3]]),
        nalgebra::UnitQuaternion::from_rotation_matrix(&rot),
    ))
}
