//! The hydrodynamic parameters of one body and the forces the water puts on it: Fossen's
//! drag `τ_D = −(D_l + D_q |ν_r|) ν_r` on the velocity relative to the water, buoyancy
//! `ρ V g` at the centre of buoyancy (REFERENCE §2.1).
//!
//! Added mass `M_A = diag(m_x, m_y, m_z, I_x, I_y, I_z)` (body axes, at the centre of
//! buoyancy) resists acceleration, not gravity (the weight stays the true mass's). rapier
//! gives each body one scalar mass and a 3×3 inertia, so it is split in two:
//! - folded into the body's rapier inertia: the rotational part whole, and the mean
//!   `s = (m_x + m_y + m_z)/3` of the translational part as a point mass at the centre of
//!   buoyancy ([`Hydrodynamics::isotropic_added_mass`]);
//! - the remainder `Δ = diag(m_x − s, m_y − s, m_z − s)`
//!   ([`Hydrodynamics::added_mass_remainder`]) as a force `−R Δ Rᵀ a_B` at the centre of
//!   buoyancy, with `a_B` that point's acceleration solved in the same step from the forces
//!   applied to the multibody and its mass matrix with the whole added mass
//!   ([`crate::multibody::Multibody::apply_added_mass_remainder`]). It is not last step's
//!   acceleration (UUV Simulator's and Gazebo's force, which oscillates when the remainder
//!   is not small against the mass): nothing lags, so nothing oscillates.
//!
//! What it costs: every force tpik applies (drag, buoyancy, weight, thrusts, joint torques)
//! accelerates every body through its whole per-axis added mass, exactly (a step force
//! from rest gives `F/(m + m_i)` on axis `i` to rounding, `tests/added_mass.rs`; the arm's
//! accelerations at rest equal Pinocchio's with `M + Σ J_Bᵀ M_A J_B` to 1e-13,
//! `tests/python/test_pinocchio.py`). Two kinds of force do not go through the solve:
//! velocity-product forces (centripetal, Coriolis, gyroscopic) and rapier's constraint
//! impulses (joint limits, contacts, a payload's joints). They see the isotropic part only:
//! their share of a body's acceleration along body axis `i` is `(m + m_i)/(m + s)` times
//! the exact one (a cylinder link of mass `m` and added mass `m_w` across its axis: along
//! it `m/(m + 2m_w/3)`, across it `(m + m_w)/(m + 2m_w/3)`; TRIDENT's arm links, `m_w` =
//! 0.26-0.63 `m`: down to 0.70 along their axis, up to 1.15 across it; the vehicle's added
//! mass is isotropic: exact), and the remainder's own velocity-product terms (part
//! of Fossen's `C_A(ν)`) are left out, as the rest of `C_A` is. The box payload's added
//! mass is isotropic (ρV on every axis): it has no remainder. Along with all of the added
//! mass, the fluid's own acceleration (a varying current) is not felt.
//!
//! Parameters come from a side file next to the URDF (`urdf/<robot>.hydro.toml`, see
//! [`HydroFile`]); what it leaves out comes from the body's collision shapes:
//! - volume and centre of buoyancy: the shapes' (or neutral buoyancy: `V = m/ρ` at the
//!   centre of gravity);
//! - quadratic drag along axis i: `½ ρ C_d A_i` with `A_i` the shape's area projected on
//!   the plane normal to i; about axis i: `ρ C_d` times the strip-theory moment
//!   ([`Shape`]'s `strip_moment`: a box `e_i (e_a⁴ + e_b⁴) / 64` for edges `e`, a cylinder
//!   about a transverse axis `r L⁴ / 32 + 4 r⁵ / 15`, none for a sphere nor a cylinder about
//!   its axis);
//! - added mass: a cylinder `ρ π r² L` across its axis (none along it), `ρ π r² L³ / 12`
//!   about its transverse axes; a sphere `½ ρ V`; a box `ρ V` on every axis.

use std::collections::BTreeMap;
use std::path::Path;

use nalgebra::{Isometry3, Vector3, Vector6};
use serde::Deserialize;

use crate::error::SimError;

