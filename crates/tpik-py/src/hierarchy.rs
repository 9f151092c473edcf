//! `tpik.Hierarchy`: the engine of tpik-core for a run-time number of degrees of freedom.

use nalgebra::SVector;
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyAny;

use tpik_core::{LevelKind, LevelRows, Params, Solver};

use crate::arrays::{matrix_into, vector, vector_into};
use crate::dispatch::{MAX_DOF, dispatch};
use crate::errors::{core, value};

/// Levels a hierarchy holds (the least-priority one included).
pub(crate) const MAX_LEVELS: usize = 16;
/// Active rows a level holds.
pub(crate) const MAX_ROWS: usize = 32;

/// One level's diagnostics, after `solve`.
#[pyclass(module = "tpik._tpik", get_all, frozen)]
#[derive(Clone, Debug)]
pub struct LevelReport {
    /// Position in the hierarchy (0 = highest priority).
    pub index: usize,
    /// "inequality", "equality" or "least_priority".
    pub kind: &'static str,
    /// Rows given.
    pub rows: usize,
    /// Rows with a non-zero activation.
    pub active_rows: usize,
    /// Largest activation.
    pub max_activation: f64,
    /// ‖A ẋ‖.
    pub requested: f64,
    /// ‖A J y‖ after this level.
    pub achieved: f64,
    /// ‖A (ẋ − J y)‖ after this level.
    pub residual: f64,
    /// Numerical rank of the level's projected task.
    pub rank: usize,
    /// Directions where the regularization bell was non-zero.
    pub regularized: usize,
    /// Largest penalty applied.
    pub max_penalty: f64,
    /// Whether an eigen-decomposition was needed.
    pub eigen_fallback: bool,
    /// Factor the saturation applied to the level's increment.
    pub saturation: f64,
}

#[pymethods]
impl LevelReport {
    /// Whether every activation was zero.
    #[getter]
    fn skipped(&self) -> bool {
        self.active_rows == 0
    }

    fn __repr__(&self) -> String {
        format!(
            "LevelReport(index={}, kind='{}', rows={}, active_rows={}, requested={:.4e}, achieved={:.4e}, residual={:.4e}, rank={}, regularized={})",
            self.index,
            self.kind,
            self.rows,
            self.active_rows,
            self.requested,
            self.achieved,
            self.residual,
            self.rank,
            self.regularized
        )
    }
}

impl From<&tpik_core::LevelReport<f64>> for LevelReport {
    fn from(r: &tpik_core::LevelReport<f64>) -> Self {
        Self {
            index: r.index,
            kind: match r.kind {
                LevelKind::Inequality => "inequality",
                LevelKind::Equality => "equality",
                LevelKind::LeastPriority => "least_priority",
            },
            rows: r.rows,
            active_rows: r.active_rows,
            max_activation: r.max_activation,
            requested: r.requested,
            achieved: r.achieved,
            residual: r.residual,
            rank: r.rank,
            regularized: r.regularized,
            max_penalty: r.max_penalty,
            eigen_fallback: r.eigen_fallback,
            saturation: r.saturation,
        }
    }
}

#[derive(Clone, Debug)]
enum Kind {
    Rows,
    Equality(f64),
    LeastPriority,
}

/// A level's place in the hierarchy's pool of numbers: `J` (row-major `m × n`), then the
/// activations (`m`), then the references (`m`); the least-priority level holds its `n`
/// weights.
#[derive(Clone, Debug)]
struct Level {
    at: usize,
    m: usize,
    kind: Kind,
}

trait DynSolver: Send + Sync {
    fn solve(
        &mut self,
        pool: &[f64],
        levels: &[Level],
        bounds: Option<&(Vec<f64>, Vec<f64>, f64)>,
    ) -> tpik_core::Result<Vec<f64>>;
    fn reports(&self) -> Vec<LevelReport>;
}

