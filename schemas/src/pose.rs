//! Poses and vectors of the Foxglove messages, from glam's types.
//!
//! Every entity lives in the drum's frame ([`crate::topics::FRAME_ID`]): x across the drum,
//! y along its axis, z up. Foxglove's cylinder primitive has its axis along its own z, so
//! the drum's cage is that cylinder turned by -90° about x ([`drum_axis`]).

use foxglove::messages as fg;
use glam::{DQuat, DVec3};

pub fn vector(v: DVec3) -> fg::Vector3 {
    fg::Vector3 {
        x: v.x,
        y: v.y,
        z: v.z,
    }
}

pub fn quaternion(q: DQuat) -> fg::Quaternion {
    fg::Quaternion {
        x: q.x,
        y: q.y,
        z: q.z,
        w: q.w,
    }
}

pub fn pose(position: DVec3, rotation: DQuat) -> fg::Pose {
    fg::Pose {
        position: Some(vector(position)),
        orientation: Some(quaternion(rotation)),
    }
}

/// The drum's frame itself.
pub fn identity() -> fg::Pose {
    pose(DVec3::ZERO, DQuat::IDENTITY)
}

/// The rotation that lays a primitive's z axis along the drum's axis (y).
pub fn drum_axis() -> DQuat {
    DQuat::from_rotation_x(-std::f64::consts::FRAC_PI_2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cylinder_axis_is_turned_onto_the_drum_axis() {
        let along = drum_axis() * DVec3::Z;
        assert!((along - DVec3::Y).length() < 1e-15, "{along}");
        // Foxglove wants a unit quaternion.
        assert!((drum_axis().length() - 1.0).abs() < 1e-15);
    }
}