/// A collision shape, in its body's frame (cylinders along their z).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    /// Edges `size`.
    Box {
        /// Edge lengths.
        size: Vector3<f64>,
    },
    /// Radius and length along z.
    Cylinder {
        /// Radius.
        radius: f64,
        /// Length.
        length: f64,
    },
    /// Radius.
    Sphere {
        /// Radius.
        radius: f64,
    },
}

impl Shape {
    /// Its volume.
    pub fn volume(&self) -> f64 {
        match *self {
            Shape::Box { size } => size.x * size.y * size.z,
            Shape::Cylinder { radius, length } => core::f64::consts::PI * radius * radius * length,
            Shape::Sphere { radius } => 4.0 / 3.0 * core::f64::consts::PI * radius.powi(3),
        }
    }

    /// The area of its shadow on the plane normal to its own axis `i`.
    fn projected_area(&self, i: usize) -> f64 {
        match *self {
            Shape::Box { size: e } => e[(i + 1) % 3] * e[(i + 2) % 3],
            Shape::Cylinder { radius, length } if i < 2 => 2.0 * radius * length,
            Shape::Cylinder { radius, .. } | Shape::Sphere { radius } => {
                core::f64::consts::PI * radius * radius
            }
        }
    }

    /// Its quadratic drag moment about its own axis `i` per `ρ C_d` (m⁵) by strip theory:
    /// a surface element at distance `l` from the axis, facing the direction it moves in,
    /// meets `½ ρ C_d (ω l)² dA` with arm `l`. A box's faces along `i` (width `e_i`, length
    /// `L`) give `e_i L⁴ / 64` each pair; a cylinder about a transverse axis its side
    /// (width `2r`, length `L`) `r L⁴ / 32` and its two end discs `4 r⁵ / 15`; a sphere,
    /// and a cylinder about its axis, move no water.
    fn strip_moment(&self, i: usize) -> f64 {
        match *self {
            Shape::Box { size: e } => {
                e[i] * (e[(i + 1) % 3].powi(4) + e[(i + 2) % 3].powi(4)) / 64.0
            }
            Shape::Cylinder { radius, length } if i < 2 => {
                radius * length.powi(4) / 32.0 + 4.0 * radius.powi(5) / 15.0
            }
            Shape::Cylinder { .. } | Shape::Sphere { .. } => 0.0,
        }
    }
}

/// How a body's displaced volume is known.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Buoyancy {
    /// Displaces its own mass of water, at its centre of gravity.
    Neutral,
    /// Displaces the volume of its collision shapes, at their centroid.
    Geometry,
}

/// One body's parameters, in its frame (FLU), the 6-vectors ordered
/// `[surge, sway, heave, roll, pitch, yaw]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hydrodynamics {
    /// Displaced volume (m³).
    pub volume: f64,
    /// Centre of buoyancy (body frame, m): where buoyancy and drag act.
    pub centre_of_buoyancy: Vector3<f64>,
    /// Added mass, diagonal (kg, kg m²).
    pub added_mass: Vector6<f64>,
    /// Linear drag `D_l`, diagonal (N s/m, N m s).
    pub linear_drag: Vector6<f64>,
    /// Quadratic drag `D_q`, diagonal (N s²/m², N m s²).
    pub quadratic_drag: Vector6<f64>,
}