struct Typed<const N: usize> {
    solver: Solver<f64, N, MAX_LEVELS, MAX_ROWS>,
    rows: LevelRows<f64, N, MAX_ROWS>,
}

impl<const N: usize> DynSolver for Typed<N> {
    fn solve(
        &mut self,
        pool: &[f64],
        levels: &[Level],
        bounds: Option<&(Vec<f64>, Vec<f64>, f64)>,
    ) -> tpik_core::Result<Vec<f64>> {
        match bounds {
            Some((lo, hi, floor)) => self.solver.set_bounds(
                &SVector::from_column_slice(lo),
                &SVector::from_column_slice(hi),
                *floor,
            )?,
            None => self.solver.clear_bounds(),
        }
        self.solver.reset();
        for l in levels {
            if let Kind::LeastPriority = l.kind {
                self.solver
                    .least_priority(&SVector::from_column_slice(&pool[l.at..l.at + N]))?;
                continue;
            }
            let (j, ax) = pool[l.at..l.at + l.m * (N + 2)].split_at(l.m * N);
            let (a, x) = ax.split_at(l.m);
            self.rows.clear();
            for r in 0..l.m {
                let row = SVector::<f64, N>::from_column_slice(&j[r * N..(r + 1) * N]);
                self.rows.push(&row, a[r], x[r])?;
            }
            match l.kind {
                Kind::Equality(alpha) => self.solver.equality_rows(&self.rows, alpha)?,
                _ => self.solver.level_rows(&self.rows)?,
            };
        }
        Ok(self.solver.finish()?.iter().copied().collect())
    }

    fn reports(&self) -> Vec<LevelReport> {
        self.solver
            .reports()
            .iter()
            .map(LevelReport::from)
            .collect()
    }
}

/// A strict hierarchy of levels over `n_dof` velocities, solved by iCAT or by the paper's form.
///
/// >>> h = tpik.Hierarchy(13, algorithm="icat", lam=1e-3, threshold=1e-4, eta=1.0)
/// >>> h.add_level(J, activation, reference)   # J (m, n), activation (m,), reference (m,)
/// >>> y = h.solve()                            # (n,) float64
/// >>> h.clear()
#[pyclass(module = "tpik._tpik")]
pub struct Hierarchy {
    n: usize,
    algorithm: &'static str,
    params: Params<f64>,
    levels: Vec<Level>,
    /// Every level's numbers, in order (kept allocated across `clear`).
    pool: Vec<f64>,
    bounds: Option<(Vec<f64>, Vec<f64>, f64)>,
    solver: Box<dyn DynSolver>,
}

impl Hierarchy {
    /// Appends a level whose numbers `read` appends to the pool (returning its row count
    /// and kind); on any error the hierarchy is as it was.
    fn push(
        &mut self,
        read: impl FnOnce(&mut Vec<f64>) -> PyResult<(usize, Kind)>,
    ) -> PyResult<()> {
        if self.levels.len() >= MAX_LEVELS {
            return Err(value(format!(
                "a hierarchy holds at most {MAX_LEVELS} levels"
            )));
        }
        if matches!(
            self.levels.last(),
            Some(Level {
                kind: Kind::LeastPriority,
                ..
            })
        ) {
            return Err(value(
                "the least-priority level must be the last: call clear() to start again",
            ));
        }
        let at = self.pool.len();
        match read(&mut self.pool) {
            Ok((m, kind)) => {
                self.levels.push(Level { at, m, kind });
                Ok(())
            }
            Err(e) => {
                self.pool.truncate(at);
                Err(e)
            }
        }
    }
}

/// Appends a level's `jacobian` (m, n) to the pool; returns m (at most `MAX_ROWS`).
fn rows(jacobian: &Bound<'_, PyAny>, n: usize, pool: &mut Vec<f64>) -> PyResult<usize> {
    let m = matrix_into(jacobian, "jacobian", n, pool)?;
    if m > MAX_ROWS {
        return Err(value(format!(
            "`jacobian` has {m} rows, a level holds at most {MAX_ROWS}"
        )));
    }
    Ok(m)
}

