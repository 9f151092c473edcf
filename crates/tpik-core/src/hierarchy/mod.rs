//! The priority recursion: a strict hierarchy of levels solved one after the other, each in
//! the freedom the levels above leave (eqs. 13-24; iCAT, REFERENCE §1.2).
//!
//! A [`Solver`] is a preallocated workspace (Pinocchio's Data) over immutable [`Params`]
//! (its Model): [`reset`](Solver::reset) it, give it the levels from the highest priority
//! down, end with [`least_priority`](Solver::least_priority), and [`finish`](Solver::finish)
//! returns `y`. Nothing allocates; a level's row count `M` is a type parameter, so a wrong
//! shape does not compile.
//!
//! ```
//! use nalgebra::{SMatrix, SVector};
//! use tpik_core::{Params, Solver};
//!
//! let mut solver = Solver::<f64, 3>::new(Params::icat(1e-3, 1e-4, 1.0)?);
//! let j = SMatrix::<f64, 1, 3>::new(1.0, 1.0, 0.0);
//! solver.reset();
//! solver.level(&j, &SVector::<f64, 1>::new(1.0), &SVector::<f64, 1>::new(0.5))?;
//! solver.least_priority(&SVector::<f64, 3>::repeat(1.0))?;
//! let y = solver.finish()?;
//! assert!((j * y)[0] - 0.5 < 1e-9);
//! # Ok::<(), tpik_core::Error>(())
//! ```

mod icat;
mod paper;
mod report;
mod rows;
mod saturation;
mod state;

use nalgebra::{SMatrix, SVector};

pub use report::{LevelKind, LevelReport};
pub use rows::LevelRows;

use crate::error::{Error, Input, Result, finite_param};
use crate::linalg::dense::{combine, gram_cols_into, gram_rows_into};
use crate::linalg::eigen::Once;
use crate::linalg::spectral::{Factor, FactorInfo, Fail, Spectral};
use crate::regularization::Regularization;
use crate::scalar::Real;
use saturation::Saturation;
use state::{State, Work};

/// Which form of the recursion a [`Solver`] runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Algorithm {
    /// iCAT (Simetti & Casalino 2016): every level multidimensional with a diagonal
    /// activation matrix, the `W` matrix and the control-direction regularization η.
    Icat,
    /// The paper's form: scalar inequality rows one after the other (eqs. 13-20, each row
    /// with the regularized pseudo-inverse of eq. 17), equality levels by eq. (22).
    Paper,
}

/// The immutable parameters of a [`Solver`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Params<T> {
    algorithm: Algorithm,
    reg: Regularization<T>,
    eta: T,
}

impl<T: Real> Params<T> {
    /// iCAT with the bell's height `lambda >= 0`, its support `threshold > 0` (compared with
    /// eigenvalues of the normal matrices) and the control-direction weight `eta >= 0`.
    /// The authors use λ = 1e-3..1e-4, threshold = 1e-4..1e-2, η = 1 (C++) or 10 (MATLAB).
    pub fn icat(lambda: T, threshold: T, eta: T) -> Result<Self> {
        let reg = Regularization::new(lambda, threshold)?;
        let eta = finite_param("eta", eta, "a finite, non-negative weight")?;
        if eta < T::zero() {
            return Err(Error::InvalidParameter {
                name: "eta",
                value: eta.to_f64(),
                expected: "a non-negative weight",
            });
        }
        Ok(Self {
            algorithm: Algorithm::Icat,
            reg,
            eta,
        })
    }

    /// The paper's form with the bell `p̄` of height `lambda > 0` on `[0, threshold]`.
    pub fn paper(lambda: T, threshold: T) -> Result<Self> {
        let reg = Regularization::new(lambda, threshold)?;
        if !(reg.lambda() > T::zero()) {
            return Err(Error::InvalidParameter {
                name: "lambda",
                value: lambda.to_f64(),
                expected: "a positive bell height (eq. 15 needs p̄ > 0 near singularities)",
            });
        }
        Ok(Self {
            algorithm: Algorithm::Paper,
            reg,
            eta: T::zero(),
        })
    }

