//! Reading numpy arguments, with errors that name the argument and what was expected.

use numpy::{
    PyArray, PyArrayDescrMethods, PyArrayMethods, PyReadonlyArray, PyReadonlyArray2,
    PyUntypedArrayMethods,
};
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
            "`{name}` must have {ndim} dimension(s), got shape {}",
            shape_text(arr.shape())
        )));
    }
    Ok(())
}

/// Appends the entries of a float64 array (row-major) to `out`; returns its shape. The common
/// case, a C-contiguous float64 ndarray of the right dimension, is one type check and one copy;
/// anything else gets `float_array`'s diagnosis.
fn extend<D: numpy::ndarray::Dimension>(
    obj: &Bound<'_, PyAny>,
    name: &str,
    out: &mut Vec<f64>,
) -> PyResult<Vec<usize>> {
    if let Ok(a) = obj.cast::<PyArray<f64, D>>() {
        // SAFETY: the slice is copied at once, with the GIL held throughout (`Bound`). Rust
        // code can hold a mutable view of a numpy array only under the GIL (rust-numpy's
        // `PyReadwriteArray` is tied to it), so none exists while this function runs; this
        // skips the borrow-tracking round trip (~80 ns per array) and nothing else.
        // `as_slice` also accepts Fortran order, whose memory is not row-major.
        if a.is_c_contiguous()
            && let Ok(s) = unsafe { a.as_slice() }
        {
            out.extend_from_slice(s);
            return Ok(a.shape().to_vec());
        }
    }
    let ro: PyReadonlyArray<f64, D> = match obj.cast::<PyArray<f64, D>>() {
        Ok(a) => a
            .try_readonly()
            .map_err(|e| value(format!("`{name}` cannot be read: {e}")))?,
        Err(_) => {
            float_array(obj, name, D::NDIM.unwrap_or(0))?;
            obj.extract()?
        }
    };
    out.extend(ro.as_array().iter().copied());
    Ok(ro.shape().to_vec())
}

/// Appends a float64 vector of length `len` (any length when `None`) to `out`; returns its
/// length. On error `out` is as it was.
pub(crate) fn vector_into(
    obj: &Bound<'_, PyAny>,
    name: &str,
    len: Option<usize>,
    out: &mut Vec<f64>,
) -> PyResult<usize> {
    let start = out.len();
    let n = extend::<numpy::Ix1>(obj, name, out)?[0];
    if let Some(want) = len
        && n != want
    {
        out.truncate(start);
        return Err(value(format!(
            "`{name}` must have shape ({want},), got ({n},)"
        )));
    }
    Ok(n)
}

/// A float64 vector of length `len` (any length when `None`).
pub(crate) fn vector(obj: &Bound<'_, PyAny>, name: &str, len: Option<usize>) -> PyResult<Vec<f64>> {
    let mut v = Vec::new();
    vector_into(obj, name, len, &mut v)?;
    Ok(v)
}

/// Appends a float64 matrix with `cols` columns, row-major, to `out`; returns its row count.
/// On error `out` is as it was.
pub(crate) fn matrix_into(
    obj: &Bound<'_, PyAny>,
    name: &str,
    cols: usize,
    out: &mut Vec<f64>,
) -> PyResult<usize> {
    let start = out.len();
    let shape = extend::<numpy::Ix2>(obj, name, out)?;
    let (r, c) = (shape[0], shape[1]);
    if c != cols {
        out.truncate(start);
        return Err(value(format!(
            "`{name}` must have shape (m, {cols}), got ({r}, {c})"
        )));
    }
    Ok(r)
}

/// Appends a float64 matrix of any shape, row-major, to `out`; returns (rows, columns).
pub(crate) fn matrix_any(
    obj: &Bound<'_, PyAny>,
    name: &str,
    out: &mut Vec<f64>,
) -> PyResult<(usize, usize)> {
    let shape = extend::<numpy::Ix2>(obj, name, out)?;
    Ok((shape[0], shape[1]))
}

/// How far from unit a `(position, quaternion)` pose's quaternion may be (tpik-rt's and
/// tpik-ros2's bound on the wire).
const UNIT_TOLERANCE: f64 = 1e-6;

/// A pose: a 4×4 homogeneous transform (its rotation block must be a rotation), or a tuple
/// `(position (3,), quaternion (4,) as x, y, z, w)`, the quaternion taken as given when it
/// is a unit one to rounding (`tpik_core::model::pose_xyzw`, as tpik-rt and tpik-ros2 take
/// theirs off the wire).
pub(crate) fn pose(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<nalgebra::Isometry3<f64>> {
    if let Ok(pair) = obj.cast::<pyo3::types::PyTuple>() {
        if pair.len() != 2 {
            return Err(value(format!(
                "`{name}` as a tuple must be (position, quaternion), got {} items",
                pair.len()
            )));
        }
        let p = vector(&pair.get_item(0)?, &format!("{name}[0]"), Some(3))?;
        let q = vector(&pair.get_item(1)?, &format!("{name}[1]"), Some(4))?;
        if p.iter().chain(&q).any(|v| !v.is_finite()) {
            return Err(value(format!("`{name}` holds NaN or infinite entries")));
        }
        let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
        if (norm - 1.0).abs() > UNIT_TOLERANCE {
            return Err(value(format!(
                "`{name}[1]` must be a unit quaternion (x, y, z, w), its norm is {norm}"
            )));
        }
        return Ok(tpik_core::model::pose_xyzw(
            [p[0], p[1], p[2]],
            [q[0], q[1], q[2], q[3]],
        ));
    }
    float_array(obj, name, 2)?;
    let a: PyReadonlyArray2<f64> = obj.extract()?;
    let m = a.as_array();
    if m.dim() != (4, 4) {
        return Err(value(format!(
            "`{name}` must be a 4×4 transform, got shape {}",
            shape_text(&[m.dim().0, m.dim().1])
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

/// A shape as numpy prints it: `(13,)`, `(3, 3)`.
pub(crate) fn shape_text(shape: &[usize]) -> String {
    match shape {
        [n] => format!("({n},)"),
        _ => {
            let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
            format!("({})", dims.join(", "))
        }
    }
}
