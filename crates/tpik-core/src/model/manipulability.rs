//! Manipulability `μ = sqrt(det(J Jᵀ))` (Yoshikawa 1985) of an arm and its gradient with
//! respect to the joints, `∂μ/∂qₖ = μ · trace(J⁺ ∂J/∂qₖ)`, with `∂J/∂qₖ` from the geometric
//! kinematic Hessian of the chain (Haviland & Corke 2020).

use nalgebra::{SMatrix, SVector, Vector3};

use super::{Kinematics, Model};
use crate::error::{Error, Result};
use crate::linalg::cholesky;
use crate::scalar::Real;

/// Which rows of the arm Jacobian the measure uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ManipulabilityRows {
    /// Linear and angular (6 rows): for arms with 6 joints or more.
    Full,
    /// Linear only (3 rows): for arms with fewer joints, or position-only tasks.
    Position,
}

/// The manipulability of a frame's chain and its gradient.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Manipulability<T, const N: usize> {
    /// `sqrt(det(J Jᵀ))`, or `sqrt(det(JᵀJ))` when the chain has fewer joints than rows.
    pub value: T,
    /// `∂μ/∂q` (zero in the vehicle components, which do not change the arm's posture).
    pub gradient: SVector<T, N>,
}

impl<T: Real, const N: usize, const F: usize> Kinematics<T, N, F> {
    /// The manipulability of the joints on the chain from the vehicle to frame `f`.
    pub fn manipulability(
        &self,
        model: &Model<T, N, F>,
        f: usize,
        rows: ManipulabilityRows,
    ) -> Result<Manipulability<T, N>> {
        if f >= model.frame_count() {
            return Err(Error::InvalidParameter {
                name: "frame",
                value: f as f64,
                expected: "a frame of the model",
            });
        }
        // the chain, base to tip: world axis, origin, revolute?, q index
        let mut chain = [(Vector3::zeros(), Vector3::zeros(), true, 0usize); N];
        let mut p = 0;
        let mut k = f;
        while k != 0 {
            if let Some(joint) = self.joint_axis(model, k) {
                chain[p] = joint;
                p += 1;
            }
            k = model.frame(k).map_or(0, |fr| fr.parent);
        }
        chain[..p].reverse();
        let r = match rows {
            ManipulabilityRows::Full => 6,
            ManipulabilityRows::Position => 3,
        };
        let pf = self.pose(f).translation.vector;
        let mut j = SMatrix::<T, 6, N>::zeros();
        for (c, &(a, o, revolute, _)) in chain[..p].iter().enumerate() {
            let (lin, ang) = column(a, o, revolute, pf);
            j.fixed_view_mut::<3, 1>(0, c).copy_from(&lin);
            j.fixed_view_mut::<3, 1>(3, c).copy_from(&ang);
        }
        let mut gradient = SVector::<T, N>::zeros();
        if p == 0 {
            return Ok(Manipulability {
                value: T::zero(),
                gradient,
            });
        }
        // W = J Jᵀ (r ≤ p) or JᵀJ (r > p), w×w
        let wide = r <= p;
        let w = if wide { r } else { p };
        let mut l = SMatrix::<T, N, N>::zeros();
        for b in 0..w {
            for a in b..w {
                let mut s = T::zero();
                if wide {
                    for c in 0..p {
                        s += j[(a, c)] * j[(b, c)];
                    }
                } else {
                    for i in 0..r {
                        s += j[(i, a)] * j[(i, b)];
                    }
                }
                l[(a, b)] = s;
            }
        }
        if !cholesky::factor(&mut l, w, T::zero()) {
            return Ok(Manipulability {
                value: T::zero(),
                gradient,
            });
        }
        let mut value = T::one();
        for i in 0..w {
            value *= l[(i, i)];
        }
        // Y = W⁻¹J (wide) or J W⁻¹ (tall): then trace(J⁺ H) = Σ Y ∘ H
        let mut y = SMatrix::<T, 6, N>::zeros();
        if wide {
            for c in 0..p {
                let mut x = [T::zero(); N];
                for a in 0..r {
                    x[a] = j[(a, c)];
                }
                cholesky::solve(&l, w, &mut x);
                for a in 0..r {
                    y[(a, c)] = x[a];
                }
            }
        } else {
            for a in 0..r {
                let mut x = [T::zero(); N];
                for c in 0..p {
                    x[c] = j[(a, c)];
                }
                cholesky::solve(&l, w, &mut x);
                for c in 0..p {
                    y[(a, c)] = x[c];
                }
            }
        }
        for (kc, &(ak, ok, rk, qk)) in chain[..p].iter().enumerate() {
            let dpf = if rk { ak.cross(&(pf - ok)) } else { ak };
            let mut t = T::zero();
            for (i, &(ai, oi, ri, _)) in chain[..p].iter().enumerate() {
                let (dai, dpi) = if i > kc {
                    if rk {
                        (ak.cross(&ai), ak.cross(&(oi - ok)))
                    } else {
                        (Vector3::zeros(), ak)
                    }
                } else {
                    (Vector3::zeros(), Vector3::zeros())
                };
                let (dlin, dang) = if ri {
                    (dai.cross(&(pf - oi)) + ai.cross(&(dpf - dpi)), dai)
                } else {
                    (dai, Vector3::zeros())
                };
                for a in 0..3 {
                    t += y[(a, i)] * dlin[a];
                    if r == 6 {
                        t += y[(a + 3, i)] * dang[a];
                    }
                }
            }
            gradient[qk] = value * t;
        }
        Ok(Manipulability { value, gradient })
    }
}

/// The Jacobian column of a joint for a point `p`: revolute `[a × (p - o); a]`, prismatic `[a; 0]`.
fn column<T: Real>(
    a: Vector3<T>,
    o: Vector3<T>,
    revolute: bool,
    p: Vector3<T>,
) -> (Vector3<T>, Vector3<T>) {
    if revolute {
        (a.cross(&(p - o)), a)
    } else {
        (a, Vector3::zeros())
    }
}