    /// The form of the recursion.
    pub fn algorithm(&self) -> Algorithm {
        self.algorithm
    }

    /// The pseudo-inverses' regularization.
    pub fn regularization(&self) -> Regularization<T> {
        self.reg
    }

    /// iCAT's control-direction weight η (0 for the paper's form).
    pub fn eta(&self) -> T {
        self.eta
    }
}

/// What one level's update produced.
pub(crate) struct Step<T> {
    pub(crate) info: FactorInfo<T>,
    pub(crate) saturation: T,
}

/// Scratch for the matrices of a level (all at most `N×N` in the coordinates of `Z`).
#[derive(Debug)]
pub(crate) struct Scratch<T, const N: usize> {
    /// iCAT's `M̃ = B̃ᵀB̃ + η KᵀK` and its factorization.
    pub(crate) mat: SMatrix<T, N, N>,
    pub(crate) factor: Factor<T, N>,
    /// The workspace of `P(M̃)`'s one product ([`Factor::compute_apply`]).
    pub(crate) once: Once<N>,
    /// The pseudo-inverse behind `X#`.
    pub(crate) rows: RowPinv<T, N>,
}

/// A regularized pseudo-inverse of a level's rows, `Xᵀ f(XXᵀ)`.
#[derive(Debug)]
pub(crate) struct RowPinv<T, const N: usize> {
    gram: SMatrix<T, N, N>,
    pub(crate) factor: Factor<T, N>,
}

impl<T: Real, const N: usize> RowPinv<T, N> {
    /// Factorizes `f` of the Gram matrix of the `m` rows `xt = Xᵀ` (coordinates, `d` long):
    /// `X Xᵀ` when `m ≤ d`, else `XᵀX`, so that [`pinv`](Self::pinv) applies
    /// `Xᵀ f(XXᵀ) = f(XᵀX) Xᵀ` with one factorization of size `min(m, d) ≤ N`. The rank
    /// counts the directions above `floor` ([`Work::noise_floor`]).
    pub(crate) fn factor_rows<const M: usize>(
        &mut self,
        xt: &SMatrix<T, N, M>,
        m: usize,
        d: usize,
        f: Spectral<T>,
        floor: T,
    ) -> core::result::Result<(), Fail> {
        let k = if m <= d {
            gram_rows_into(xt, m, &mut self.gram);
            m
        } else {
            gram_cols_into(xt, m, d, &mut self.gram);
            d
        };
        self.factor.compute(&self.gram, k, f, floor)
    }

    /// `Xᵀ f(XXᵀ) u` for the rows last given to [`factor_rows`](Self::factor_rows).
    pub(crate) fn pinv<const M: usize>(
        &self,
        xt: &SMatrix<T, N, M>,
        m: usize,
        d: usize,
        u: &[T; M],
    ) -> SVector<T, N> {
        Self::pinv_with(&self.factor, xt, m, d, u)
    }

    /// [`pinv`](Self::pinv) from the factor alone (the Gram buffer free for other work).
    pub(crate) fn pinv_with<const M: usize>(
        factor: &Factor<T, N>,
        xt: &SMatrix<T, N, M>,
        m: usize,
        d: usize,
        u: &[T; M],
    ) -> SVector<T, N> {
        if m <= d {
            let mut v = [T::zero(); N];
            v[..m].copy_from_slice(&u[..m]);
            let g = factor.apply(&v);
            let mut gm = [T::zero(); M];
            gm[..m].copy_from_slice(&g[..m]);
            combine(xt, &gm, m)
        } else {
            SVector::from(factor.apply(&combine(xt, u, m).into()))
        }
    }
}

