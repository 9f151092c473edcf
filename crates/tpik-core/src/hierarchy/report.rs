//! Per-level diagnostics a user can log.

use crate::scalar::Real;

/// How a level was given to the solver.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LevelKind {
    /// Rows with their own activations ([`Solver::level`](super::Solver::level)).
    Inequality,
    /// Rows with one activation ([`Solver::equality`](super::Solver::equality)).
    Equality,
    /// The least-priority minimization of eq. (24)
    /// ([`Solver::least_priority`](super::Solver::least_priority)).
    LeastPriority,
}

/// What one level asked for, what it achieved and how much regularization it took.
///
/// Rates are activation-weighted Euclidean norms over the level's rows: `requested` is
/// `‖A ẋ‖`, `achieved` is `‖A J y‖` with `y` as it stands after this level, `residual` is
/// `‖A (ẋ - J y)‖`. Lower levels do not change what a fully active, feasible level achieved.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LevelReport<T> {
    /// The level's index in the solve (0-based).
    pub index: usize,
    /// How the level was given.
    pub kind: LevelKind,
    /// Rows given.
    pub rows: usize,
    /// Rows with a non-zero activation (the others cannot influence the result).
    pub active_rows: usize,
    /// The largest activation (after any transition ramp the caller applied).
    pub max_activation: T,
    /// `‖A ẋ‖`.
    pub requested: T,
    /// `‖A J y‖` after this level.
    pub achieved: T,
    /// `‖A (ẋ - J y)‖` after this level.
    pub residual: T,
    /// Numerical rank of the level's (projected, activated) task.
    pub rank: usize,
    /// Number of singular directions where the regularization bell was non-zero.
    pub regularized: usize,
    /// The largest regularization penalty applied.
    pub max_penalty: T,
    /// Whether a bounded eigen-decomposition was needed (the regularization was active or a
    /// Cholesky could not prove it inactive).
    pub eigen_fallback: bool,
    /// The factor the saturation applied to this level's velocity increment (1: none).
    pub saturation: T,
}

impl<T: Real> LevelReport<T> {
    pub(crate) fn empty(index: usize, kind: LevelKind, rows: usize) -> Self {
        Self {
            index,
            kind,
            rows,
            active_rows: 0,
            max_activation: T::zero(),
            requested: T::zero(),
            achieved: T::zero(),
            residual: T::zero(),
            rank: 0,
            regularized: 0,
            max_penalty: T::zero(),
            eigen_fallback: false,
            saturation: T::one(),
        }
    }

    /// `true` when every activation was zero and the level was skipped.
    pub fn skipped(&self) -> bool {
        self.active_rows == 0
    }
}
