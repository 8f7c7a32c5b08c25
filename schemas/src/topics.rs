//! Topic names, schema names and the simulated-time clock of a granrot file.

/// Species and diameters, once at the start (`granrot.v1.Particles`).
pub const PARTICLES: &str = "/granrot/particles";
/// Quantised, compressed positions (`granrot.v1.ParticleFrame`).
pub const FRAME: &str = "/granrot/frame";
/// Axial concentration profile (`granrot.v1.SliceConcentrations`).
pub const SLICES: &str = "/granrot/slices";
/// Energies, overlaps, contacts, speed (`granrot.v1.Diagnostics`).
pub const DIAGNOSTICS: &str = "/granrot/diagnostics";
/// Full f64 state for restarts (`granrot.v1.Checkpoint`).
pub const CHECKPOINT: &str = "/granrot/checkpoint";
/// Spheres by species and the cylinder, for Foxglove's 3D panel (`foxglove.SceneUpdate`).
pub const SCENE: &str = "/scene";
/// Optional point cloud of all particles (`foxglove.PointCloud`), for very large runs.
pub const POINT_CLOUD: &str = "/particles";
/// The drum's frame [`DRUM_FRAME_ID`] turning in [`FRAME_ID`] at Ω t (`foxglove.FrameTransforms`).
pub const TF: &str = "/tf";
/// The drum's outline with marks, in [`DRUM_FRAME_ID`], once at the start (`foxglove.SceneUpdate`).
pub const DRUM: &str = "/drum";
/// Service calls and other events of the run (`granrot.v1.Event`).
pub const EVENTS: &str = "/granrot/events";

/// Name of the MCAP metadata record holding [`crate::RunMetadata`].
pub const RUN_METADATA: &str = "granrot.run";
/// Name of the metadata record holding a CRC-checked copy of [`RUN_METADATA`] and of the
/// [`RUN_TOML`] attachment (see [`crate::metadata::copy_record`]).
pub const RUN_METADATA_COPY: &str = "granrot.run.copy";
/// Name of the attachment holding the run configuration as TOML text.
pub const RUN_TOML: &str = "run.toml";
/// Media type of the [`RUN_TOML`] attachment.
pub const RUN_TOML_MEDIA_TYPE: &str = "application/toml";
/// Message (and schema) encoding of every channel.
pub const ENCODING: &str = "protobuf";
/// Frame id used by the Foxglove messages (the simulation's own coordinates: axis along y,
/// gravity along -z).
pub const FRAME_ID: &str = "cylinder";
/// Frame id of the turning drum (child of [`FRAME_ID`], on [`TF`]).
pub const DRUM_FRAME_ID: &str = "drum";

/// Converts simulated time (reduced units, 1 unit = 1 s) to MCAP log time in nanoseconds.
///
/// Negative times and NaN map to 0 and times past ~584 years saturate, because MCAP log times are
/// unsigned and a message must still be written.
pub fn time_to_ns(t: f64) -> u64 {
    let ns = (t * 1e9).round();
    // `as` saturates and sends NaN to 0, which is the clamping documented above.
    ns as u64
}

/// Inverse of [`time_to_ns`] (exact for times written by granrot to within 0.5 ns).
pub fn ns_to_time(ns: u64) -> f64 {
    ns as f64 * 1e-9
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_conversion() {
        assert_eq!(time_to_ns(0.0), 0);
        assert_eq!(time_to_ns(1.5), 1_500_000_000);
        assert_eq!(time_to_ns(0.005), 5_000_000);
        assert_eq!(time_to_ns(-3.0), 0);
        assert_eq!(time_to_ns(f64::NAN), 0);
        assert_eq!(time_to_ns(1e300), u64::MAX);
        assert!((ns_to_time(time_to_ns(1234.567)) - 1234.567).abs() < 1e-9);
    }
}