/// The task-priority solver for `N` degrees of freedom, recording up to `L` level reports,
/// with a workspace for levels of up to `R` active rows (`R >= N`; the least-priority level
/// may have `N`).
#[derive(Debug)]
pub struct Solver<T: Real, const N: usize, const L: usize = 16, const R: usize = 32> {
    params: Params<T>,
    state: State<T, N>,
    scratch: Scratch<T, N>,
    work: Work<T, N, R>,
    saturation: Option<Saturation<T, N>>,
    reports: [LevelReport<T>; L],
    /// Per pass and level, whether its `M̃` last had an eigenvalue in the bell
    /// ([`Factor::compute_apply`]'s hint; kept across solves, see [`Solver::reset_as`]).
    hints: [[bool; L]; 2],
    pass: usize,
    /// Levels with rows so far in this solve (the hints' index).
    filled: usize,
    levels: usize,
    closed: bool,
    error: Option<Error>,
}

impl<T: Real, const N: usize, const L: usize, const R: usize> Solver<T, N, L, R> {
    /// A solver ready for its first [`reset`](Self::reset).
    pub fn new(params: Params<T>) -> Self {
        const { assert!(R >= N, "the solver's row capacity R must be at least N") };
        Self {
            params,
            state: State::new(),
            work: Work::new(),
            scratch: Scratch {
                mat: SMatrix::zeros(),
                factor: Factor::new(),
                once: Once::new(),
                rows: RowPinv {
                    gram: SMatrix::zeros(),
                    factor: Factor::new(),
                },
            },
            saturation: None,
            reports: [LevelReport::empty(0, LevelKind::Inequality, 0); L],
            hints: [[false; L]; 2],
            pass: 0,
            filled: 0,
            levels: 0,
            closed: false,
            error: None,
        }
    }

    /// [`new`](Self::new) written field by field at `p`, with no solver-sized temporary
    /// (for [`Controller::new_in`](crate::controller::Controller::new_in)).
    ///
    /// # Safety
    /// `p` must be valid for writes and aligned; every field is written, nothing is read.
    pub(crate) unsafe fn init_at(p: *mut Self, params: Params<T>) {
        const { assert!(R >= N, "the solver's row capacity R must be at least N") };
        use core::ptr::addr_of_mut;
        // a field added to these structs and not written below stops this from compiling
        let _every_field = |s: &Self| {
            let Self {
                params: _,
                state: _,
                scratch:
                    Scratch {
                        mat: _,
                        factor: _,
                        once: _,
                        rows: RowPinv { gram: _, factor: _ },
                    },
                work: _,
                saturation: _,
                reports: _,
                hints: _,
                pass: _,
                filled: _,
                levels: _,
                closed: _,
                error: _,
            } = s;
        };
        // SAFETY: the caller's guarantee; `addr_of_mut!` forms no reference to the
        // uninitialized fields, each of which is written once.
        unsafe {
            addr_of_mut!((*p).params).write(params);
            addr_of_mut!((*p).state).write(State::new());
            let scratch = addr_of_mut!((*p).scratch);
            addr_of_mut!((*scratch).mat).write(SMatrix::zeros());
            addr_of_mut!((*scratch).factor).write(Factor::new());
            addr_of_mut!((*scratch).once).write(Once::new());
            addr_of_mut!((*scratch).rows.gram).write(SMatrix::zeros());
            addr_of_mut!((*scratch).rows.factor).write(Factor::new());
            Work::init_at(addr_of_mut!((*p).work));
            addr_of_mut!((*p).saturation).write(None);
            addr_of_mut!((*p).reports).write([LevelReport::empty(0, LevelKind::Inequality, 0); L]);
            addr_of_mut!((*p).hints).write([[false; L]; 2]);
            addr_of_mut!((*p).pass).write(0);
            addr_of_mut!((*p).filled).write(0);
            addr_of_mut!((*p).levels).write(0);
            addr_of_mut!((*p).closed).write(false);
            addr_of_mut!((*p).error).write(None);
        }
    }