impl Hydrodynamics {
    /// Parameters from collision shapes (`(shape, its pose in the body frame)`), for a body of
    /// mass `mass` with centre of gravity `com`.
    pub fn from_shapes(
        shapes: &[(Shape, Isometry3<f64>)],
        mass: f64,
        com: &Vector3<f64>,
        density: f64,
        buoyancy: Buoyancy,
        drag_coefficient: f64,
    ) -> Self {
        let mut volume = 0.0;
        let mut moment = Vector3::zeros();
        let mut added = Vector6::zeros();
        let mut quadratic = Vector6::zeros();
        for (shape, pose) in shapes {
            let v = shape.volume();
            volume += v;
            moment += pose.translation.vector * v;
            let mut local_added = Vector6::zeros();
            let mut local_drag = Vector6::zeros();
            for i in 0..3 {
                local_drag[i] = 0.5 * density * drag_coefficient * shape.projected_area(i);
                local_drag[3 + i] = density * drag_coefficient * shape.strip_moment(i);
            }
            match *shape {
                Shape::Cylinder { radius, length } => {
                    let m = density * core::f64::consts::PI * radius * radius * length;
                    local_added = Vector6::new(
                        m,
                        m,
                        0.0,
                        m * length * length / 12.0,
                        m * length * length / 12.0,
                        0.0,
                    );
                }
                Shape::Sphere { .. } => {
                    let m = 0.5 * density * v;
                    local_added = Vector6::new(m, m, m, 0.0, 0.0, 0.0);
                }
                Shape::Box { .. } => {
                    let m = density * v;
                    local_added.fixed_rows_mut::<3>(0).fill(m);
                }
            }
            // rotate the diagonal terms into the body frame (magnitudes of the rotation's
            // entries: exact for shapes aligned with the body axes, an estimate otherwise)
            let r = pose.rotation.to_rotation_matrix();
            for i in 0..3 {
                for k in 0..3 {
                    let w = r[(i, k)] * r[(i, k)];
                    added[i] += w * local_added[k];
                    added[3 + i] += w * local_added[3 + k];
                    quadratic[i] += w * local_drag[k];
                    quadratic[3 + i] += w * local_drag[3 + k];
                }
            }
        }
        let (volume, centre) = match buoyancy {
            Buoyancy::Neutral => (mass / density, *com),
            Buoyancy::Geometry if volume > 0.0 => (volume, moment / volume),
            Buoyancy::Geometry => (0.0, *com),
        };
        Self {
            volume,
            centre_of_buoyancy: centre,
            added_mass: added,
            linear_drag: Vector6::zeros(),
            quadratic_drag: quadratic,
        }
    }

    /// Fossen's drag on the body velocity relative to the water `nu_r` (body frame,
    /// `[v; ω]` at the centre of buoyancy): `−(D_l + D_q |ν_r|) ν_r`, componentwise.
    pub fn drag(&self, nu_r: &Vector6<f64>) -> Vector6<f64> {
        Vector6::from_fn(|i, _| {
            -(self.linear_drag[i] + self.quadratic_drag[i] * nu_r[i].abs()) * nu_r[i]
        })
    }

    /// The translational added mass folded into the body's (scalar) rapier mass: the mean
    /// of the three diagonal terms (the Girona 500's is isotropic: all of it).
    pub fn isotropic_added_mass(&self) -> f64 {
        (self.added_mass[0] + self.added_mass[1] + self.added_mass[2]) / 3.0
    }

    /// The rest of the translational added mass, per body axis (kg, summing to 0): applied
    /// as a force solved with the multibody's accelerations (module doc).
    pub fn added_mass_remainder(&self) -> Vector3<f64> {
        let s = self.isotropic_added_mass();
        Vector3::new(
            self.added_mass[0] - s,
            self.added_mass[1] - s,
            self.added_mass[2] - s,
        )
    }

    fn check(&self, body: &str, file: &str) -> Result<(), SimError> {
        let bad = |field: &str, message: &str| SimError::Hydrodynamics {
            file: file.into(),
            body: body.into(),
            field: field.into(),
            message: message.into(),
        };
        if !(self.volume.is_finite() && self.volume >= 0.0) {
            return Err(bad("volume", "must be finite and >= 0"));
        }
        if !self.centre_of_buoyancy.iter().all(|v| v.is_finite()) {
            return Err(bad("centre_of_buoyancy", "must be finite"));
        }
        for (name, v) in [
            ("added_mass", &self.added_mass),
            ("linear_drag", &self.linear_drag),
            ("quadratic_drag", &self.quadratic_drag),
        ] {
            if !v.iter().all(|x| x.is_finite() && *x >= 0.0) {
                return Err(bad(name, "every entry must be finite and >= 0"));
            }
        }
        Ok(())
    }
}

#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct Defaults {
    buoyancy: Option<Buoyancy>,
    drag_coefficient: Option<f64>,
}

#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct BodyEntry {
    buoyancy: Option<Buoyancy>,
    volume: Option<f64>,
    centre_of_buoyancy: Option<[f64; 3]>,
    added_mass: Option<[f64; 6]>,
    linear_drag: Option<[f64; 6]>,
    quadratic_drag: Option<[f64; 6]>,
}

#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileText {
    #[serde(default)]
    defaults: Defaults,
    #[serde(default)]
    body: BTreeMap<String, BodyEntry>,
}

