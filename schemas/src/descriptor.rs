//! The encoded FileDescriptorSet of the `granrot.v1` schemas and the full message names that
//! MCAP schema records carry.
//!
//! Every granrot schema record holds the same set (all granrot files, with comments), so a reader
//! that has one of them can decode every granrot message.

/// `google.protobuf.FileDescriptorSet` of all `granrot/v1/*.proto` files, protobuf-encoded.
pub static FILE_DESCRIPTOR_SET: &[u8] =
    include_bytes!(concat!(env!("OUT_DIR"), "/granrot_descriptor_set.bin"));

/// Schema name of [`crate::pb::Particles`].
pub const PARTICLES: &str = "granrot.v1.Particles";
/// Schema name of [`crate::pb::ParticleFrame`].
pub const PARTICLE_FRAME: &str = "granrot.v1.ParticleFrame";
/// Schema name of [`crate::pb::SliceConcentrations`].
pub const SLICE_CONCENTRATIONS: &str = "granrot.v1.SliceConcentrations";
/// Schema name of [`crate::pb::Diagnostics`].
pub const DIAGNOSTICS: &str = "granrot.v1.Diagnostics";
/// Schema name of [`crate::pb::Checkpoint`].
pub const CHECKPOINT: &str = "granrot.v1.Checkpoint";

/// Schema name of [`crate::pb::Event`].
pub const EVENT: &str = "granrot.v1.Event";

/// Every granrot message name, in the order their channels are registered.
pub const MESSAGE_NAMES: [&str; 6] = [
    PARTICLES,
    PARTICLE_FRAME,
    SLICE_CONCENTRATIONS,
    DIAGNOSTICS,
    CHECKPOINT,
    EVENT,
];