    /// The solver's parameters.
    pub fn params(&self) -> &Params<T> {
        &self.params
    }

    /// Bounds every component of `y`: `lower <= 0 <= upper` (infinite bounds allowed), with
    /// the budget floor of the authors' saturation (`hierarchy/saturation.rs`; they use 0.1).
    pub fn set_bounds(
        &mut self,
        lower: &SVector<T, N>,
        upper: &SVector<T, N>,
        floor: T,
    ) -> Result<()> {
        self.saturation = Some(Saturation::new(lower, upper, floor)?);
        Ok(())
    }

    /// Removes the bounds on `y`.
    pub fn clear_bounds(&mut self) {
        self.saturation = None;
    }

    /// Starts a new solve: `ρ = 0`, `Q = I`, the saturation budget restored.
    pub fn reset(&mut self) {
        self.reset_as(0);
    }

    /// [`reset`](Self::reset) for a solver that alternates between two hierarchies (the
    /// arm-vehicle coordination's two solves per step): `pass` 0 or 1 (above 1 counts as 1)
    /// keeps each one's memory of which levels needed the regularized spectral path last
    /// time, so that it goes there at once. The same levels solved again give the same `y`
    /// to the bit; after different ones, the path a level takes may differ, and `y` with it
    /// by rounding only (both paths compute the same regularized inverse).
    pub fn reset_as(&mut self, pass: usize) {
        self.pass = pass.min(1);
        self.filled = 0;
        self.state.reset();
        if let Some(s) = self.saturation.as_mut() {
            s.reset();
        }
        self.levels = 0;
        self.closed = false;
        self.error = None;
    }

    /// `y` as the levels given so far make it (zero after an error).
    pub fn y(&self) -> &SVector<T, N> {
        &self.state.rho
    }

    /// `Q`, the regularized projector onto what the levels given so far leave free (eq. 20;
    /// iCAT's `Q`): `I` after a [`reset`](Self::reset). Formed on request (`N×N`); the
    /// recursion itself keeps it in the coordinates of the directions constrained.
    pub fn projector(&self) -> SMatrix<T, N, N> {
        self.state.projector()
    }

    /// The reports of the levels solved since the last [`reset`](Self::reset).
    pub fn reports(&self) -> &[LevelReport<T>] {
        &self.reports[..self.levels.min(L)]
    }

    /// Ends the solve: `y`, scaled uniformly into the bounds if any are set.
    pub fn finish(&mut self) -> Result<SVector<T, N>> {
        if let Some(e) = self.error {
            return Err(e);
        }
        let mut y = self.state.rho;
        if let Some(s) = self.saturation.as_ref() {
            s.clamp(&mut y);
        }
        Ok(y)
    }

    /// A level of `M` rows with its own activation per row, `a ∈ [0, 1]ᴹ`: an inequality
    /// level (or any level; an equality is one with activations 1).
    ///
    /// iCAT solves it as one multidimensional level with `A = diag(a)`; the paper's form
    /// solves its rows one after the other, each a scalar inequality row of eq. (13)-(20).
    pub fn level<const M: usize>(
        &mut self,
        jacobian: &SMatrix<T, M, N>,
        activation: &SVector<T, M>,
        reference: &SVector<T, M>,
    ) -> Result<LevelReport<T>> {
        self.run(LevelKind::Inequality, M, |s, index| {
            check_matrix(index, jacobian)?;
            check_activations(index, activation)?;
            check_vector(index, Input::Reference, reference)?;
            let step = s
                .work
                .gather(jacobian, activation, reference)
                .and_then(|()| s.state.coords(&mut s.work))
                .and_then(|()| match s.params.algorithm {
                    Algorithm::Icat => s.icat(true),
                    Algorithm::Paper => s.paper_rows(),
                });
            s.finish_level(index, M, step)
        })
    }