/// A side file of hydrodynamic parameters (TOML):
///
/// ```toml
/// [defaults]                 # for every body, optional
/// buoyancy = "neutral"       # or "geometry"
/// drag_coefficient = 1.0
///
/// [body.vehicle]             # a body by its URDF link name; every field optional
/// volume = 0.0956            # m³ (overrides buoyancy)
/// centre_of_buoyancy = [0, 0, 0.05]
/// added_mass = [49, 49, 49, 0, 0, 0]
/// linear_drag = [0, 0, 0, 130, 130, 130]
/// quadratic_drag = [148, 148, 148, 180, 180, 180]
/// ```
#[derive(Clone, Debug, Default)]
pub struct HydroFile {
    file: String,
    text: FileText,
}

impl HydroFile {
    /// No side file: every body from its shapes, neutrally buoyant, `C_d = 1`.
    pub fn none() -> Self {
        Self {
            file: "<defaults>".into(),
            text: FileText::default(),
        }
    }

    /// Reads a side file.
    pub fn load(path: &Path) -> Result<Self, SimError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| SimError::Io {
            path: file.clone(),
            message: e.to_string(),
        })?;
        Self::parse(&text, &file)
    }

    /// Parses side-file text; `file` names it in errors.
    pub fn parse(text: &str, file: &str) -> Result<Self, SimError> {
        let text: FileText = toml::from_str(text).map_err(|e| SimError::Parse {
            file: file.into(),
            message: e.to_string(),
        })?;
        Ok(Self {
            file: file.into(),
            text,
        })
    }

    /// The bodies the file names.
    pub fn bodies(&self) -> impl Iterator<Item = &str> {
        self.text.body.keys().map(String::as_str)
    }

    /// The file's name.
    pub fn file(&self) -> &str {
        &self.file
    }

    /// The parameters of body `name`: the file's entries over the shapes' defaults.
    pub fn parameters(
        &self,
        name: &str,
        shapes: &[(Shape, Isometry3<f64>)],
        mass: f64,
        com: &Vector3<f64>,
        density: f64,
    ) -> Result<Hydrodynamics, SimError> {
        let entry = self.text.body.get(name).cloned().unwrap_or_default();
        let buoyancy = entry
            .buoyancy
            .or(self.text.defaults.buoyancy)
            .unwrap_or(Buoyancy::Neutral);
        let cd = self.text.defaults.drag_coefficient.unwrap_or(1.0);
        if !(cd.is_finite() && cd >= 0.0) {
            return Err(SimError::Hydrodynamics {
                file: self.file.clone(),
                body: "defaults".into(),
                field: "drag_coefficient".into(),
                message: "must be finite and >= 0".into(),
            });
        }
        let mut h = Hydrodynamics::from_shapes(shapes, mass, com, density, buoyancy, cd);
        if let Some(v) = entry.volume {
            h.volume = v;
        }
        if let Some(c) = entry.centre_of_buoyancy {
            h.centre_of_buoyancy = Vector3::from(c);
        }
        if let Some(a) = entry.added_mass {
            h.added_mass = Vector6::from(a);
        }
        if let Some(d) = entry.linear_drag {
            h.linear_drag = Vector6::from(d);
        }
        if let Some(d) = entry.quadratic_drag {
            h.quadratic_drag = Vector6::from(d);
        }
        h.check(name, &self.file)?;
        Ok(h)
    }
}

#[cfg(test)]
mod tests {
    //! The shapes' parameters against closed forms written here and strip theory summed
    //! numerically over each shape's surface (not the module's closed forms).
    use super::*;
    use core::f64::consts::PI;
    use nalgebra::UnitQuaternion;

    const RHO: f64 = 1000.0;
    const CD: f64 = 1.2;

    fn close(got: f64, want: f64, rel: f64, what: &str) {
        assert!(
            (got - want).abs() <= rel * want.abs().max(1e-12),
            "{what}: {got} against {want}"
        );
    }

    fn geometry(shapes: &[(Shape, Isometry3<f64>)]) -> Hydrodynamics {
        let com = Vector3::new(0.0, 0.0, -0.1);
        Hydrodynamics::from_shapes(shapes, 7.0, &com, RHO, Buoyancy::Geometry, CD)
    }

