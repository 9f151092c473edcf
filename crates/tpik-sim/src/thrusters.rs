//! The vehicle's thrusters: their layout, the allocation of a body wrench to thrusts, and
//! each thruster's saturation and first-order lag.
//!
//! The allocation matrix `B` (6 × n, columns `[dᵢ; pᵢ × dᵢ]` in the vehicle frame, about its
//! origin) is inverted once, with nalgebra's SVD: `B⁺` drops the directions whose singular value
//! is below [`Thrusters::TOLERANCE`] of the largest, i.e. those the layout cannot actuate
//! (the Girona 500 has no roll authority: it is passively stable in roll). A demanded wrench
//! is allocated as `u = B⁺ τ`; when a thrust would pass its limit, every thrust is scaled by
//! the same factor, which keeps the direction of the wrench.

use nalgebra::{DMatrix, DVector, Unit, Vector3, Vector6};

use crate::error::{SimError, ensure};

/// One thruster, fixed on the vehicle.
#[derive(Clone, Debug, PartialEq)]
pub struct Thruster {
    /// Its name.
    pub name: String,
    /// Where it pushes (vehicle frame, FLU, m).
    pub position: Vector3<f64>,
    /// Which way a positive thrust pushes the vehicle (vehicle frame).
    pub direction: Unit<Vector3<f64>>,
    /// The largest thrust, either way (N).
    pub max_thrust: f64,
    /// Time constant of its response to a new command (s; 0 is immediate).
    pub time_constant: f64,
}

/// What an allocation gave.
#[derive(Clone, Debug, PartialEq)]
pub struct Allocation {
    /// The wrench the commands produce once reached (vehicle frame).
    pub wrench: Vector6<f64>,
    /// The factor applied to every thrust to respect the limits (1 when none is reached).
    pub scale: f64,
}

/// A set of thrusters with its allocation.
#[derive(Clone, Debug)]
pub struct Thrusters {
    thrusters: Vec<Thruster>,
    b: DMatrix<f64>,
    pinv: DMatrix<f64>,
    rank: usize,
    thrust: DVector<f64>,
    command: DVector<f64>,
}

impl Thrusters {
    /// Singular values below this fraction of the largest are not actuated.
    pub const TOLERANCE: f64 = 0.05;

    /// A set from its thrusters; checks every parameter.
    pub fn new(thrusters: Vec<Thruster>) -> Result<Self, SimError> {
        ensure(!thrusters.is_empty(), "thrusters", "at least one is needed")?;
        for t in &thrusters {
            let what = |p: &str| format!("thruster \"{}\" {p}", t.name);
            ensure(
                t.position.iter().all(|v| v.is_finite()),
                what("position"),
                "must be finite",
            )?;
            ensure(
                t.direction.iter().all(|v| v.is_finite()),
                what("direction"),
                "must be a finite unit vector",
            )?;
            ensure(
                t.max_thrust.is_finite() && t.max_thrust > 0.0,
                what("max_thrust"),
                "must be finite and > 0",
            )?;
            ensure(
                t.time_constant.is_finite() && t.time_constant >= 0.0,
                what("time_constant"),
                "must be finite and >= 0",
            )?;
        }
        let n = thrusters.len();
        let b = DMatrix::from_fn(6, n, |r, c| {
            let t = &thrusters[c];
            let m = t.position.cross(&t.direction);
            if r < 3 { t.direction[r] } else { m[r - 3] }
        });
        let (pinv, rank) = pseudo_inverse(&b)?;
        Ok(Self {
            thrusters,
            b,
            pinv,
            rank,
            thrust: DVector::zeros(n),
            command: DVector::zeros(n),
        })
    }