fn check_finite(name: &str, v: &[f64], cols: usize) -> PyResult<()> {
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(if cols > 1 {
            value(format!(
                "`{name}` holds NaN or infinite entries, at [{}, {}]",
                i / cols,
                i % cols
            ))
        } else {
            value(format!("`{name}` holds NaN or infinite entries, at [{i}]"))
        });
    }
    Ok(())
}

#[pymethods]
impl Hierarchy {
    /// `algorithm`: "icat" or "paper"; `lam`, `threshold`: the regularization bell (the
    /// threshold is compared with squared singular values); `eta`: iCAT's η.
    #[new]
    #[pyo3(signature = (n_dof, algorithm = "icat", lam = 1e-3, threshold = 1e-4, eta = 1.0))]
    fn new(n_dof: usize, algorithm: &str, lam: f64, threshold: f64, eta: f64) -> PyResult<Self> {
        let (algorithm, params) = match algorithm {
            "icat" => ("icat", Params::icat(lam, threshold, eta)),
            "paper" => ("paper", Params::paper(lam, threshold)),
            other => {
                return Err(value(format!(
                    "`algorithm` must be \"icat\" or \"paper\", got {other:?}"
                )));
            }
        };
        // the core names the bell height `lambda`; from Python it is the argument `lam`
        let params = params.map_err(|e| match e {
            tpik_core::Error::InvalidParameter {
                name: "lambda",
                value: got,
                expected,
            } => value(format!("parameter `lam` = {got}: expected {expected}")),
            e => core(e),
        })?;
        let solver: Box<dyn DynSolver> = dispatch!(n_dof, N => Box::new(Typed::<N> {
            solver: Solver::new(params),
            rows: LevelRows::new(),
        }) as Box<dyn DynSolver>)
        .ok_or_else(|| {
            value(format!(
                "`n_dof` must be between 1 and {MAX_DOF}, got {n_dof}"
            ))
        })?;
        Ok(Self {
            n: n_dof,
            algorithm,
            params,
            levels: Vec::with_capacity(MAX_LEVELS),
            pool: Vec::new(),
            bounds: None,
            solver,
        })
    }

    /// Adds a level below the others: rows `J` (m, n) with their own activations (m,) in
    /// [0, 1] and reference rates (m,). iCAT solves it as one level with A = diag(activation);
    /// the paper's form row by row (eqs. 13-20). `J = I`, ones and zeros last is the
    /// least-priority minimization.
    fn add_level(
        &mut self,
        jacobian: &Bound<'_, PyAny>,
        activation: &Bound<'_, PyAny>,
        reference: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        let n = self.n;
        self.push(|pool| {
            let at = pool.len();
            let m = rows(jacobian, n, pool)?;
            vector_into(activation, "activation", Some(m), pool)?;
            vector_into(reference, "reference", Some(m), pool)?;
            let (j, ax) = pool[at..].split_at(m * n);
            check_finite("jacobian", j, n)?;
            check_finite("activation", &ax[..m], 1)?;
            check_finite("reference", &ax[m..], 1)?;
            if let Some(i) = ax[..m].iter().position(|v| !(0.0..=1.0).contains(v)) {
                return Err(value(format!(
                    "`activation`[{i}] = {} is outside [0, 1]",
                    ax[i]
                )));
            }
            Ok((m, Kind::Rows))
        })
    }

    /// Adds an equality level: rows `J` (m, n) and reference (m,) with one activation
    /// `alpha` (1, or an action-transition ramp); the paper's form uses eq. (22).
    #[pyo3(signature = (jacobian, reference, alpha = 1.0))]
    fn add_equality(
        &mut self,
        jacobian: &Bound<'_, PyAny>,
        reference: &Bound<'_, PyAny>,
        alpha: f64,
    ) -> PyResult<()> {
        if !(0.0..=1.0).contains(&alpha) {
            return Err(value(format!("`alpha` = {alpha} is outside [0, 1]")));
        }
        let n = self.n;
        self.push(|pool| {
            let at = pool.len();
            let m = rows(jacobian, n, pool)?;
            pool.resize(at + m * (n + 1), alpha);
            vector_into(reference, "reference", Some(m), pool)?;
            check_finite("jacobian", &pool[at..at + m * n], n)?;
            check_finite("reference", &pool[at + m * (n + 1)..], 1)?;
            Ok((m, Kind::Equality(alpha)))
        })
    }