    /// `∫ ½ ρ C_d w(l) |l|³ dl` over `l ∈ [-half, half]` by the midpoint rule: the drag moment
    /// of a face of width `w(l)` at distance `l` from the axis, turning at 1 rad/s.
    fn strips(half: f64, w: impl Fn(f64) -> f64) -> f64 {
        let n = 200_000;
        let dl = 2.0 * half / n as f64;
        (0..n)
            .map(|s| {
                let l = -half + (s as f64 + 0.5) * dl;
                0.5 * RHO * CD * w(l) * l.abs().powi(3) * dl
            })
            .sum()
    }

    #[test]
    fn a_box_has_its_volume_centroid_projected_areas_strip_moments_and_displaced_mass() {
        let e = Vector3::new(0.2, 0.3, 0.5);
        let h = geometry(&[(
            Shape::Box { size: e },
            Isometry3::translation(0.1, -0.2, 0.3),
        )]);
        let v = 0.2 * 0.3 * 0.5;
        close(h.volume, v, 1e-14, "volume");
        assert!((h.centre_of_buoyancy - Vector3::new(0.1, -0.2, 0.3)).norm() < 1e-15);
        let areas = [0.3 * 0.5, 0.5 * 0.2, 0.2 * 0.3];
        for i in 0..3 {
            let (a, b) = ((i + 1) % 3, (i + 2) % 3);
            // the faces normal to a sweep with their extent along b, and those normal to b
            // with theirs along a; both are e_i wide
            let moment = strips(e[b] / 2.0, |_| e[i]) + strips(e[a] / 2.0, |_| e[i]);
            close(
                h.quadratic_drag[i],
                0.5 * RHO * CD * areas[i],
                1e-14,
                "drag",
            );
            close(h.quadratic_drag[3 + i], moment, 1e-8, "drag moment");
            close(h.added_mass[i], RHO * v, 1e-14, "added mass");
            assert_eq!(h.added_mass[3 + i], 0.0);
        }
        assert_eq!(h.linear_drag, Vector6::zeros());
    }

    #[test]
    fn a_cylinder_across_the_body_has_its_shadows_strip_moments_and_the_water_it_displaces() {
        // axis along the body's x (its z turned by +90° about y)
        let (r, l) = (0.05, 0.4);
        let pose = Isometry3::from_parts(
            nalgebra::Translation3::new(0.0, 0.2, 0.0),
            UnitQuaternion::from_axis_angle(&Vector3::y_axis(), PI / 2.0),
        );
        let h = geometry(&[(
            Shape::Cylinder {
                radius: r,
                length: l,
            },
            pose,
        )]);
        let v = PI * r * r * l;
        close(h.volume, v, 1e-14, "volume");
        assert!((h.centre_of_buoyancy - Vector3::new(0.0, 0.2, 0.0)).norm() < 1e-15);
        let m = RHO * v;
        let added = [0.0, m, m, 0.0, m * l * l / 12.0, m * l * l / 12.0];
        let drag = [PI * r * r, 2.0 * r * l, 2.0 * r * l].map(|a| 0.5 * RHO * CD * a);
        // about a transverse axis: its side, 2r wide, and its end discs, of width
        // 2√(r² − l²) at distance l
        let transverse =
            strips(l / 2.0, |_| 2.0 * r) + strips(r, |x| 2.0 * (r * r - x * x).max(0.0).sqrt());
        for i in 0..3 {
            close(h.added_mass[i], added[i], 1e-12, "added mass");
            close(h.added_mass[3 + i], added[3 + i], 1e-12, "added inertia");
            close(h.quadratic_drag[i], drag[i], 1e-12, "drag");
        }
        assert!(h.quadratic_drag[3].abs() < 1e-15, "about its axis");
        close(h.quadratic_drag[4], transverse, 1e-6, "drag moment");
        close(h.quadratic_drag[5], transverse, 1e-6, "drag moment");
    }

    #[test]
    fn a_sphere_carries_half_the_water_it_displaces_and_turns_without_drag() {
        let r = 0.1;
        let h = geometry(&[(Shape::Sphere { radius: r }, Isometry3::identity())]);
        let v = 4.0 / 3.0 * PI * r.powi(3);
        close(h.volume, v, 1e-14, "volume");
        for i in 0..3 {
            close(h.added_mass[i], 0.5 * RHO * v, 1e-14, "added mass");
            close(
                h.quadratic_drag[i],
                0.5 * RHO * CD * PI * r * r,
                1e-14,
                "drag",
            );
            assert_eq!((h.added_mass[3 + i], h.quadratic_drag[3 + i]), (0.0, 0.0));
        }
    }