    /// A level of `M` rows sharing one activation `alpha ∈ [0, 1]`: 1, or the ramp of an
    /// action transition. The paper's form solves it by eq. (22) (with eq. 16's `1 - α`
    /// regularization when `alpha < 1`); iCAT as a level with `A = alpha·I`.
    pub fn equality<const M: usize>(
        &mut self,
        jacobian: &SMatrix<T, M, N>,
        reference: &SVector<T, M>,
        alpha: T,
    ) -> Result<LevelReport<T>> {
        self.run(LevelKind::Equality, M, |s, index| {
            check_matrix(index, jacobian)?;
            check_activation(index, 0, alpha)?;
            check_vector(index, Input::Reference, reference)?;
            let a = SVector::<T, M>::repeat(alpha);
            let step = s
                .work
                .gather(jacobian, &a, reference)
                .and_then(|()| s.state.coords(&mut s.work))
                .and_then(|()| match s.params.algorithm {
                    Algorithm::Icat => s.icat(true),
                    Algorithm::Paper => s.paper_equality(alpha, true),
                });
            s.finish_level(index, M, step)
        })
    }

    /// A level assembled at run time, with the semantics of [`level`](Self::level).
    pub fn level_rows<const R2: usize>(
        &mut self,
        rows: &LevelRows<T, N, R2>,
    ) -> Result<LevelReport<T>> {
        self.run(LevelKind::Inequality, rows.len, |s, index| {
            check_columns(index, rows)?;
            for r in 0..rows.len {
                check_activation(index, r, rows.a[r])?;
            }
            let step = s
                .work
                .gather_level(rows, None)
                .and_then(|()| s.state.coords(&mut s.work))
                .and_then(|()| match s.params.algorithm {
                    Algorithm::Icat => s.icat(true),
                    Algorithm::Paper => s.paper_rows(),
                });
            s.finish_level(index, rows.len, step)
        })
    }

    /// A level assembled at run time, with the semantics of [`equality`](Self::equality): the
    /// rows' own activations are ignored for `alpha`.
    pub fn equality_rows<const R2: usize>(
        &mut self,
        rows: &LevelRows<T, N, R2>,
        alpha: T,
    ) -> Result<LevelReport<T>> {
        self.run(LevelKind::Equality, rows.len, |s, index| {
            check_columns(index, rows)?;
            check_activation(index, 0, alpha)?;
            let step = s
                .work
                .gather_level(rows, Some(alpha))
                .and_then(|()| s.state.coords(&mut s.work))
                .and_then(|()| match s.params.algorithm {
                    Algorithm::Icat => s.icat(true),
                    Algorithm::Paper => s.paper_equality(alpha, true),
                });
            s.finish_level(index, rows.len, step)
        })
    }

    /// The least-priority level, `min ‖diag(w) y‖²` in the freedom left (eq. 24 with
    /// `w = [0; 1]` minimizes the vehicle velocity alone; `w = 1` is iCAT's `J = I` level).
    /// It must be the last level of the solve.
    pub fn least_priority(&mut self, weights: &SVector<T, N>) -> Result<LevelReport<T>> {
        let r = self.run(LevelKind::LeastPriority, N, |s, index| {
            check_vector(index, Input::Weights, weights)?;
            // J = c·I acts in span(Z) only; other weights need their own directions
            let uniform = weights.iter().all(|w| *w == weights[0]);
            let gathered = s.work.gather_weights(weights);
            let lv = gathered.and_then(|()| {
                if uniform {
                    s.state.identity_coords(weights[0], &mut s.work);
                    Ok(())
                } else {
                    s.state.coords(&mut s.work)
                }
            });
            let free = if uniform && weights[0] != T::zero() {
                N - s.state.d
            } else {
                0
            };
            let step = lv
                .and_then(|()| match s.params.algorithm {
                    Algorithm::Icat => s.icat(false),
                    Algorithm::Paper => s.paper_equality(T::one(), false),
                })
                .map(|mut step| {
                    // the directions no level constrained are free: full rank there
                    step.info.rank += free;
                    step
                });
            // the report reads the level's rows in full coordinates
            if uniform && s.work.gather_weights(weights).is_err() {
                return Err(Error::TooManyRows { capacity: R });
            }
            s.finish_level(index, N, step)
        });
        self.closed = true;
        r
    }

