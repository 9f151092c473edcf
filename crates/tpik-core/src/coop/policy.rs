//! The coordination policy's arithmetic (Simetti & Casalino 2017, section IV), as functions
//! on fixed-size matrices: the feasible-velocity projector each agent sends, the weights, the
//! weighted velocity and its projection onto both agents' feasible spaces.

use nalgebra::{Matrix6, SMatrix, Vector6};

use crate::error::{Error, Input, Result};
use crate::linalg::spectral::{Factor, Fail, Spectral};
use crate::regularization::Regularization;
use crate::scalar::Real;

/// `Hᵢ = (J_o Q)(J_o Q)^#`: the projector onto the object velocities the agent can produce
/// with its higher-priority levels respected (`Q` the regularized projector those levels
/// leave, [`Solver::projector`](crate::Solver::projector)).
///
/// With `G = (J_o Q)(J_o Q)ᵀ` and iCAT's regularized inverse `P` (the engine's), `(J_o Q)^# =
/// (J_o Q)ᵀ P(G)`, so `Hᵢ = G P(G)`: symmetric, eigenvalues `s²/(s² + p(s))` in `[0, 1]` for
/// the eigenvalues `s` of `G`. With no constraint active (`Q = I`) it is `J_o J_o^#`; a
/// direction a constraint blocks leaves it smoothly, as the constraint's activation rises.
pub fn feasible<T: Real, const N: usize>(
    j_o: &SMatrix<T, 6, N>,
    q: &SMatrix<T, N, N>,
    reg: &Regularization<T>,
) -> Result<Matrix6<T>> {
    check(j_o, Input::Jacobian)?;
    check(q, Input::Value)?;
    let x = j_o * q;
    let g = symmetrize(&(x * x.transpose()));
    let p = inverse(&g, reg)?;
    // H = P(G) G, column by column (P(G) and G commute)
    let mut h = Matrix6::zeros();
    for c in 0..6 {
        let col: [T; 6] = g.column(c).into_owned().into();
        h.set_column(c, &Vector6::from(p.apply(&col)));
    }
    let h = symmetrize(&h);
    check(&h, Input::Value).map_err(|_| Error::Overflow { level: 0 })?;
    Ok(h)
}

/// The weights `μᵢ = μ₀ + ‖ẋ̄ − ẋᵢ‖`: an agent its constraints hold back from the desired
/// object velocity `ẋ̄` (a large `‖ẋ̄ − ẋᵢ‖`) weighs more in the blend.
pub fn weight<T: Real>(mu0: T, desired: &Vector6<T>, own: &Vector6<T>) -> T {
    mu0 + (desired - own).norm()
}

/// `x̂ = (μ_a ẋ_a + μ_b ẋ_b)/(μ_a + μ_b)`.
pub fn blend<T: Real>(x_a: &Vector6<T>, mu_a: T, x_b: &Vector6<T>, mu_b: T) -> Result<Vector6<T>> {
    let s = mu_a + mu_b;
    if !(mu_a >= T::zero() && mu_b >= T::zero() && s > T::zero() && s.finite()) {
        return Err(Error::InvalidParameter {
            name: "weights",
            value: s.to_f64(),
            expected: "non-negative weights with a positive, finite sum",
        });
    }
    Ok((x_a * mu_a + x_b * mu_b) / s)
}

/// The cooperative velocities: `x̂` projected onto both feasible spaces,
///
/// ```text
/// C = [H_a  −H_b],   [x̃_a; x̃_b] = blkdiag(H_a, H_b) (I₁₂ − C^# C) [x̂; x̂]
/// ```
///
/// `C^# = Cᵀ P(CCᵀ)` with iCAT's regularized inverse `P` of the `6×6` `CCᵀ = H_a H_aᵀ + H_b
/// H_bᵀ`, so no `12×12` matrix is formed: `w = P(CCᵀ) C [x̂; x̂]`, `x̃_a = H_a (x̂ − H_aᵀ w)`,
/// `x̃_b = H_b (x̂ + H_bᵀ w)`. Where `H_a` and `H_b` are projectors and `CCᵀ` has no
/// eigenvalue in the bell, `H_i x̃_i = x̃_i` and `x̃_a = x̃_b`: a velocity both agents can
/// produce, the same for both (a rigid grasp). The bell keeps the result continuous as
/// the two spaces' intersection changes dimension.
pub fn project<T: Real>(
    h_a: &Matrix6<T>,
    h_b: &Matrix6<T>,
    x_hat: &Vector6<T>,
    reg: &Regularization<T>,
) -> Result<(Vector6<T>, Vector6<T>)> {
    check(h_a, Input::Value)?;
    check(h_b, Input::Value)?;
    check(x_hat, Input::Reference)?;
    let cct = symmetrize(&(h_a * h_a.transpose() + h_b * h_b.transpose()));
    let cu: [T; 6] = (h_a * x_hat - h_b * x_hat).into();
    let w = Vector6::from(inverse(&cct, reg)?.apply(&cu));
    let a = h_a * (x_hat - h_a.transpose() * w);
    let b = h_b * (x_hat + h_b.transpose() * w);
    check(&a, Input::Value).map_err(|_| Error::Overflow { level: 0 })?;
    check(&b, Input::Value).map_err(|_| Error::Overflow { level: 0 })?;
    Ok((a, b))
}

/// iCAT's regularized inverse `P` of a symmetric PSD `6×6` matrix, factored: a Cholesky
/// solve when it proves no eigenvalue is in the bell (the usual case: an agent free in every
/// direction), the bounded eigen-decomposition otherwise; eigenvalues `<= 1e-8` dropped.
fn inverse<T: Real>(m: &Matrix6<T>, reg: &Regularization<T>) -> Result<Factor<T, 6>> {
    let mut f = Factor::new();
    f.compute(m, 6, Spectral::Icat(*reg), T::zero())
        .map_err(|e| match e {
            Fail::NotConverged => Error::NotConverged { level: 0 },
            Fail::Overflow | Fail::Capacity => Error::Overflow { level: 0 },
        })?;
    Ok(f)
}

/// `(M + Mᵀ)/2`: the exact symmetry rounding leaves out.
fn symmetrize<T: Real>(m: &Matrix6<T>) -> Matrix6<T> {
    (m + m.transpose()) * T::lit(0.5)
}

fn check<T: Real, const R: usize, const C: usize>(
    m: &SMatrix<T, R, C>,
    input: Input,
) -> Result<()> {
    for c in 0..C {
        for r in 0..R {
            if !m[(r, c)].finite() {
                return Err(Error::NonFinite {
                    level: None,
                    input,
                    row: r,
                    col: c,
                });
            }
        }
    }
    Ok(())
}