    /// The Girona 500's five thrusters (Stonefish positions, REFERENCE §2.2, converted from
    /// NED to the vehicle's FLU frame): two surge, two heave (bow, stern), one sway; 154 N
    /// each (`ct · 1500²` of the UWSim model), first-order lag of 0.2 s.
    pub fn girona500() -> Self {
        let t = |name: &str, p: [f64; 3], d: [f64; 3]| Thruster {
            name: name.into(),
            position: Vector3::from(p),
            direction: Unit::new_normalize(Vector3::from(d)),
            max_thrust: 6.835e-5 * 1500.0 * 1500.0,
            time_constant: 0.2,
        };
        let set = vec![
            t("surge_port", [-0.3297, 0.2587, 0.021], [1.0, 0.0, 0.0]),
            t(
                "surge_starboard",
                [-0.3297, -0.2587, 0.021],
                [1.0, 0.0, 0.0],
            ),
            t("heave_bow", [0.5347, 0.0, 0.3137], [0.0, 0.0, 1.0]),
            t("heave_stern", [-0.5827, 0.0, 0.3137], [0.0, 0.0, 1.0]),
            t("sway", [-0.0627, -0.0307, 0.021], [0.0, 1.0, 0.0]),
        ];
        match Self::new(set) {
            Ok(s) => s,
            Err(e) => unreachable!("the Girona 500 layout is valid: {e}"),
        }
    }

    /// The thrusters.
    pub fn thrusters(&self) -> &[Thruster] {
        &self.thrusters
    }

    /// The allocation matrix `B` (6 × n).
    pub fn matrix(&self) -> &DMatrix<f64> {
        &self.b
    }

    /// The number of wrench directions the layout actuates.
    pub fn rank(&self) -> usize {
        self.rank
    }

    /// Allocates a body wrench (vehicle frame, about its origin) into thrust commands,
    /// within the limits; the commands take effect through each thruster's lag.
    pub fn allocate(&mut self, wrench: &Vector6<f64>) -> Allocation {
        if !wrench.iter().all(|v| v.is_finite()) {
            self.command.fill(0.0);
            return Allocation {
                wrench: Vector6::zeros(),
                scale: 0.0,
            };
        }
        self.command = &self.pinv * wrench;
        let ratio = self
            .command
            .iter()
            .zip(&self.thrusters)
            .map(|(u, t)| u.abs() / t.max_thrust)
            .fold(0.0, f64::max);
        let scale = if ratio > 1.0 { 1.0 / ratio } else { 1.0 };
        self.command *= scale;
        let w = &self.b * &self.command;
        Allocation {
            wrench: Vector6::from_column_slice(w.as_slice()),
            scale,
        }
    }

    /// Allocates `wrench` as [`allocate`](Self::allocate) does and sets every thrust to its
    /// command at once, lag or not: thrusters already producing it when a run begins.
    pub fn preload(&mut self, wrench: &Vector6<f64>) -> Allocation {
        let a = self.allocate(wrench);
        self.thrust.copy_from(&self.command);
        a
    }

    /// The commanded thrusts (N).
    pub fn commands(&self) -> &DVector<f64> {
        &self.command
    }

    /// The thrusts now (N).
    pub fn thrusts(&self) -> &DVector<f64> {
        &self.thrust
    }

    /// Advances each thrust towards its command by `dt` (exact first-order response).
    pub fn step(&mut self, dt: f64) {
        for (i, t) in self.thrusters.iter().enumerate() {
            let a = if t.time_constant > 0.0 {
                1.0 - (-dt / t.time_constant).exp()
            } else {
                1.0
            };
            self.thrust[i] += a * (self.command[i] - self.thrust[i]);
        }
    }

    /// The wrench the thrusts produce now (vehicle frame, about its origin).
    pub fn wrench(&self) -> Vector6<f64> {
        let w = &self.b * &self.thrust;
        Vector6::from_column_slice(w.as_slice())
    }

    /// Each thruster's force now and where it acts (vehicle frame).
    pub fn forces(&self) -> impl Iterator<Item = (Vector3<f64>, Vector3<f64>)> + '_ {
        self.thrusters
            .iter()
            .zip(self.thrust.iter())
            .map(|(t, f)| (t.position, t.direction.into_inner() * *f))
    }
}

