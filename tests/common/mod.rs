//! Independent references for the integration tests, written with faer straight from the
//! formulas (REFERENCE §1.2 and the paper), sharing no code with tpik-core: dense `n×n`
//! SVDs where the core uses structured Cholesky solves.
#![allow(dead_code)]

use faer::Mat;
use nalgebra::{Isometry3, SMatrix, SVector, UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tpik::core::{LevelReport, Result, Solver};

/// One level: Jacobian (m×n), activations (m), reference (m).
#[derive(Clone, Debug)]
pub struct Level {
    pub j: Mat<f64>,
    pub a: Vec<f64>,
    pub x: Vec<f64>,
}

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

pub fn random_mat(rng: &mut ChaCha8Rng, r: usize, c: usize) -> Mat<f64> {
    Mat::from_fn(r, c, |_, _| rng.random_range(-1.0..1.0))
}

pub fn random_vec(rng: &mut ChaCha8Rng, n: usize, scale: f64) -> Vec<f64> {
    (0..n).map(|_| rng.random_range(-scale..scale)).collect()
}

/// Activations with exact zeros and ones mixed in, as real stacks have.
pub fn random_activations(rng: &mut ChaCha8Rng, m: usize) -> Vec<f64> {
    (0..m)
        .map(|_| match rng.random_range(0..4) {
            0 => 0.0,
            1 => 1.0,
            _ => rng.random_range(0.0..1.0),
        })
        .collect()
}

pub fn random_levels(rng: &mut ChaCha8Rng, n: usize, sizes: &[usize], binary: bool) -> Vec<Level> {
    sizes
        .iter()
        .map(|&m| Level {
            j: random_mat(rng, m, n),
            a: if binary {
                (0..m)
                    .map(|_| {
                        if rng.random_range(0..5) == 0 {
                            0.0
                        } else {
                            1.0
                        }
                    })
                    .collect()
            } else {
                random_activations(rng, m)
            },
            x: random_vec(rng, m, 1.0),
        })
        .collect()
}

/// The bell `p(s)` of REFERENCE §1.2: `λ(½cos(πs/th) + ½)` on `[0, th]`, zero above.
pub fn raised_cosine(s: f64, th: f64, lambda: f64) -> f64 {
    let s = s.abs();
    if s <= th {
        lambda * (0.5 * (s / th * std::f64::consts::PI).cos() + 0.5)
    } else {
        0.0
    }
}

/// The diagonal matrix of `v`.
pub fn diag(v: &[f64]) -> Mat<f64> {
    Mat::from_fn(v.len(), v.len(), |i, j| if i == j { v[i] } else { 0.0 })
}

/// The authors' `RegPseudoInverse`: SVD of `m`, singular values <= 1e-8 dropped, the others
/// mapped to σ/(σ² + p(σ)).
pub fn reg_pinv(m: &Mat<f64>, lambda: f64, th: f64) -> Mat<f64> {
    let svd = m.svd().expect("svd");
    let (u, v) = (svd.U(), svd.V());
    let s = svd.S().column_vector();
    let k = s.nrows();
    let mut out = Mat::<f64>::zeros(m.ncols(), m.nrows());
    for i in 0..k {
        let sigma = s[i];
        if sigma <= 1e-8 {
            continue;
        }
        let g = sigma / (sigma * sigma + raised_cosine(sigma, th, lambda));
        for r in 0..m.ncols() {
            for c in 0..m.nrows() {
                out[(r, c)] += v[(r, i)] * g * u[(c, i)];
            }
        }
    }
    out
}

/// One iCAT level exactly as REFERENCE §1.2 writes it, on dense matrices.
pub fn icat_level(l: &Level, q: &mut Mat<f64>, rho: &mut Mat<f64>, lambda: f64, th: f64, eta: f64) {
    icat_level_bounded(l, q, rho, lambda, th, eta, None);
}

/// [`icat_level`] with the level's increment of `ρ` spent from a velocity budget.
pub fn icat_level_bounded(
    l: &Level,
    q: &mut Mat<f64>,
    rho: &mut Mat<f64>,
    lambda: f64,
    th: f64,
    eta: f64,
    budget: Option<&mut Budget>,
) {
    if l.a.iter().all(|&a| a == 0.0) {
        return;
    }
    let n = q.nrows();
    let m = l.a.len();
    let eye_n = Mat::<f64>::identity(n, n);
    let eye_m = Mat::<f64>::identity(m, m);
    let a = diag(&l.a);
    let x = &l.j * &*q;
    let xt_a2 = x.transpose() * &a * &a;
    let h = x.transpose() * (&eye_m - &a) * &a * &x;
    let iq = &eye_n - &*q;
    let r = iq.transpose() * &iq * eta;
    let xq = reg_pinv(&(&xt_a2 * &x + &h + &r), lambda, th) * &xt_a2;
    let xi = reg_pinv(&(&xt_a2 * &x + &h), lambda, th) * &xt_a2;
    let w = &x * &xq;
    let xdot = Mat::from_fn(m, 1, |i, _| l.x[i]);
    let e = &xdot - &l.j * &*rho;
    let delta = &*q * &xi * &w * &e;
    let new_q = &*q * (&eye_n - &xi * &x);
    spend(rho, delta, budget);
    *q = new_q;
}

/// `ρ += Δ`, with `Δ` first scaled into `budget` (and spent from it) if there is one.
fn spend(rho: &mut Mat<f64>, delta: Mat<f64>, budget: Option<&mut Budget>) {
    let mut d: Vec<f64> = (0..delta.nrows()).map(|i| delta[(i, 0)]).collect();
    if let Some(b) = budget {
        b.spend(&mut d);
    }
    for (i, v) in d.iter().enumerate() {
        rho[(i, 0)] += v;
    }
}

/// The velocity saturation of the authors' library (REFERENCE §1.2), from its description:
/// each level's increment is scaled uniformly (its direction kept) so that it fits the budget
/// left per component; the budget then shrinks by the increment, but never below `floor`
/// times the original bound; the final `y` is scaled uniformly into the original bounds.
#[derive(Clone, Debug)]
pub struct Budget {
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
    pub floor: f64,
    left_lower: Vec<f64>,
    left_upper: Vec<f64>,
    /// The factor each increment was scaled by, in order.
    pub factors: Vec<f64>,
}

impl Budget {
    pub fn new(lower: &[f64], upper: &[f64], floor: f64) -> Self {
        Self {
            lower: lower.to_vec(),
            upper: upper.to_vec(),
            floor,
            left_lower: lower.to_vec(),
            left_upper: upper.to_vec(),
            factors: Vec::new(),
        }
    }

    /// The largest `s ≤ 1` with `lo ≤ s·d ≤ hi` componentwise (`lo ≤ 0 ≤ hi`).
    fn fit(d: &[f64], lo: &[f64], hi: &[f64]) -> f64 {
        let mut s: f64 = 1.0;
        for i in 0..d.len() {
            if d[i] > 0.0 && d[i] * s > hi[i] {
                s = hi[i] / d[i];
            } else if d[i] < 0.0 && d[i] * s < lo[i] {
                s = lo[i] / d[i];
            }
        }
        s
    }

    pub fn spend(&mut self, d: &mut [f64]) {
        let s = Self::fit(d, &self.left_lower, &self.left_upper);
        self.factors.push(s);
        for i in 0..d.len() {
            d[i] *= s;
            if self.upper[i].is_finite() {
                self.left_upper[i] = (self.left_upper[i] - d[i]).max(self.floor * self.upper[i]);
            }
            if self.lower[i].is_finite() {
                self.left_lower[i] = (self.left_lower[i] - d[i]).min(self.floor * self.lower[i]);
            }
        }
    }

    pub fn clamp(&self, y: &mut [f64]) {
        let s = Self::fit(y, &self.lower, &self.upper);
        for v in y.iter_mut() {
            *v *= s;
        }
    }
}

/// The least-priority level `min ‖diag(w) y‖²` as a level (J = diag(w), A = I, ẋ = 0).
pub fn least_priority_level(w: &[f64]) -> Level {
    Level {
        j: diag(w),
        a: vec![1.0; w.len()],
        x: vec![0.0; w.len()],
    }
}

/// The reference iCAT solve: the levels, then the least-priority level if weights are given.
pub fn icat_solve(
    levels: &[Level],
    n: usize,
    lambda: f64,
    th: f64,
    eta: f64,
    lp: Option<&[f64]>,
) -> Vec<f64> {
    let mut q = Mat::<f64>::identity(n, n);
    let mut rho = Mat::<f64>::zeros(n, 1);
    for l in levels {
        icat_level(l, &mut q, &mut rho, lambda, th, eta);
    }
    if let Some(w) = lp {
        icat_level(&least_priority_level(w), &mut q, &mut rho, lambda, th, eta);
    }
    (0..n).map(|i| rho[(i, 0)]).collect()
}

/// The regularized pseudo-inverse of `αX` by the paper's eq. (17) generalized per singular
/// value: `V diag(ασ/(α²σ² + (1-α) + p̄(α²σ²))) Uᵀ`.
fn paper_pinv(x: &Mat<f64>, alpha: f64, lambda: f64, th: f64) -> Mat<f64> {
    let svd = x.svd().expect("svd");
    let (u, v) = (svd.U(), svd.V());
    let s = svd.S().column_vector();
    let mut out = Mat::<f64>::zeros(x.ncols(), x.nrows());
    for i in 0..s.nrows() {
        let sg = s[i];
        let x2 = alpha * alpha * sg * sg;
        let g = alpha * sg / (x2 + (1.0 - alpha) + raised_cosine(x2, th, lambda));
        for r in 0..x.ncols() {
            for c in 0..x.nrows() {
                out[(r, c)] += v[(r, i)] * g * u[(c, i)];
            }
        }
    }
    out
}

/// One level of the paper's form: `rows` true for scalar inequality rows (eq. 13-20, each
/// row its own priority), false for an equality level with activation `a[0]` (eq. 22).
pub fn paper_level(
    l: &Level,
    rows: bool,
    q: &mut Mat<f64>,
    rho: &mut Mat<f64>,
    lambda: f64,
    th: f64,
) {
    paper_level_bounded(l, rows, q, rho, lambda, th, None);
}

/// [`paper_level`] with each row's (or the equality level's) increment spent from a budget.
pub fn paper_level_bounded(
    l: &Level,
    rows: bool,
    q: &mut Mat<f64>,
    rho: &mut Mat<f64>,
    lambda: f64,
    th: f64,
    mut budget: Option<&mut Budget>,
) {
    let n = q.nrows();
    let eye = Mat::<f64>::identity(n, n);
    let parts: Vec<(Vec<usize>, f64)> = if rows {
        (0..l.a.len())
            .filter(|&i| l.a[i] > 0.0)
            .map(|i| (vec![i], l.a[i]))
            .collect()
    } else if l.a[0] > 0.0 {
        vec![((0..l.a.len()).collect(), l.a[0])]
    } else {
        vec![]
    };
    for (idx, alpha) in parts {
        let g = Mat::from_fn(idx.len(), n, |r, c| l.j[(idx[r], c)]);
        let xd = Mat::from_fn(idx.len(), 1, |r, _| l.x[idx[r]]);
        let ghat = &g * &*q;
        let pinv = paper_pinv(&ghat, alpha, lambda, th);
        let delta = &*q * &pinv * (&xd - &g * &*rho) * alpha;
        let new_q = &*q * (&eye - &pinv * &ghat * alpha);
        spend(rho, delta, budget.as_deref_mut());
        *q = new_q;
    }
}

/// Strict lexicographic least squares by orthonormal null-space bases: each level's active
/// rows solved in least squares (minimum-norm increment) within the null space of the
/// levels above; then the least-priority `min ‖diag(w) y‖` the same way.
pub fn lexicographic(levels: &[Level], n: usize, lp: Option<&[f64]>) -> Vec<f64> {
    let mut y = Mat::<f64>::zeros(n, 1);
    let mut basis = Mat::<f64>::identity(n, n);
    let mut all: Vec<Level> = levels.to_vec();
    if let Some(w) = lp {
        all.push(least_priority_level(w));
    }
    for l in &all {
        let idx: Vec<usize> = (0..l.a.len()).filter(|&i| l.a[i] > 0.0).collect();
        if idx.is_empty() || basis.ncols() == 0 {
            continue;
        }
        let j = Mat::from_fn(idx.len(), n, |r, c| l.j[(idx[r], c)]);
        let xd = Mat::from_fn(idx.len(), 1, |r, _| l.x[idx[r]]);
        let a = &j * &basis;
        let svd = a.svd().expect("svd");
        let s = svd.S().column_vector();
        let smax = (0..s.nrows()).map(|i| s[i]).fold(0.0, f64::max);
        let tol = 1e-10 * smax.max(1e-300);
        let rank = (0..s.nrows()).filter(|&i| s[i] > tol).count();
        let (u, v) = (svd.U(), svd.V());
        let resid = &xd - &j * &y;
        let mut z = Mat::<f64>::zeros(basis.ncols(), 1);
        for i in 0..rank {
            let mut uc = 0.0;
            for r in 0..idx.len() {
                uc += u[(r, i)] * resid[(r, 0)];
            }
            for r in 0..basis.ncols() {
                z[(r, 0)] += v[(r, i)] * uc / s[i];
            }
        }
        y = &y + &basis * &z;
        let null = Mat::from_fn(basis.ncols(), basis.ncols() - rank, |r, c| v[(r, rank + c)]);
        basis = &basis * &null;
    }
    (0..n).map(|i| y[(i, 0)]).collect()
}

/// Reference solve of the paper's form; `kinds[i]` true for an inequality-rows level.
pub fn paper_solve(
    levels: &[Level],
    kinds: &[bool],
    n: usize,
    lambda: f64,
    th: f64,
    lp: Option<&[f64]>,
) -> Vec<f64> {
    let mut q = Mat::<f64>::identity(n, n);
    let mut rho = Mat::<f64>::zeros(n, 1);
    for (l, &rows) in levels.iter().zip(kinds) {
        paper_level(l, rows, &mut q, &mut rho, lambda, th);
    }
    if let Some(w) = lp {
        paper_level(
            &least_priority_level(w),
            false,
            &mut q,
            &mut rho,
            lambda,
            th,
        );
    }
    (0..n).map(|i| rho[(i, 0)]).collect()
}

/// `‖a - b‖ / ‖b‖`, with `‖b‖` floored at 1e-3 (the problems have unit scale) so that a solution that is zero up to
/// rounding (every level inactive or satisfied) is compared absolutely.
pub fn rel_err(a: &[f64], b: &[f64]) -> f64 {
    let num: f64 = a
        .iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt();
    let den: f64 = b.iter().map(|x| x * x).sum::<f64>().sqrt();
    num / den.max(1e-3)
}

pub fn norm(a: &[f64]) -> f64 {
    a.iter().map(|x| x * x).sum::<f64>().sqrt()
}

pub fn to_smatrix<const M: usize, const N: usize>(j: &Mat<f64>) -> SMatrix<f64, M, N> {
    SMatrix::from_fn(|r, c| j[(r, c)])
}

pub fn to_svector<const M: usize>(v: &[f64]) -> SVector<f64, M> {
    SVector::from_fn(|r, _| v[r])
}

macro_rules! dispatch_rows {
    ($m:expr, $body:ident, $($k:literal),*) => {
        match $m {
            $($k => $body!($k),)*
            other => panic!("test helper: {other} rows not instantiated"),
        }
    };
}

/// Gives a runtime-sized level to the solver (the solver's row count is a type parameter).
pub fn push<const N: usize>(
    s: &mut Solver<f64, N>,
    l: &Level,
    equality: bool,
) -> Result<LevelReport<f64>> {
    macro_rules! go {
        ($k:literal) => {{
            let j = to_smatrix::<$k, N>(&l.j);
            let x = to_svector::<$k>(&l.x);
            if equality {
                s.equality(&j, &x, l.a[0])
            } else {
                s.level(&j, &to_svector::<$k>(&l.a), &x)
            }
        }};
    }
    dispatch_rows!(
        l.a.len(),
        go,
        1,
        2,
        3,
        4,
        5,
        6,
        7,
        8,
        9,
        10,
        11,
        12,
        13,
        14,
        15,
        16
    )
}

/// Runs a whole hierarchy through the solver.
pub fn tpik_solve<const N: usize>(
    s: &mut Solver<f64, N>,
    levels: &[Level],
    equality: &[bool],
    lp: Option<&[f64]>,
) -> Result<Vec<f64>> {
    s.reset();
    for (l, &eq) in levels.iter().zip(equality) {
        push(s, l, eq)?;
    }
    if let Some(w) = lp {
        s.least_priority(&to_svector::<N>(w))?;
    }
    Ok(s.finish()?.iter().copied().collect())
}

/// The state moved by `s` along direction `k` of `y = [q̇; v]`: arm joint `k`, or the
/// vehicle's body twist component `k - dof` (linear, then angular).
pub fn perturbed(q: &[f64], pose: &Isometry3<f64>, k: usize, s: f64) -> (Vec<f64>, Isometry3<f64>) {
    let mut q = q.to_vec();
    let mut p = *pose;
    let dof = q.len();
    if k < dof {
        q[k] += s;
    } else if k < dof + 3 {
        let mut e = Vector3::zeros();
        e[k - dof] = s;
        p.translation.vector += p.rotation * e;
    } else {
        let mut e = Vector3::zeros();
        e[k - dof - 3] = s;
        p.rotation *= UnitQuaternion::from_scaled_axis(e);
    }
    (q, p)
}

/// [`icat_solve`] (or [`paper_solve`] when `paper` gives the level kinds) with the authors'
/// velocity budget: every level's increment, the least-priority one's included, spent from
/// `budget`, and the result scaled into the bounds.
pub fn bounded_solve(
    levels: &[Level],
    paper: Option<&[bool]>,
    n: usize,
    (lambda, th, eta): (f64, f64, f64),
    lp: Option<&[f64]>,
    budget: &mut Budget,
) -> Vec<f64> {
    let mut q = Mat::<f64>::identity(n, n);
    let mut rho = Mat::<f64>::zeros(n, 1);
    let lp_level = lp.map(least_priority_level);
    for (k, l) in levels.iter().chain(lp_level.as_ref()).enumerate() {
        match paper {
            Some(kinds) => {
                let rows = kinds.get(k).copied().unwrap_or(false);
                paper_level_bounded(l, rows, &mut q, &mut rho, lambda, th, Some(budget));
            }
            None => icat_level_bounded(l, &mut q, &mut rho, lambda, th, eta, Some(budget)),
        }
    }
    let mut y: Vec<f64> = (0..n).map(|i| rho[(i, 0)]).collect();
    budget.clamp(&mut y);
    y
}
