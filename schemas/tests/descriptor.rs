//! The embedded FileDescriptorSet decodes with prost-types and describes every message.

use prost::Message;
use prost_types::FileDescriptorSet;
use prost_types::field_descriptor_proto::{Label, Type};

fn message<'a>(set: &'a FileDescriptorSet, full_name: &str) -> &'a prost_types::DescriptorProto {
    let (package, name) = full_name.rsplit_once('.').unwrap();
    set.file
        .iter()
        .filter(|f| f.package() == package)
        .flat_map(|f| &f.message_type)
        .find(|m| m.name() == name)
        .unwrap_or_else(|| panic!("{full_name} not in the descriptor set"))
}

fn fields(m: &prost_types::DescriptorProto) -> Vec<(&str, Type, bool)> {
    m.field
        .iter()
        .map(|f| (f.name(), f.r#type(), f.label() == Label::Repeated))
        .collect()
}

#[test]
fn descriptor_set_holds_every_message_with_its_fields() {
    let set = FileDescriptorSet::decode(schemas::descriptor::FILE_DESCRIPTOR_SET).unwrap();
    for name in schemas::descriptor::MESSAGE_NAMES {
        message(&set, name);
    }
    use Type::*;
    assert_eq!(
        fields(message(&set, "granrot.v1.Particles")),
        [("species", Uint32, true), ("diameters", Double, true)]
    );
    let frame = fields(message(&set, "granrot.v1.ParticleFrame"));
    for expected in [
        ("step", Uint64, false),
        ("time", Double, false),
        ("turn", Double, false),
        ("precision", Double, false),
        ("count", Uint32, false),
        ("data", Bytes, false),
    ] {
        assert!(
            frame.contains(&expected),
            "{expected:?} missing from {frame:?}"
        );
    }
    assert_eq!(
        fields(message(&set, "granrot.v1.SliceConcentrations")),
        [
            ("step", Uint64, false),
            ("time", Double, false),
            ("turn", Double, false),
            ("y_min", Double, false),
            ("slice_width", Double, false),
            ("small_fraction", Double, true),
            ("small_volume", Double, true),
            ("big_volume", Double, true),
        ]
    );
    let diag: Vec<_> = fields(message(&set, "granrot.v1.Diagnostics"))
        .into_iter()
        .map(|f| f.0)
        .collect();
    assert_eq!(
        diag,
        [
            "step",
            "time",
            "turn",
            "kinetic_translational",
            "kinetic_rotational",
            "potential",
            "max_overlap",
            "mean_overlap",
            "contacts",
            "rebuilds",
            "particle_steps_per_second",
            "wall_seconds",
            "live_lost"
        ]
    );
    let checkpoint = fields(message(&set, "granrot.v1.Checkpoint"));
    for expected in [
        ("positions", Double, true),
        ("velocities", Double, true),
        ("angular_velocities", Double, true),
        ("accelerations", Double, true),
        ("angular_accelerations", Double, true),
        ("rng_state", Uint64, true),
        ("rebuilds", Uint64, false),
        ("arithmetic", String, false),
    ] {
        assert!(checkpoint.contains(&expected), "{expected:?} missing");
    }
}

#[test]
fn descriptor_set_is_self_contained() {
    // Every type a field refers to is defined in the set, so decoders need nothing else.
    let set = FileDescriptorSet::decode(schemas::descriptor::FILE_DESCRIPTOR_SET).unwrap();
    let mut defined = Vec::new();
    for f in &set.file {
        for m in &f.message_type {
            defined.push(format!(".{}.{}", f.package(), m.name()));
        }
        for e in &f.enum_type {
            defined.push(format!(".{}.{}", f.package(), e.name()));
        }
    }
    for f in &set.file {
        for m in &f.message_type {
            for field in &m.field {
                if !field.type_name().is_empty() {
                    assert!(
                        defined.contains(&field.type_name().to_owned()),
                        "{}",
                        field.type_name()
                    );
                }
            }
        }
    }
}
