//! `tpik.Robot`: a vehicle-manipulator model loaded from URDF, its kinematics.

use std::sync::Arc;

use nalgebra::Isometry3;
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyAny;

use tpik_core::dynamic::{self, AnyRobot};
use tpik_core::model::ManipulabilityRows;
use tpik_core::model::urdf::Names;

use crate::arrays::{pose, vector};
use crate::errors::{display, value};

/// A vehicle-manipulator model: a floating vehicle (the URDF's root link) carrying serial
/// arms. World ENU, vehicle FLU; `y = [q̇ (arm joints, in `joint_names` order); v (vehicle
/// frame: linear, angular)]`.
#[pyclass(module = "tpik._tpik", frozen)]
pub struct Robot {
    pub(crate) inner: Arc<dyn AnyRobot>,
    pub(crate) names: Arc<Names>,
    pub(crate) path: String,
}

impl Robot {
    pub(crate) fn frame(&self, frame: &Bound<'_, PyAny>) -> PyResult<usize> {
        if let Ok(name) = frame.extract::<String>() {
            return self.names.frame(&name).ok_or_else(|| {
                value(format!(
                    "`frame`: no link \"{name}\" in robot \"{}\" (links: {})",
                    self.names.robot,
                    self.names.frames.join(", ")
                ))
            });
        }
        if let Ok(i) = frame.extract::<usize>() {
            if i < self.names.frames.len() {
                return Ok(i);
            }
            return Err(value(format!(
                "`frame` index {i} is beyond the model's {} frames",
                self.names.frames.len()
            )));
        }
        Err(crate::errors::type_error(
            "`frame` must be a link name (str) or a frame index (int)",
        ))
    }

    fn state(
        &self,
        q: &Bound<'_, PyAny>,
        vehicle_pose: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<(Vec<f64>, Isometry3<f64>)> {
        let q = vector(q, "q", Some(self.inner.n() - 6))?;
        if let Some(i) = q.iter().position(|v| !v.is_finite()) {
            return Err(value(format!("`q`[{i}] is NaN or infinite")));
        }
        let v = match vehicle_pose {
            Some(p) => pose(p, "vehicle_pose")?,
            None => Isometry3::identity(),
        };
        Ok((q, v))
    }
}

pub(crate) fn to_matrix(m: &Isometry3<f64>) -> [[f64; 4]; 4] {
    let h = m.to_homogeneous();
    let mut out = [[0.0; 4]; 4];
    for (r, row) in out.iter_mut().enumerate() {
        for (c, v) in row.iter_mut().enumerate() {
            *v = h[(r, c)];
        }
    }
    out
}

pub(crate) fn rows_of(rows: &str) -> PyResult<ManipulabilityRows> {
    match rows {
        "full" => Ok(ManipulabilityRows::Full),
        "position" => Ok(ManipulabilityRows::Position),
        other => Err(value(format!(
            "`rows` must be \"full\" or \"position\", got {other:?}"
        ))),
    }
}

#[pymethods]
impl Robot {
    /// Loads a model from a URDF file (the root link is the vehicle).
    #[staticmethod]
    fn from_urdf(py: Python<'_>, path: &str) -> PyResult<Self> {
        let path = path.to_string();
        py.detach(|| {
            let (inner, names) = dynamic::load(&path).map_err(display)?;
            Ok(Robot {
                inner,
                names: Arc::new(names),
                path: path.clone(),
            })
        })
    }

    /// The robot's name.
    #[getter]
    fn name(&self) -> String {
        self.names.robot.clone()
    }

    /// Number of arm joints.
    #[getter]
    fn dof(&self) -> usize {
        self.inner.n() - 6
    }

    /// Dimension of y: arm joints + 6.
    #[getter]
    fn n_dof(&self) -> usize {
        self.inner.n()
    }

    /// Arm joint names, in q's order.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.names.joints.clone()
    }

    /// Link (frame) names; frame 0 is the vehicle.
    #[getter]
    fn frame_names(&self) -> Vec<String> {
        self.names.frames.clone()
    }

    /// Lower joint limits (-inf for continuous joints).
    #[getter]
    fn lower_limits<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.inner.limits().iter().map(|l| l.0).collect())
    }

    /// Upper joint limits (inf for continuous joints).
    #[getter]
    fn upper_limits<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.inner.limits().iter().map(|l| l.1).collect())
    }

    /// Joint velocity limits (inf when the URDF gives none).
    #[getter]
    fn velocity_limits<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.inner.limits().iter().map(|l| l.2).collect())
    }

    /// The URDF file.
    #[getter]
    fn path(&self) -> String {
        self.path.clone()
    }

    /// The world pose (4×4) of `frame` (name or index) for joint positions `q` and the
    /// vehicle's pose (4×4, identity when omitted).
    #[pyo3(signature = (frame, q, vehicle_pose = None))]
    fn forward_kinematics<'py>(
        &self,
        py: Python<'py>,
        frame: &Bound<'_, PyAny>,
        q: &Bound<'_, PyAny>,
        vehicle_pose: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let f = self.frame(frame)?;
        let (q, v) = self.state(q, vehicle_pose)?;
        let m = to_matrix(&self.inner.pose(f, &q, &v).map_err(display)?);
        PyArray1::from_vec(py, m.iter().flatten().copied().collect()).reshape([4, 4])
    }

    /// The geometric Jacobian (6 × n_dof) of `frame`: rows 0-2 the world linear velocity of
    /// its origin, rows 3-5 its world angular velocity, with respect to y.
    #[pyo3(signature = (frame, q, vehicle_pose = None))]
    fn jacobian<'py>(
        &self,
        py: Python<'py>,
        frame: &Bound<'_, PyAny>,
        q: &Bound<'_, PyAny>,
        vehicle_pose: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let f = self.frame(frame)?;
        let (q, v) = self.state(q, vehicle_pose)?;
        let j = self.inner.jacobian(f, &q, &v).map_err(display)?;
        let n = self.inner.n();
        PyArray1::from_vec(py, j).reshape([6, n])
    }

    /// Manipulability μ of the chain to `frame` and its gradient (n_dof,) with respect to y
    /// (zero in the vehicle part). `rows`: "full" (6 rows) or "position" (3).
    #[pyo3(signature = (frame, q, rows = "full"))]
    fn manipulability<'py>(
        &self,
        py: Python<'py>,
        frame: &Bound<'_, PyAny>,
        q: &Bound<'_, PyAny>,
        rows: &str,
    ) -> PyResult<(f64, Bound<'py, PyArray1<f64>>)> {
        let f = self.frame(frame)?;
        let (q, _) = self.state(q, None)?;
        let (mu, g) = self
            .inner
            .manipulability(f, &q, rows_of(rows)?)
            .map_err(display)?;
        Ok((mu, PyArray1::from_vec(py, g)))
    }

    fn __repr__(&self) -> String {
        format!(
            "Robot(name={:?}, dof={}, frames={})",
            self.names.robot,
            self.inner.n() - 6,
            self.names.frames.len()
        )
    }
}
