//! The Foxglove layout (`tools::layout`) has the structure Foxglove imports (`configById`
//! and a `layout` tree whose leaves are exactly its panel ids), titles in
//! `foxglovePanelTitle`, plots against `.turn`, three slices inside the run's axis, and only
//! message paths that name fields of the granrot schemas (the FileDescriptorSet compiled from
//! `schemas/proto/granrot/v1`, the one written into every file); `examples/foxglove-layout.json`
//! is the layout of preset A as generated.

use std::collections::{BTreeMap, BTreeSet};

use prost::Message;
use prost_types::FileDescriptorSet;
use prost_types::field_descriptor_proto::{Label, Type};
use schemas::{RunMetadata, cloud, descriptor, topics};
use serde_json::Value;
use tools::layout::{self, foxglove_layout, message_paths, panel_ids};

fn metadata(name: &str, length: f64, diameter: f64, slice_width: f64) -> RunMetadata {
    RunMetadata {
        name: name.into(),
        n_particles: 100,
        length,
        diameter,
        periodic: true,
        omega: 0.5,
        dt: 0.005,
        big_diameter: 1.3,
        seed: 1,
        steps_per_turn: 2513.0,
        slice_width,
        frame_precision: 0.001,
        granrot_version: "test".into(),
        extra: BTreeMap::new(),
    }
}

/// Field name -> (repeated, type) of every granrot.v1 message, from the embedded set.
fn granrot_fields() -> BTreeMap<String, BTreeMap<String, (bool, Type)>> {
    let set = FileDescriptorSet::decode(descriptor::FILE_DESCRIPTOR_SET).unwrap();
    let mut out = BTreeMap::new();
    for file in &set.file {
        for m in &file.message_type {
            let fields = m
                .field
                .iter()
                .map(|f| {
                    (
                        f.name().to_owned(),
                        (f.label() == Label::Repeated, f.r#type()),
                    )
                })
                .collect();
            out.insert(format!("{}.{}", file.package(), m.name()), fields);
        }
    }
    out
}

fn schema_of(topic: &str) -> Option<&'static str> {
    Some(match topic {
        topics::SLICES => descriptor::SLICE_CONCENTRATIONS,
        topics::DIAGNOSTICS => descriptor::DIAGNOSTICS,
        topics::FRAME => descriptor::PARTICLE_FRAME,
        topics::PARTICLES => descriptor::PARTICLES,
        topics::CHECKPOINT => descriptor::CHECKPOINT,
        _ => return None,
    })
}

/// Checks `/topic.field` or `/topic.field[k]` against the schemas: the field exists, is a
/// number, indexed exactly when repeated, and `small_fraction[k]` is one of the run's slices.
fn check_path(path: &str, slices: usize) {
    let fields = granrot_fields();
    let (topic, rest) = path.split_once('.').unwrap_or_else(|| panic!("{path}"));
    let schema = schema_of(topic).unwrap_or_else(|| panic!("{path}: not a granrot topic"));
    let (field, index) = match rest.split_once('[') {
        Some((f, k)) => (
            f,
            Some(k.strip_suffix(']').unwrap().parse::<usize>().unwrap()),
        ),
        None => (rest, None),
    };
    let &(repeated, kind) = fields[schema]
        .get(field)
        .unwrap_or_else(|| panic!("{path}: {schema} has no field {field}"));
    assert!(
        matches!(
            kind,
            Type::Double | Type::Float | Type::Uint64 | Type::Uint32 | Type::Int64
        ),
        "{path}: {kind:?} is not a number"
    );
    assert_eq!(repeated, index.is_some(), "{path}");
    if field == "small_fraction" {
        assert!(index.unwrap() < slices, "{path}: {slices} slices");
    }
}

fn check_layout(l: &Value, m: &RunMetadata) {
    let config = l["configById"].as_object().unwrap();
    let ids = panel_ids(&l["layout"]);
    let placed: BTreeSet<_> = ids.iter().map(String::as_str).collect();
    let configured: BTreeSet<_> = config.keys().map(String::as_str).collect();
    assert_eq!(placed.len(), ids.len(), "a panel placed twice");
    assert_eq!(placed, configured);
    for (id, c) in config {
        let (kind, _) = id.split_once('!').unwrap();
        assert!(["3D", "Plot"].contains(&kind), "{id}");
        assert!(
            c["foxglovePanelTitle"]
                .as_str()
                .is_some_and(|t| !t.is_empty())
        );
        assert!(c.get("title").is_none(), "{id}: deprecated title key");
        if kind == "Plot" {
            assert_eq!(c["xAxisVal"], "custom");
            let x = c["xAxisPath"]["value"].as_str().unwrap();
            let topic = x.strip_suffix(".turn").unwrap();
            for p in c["paths"].as_array().unwrap() {
                assert!(
                    p["value"]
                        .as_str()
                        .unwrap()
                        .starts_with(&format!("{topic}."))
                );
            }
        }
    }
    let slices = layout::slice_count(m).unwrap();
    for p in message_paths(l) {
        check_path(&p, slices);
    }
    let plotted = l["configById"]["Plot!slices"]["paths"].as_array().unwrap();
    assert_eq!(plotted.len(), slices.min(3));
    let view = &l["configById"]["3D!granrot"]["topics"];
    for topic in view.as_object().unwrap().keys() {
        assert!([topics::SCENE, topics::POINT_CLOUD].contains(&topic.as_str()));
    }
    let field = view[topics::POINT_CLOUD]["colorField"].as_str().unwrap();
    assert!(cloud::FIELDS.iter().any(|f| f.0 == field));
}

#[test]
fn layouts_of_runs_of_any_length_are_what_foxglove_imports() {
    for (length, width) in [
        (128.0, 1.0),
        (12.0, 1.0),
        (30.0, 1.5),
        (2.0, 1.0),
        (0.8, 0.8),
    ] {
        let m = metadata("X", length, 10.0, width);
        for clouds in [false, true] {
            let l = foxglove_layout(&m, clouds).unwrap();
            check_layout(&l, &m);
            let view = &l["configById"]["3D!granrot"]["topics"];
            assert_eq!(view[topics::POINT_CLOUD]["visible"], clouds);
            assert_eq!(view[topics::SCENE]["visible"], !clouds);
        }
    }
    let l = foxglove_layout(&metadata("A", 128.0, 16.0, 1.0), false).unwrap();
    let paths = message_paths(&l);
    for k in [16, 64, 112] {
        assert!(paths.contains(&format!("/granrot/slices.small_fraction[{k}]")));
    }
    let l = foxglove_layout(&metadata("S", 12.0, 10.0, 1.0), false).unwrap();
    let labels: Vec<_> = l["configById"]["Plot!slices"]["paths"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["label"].as_str().unwrap().to_owned())
        .collect();
    assert_eq!(
        labels,
        [
            "slice 1 (y = -4.5)",
            "slice 6 (y = 0.5)",
            "slice 10 (y = 4.5)"
        ]
    );
}

#[test]
fn the_example_layout_is_preset_a_as_generated() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let example = std::fs::read_to_string(root.join("examples/foxglove-layout.json")).unwrap();
    let generated = layout::layout_text(&metadata("A", 128.0, 16.0, 1.0), false).unwrap();
    assert_eq!(
        example, generated,
        "regenerate with granrot-info A.mcap --foxglove-layout -o examples/foxglove-layout.json"
    );
    let parsed: Value = serde_json::from_str(&example).unwrap();
    check_layout(&parsed, &metadata("A", 128.0, 16.0, 1.0));
}