/// `B⁺` by nalgebra's SVD (bounded: at most 1 000 sweeps, else an error), singular values
/// below `TOLERANCE · σ_max` dropped; and the rank.
fn pseudo_inverse(b: &DMatrix<f64>) -> Result<(DMatrix<f64>, usize), SimError> {
    let (m, n) = b.shape();
    ensure(
        b.iter().all(|v| v.is_finite()),
        "thruster allocation",
        "the allocation matrix has a NaN or infinite entry",
    )?;
    let svd =
        nalgebra::SVD::try_new(b.clone(), true, true, f64::EPSILON, 1000).ok_or_else(|| {
            SimError::Invalid {
                what: "thruster allocation".into(),
                message: "the SVD of the allocation matrix did not converge".into(),
            }
        })?;
    let (Some(u), Some(v_t)) = (svd.u.as_ref(), svd.v_t.as_ref()) else {
        return Err(SimError::Invalid {
            what: "thruster allocation".into(),
            message: "the SVD of the allocation matrix gave no singular vectors".into(),
        });
    };
    let s = &svd.singular_values;
    let k = m.min(n);
    let smax = (0..k).map(|i| s[i]).fold(0.0, f64::max);
    ensure(
        smax > 0.0,
        "thruster allocation",
        "no thruster produces a wrench",
    )?;
    let kept: Vec<usize> = (0..k)
        .filter(|&i| s[i] > Thrusters::TOLERANCE * smax)
        .collect();
    let pinv = DMatrix::from_fn(n, m, |r, c| {
        kept.iter().map(|&i| v_t[(i, r)] * u[(c, i)] / s[i]).sum()
    });
    Ok((pinv, kept.len()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn thruster(name: &str, p: [f64; 3], d: [f64; 3], tau: f64) -> Thruster {
        Thruster {
            name: name.into(),
            position: Vector3::from(p),
            direction: Unit::new_normalize(Vector3::from(d)),
            max_thrust: 10.0,
            time_constant: tau,
        }
    }

    /// `p × d` written out, not nalgebra's.
    fn moment(p: &Vector3<f64>, d: &Vector3<f64>) -> [f64; 3] {
        [
            p.y * d.z - p.z * d.y,
            p.z * d.x - p.x * d.z,
            p.x * d.y - p.y * d.x,
        ]
    }

    #[test]
    fn the_matrix_holds_each_thrusters_direction_and_moment_and_the_wrench_its_forces() {
        let mut t = Thrusters::girona500();
        for (c, th) in t.thrusters().iter().enumerate() {
            let m = moment(&th.position, &th.direction);
            for r in 0..3 {
                assert_eq!(t.matrix()[(r, c)], th.direction[r]);
                assert!((t.matrix()[(3 + r, c)] - m[r]).abs() < 1e-15);
            }
        }
        t.allocate(&Vector6::new(80.0, -30.0, 40.0, 0.0, 5.0, -8.0));
        t.step(1.0);
        let mut sum = Vector6::zeros();
        for (p, f) in t.forces() {
            let m = moment(&p, &f);
            sum += Vector6::new(f.x, f.y, f.z, m[0], m[1], m[2]);
        }
        assert!((t.wrench() - sum).norm() < 1e-12);
        assert!(t.thrusts().norm() > 10.0, "the thrusts moved");
    }

    #[test]
    fn the_girona_500_has_five_154_n_thrusters_with_a_lag_of_0_2_s() {
        // UWSim's model: thrust ct·n² with ct = 6.835e-5 at its 1500 rpm limit
        let t = Thrusters::girona500();
        assert_eq!(t.thrusters().len(), 5);
        for th in t.thrusters() {
            assert!((th.max_thrust - 153.7875).abs() < 1e-9, "{}", th.max_thrust);
            assert_eq!(th.time_constant, 0.2);
        }
    }

    #[test]
    fn a_full_layout_allocates_the_linear_solve_and_saturates_by_one_factor() {
        // six thrusters that actuate every direction: B⁺ is B⁻¹
        let set = vec![
            thruster("a", [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], 0.0),
            thruster("b", [-1.0, 0.0, 0.0], [0.0, 1.0, 1.0], 0.0),
            thruster("c", [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], 0.0),
            thruster("d", [0.0, -1.0, 0.0], [1.0, 0.0, 1.0], 0.0),
            thruster("e", [0.0, 0.0, 1.0], [1.0, 0.0, 0.0], 0.0),
            thruster("f", [0.0, 0.0, -1.0], [1.0, 1.0, 0.0], 0.0),
        ];
        let mut t = Thrusters::new(set).unwrap();
        assert_eq!(t.rank(), 6);
        let tau = Vector6::new(1.0, -2.0, 0.5, 0.3, -0.7, 1.1);
        let u = t
            .matrix()
            .clone()
            .lu()
            .solve(&DVector::from_column_slice(tau.as_slice()));
        let u = u.unwrap();
        let a = t.allocate(&tau);
        assert_eq!(a.scale, 1.0);
        assert!((t.commands() - &u).norm() < 1e-12 * u.norm());
        assert!((a.wrench - tau).norm() < 1e-12);
        // exactly at the limit: no scaling; past it: every thrust by the same factor
        let k = 10.0 / u.amax();
        let a = t.allocate(&(tau * k));
        assert!((a.scale - 1.0).abs() < 1e-12);
        let a = t.allocate(&(tau * 3.0 * k));
        assert!((a.scale - 1.0 / 3.0).abs() < 1e-12);
        assert!((t.commands() - &u * k).norm() < 1e-9);
        assert!((a.wrench - tau * k).norm() < 1e-9);
        // immediate thrusters reach their commands in one step
        t.step(1e-3);
        assert_eq!(t.thrusts(), t.commands());
    }

    #[test]
    fn a_direction_below_the_tolerance_is_not_actuated() {
        // two surge thrusters 2h apart: yaw's singular value is h√2 against surge's √2
        let pair = |h: f64| {
            Thrusters::new(vec![
                thruster("port", [0.0, h, 0.0], [1.0, 0.0, 0.0], 0.1),
                thruster("starboard", [0.0, -h, 0.0], [1.0, 0.0, 0.0], 0.1),
            ])
            .unwrap()
        };
        let yaw = Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.1);
        let mut weak = pair(0.04);
        assert_eq!(weak.rank(), 1);
        let a = weak.allocate(&yaw);
        assert!(a.wrench.norm() < 1e-15 && weak.commands().norm() < 1e-15);
        let mut strong = pair(0.06);
        assert_eq!(strong.rank(), 2);
        let a = strong.allocate(&yaw);
        assert!((a.wrench - yaw).norm() < 1e-12);
        // a lag of 0.1 s: 1 − e^(−dt/τ) of the way per step
        strong.step(0.05);
        let want = strong.commands() * (1.0 - (-0.5f64).exp());
        assert!((strong.thrusts() - want).norm() < 1e-12);
    }

    #[test]
    fn a_non_finite_wrench_commands_nothing() {
        let mut t = Thrusters::girona500();
        t.allocate(&Vector6::new(50.0, 0.0, 0.0, 0.0, 0.0, 0.0));
        for bad in [f64::NAN, f64::INFINITY] {
            let a = t.allocate(&Vector6::new(1.0, 0.0, bad, 0.0, 0.0, 0.0));
            assert_eq!((a.wrench, a.scale), (Vector6::zeros(), 0.0));
            assert!(t.commands().iter().all(|&u| u == 0.0));
        }
    }

    #[test]
    fn every_bad_parameter_is_named() {
        let ok = thruster("t", [0.0; 3], [1.0, 0.0, 0.0], 0.0);
        assert!(
            Thrusters::new(vec![ok.clone()]).is_ok(),
            "a lag of 0 is immediate"
        );
        let e = Thrusters::new(vec![]).unwrap_err().to_string();
        assert!(e.contains("thrusters"), "{e}");
        type Spoil = fn(&mut Thruster);
        let cases: [(&str, Spoil); 6] = [
            ("position", |t| t.position.y = f64::INFINITY),
            ("direction", |t| {
                t.direction = Unit::new_unchecked(Vector3::new(f64::NAN, 0.0, 0.0))
            }),
            ("max_thrust", |t| t.max_thrust = 0.0),
            ("max_thrust", |t| t.max_thrust = f64::INFINITY),
            ("time_constant", |t| t.time_constant = -1e-9),
            ("time_constant", |t| t.time_constant = f64::NAN),
        ];
        for (field, spoil) in cases {
            let mut bad = ok.clone();
            spoil(&mut bad);
            let e = Thrusters::new(vec![ok.clone(), bad])
                .unwrap_err()
                .to_string();
            assert!(
                e.contains(&format!("thruster \"t\" {field}")),
                "{field}: {e}"
            );
        }
    }
}
