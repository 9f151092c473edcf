//! The bus's frame convention, converted at the boundary only: tpik (its URDFs, its
//! controller) is REP 103's ENU world and FLU body; COLA2, Stonefish and the Girona 500
//! literature use NED and FRD. Every pose and twist that enters or leaves the node passes
//! here once.
//!
//! The change of world is `C` (x ↔ y, z → −z), of body `D` (y → −y, z → −z): both rotations
//! by π, so each is its own inverse, and a vehicle's attitude maps as `R' = C R D`, an
//! object's (a world change only) as `R' = C R`. On positions and twists these are exact
//! (swaps and sign flips); a quaternion maps by the products `q_C ⊗ q ⊗ q_D`, `q_C ⊗ q`
//! with `q_C = (0, s, s, 0)`, `s = 1/√2`, `q_D = (0, 1, 0, 0)` (x, y, z, w), written out in
//! [`vehicle_quaternion`] and [`world_quaternion`] so that a client can reproduce them to
//! the bit.

use std::f64::consts::FRAC_1_SQRT_2 as S;
use std::fmt;
use std::str::FromStr;

/// How the bus expresses poses and twists.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Frames {
    /// ENU world, FLU body (REP 103): as tpik, nothing converted.
    #[default]
    Enu,
    /// NED world, FRD body (Fossen; COLA2, Stonefish).
    Ned,
}

impl FromStr for Frames {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        match s.trim().to_ascii_lowercase().as_str() {
            "enu" | "flu" | "enu/flu" => Ok(Self::Enu),
            "ned" | "frd" | "ned/frd" => Ok(Self::Ned),
            other => Err(format!(
                "frames `{other}`: expected `enu` (ENU world, FLU body) or `ned` (NED world, FRD body)"
            )),
        }
    }
}

impl fmt::Display for Frames {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Enu => "enu",
            Self::Ned => "ned",
        })
    }
}

impl Frames {
    /// A world position, either way (`C` is its own inverse).
    pub fn position(self, [x, y, z]: [f64; 3]) -> [f64; 3] {
        match self {
            Self::Enu => [x, y, z],
            Self::Ned => [y, x, -z],
        }
    }

    /// A body vector (linear or angular velocity), either way (`D`).
    pub fn body(self, [x, y, z]: [f64; 3]) -> [f64; 3] {
        match self {
            Self::Enu => [x, y, z],
            Self::Ned => [x, -y, -z],
        }
    }

    /// A body twist `[linear; angular]`, either way.
    pub fn twist(self, v: [f64; 6]) -> [f64; 6] {
        let l = self.body([v[0], v[1], v[2]]);
        let a = self.body([v[3], v[4], v[5]]);
        [l[0], l[1], l[2], a[0], a[1], a[2]]
    }

    /// A frame's pose relative to the vehicle's body (a link's): its attitude, `q_D ⊗ q`,
    /// either way (its position: [`body`](Self::body)).
    pub fn body_quaternion(self, [x, y, z, w]: [f64; 4]) -> [f64; 4] {
        match self {
            Self::Enu => [x, y, z, w],
            Self::Ned => [w, -z, y, -x],
        }
    }

    /// A vehicle's attitude (world from body), `[x, y, z, w]`, either way.
    pub fn vehicle_quaternion(self, q: [f64; 4]) -> [f64; 4] {
        match self {
            Self::Enu => q,
            Self::Ned => vehicle_quaternion(q),
        }
    }

    /// An object's orientation in the world (its own axes unchanged), either way.
    pub fn world_quaternion(self, q: [f64; 4]) -> [f64; 4] {
        match self {
            Self::Enu => q,
            Self::Ned => world_quaternion(q),
        }
    }
}

/// `q_C ⊗ q ⊗ q_D` for `q = [x, y, z, w]`: `[−s(x + y), s(y − x), s(z − w), −s(w + z)]`.
pub fn vehicle_quaternion([x, y, z, w]: [f64; 4]) -> [f64; 4] {
    [-(S * (x + y)), S * (y - x), S * (z - w), -(S * (w + z))]
}

