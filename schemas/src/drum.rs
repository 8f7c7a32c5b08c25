//! The turning drum for Foxglove's 3D panel: the frame [`topics::DRUM_FRAME_ID`] rotating in
//! the lab frame [`topics::FRAME_ID`] at Ω t (`/tf`, `foxglove.FrameTransforms`) and the
//! drum's outline drawn in it (`/drum`, `foxglove.SceneUpdate`, once), with marks that make
//! the rotation visible: both rims, eight generators of the wall, spokes on both ends and one
//! generator drawn thick and coloured.
//!
//! The sense of rotation is the model's (`model/src/container.rs`): the wall moves with
//! velocity `Ω s`, `s = (D/2) r̂ × ŷ`, so the drum turns about −y for Ω > 0 and the wall
//! rises on the +x side. The grains are not in the drum's frame (they are in the lab frame,
//! where the bed's surface stands still on average).

use crate::cloud::timestamp;
use crate::topics;
use crate::{RunMetadata, pose};
use foxglove::messages as fg;
use glam::{DQuat, DVec3};

/// Generators of the wall the outline draws (one of them marked).
pub const GENERATORS: usize = 8;
/// Points of each rim.
const RIM_POINTS: usize = 72;

/// The drum's orientation in the lab frame at simulated `time`: Ω t about −y.
pub fn rotation(time: f64, omega: f64) -> DQuat {
    DQuat::from_axis_angle(DVec3::NEG_Y, omega * time)
}

/// The `/tf` message at `time`: the drum's frame in the lab frame.
pub fn frame_transforms(time: f64, omega: f64) -> fg::FrameTransforms {
    fg::FrameTransforms {
        transforms: vec![fg::FrameTransform {
            timestamp: Some(timestamp(time)),
            parent_frame_id: topics::FRAME_ID.into(),
            child_frame_id: topics::DRUM_FRAME_ID.into(),
            translation: Some(pose::vector(DVec3::ZERO)),
            rotation: Some(pose::quaternion(rotation(time, omega))),
        }],
    }
}

fn point(v: DVec3) -> fg::Point3 {
    fg::Point3 {
        x: v.x,
        y: v.y,
        z: v.z,
    }
}

fn colour(r: f64, g: f64, b: f64, a: f64) -> fg::Color {
    fg::Color { r, g, b, a }
}

fn lines(
    kind: fg::line_primitive::Type,
    points: Vec<DVec3>,
    thickness: f64,
    c: fg::Color,
) -> fg::LinePrimitive {
    fg::LinePrimitive {
        r#type: kind as i32,
        pose: Some(pose::identity()),
        thickness,
        scale_invariant: true,
        points: points.into_iter().map(point).collect(),
        color: Some(c),
        colors: Vec::new(),
        indices: Vec::new(),
    }
}

/// The `/drum` message: the outline of a drum of `meta`'s diameter and length in the drum's
/// frame, stamped at `time` (the run's first step).
pub fn outline(time: f64, meta: &RunMetadata) -> fg::SceneUpdate {
    let r = meta.diameter / 2.0;
    let h = meta.length / 2.0;
    let at = |angle: f64, y: f64| DVec3::new(r * angle.cos(), y, r * angle.sin());
    let grey = colour(0.75, 0.75, 0.75, 0.6);
    let mark = colour(0.95, 0.25, 0.2, 1.0);
    let tau = std::f64::consts::TAU;
    let mut primitives = Vec::new();
    for y in [-h, h] {
        let rim = (0..RIM_POINTS)
            .map(|k| at(tau * k as f64 / RIM_POINTS as f64, y))
            .collect();
        primitives.push(lines(fg::line_primitive::Type::LineLoop, rim, 1.5, grey));
        // Spokes: the ends' marks, seen when looking along the axis.
        let spokes = (0..4)
            .flat_map(|k| [DVec3::new(0.0, y, 0.0), at(tau * k as f64 / 4.0, y)])
            .collect();
        primitives.push(lines(fg::line_primitive::Type::LineList, spokes, 1.0, grey));
    }
    let generators = (1..GENERATORS)
        .flat_map(|k| {
            let a = tau * k as f64 / GENERATORS as f64;
            [at(a, -h), at(a, h)]
        })
        .collect();
    primitives.push(lines(
        fg::line_primitive::Type::LineList,
        generators,
        1.0,
        grey,
    ));
    // Generator 0 (at +x when t = 0), thick and red: the mark that shows the turning.
    primitives.push(lines(
        fg::line_primitive::Type::LineList,
        vec![at(0.0, -h), at(0.0, h)],
        4.0,
        mark,
    ));
    fg::SceneUpdate {
        deletions: Vec::new(),
        entities: vec![fg::SceneEntity {
            timestamp: Some(timestamp(time)),
            frame_id: topics::DRUM_FRAME_ID.into(),
            id: "drum".into(),
            lifetime: None,
            frame_locked: true,
            metadata: Vec::new(),
            lines: primitives,
            ..Default::default()
        }],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The drum's bottom moves +x (the model's sign), at Ω, and a turn brings it back.
    #[test]
    fn the_drum_turns_as_the_model_s_wall_moves() {
        let (omega, r) = (0.5, 8.0);
        let bottom = DVec3::new(0.0, 0.0, -r);
        let dt = 1e-6;
        let moved = rotation(dt, omega) * bottom - bottom;
        let v = moved / dt;
        assert!((v - DVec3::new(omega * r, 0.0, 0.0)).length() < 1e-4, "{v}");
        let turn = std::f64::consts::TAU / omega;
        let back = rotation(turn, omega) * bottom;
        assert!((back - bottom).length() < 1e-12, "{back}");
        let tf = frame_transforms(1.0, omega);
        assert_eq!(tf.transforms[0].parent_frame_id, "cylinder");
        assert_eq!(tf.transforms[0].child_frame_id, "drum");
    }

    #[test]
    fn the_outline_lies_on_the_drum_wall_in_the_drum_frame() {
        let meta = RunMetadata {
            name: "t".into(),
            n_particles: 1,
            length: 12.0,
            diameter: 10.0,
            periodic: true,
            omega: 0.5,
            dt: 0.005,
            big_diameter: 1.3,
            seed: 1,
            steps_per_turn: 2513.0,
            slice_width: 1.0,
            frame_precision: 0.001,
            granrot_version: "t".into(),
            extra: Default::default(),
        };
        let s = outline(0.0, &meta);
        let e = &s.entities[0];
        assert_eq!(e.frame_id, "drum");
        for l in &e.lines {
            for p in &l.points {
                let rho = (p.x * p.x + p.z * p.z).sqrt();
                assert!(rho < 1e-12 || (rho - 5.0).abs() < 1e-12, "{p:?}");
                assert!(p.y.abs() <= 6.0 + 1e-12);
            }
        }
        // One marked generator, thicker than the rest.
        assert_eq!(e.lines.iter().filter(|l| l.thickness > 2.0).count(), 1);
    }
}
