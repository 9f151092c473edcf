//! The bodies and their poses as the Foxglove SDK's typed well-known messages
//! (foxglove.FrameTransforms on /tf, foxglove.SceneUpdate on /scene). Every number given here
//! has been checked finite by the caller.

use foxglove::schemas::{
    Color, CubePrimitive, CylinderPrimitive, Duration, FrameTransform, FrameTransforms, Pose,
    Quaternion, SceneEntity, SceneUpdate, SpherePrimitive, Timestamp, Vector3,
};
use nalgebra::{Isometry3, Vector3 as V3};

use super::{Body, Geometry, WORLD_FRAME};

/// The time of `nanos` nanoseconds; `nanos` is below 2^32 s (checked by the caller).
pub(super) fn timestamp(nanos: u64) -> Timestamp {
    let sec = u32::try_from(nanos / 1_000_000_000).unwrap_or(u32::MAX);
    Timestamp::new(sec, (nanos % 1_000_000_000) as u32)
}

fn vector(v: &V3<f64>) -> Vector3 {
    Vector3 {
        x: v.x,
        y: v.y,
        z: v.z,
    }
}

fn quaternion(pose: &Isometry3<f64>) -> Quaternion {
    let q = &pose.rotation.coords;
    Quaternion {
        x: q[0],
        y: q[1],
        z: q[2],
        w: q[3],
    }
}

fn pose(p: &Isometry3<f64>) -> Pose {
    Pose {
        position: Some(vector(&p.translation.vector)),
        orientation: Some(quaternion(p)),
    }
}

/// The pose of every body in [`WORLD_FRAME`] at `nanos`.
pub(super) fn frame_transforms(
    nanos: u64,
    bodies: &[Body],
    poses: &[Isometry3<f64>],
) -> FrameTransforms {
    let stamp = timestamp(nanos);
    FrameTransforms {
        transforms: bodies
            .iter()
            .zip(poses)
            .map(|(body, p)| FrameTransform {
                timestamp: Some(stamp),
                parent_frame_id: WORLD_FRAME.into(),
                child_frame_id: body.frame.clone(),
                translation: Some(vector(&p.translation.vector)),
                rotation: Some(quaternion(p)),
            })
            .collect(),
    }
}

/// One never-expiring entity per body, locked to its frame, at time 0.
pub(super) fn scene_update(bodies: &[Body]) -> SceneUpdate {
    let entity = |body: &Body| {
        let mut e = SceneEntity {
            timestamp: Some(timestamp(0)),
            frame_id: body.frame.clone(),
            id: body.frame.clone(),
            lifetime: Some(Duration::new(0, 0)),
            frame_locked: true,
            ..Default::default()
        };
        for v in &body.visuals {
            let [r, g, b, a] = v.color;
            let color = Some(Color { r, g, b, a });
            let at = Some(pose(&v.origin));
            match v.geometry {
                Geometry::Box { ref size } => e.cubes.push(CubePrimitive {
                    pose: at,
                    size: Some(vector(size)),
                    color,
                }),
                Geometry::Sphere { radius } => e.spheres.push(SpherePrimitive {
                    pose: at,
                    size: Some(vector(&V3::repeat(2.0 * radius))),
                    color,
                }),
                Geometry::Cylinder { radius, length } => e.cylinders.push(CylinderPrimitive {
                    pose: at,
                    size: Some(vector(&V3::new(2.0 * radius, 2.0 * radius, length))),
                    bottom_scale: 1.0,
                    top_scale: 1.0,
                    color,
                }),
            }
        }
        e
    };
    SceneUpdate {
        deletions: Vec::new(),
        entities: bodies.iter().map(entity).collect(),
    }
}