/// `q_C ⊗ q` for `q = [x, y, z, w]`: `[s(w + z), s(w − z), s(y − x), −s(x + y)]`.
pub fn world_quaternion([x, y, z, w]: [f64; 4]) -> [f64; 4] {
    [S * (w + z), S * (w - z), S * (y - x), -(S * (x + y))]
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, Quaternion, Rotation3, UnitQuaternion, Vector3};

    const C: [[f64; 3]; 3] = [[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]];
    const D: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]];

    fn m(a: [[f64; 3]; 3]) -> Matrix3<f64> {
        Matrix3::from_fn(|i, j| a[i][j])
    }

    fn rotation([x, y, z, w]: [f64; 4]) -> Matrix3<f64> {
        UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z))
            .to_rotation_matrix()
            .into_inner()
    }

    fn attitudes() -> Vec<[f64; 4]> {
        let mut out = vec![[0.0, 0.0, 0.0, 1.0]];
        for (r, p, y) in [
            (0.1, -0.2, 0.3),
            (3.0, 0.5, -2.0),
            (-1.2, 1.4, 2.9),
            (0.0, 0.0, -0.5232),
        ] {
            let q = UnitQuaternion::from_euler_angles(r, p, y);
            out.push([q.i, q.j, q.k, q.w]);
        }
        out
    }

    // the quaternion formulas against the matrices they stand for, `C R D` and `C R`
    // (nalgebra's quaternion-to-matrix conversion: independent of the formulas)
    #[test]
    fn quaternions_are_the_matrix_products() {
        for q in attitudes() {
            let r = rotation(q);
            let want = m(C) * r * m(D);
            let got = rotation(vehicle_quaternion(q));
            assert!(
                (got - want).norm() < 1e-15,
                "vehicle {q:?}: {got} vs {want}"
            );
            let want = m(C) * r;
            let got = rotation(world_quaternion(q));
            assert!((got - want).norm() < 1e-15, "world {q:?}: {got} vs {want}");
            let want = m(D) * r;
            let got = rotation(Frames::Ned.body_quaternion(q));
            assert!((got - want).norm() < 1e-15, "body {q:?}: {got} vs {want}");
        }
    }

    #[test]
    fn positions_and_twists_are_the_matrix_products() {
        let p = [1.5, -2.25, 3.125];
        let got = Frames::Ned.position(p);
        assert_eq!(Vector3::from(got), m(C) * Vector3::from(p));
        let v = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6];
        let got = Frames::Ned.twist(v);
        assert_eq!(
            Vector3::new(got[0], got[1], got[2]),
            m(D) * Vector3::new(0.1, 0.2, 0.3)
        );
        assert_eq!(
            Vector3::new(got[3], got[4], got[5]),
            m(D) * Vector3::new(0.4, 0.5, 0.6)
        );
        assert_eq!(Frames::Enu.position(p), p);
        assert_eq!(Frames::Enu.twist(v), v);
        assert_eq!(Frames::Ned.position(Frames::Ned.position(p)), p);
        assert_eq!(Frames::Ned.twist(Frames::Ned.twist(v)), v);
    }

    // a vehicle level and facing north-east in ENU faces north-east in NED too, level,
    // with its body's z down: the conversion as a marine engineer reads it
    #[test]
    fn a_level_vehicle_heading_north_east() {
        let enu = UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_4);
        let q = vehicle_quaternion([enu.i, enu.j, enu.k, enu.w]);
        let r = Rotation3::from_matrix_unchecked(rotation(q));
        let (roll, pitch, yaw) = r.euler_angles();
        assert!(roll.abs() < 1e-15 && pitch.abs() < 1e-15, "{roll} {pitch}");
        assert!((yaw - std::f64::consts::FRAC_PI_4).abs() < 1e-15, "{yaw}");
        // ENU yaw 0 (east) is NED yaw 90° (east, clockwise from north)
        let q = vehicle_quaternion([0.0, 0.0, 0.0, 1.0]);
        let (_, _, yaw) = Rotation3::from_matrix_unchecked(rotation(q)).euler_angles();
        assert!((yaw - std::f64::consts::FRAC_PI_2).abs() < 1e-15, "{yaw}");
    }

    #[test]
    fn names() {
        assert_eq!("NED".parse::<Frames>(), Ok(Frames::Ned));
        assert_eq!("enu".parse::<Frames>(), Ok(Frames::Enu));
        assert!("xyz".parse::<Frames>().unwrap_err().contains("`xyz`"));
        assert_eq!(Frames::Ned.to_string(), "ned");
    }
}
