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
//! - quadratic drag along axis i: `½ ρ C_d A_i` with `A_i` the shapes' area projected on
//!   the plane normal to i; about axis i: `ρ C_d w L⁴ / 64` for each extent `L` swept
//!   normal to i by a face of width `w`;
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

    /// Its extents along its own axes.
    fn extents(&self) -> Vector3<f64> {
        match *self {
            Shape::Box { size } => size,
            Shape::Cylinder { radius, length } => Vector3::new(2.0 * radius, 2.0 * radius, length),
            Shape::Sphere { radius } => Vector3::repeat(2.0 * radius),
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
            let e = shape.extents();
            let mut local_added = Vector6::zeros();
            let mut local_drag = Vector6::zeros();
            for i in 0..3 {
                let (a, b) = ((i + 1) % 3, (i + 2) % 3);
                local_drag[i] = 0.5 * density * drag_coefficient * e[a] * e[b];
                local_drag[3 + i] =
                    density * drag_coefficient * (e[b] * e[a].powi(4) + e[a] * e[b].powi(4)) / 64.0;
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
                    // a cylinder spinning about its axis sweeps nothing
                    local_drag[5] = 0.0;
                }
                Shape::Sphere { .. } => {
                    let m = 0.5 * density * v;
                    local_added = Vector6::new(m, m, m, 0.0, 0.0, 0.0);
                    local_drag.fixed_rows_mut::<3>(3).fill(0.0);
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