    /// Runs one level: numbering, error state, report storage.
    fn run(
        &mut self,
        kind: LevelKind,
        rows: usize,
        f: impl FnOnce(&mut Self, usize) -> Result<LevelReport<T>>,
    ) -> Result<LevelReport<T>> {
        if let Some(e) = self.error {
            return Err(e);
        }
        let index = self.levels;
        let result = if self.closed {
            Err(Error::LevelAfterLeastPriority { level: index })
        } else if index >= L {
            Err(Error::TooManyLevels { capacity: L })
        } else {
            f(self, index)
        };
        match result {
            Ok(mut report) => {
                report.kind = kind;
                report.rows = rows;
                self.reports[index] = report;
                self.levels += 1;
                Ok(report)
            }
            Err(e) => {
                self.error = Some(e);
                self.state.rho.fill(T::zero());
                Err(e)
            }
        }
    }

    /// Checks the new `ρ` and fills the level's report.
    fn finish_level(
        &mut self,
        index: usize,
        given: usize,
        step: core::result::Result<Step<T>, Fail>,
    ) -> Result<LevelReport<T>> {
        let step = step.map_err(|f| match f {
            Fail::Overflow => Error::Overflow { level: index },
            Fail::NotConverged => Error::NotConverged { level: index },
            Fail::Capacity => Error::TooManyRows { capacity: R },
        })?;
        let rows = &self.work;
        if !self.state.rho.iter().all(|v| v.finite()) {
            return Err(Error::Overflow { level: index });
        }
        let mut report = LevelReport::empty(index, LevelKind::Inequality, given);
        let jy = crate::linalg::dense::dots(&rows.jt, &self.state.rho, rows.m);
        let (mut req, mut ach, mut res) = (T::zero(), T::zero(), T::zero());
        for i in 0..rows.m {
            let a = rows.a[i];
            if a > report.max_activation {
                report.max_activation = a;
            }
            req += (a * rows.x[i]) * (a * rows.x[i]);
            ach += (a * jy[i]) * (a * jy[i]);
            res += (a * (rows.x[i] - jy[i])) * (a * (rows.x[i] - jy[i]));
        }
        report.active_rows = rows.m;
        report.requested = req.sqrt();
        report.achieved = ach.sqrt();
        report.residual = res.sqrt();
        report.rank = step.info.rank;
        report.regularized = step.info.regularized;
        report.max_penalty = step.info.max_penalty;
        report.eigen_fallback = step.info.eigen;
        report.saturation = step.saturation;
        Ok(report)
    }

    /// Adds a level's increment to `ρ` through the saturation; returns the factor applied.
    pub(crate) fn add(
        state: &mut State<T, N>,
        saturation: &mut Option<Saturation<T, N>>,
        mut dy: SVector<T, N>,
    ) -> T {
        let factor = match saturation.as_mut() {
            Some(s) => s.limit(&mut dy),
            None => T::one(),
        };
        state.rho += dy;
        factor
    }
}

fn check_matrix<T: Real, const M: usize, const N: usize>(
    level: usize,
    j: &SMatrix<T, M, N>,
) -> Result<()> {
    for c in 0..N {
        for r in 0..M {
            if !j[(r, c)].finite() {
                return Err(Error::NonFinite {
                    level: Some(level),
                    input: Input::Jacobian,
                    row: r,
                    col: c,
                });
            }
        }
    }
    Ok(())
}

