//! A representative hierarchy of the authors' shape, for the main job, the benchmarks and
//! the allocation test: 13 DOF (`y = [q̇ (7 arm joints); v (6 vehicle velocities)]`) and
//! levels of 7, 1, 2 and 6 rows, as in the TRIDENT grasp stack:
//!
//! 1. joint limits (7 rows, one per joint): two joints in their transition band;
//! 2. manipulability (1 row): in its band;
//! 3. camera centering (2 rows): one active, one in its band;
//! 4. end-effector pose (6 rows): an equality, fully active;
//!
//! then the least-priority minimization. The Jacobians are fixed, deterministic, dense
//! matrices of unit scale (not a robot model: that arrives with the task library).

use nalgebra::{SMatrix, SVector};
use tpik_core::{Real, Result, Solver};

/// Degrees of freedom of the demo hierarchy.
pub const DOF: usize = 13;

/// One level: Jacobian, activations, reference.
pub type Level<T, const M: usize> = (SMatrix<T, M, DOF>, SVector<T, M>, SVector<T, M>);

/// The demo hierarchy.
pub struct Demo<T: Real> {
    /// Joint limits.
    pub joint_limits: Level<T, 7>,
    /// Manipulability.
    pub manipulability: Level<T, 1>,
    /// Camera centering.
    pub camera: Level<T, 2>,
    /// End-effector pose (an equality).
    pub pose: Level<T, 6>,
    /// Weights of the least-priority level.
    pub least_priority: SVector<T, DOF>,
}

/// Rows `sin(fᵢ j + φᵢ)` with a frequency `fᵢ` distinct for every row of every level, so
/// that no row lies in the span of others.
fn dense<T: Real, const M: usize>(seed: f64) -> SMatrix<T, M, DOF> {
    SMatrix::from_fn(|i, j| {
        let (i, j) = (i as f64, j as f64);
        T::lit(((0.5 + 0.13 * i + 0.29 * seed) * j + 1.3 * i + seed).sin())
    })
}

impl<T: Real> Demo<T> {
    /// The hierarchy with every activation as the TRIDENT stack has them mid-approach, and
    /// the authors' `J = I` least-priority level.
    pub fn new() -> Self {
        let mut jl = SMatrix::<T, 7, DOF>::zeros();
        for i in 0..7 {
            jl[(i, i)] = T::one();
        }
        let a = |v: [f64; 7]| SVector::<T, 7>::from_fn(|i, _| T::lit(v[i]));
        Self {
            joint_limits: (
                jl,
                a([0.0, 0.35, 0.0, 0.0, 1.0, 0.0, 0.0]),
                a([0.0, -0.2, 0.0, 0.0, 0.15, 0.0, 0.0]),
            ),
            manipulability: (
                dense(0.3),
                SVector::from_element(T::lit(0.6)),
                SVector::from_element(T::lit(0.05)),
            ),
            camera: (
                dense(1.1),
                SVector::from([T::lit(1.0), T::lit(0.25)]),
                SVector::from([T::lit(-0.1), T::lit(0.04)]),
            ),
            pose: (
                dense(2.3),
                SVector::repeat(T::one()),
                SVector::from_fn(|i, _| T::lit(0.1 * ((i as f64) - 2.5))),
            ),
            least_priority: SVector::repeat(T::one()),
        }
    }

    /// The same hierarchy with every activation inside its transition band, so that every
    /// level's regularization is active: the solver's slowest path.
    pub fn transitional() -> Self {
        let mut d = Self::new();
        d.joint_limits.1 = SVector::from_fn(|i, _| T::lit(0.1 + 0.1 * i as f64));
        d.manipulability.1 = SVector::from_element(T::lit(0.02));
        d.camera.1 = SVector::from([T::lit(0.5), T::lit(0.97)]);
        d.pose.1 = SVector::repeat(T::lit(0.999));
        d
    }

    /// Gives the hierarchy to `solver` (iCAT levels, or the paper's rows and equality) and
    /// returns `y`.
    pub fn solve<const L: usize>(&self, solver: &mut Solver<T, DOF, L>) -> Result<SVector<T, DOF>> {
        solver.reset();
        let (j, a, x) = &self.joint_limits;
        solver.level(j, a, x)?;
        let (j, a, x) = &self.manipulability;
        solver.level(j, a, x)?;
        let (j, a, x) = &self.camera;
        solver.level(j, a, x)?;
        let (j, a, x) = &self.pose;
        solver.equality(j, x, a[0])?;
        solver.least_priority(&self.least_priority)?;
        solver.finish()
    }
}

impl<T: Real> Default for Demo<T> {
    fn default() -> Self {
        Self::new()
    }
}
