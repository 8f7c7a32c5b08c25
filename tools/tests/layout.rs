//! The Foxglove layout (`tools::layout`) has the structure Foxglove imports (`configById`
//! and a `layout` tree whose leaves are exactly its panel ids), titles in
//! `foxglovePanelTitle`, plots against `.turn`, three slices inside the run's axis, and only
//! message paths that name fields of the granrot schemas (the FileDescriptorSet compiled from
//! `schemas/proto/granrot/v1`, the one written into every file); `examples/foxglove-layout.json`
//! is the layout of preset A as generated. On a real run of granrot-sim, the layout that
//! `granrot-info --foxglove-layout` writes names only topics the file has and fields of the
//! schema records the file itself carries (what Foxglove decodes with), the 3D panel shows
//! topics of the file with the schema it expects, and colours the cloud by a field its
//! messages have.

use crate::common;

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

/// Every split of a layout tree is what Foxglove's mosaic reads: `first` and `second`
/// (each a panel id or a split), a `direction` of `row` or `column` and a
/// `splitPercentage` strictly between 0 and 100.
fn check_tree(node: &Value) {
    match node {
        Value::String(id) => assert!(id.contains('!'), "panel id {id} without its type"),
        Value::Object(split) => {
            let keys: BTreeSet<_> = split.keys().map(String::as_str).collect();
            assert_eq!(
                keys,
                BTreeSet::from(["first", "second", "direction", "splitPercentage"])
            );
            assert!(["row", "column"].contains(&split["direction"].as_str().unwrap()));
            let pct = split["splitPercentage"].as_f64().unwrap();
            assert!(pct > 0.0 && pct < 100.0, "{pct}");
            check_tree(&split["first"]);
            check_tree(&split["second"]);
        }
        other => panic!("not a layout node: {other}"),
    }
}

fn check_layout(l: &Value, m: &RunMetadata) {
    check_tree(&l["layout"]);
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
        assert!([topics::SCENE, topics::POINT_CLOUD, topics::DRUM].contains(&topic.as_str()));
    }
    if let Some(field) = view[topics::POINT_CLOUD]["colorField"].as_str() {
        assert!(cloud::FIELDS.iter().any(|f| f.0 == field));
    }
}

/// The topics of a file of granrot-sim, with or without point clouds.
fn file_topics(clouds: bool) -> Vec<&'static str> {
    let mut t = vec![
        topics::PARTICLES,
        topics::FRAME,
        topics::SLICES,
        topics::DIAGNOSTICS,
        topics::CHECKPOINT,
        topics::SCENE,
        topics::TF,
        topics::DRUM,
    ];
    if clouds {
        t.push(topics::POINT_CLOUD);
    }
    t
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
            let l = foxglove_layout(&m, &file_topics(clouds)).unwrap();
            check_layout(&l, &m);
            let view = &l["configById"]["3D!granrot"]["topics"];
            // Only the topics the run has; the drum beside clouds or spheres.
            assert_eq!(view.get(topics::POINT_CLOUD).is_some(), clouds);
            assert_eq!(
                view[topics::POINT_CLOUD]["visible"].as_bool(),
                clouds.then_some(true)
            );
            assert_eq!(view[topics::SCENE]["visible"], !clouds);
            assert_eq!(view[topics::DRUM]["visible"], true);
        }
        // A run without /scene (no scenes written) lists none.
        let l = foxglove_layout(&m, &[topics::SLICES, topics::DIAGNOSTICS]).unwrap();
        let view = l["configById"]["3D!granrot"]["topics"].as_object().unwrap();
        assert!(view.is_empty(), "{view:?}");
    }
    let l = foxglove_layout(&metadata("A", 128.0, 16.0, 1.0), &file_topics(false)).unwrap();
    let paths = message_paths(&l);
    for k in [16, 64, 112] {
        assert!(paths.contains(&format!("/granrot/slices.small_fraction[{k}]")));
    }
    let l = foxglove_layout(&metadata("S", 12.0, 10.0, 1.0), &file_topics(false)).unwrap();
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
    let generated =
        layout::layout_text(&metadata("A", 128.0, 16.0, 1.0), &file_topics(false)).unwrap();
    if std::env::var_os("GRANROT_BLESS").is_some() {
        std::fs::write(root.join("examples/foxglove-layout.json"), &generated).unwrap();
    }
    let example = std::fs::read_to_string(root.join("examples/foxglove-layout.json")).unwrap();
    assert_eq!(
        example, generated,
        "regenerate with granrot-info A.mcap --foxglove-layout -o examples/foxglove-layout.json"
    );
    let parsed: Value = serde_json::from_str(&example).unwrap();
    check_layout(&parsed, &metadata("A", 128.0, 16.0, 1.0));
    // The layout for watching preset A live (`granrot-sim --live --layout FILE` writes it;
    // the live view always serves clouds): the same with /particles shown. GRANROT_BLESS=1
    // rewrites it.
    let live = root.join("examples/foxglove-layout-live.json");
    let generated =
        layout::layout_text(&metadata("A", 128.0, 16.0, 1.0), &file_topics(true)).unwrap();
    if std::env::var_os("GRANROT_BLESS").is_some() {
        std::fs::write(&live, &generated).unwrap();
    }
    let example = std::fs::read_to_string(&live).unwrap();
    assert_eq!(example, generated, "regenerate with GRANROT_BLESS=1");
    let parsed: Value = serde_json::from_str(&example).unwrap();
    check_layout(&parsed, &metadata("A", 128.0, 16.0, 1.0));
    assert_eq!(
        parsed["configById"]["3D!granrot"]["topics"][topics::POINT_CLOUD]["visible"],
        true
    );
}