    #[test]
    fn shapes_add_up_and_buoyancy_sits_at_their_centroid_or_the_centre_of_gravity() {
        let (a, b) = (Vector3::new(0.1, 0.1, 0.1), Vector3::new(0.2, 0.1, 0.1));
        let shapes = [
            (
                Shape::Box { size: a },
                Isometry3::translation(1.0, 0.0, 0.0),
            ),
            (
                Shape::Box { size: b },
                Isometry3::translation(0.0, 2.0, 0.0),
            ),
        ];
        let h = geometry(&shapes);
        let (va, vb) = (1e-3, 2e-3);
        close(h.volume, va + vb, 1e-14, "volume");
        let c = (Vector3::new(1.0, 0.0, 0.0) * va + Vector3::new(0.0, 2.0, 0.0) * vb) / (va + vb);
        assert!((h.centre_of_buoyancy - c).norm() < 1e-14);
        close(h.added_mass[0], RHO * (va + vb), 1e-14, "added mass");
        close(
            h.quadratic_drag[0],
            0.5 * RHO * CD * (0.01 + 0.01),
            1e-14,
            "drag",
        );
        close(
            h.quadratic_drag[1],
            0.5 * RHO * CD * (0.01 + 0.02),
            1e-14,
            "drag",
        );

        let com = Vector3::new(0.0, 0.0, -0.1);
        let neutral = Hydrodynamics::from_shapes(&shapes, 7.0, &com, RHO, Buoyancy::Neutral, CD);
        close(neutral.volume, 7.0 / RHO, 1e-14, "neutral volume");
        assert_eq!(neutral.centre_of_buoyancy, com);
        assert_eq!(neutral.added_mass, h.added_mass);
        let none = Hydrodynamics::from_shapes(&[], 7.0, &com, RHO, Buoyancy::Geometry, CD);
        assert_eq!((none.volume, none.centre_of_buoyancy), (0.0, com));
    }

    #[test]
    fn drag_opposes_the_relative_velocity_on_each_axis_linearly_and_quadratically() {
        let h = Hydrodynamics {
            volume: 0.0,
            centre_of_buoyancy: Vector3::zeros(),
            added_mass: Vector6::new(30.0, 60.0, 90.0, 1.0, 2.0, 3.0),
            linear_drag: Vector6::new(1.0, 2.0, 3.0, 4.0, 5.0, 6.0),
            quadratic_drag: Vector6::new(10.0, 20.0, 30.0, 40.0, 50.0, 60.0),
        };
        let nu = Vector6::new(0.5, -0.5, 2.0, -1.0, 0.0, 0.1);
        let d = h.drag(&nu);
        for i in 0..6 {
            let want = -(h.linear_drag[i] * nu[i] + h.quadratic_drag[i] * nu[i] * nu[i].abs());
            close(d[i], want, 1e-14, "drag");
        }
        assert_eq!(h.isotropic_added_mass(), 60.0);
        assert_eq!(h.added_mass_remainder(), Vector3::new(-30.0, 0.0, 30.0));
    }