fn check_columns<T: Real, const N: usize, const R: usize>(
    level: usize,
    rows: &LevelRows<T, N, R>,
) -> Result<()> {
    for r in 0..rows.len {
        for c in 0..N {
            if !rows.jt[(c, r)].finite() {
                return Err(Error::NonFinite {
                    level: Some(level),
                    input: Input::Jacobian,
                    row: r,
                    col: c,
                });
            }
        }
        if !rows.x[r].finite() {
            return Err(Error::NonFinite {
                level: Some(level),
                input: Input::Reference,
                row: r,
                col: 0,
            });
        }
    }
    Ok(())
}

fn check_vector<T: Real, const M: usize>(
    level: usize,
    input: Input,
    v: &SVector<T, M>,
) -> Result<()> {
    for r in 0..M {
        if !v[r].finite() {
            return Err(Error::NonFinite {
                level: Some(level),
                input,
                row: r,
                col: 0,
            });
        }
    }
    Ok(())
}

fn check_activation<T: Real>(level: usize, row: usize, a: T) -> Result<()> {
    if !a.finite() {
        return Err(Error::NonFinite {
            level: Some(level),
            input: Input::Activation,
            row,
            col: 0,
        });
    }
    if !(a >= T::zero() && a <= T::one()) {
        return Err(Error::ActivationOutOfRange {
            level,
            row,
            value: a.to_f64(),
        });
    }
    Ok(())
}

fn check_activations<T: Real, const M: usize>(level: usize, a: &SVector<T, M>) -> Result<()> {
    for r in 0..M {
        check_activation(level, r, a[r])?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix1x3, Matrix2x3, Vector1, Vector2};

    /// Solves a level constraining z, then one of two rows `j` (iCAT's `M̃` is formed below
    /// the first level only), and returns `y` and whether the second level's `M̃` was given
    /// a Cholesky certificate.
    fn solve(
        s: &mut Solver<f64, 3, 4, 3>,
        pass: Option<usize>,
        j: &Matrix2x3<f64>,
    ) -> ([f64; 3], bool) {
        match pass {
            Some(p) => s.reset_as(p),
            None => s.reset(),
        }
        s.level(
            &Matrix1x3::new(0.0, 0.0, 1.0),
            &Vector1::new(1.0),
            &Vector1::new(0.1),
        )
        .unwrap();
        s.level(j, &Vector2::repeat(1.0), &Vector2::new(0.3, -0.2))
            .unwrap();
        ((*s.y()).into(), s.scratch.factor.info.certificate)
    }

    #[test]
    fn a_level_that_needed_the_spectral_path_goes_there_at_once_next_time_per_pass() {
        let mut s = Solver::<f64, 3, 4, 3>::new(Params::icat(1e-2, 1e-2, 1.0).unwrap());
        // nearly parallel rows: M̃ has an eigenvalue in the bell, the certificate fails
        let near = Matrix2x3::new(1.0, 0.0, 0.0, 1.0, 1e-4, 0.0);
        // orthonormal rows: far from the bell, the certificate holds
        let far = Matrix2x3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0);
        let (y1, tried) = solve(&mut s, Some(0), &near);
        assert!(tried, "the first time, the certificate is tried");
        assert!(s.reports()[1].eigen_fallback);
        let (y2, tried) = solve(&mut s, Some(0), &near);
        assert!(!tried, "the second time, it is skipped");
        assert_eq!(
            y1, y2,
            "the same level solved again gives the same y, to the bit"
        );
        // the other pass keeps its own memory: the far level tries (and passes) its
        // certificate, and pass 0's memory of the near one survives it
        for _ in 0..2 {
            assert!(solve(&mut s, Some(1), &far).1);
            assert!(!s.reports()[1].eigen_fallback);
            assert!(!solve(&mut s, Some(0), &near).1);
        }
        // a plain reset is pass 0
        assert!(!solve(&mut s, None, &near).1);
    }
}