/// Topic -> (schema name, message fields by name: (repeated, type)) from a run file's own
/// schema and channel records.
type FileSchemas = BTreeMap<String, (String, BTreeMap<String, (bool, Type)>)>;

fn file_schemas(path: &std::path::Path) -> FileSchemas {
    let bytes = std::fs::read(path).unwrap();
    let summary = mcap::read::Summary::read(&bytes).unwrap().unwrap();
    let mut out = BTreeMap::new();
    for ch in summary.channels.values() {
        let schema = ch.schema.as_ref().unwrap();
        assert_eq!(schema.encoding, "protobuf", "{}", ch.topic);
        let set = FileDescriptorSet::decode(&schema.data[..]).unwrap();
        let mut fields = None;
        for file in &set.file {
            for msg in &file.message_type {
                if format!("{}.{}", file.package(), msg.name()) == schema.name {
                    fields = Some(
                        msg.field
                            .iter()
                            .map(|f| {
                                (
                                    f.name().to_owned(),
                                    (f.label() == Label::Repeated, f.r#type()),
                                )
                            })
                            .collect(),
                    );
                }
            }
        }
        let fields = fields.unwrap_or_else(|| {
            panic!(
                "{}: {} is not in its own descriptor set",
                ch.topic, schema.name
            )
        });
        out.insert(ch.topic.clone(), (schema.name.clone(), fields));
    }
    out
}

#[test]
fn the_layout_of_a_real_run_names_its_topics_and_fields() {
    let exe = std::env::current_exe().unwrap();
    let sim = exe
        .parent()
        .and_then(|d| d.parent())
        .unwrap()
        .join("granrot-sim");
    if !sim.exists() {
        eprintln!("SKIP: {} is not built in this profile", sim.display());
        return;
    }
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("granrot-layout-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for clouds in [false, true] {
        let run = dir.join(format!("run-{clouds}.mcap"));
        let mut args: Vec<&str> = common::SMALL_DRUM.to_vec();
        args.extend(["--turns", "0.2", "--threads", "1", "-q"]);
        if clouds {
            args.extend(["--point-cloud-every", "0.1"]);
        }
        let o = std::process::Command::new(&sim)
            .args(&args)
            .arg("-o")
            .arg(&run)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let out = dir.join(format!("layout-{clouds}.json"));
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_granrot-info"))
            .arg(&run)
            .args(["--foxglove-layout", "-o"])
            .arg(&out)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let l: Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
        let r = schemas::RunReader::open(&run).unwrap();
        check_layout(&l, r.metadata());
        let schemas = file_schemas(&run);
        let slices = r.slices().next().unwrap().unwrap().small_fraction.len();
        for path in message_paths(&l) {
            let (topic, rest) = path.split_once('.').unwrap();
            let (_, fields) = schemas
                .get(topic)
                .unwrap_or_else(|| panic!("{path}: the file has no topic {topic}"));
            let (field, index) = match rest.split_once('[') {
                Some((f, k)) => (f, Some(k.trim_end_matches(']').parse::<usize>().unwrap())),
                None => (rest, None),
            };
            let &(repeated, kind) = fields
                .get(field)
                .unwrap_or_else(|| panic!("{path}: no field {field} in the file's schema"));
            assert_eq!(repeated, index.is_some(), "{path}");
            assert!(
                matches!(kind, Type::Double | Type::Float),
                "{path}: {kind:?}"
            );
            if let Some(k) = index {
                assert!(k < slices, "{path}: the file's slices have {slices} values");
            }
        }
        // The 3D panel: what it shows is in the file, with the schema the panel draws.
        let view = l["configById"]["3D!granrot"]["topics"].as_object().unwrap();
        for (topic, settings) in view {
            let want = match topic.as_str() {
                topics::SCENE => "foxglove.SceneUpdate",
                topics::POINT_CLOUD => "foxglove.PointCloud",
                topics::DRUM => "foxglove.SceneUpdate",
                other => panic!("3D panel shows {other}"),
            };
            match schemas.get(topic) {
                Some((name, _)) => assert_eq!(name, want),
                None => assert_eq!(settings["visible"], false, "{topic} shown, not in the file"),
            }
        }
        assert_eq!(schemas.contains_key(topics::POINT_CLOUD), clouds);
        if clouds {
            let cloud = r.point_clouds().next().unwrap().unwrap();
            let field = view[topics::POINT_CLOUD]["colorField"].as_str().unwrap();
            assert!(cloud.fields.iter().any(|f| f.name == field), "{field}");
            assert_eq!(view[topics::POINT_CLOUD]["visible"], true);
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