    /// Adds the least-priority level, min ‖diag(weights) y‖² (eq. 24 with weights [0; 1]
    /// minimizes only the vehicle velocities). It must be the last level.
    fn add_least_priority(&mut self, weights: &Bound<'_, PyAny>) -> PyResult<()> {
        let n = self.n;
        self.push(|pool| {
            let at = pool.len();
            vector_into(weights, "weights", Some(n), pool)?;
            check_finite("weights", &pool[at..], 1)?;
            Ok((0, Kind::LeastPriority))
        })
    }

    /// Bounds every component of y (lower ≤ 0 ≤ upper, ±inf allowed), carried from level to
    /// level with the authors' budget floor; `None` removes them.
    #[pyo3(signature = (lower, upper, floor = 0.1))]
    fn set_bounds(
        &mut self,
        lower: Option<&Bound<'_, PyAny>>,
        upper: Option<&Bound<'_, PyAny>>,
        floor: f64,
    ) -> PyResult<()> {
        match (lower, upper) {
            (Some(l), Some(u)) => {
                let lo = vector(l, "lower", Some(self.n))?;
                let hi = vector(u, "upper", Some(self.n))?;
                if let Some(i) = lo.iter().position(|v| !(*v <= 0.0)) {
                    return Err(value(format!("`lower`[{i}] = {} must be <= 0", lo[i])));
                }
                if let Some(i) = hi.iter().position(|v| !(*v >= 0.0)) {
                    return Err(value(format!("`upper`[{i}] = {} must be >= 0", hi[i])));
                }
                if !(0.0..=1.0).contains(&floor) {
                    return Err(value(format!("`floor` = {floor} is outside [0, 1]")));
                }
                self.bounds = Some((lo, hi, floor));
            }
            (None, None) => self.bounds = None,
            _ => return Err(value("give both `lower` and `upper`, or neither")),
        }
        Ok(())
    }

    /// Solves the hierarchy and returns y (n,). It raises `ValueError` naming the level when
    /// the levels cannot be solved (overflowing magnitudes); unlike the Rust solver, which
    /// gives a zero `y` after an error until its next `reset`, nothing is returned then. The
    /// levels stay until `clear()`, and an `add_*` call that raised left them as they were.
    fn solve<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let y = self
            .solver
            .solve(&self.pool, &self.levels, self.bounds.as_ref())
            .map_err(core)?;
        Ok(PyArray1::from_vec(py, y))
    }

    /// Removes every level (bounds stay).
    fn clear(&mut self) {
        self.levels.clear();
        self.pool.clear();
    }

    /// Each level's diagnostics from the last `solve`.
    #[getter]
    fn reports(&self) -> Vec<LevelReport> {
        self.solver.reports()
    }

    /// The number of velocities.
    #[getter]
    fn n_dof(&self) -> usize {
        self.n
    }

    /// "icat" or "paper".
    #[getter]
    fn algorithm(&self) -> &'static str {
        self.algorithm
    }

    /// The regularization's (lam, threshold) and iCAT's eta.
    #[getter]
    fn parameters(&self) -> (f64, f64, f64) {
        let r = self.params.regularization();
        (r.lambda(), r.threshold(), self.params.eta())
    }

    fn __len__(&self) -> usize {
        self.levels.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "Hierarchy(n_dof={}, algorithm='{}', levels={})",
            self.n,
            self.algorithm,
            self.levels.len()
        )
    }
}