    #[test]
    fn a_side_file_overrides_each_field_and_scales_the_shapes_drag() {
        let shapes = [(
            Shape::Box {
                size: Vector3::new(0.1, 0.2, 0.3),
            },
            Isometry3::identity(),
        )];
        let com = Vector3::zeros();
        let file = HydroFile::parse(
            "[defaults]\nbuoyancy = \"geometry\"\ndrag_coefficient = 2.0\n\
             [body.b]\nvolume = 0.5\ncentre_of_buoyancy = [1, 2, 3]\n\
             added_mass = [1, 2, 3, 4, 5, 6]\nlinear_drag = [6, 5, 4, 3, 2, 1]\n\
             [body.c]\nbuoyancy = \"neutral\"\nquadratic_drag = [1, 1, 1, 2, 2, 2]\n",
            "side.toml",
        )
        .unwrap();
        assert_eq!(file.bodies().collect::<Vec<_>>(), ["b", "c"]);
        let a = file.parameters("a", &shapes, 3.0, &com, RHO).unwrap();
        close(a.volume, 0.006, 1e-14, "geometry from the defaults");
        close(
            a.quadratic_drag[0],
            0.5 * RHO * 2.0 * 0.06,
            1e-14,
            "C_d from the defaults",
        );
        let b = file.parameters("b", &shapes, 3.0, &com, RHO).unwrap();
        assert_eq!(b.volume, 0.5);
        assert_eq!(b.centre_of_buoyancy, Vector3::new(1.0, 2.0, 3.0));
        assert_eq!(b.added_mass, Vector6::new(1.0, 2.0, 3.0, 4.0, 5.0, 6.0));
        assert_eq!(b.linear_drag, Vector6::new(6.0, 5.0, 4.0, 3.0, 2.0, 1.0));
        assert_eq!(b.quadratic_drag, a.quadratic_drag);
        let c = file.parameters("c", &shapes, 3.0, &com, RHO).unwrap();
        close(c.volume, 3.0 / RHO, 1e-14, "the body's own buoyancy");
        assert_eq!(c.quadratic_drag, Vector6::new(1.0, 1.0, 1.0, 2.0, 2.0, 2.0));
        let none = HydroFile::none()
            .parameters("a", &shapes, 3.0, &com, RHO)
            .unwrap();
        close(none.volume, 3.0 / RHO, 1e-14, "neutral by default");
        close(
            none.quadratic_drag[0],
            0.5 * RHO * 0.06,
            1e-14,
            "C_d 1 by default",
        );
    }

    #[test]
    fn a_side_file_is_read_from_disk_and_named_in_errors() {
        let text = "[body.b]\nvolume = 0.25\n";
        let path = std::env::temp_dir().join(format!("tpik-hydro-{}.toml", std::process::id()));
        std::fs::write(&path, text).unwrap();
        let loaded = HydroFile::load(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        assert_eq!(loaded.file(), path.display().to_string());
        let shapes = [(Shape::Sphere { radius: 0.1 }, Isometry3::identity())];
        let h = loaded.parameters("b", &shapes, 1.0, &Vector3::zeros(), RHO);
        assert_eq!(h.unwrap().volume, 0.25);
        let e = HydroFile::load(&path).unwrap_err().to_string();
        assert!(e.contains(&path.display().to_string()), "{e}");
        assert_eq!(
            HydroFile::parse(text, "side.toml").unwrap().file(),
            "side.toml"
        );
        assert_eq!(HydroFile::none().file(), "<defaults>");
    }

    #[test]
    fn a_bad_drag_coefficient_or_field_is_named() {
        let shapes = [(Shape::Sphere { radius: 0.1 }, Isometry3::identity())];
        let com = Vector3::zeros();
        let err = |text: &str| {
            HydroFile::parse(text, "side.toml")
                .unwrap()
                .parameters("b", &shapes, 1.0, &com, RHO)
                .unwrap_err()
                .to_string()
        };
        for (text, field) in [
            ("[defaults]\ndrag_coefficient = -1.0\n", "drag_coefficient"),
            ("[defaults]\ndrag_coefficient = nan\n", "drag_coefficient"),
            ("[body.b]\nvolume = -1.0\n", "volume"),
            ("[body.b]\nvolume = inf\n", "volume"),
            (
                "[body.b]\ncentre_of_buoyancy = [0, nan, 0]\n",
                "centre_of_buoyancy",
            ),
            ("[body.b]\nadded_mass = [0, 0, 0, 0, 0, -1]\n", "added_mass"),
            (
                "[body.b]\nquadratic_drag = [inf, 0, 0, 0, 0, 0]\n",
                "quadratic_drag",
            ),
        ] {
            let e = err(text);
            assert!(e.contains(field) && e.contains("side.toml"), "{text}: {e}");
        }
        let zero = "[defaults]\ndrag_coefficient = 0.0\n[body.b]\nvolume = 0.0\n";
        let h = HydroFile::parse(zero, "side.toml").unwrap();
        let h = h.parameters("b", &shapes, 1.0, &com, RHO).unwrap();
        assert_eq!((h.volume, h.quadratic_drag), (0.0, Vector6::zeros()));
    }
}
