//! What Foxglove plays back: `--point-cloud-every` writes the grains of every frame as a
//! `/particles` point cloud in the layout FORMAT.md gives, at the frames' positions; without
//! it the channel is not in the file. The drum turns: `/tf` puts the frame `drum` at Ω t
//! about −y every 1/8 turn, `/drum` draws the outline in it, both under the foxglove
//! schemas the file itself carries.

use granrot_e2e::{SMALL_DRUM, run, scratch, stderr};
use schemas::reader::RunReader;
use schemas::{cloud, topics};

fn sim(extra: &[&str]) -> std::process::Output {
    let mut all: Vec<&str> = SMALL_DRUM.to_vec();
    all.extend_from_slice(extra);
    run("granrot-sim", &all)
}

#[test]
fn point_clouds_hold_every_frames_grains_at_f32_precision() {
    let d = scratch("foxglove-cloud");
    let f = d.join("run.mcap");
    let path = f.to_str().unwrap();
    let o = sim(&[
        "--turns",
        "0.35",
        "--frame-every",
        "0.1",
        "--point-cloud-every",
        "0.1",
        "-o",
        path,
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r = RunReader::open(&f).unwrap();
    assert!(r.is_complete());
    let n = r.metadata().n_particles as usize;
    assert!(n > 100, "{n} grains");
    let species: Vec<u8> = r
        .particles()
        .unwrap()
        .unwrap()
        .species
        .iter()
        .map(|&s| s as u8)
        .collect();
    let frames: Vec<_> = r.frames().collect::<Result<_, _>>().unwrap();
    let clouds: Vec<_> = r
        .raw_messages(topics::POINT_CLOUD, 0, u64::MAX)
        .collect::<Result<_, _>>()
        .unwrap();
    // Turns 0, 0.1, 0.2, 0.3 and the final 0.35, each with its frame.
    assert_eq!(frames.len(), 5);
    assert_eq!(clouds.len(), frames.len());
    assert_eq!(r.message_counts()[topics::POINT_CLOUD], 5);
    let decoded: Vec<_> = r.point_clouds().collect::<Result<_, _>>().unwrap();
    for ((raw, c), frame) in clouds.iter().zip(&decoded).zip(&frames) {
        assert_eq!(raw.log_time, schemas::time_to_ns(frame.time));
        assert_eq!(c.point_stride, 13);
        assert_eq!(c.frame_id, topics::FRAME_ID);
        let layout: Vec<_> = c
            .fields
            .iter()
            .map(|f| (f.name.as_str(), f.offset, f.r#type))
            .collect();
        // PackedElementField.NumericType: UINT8 = 1, FLOAT32 = 7.
        assert_eq!(
            layout,
            [("x", 0, 7), ("y", 4, 7), ("z", 8, 7), ("species", 12, 1)]
        );
        assert_eq!(c.data.len(), 13 * n);
        // A cloud costs its points and ~100 bytes of header, nothing per grain beyond 13 B.
        assert!(raw.data.len() < 13 * n + 128, "{} bytes", raw.data.len());
        let (xyz, s) = cloud::points(c).unwrap();
        assert_eq!(xyz.len(), n);
        assert_eq!(s, species);
        // The frame is quantised to p, the cloud rounded to f32: they agree to p/2 plus an
        // f32 rounding of the coordinate.
        for (p, q) in xyz.iter().zip(&frame.positions) {
            for a in 0..3 {
                let tol = frame.precision / 2.0 + q[a].abs() * f64::from(f32::EPSILON) + 1e-12;
                assert!(
                    (f64::from(p[a]) - q[a]).abs() <= tol,
                    "turn {}: {} vs {}",
                    frame.turn,
                    p[a],
                    q[a]
                );
            }
        }
    }
    // The last cloud is the final state, which the closing checkpoint holds in full: it is
    // exactly that state rounded to f32.
    let ck = r.last_checkpoint().unwrap().unwrap();
    let (last, _) = cloud::points(decoded.last().unwrap()).unwrap();
    let want: Vec<f32> = ck.positions.iter().map(|&c| c as f32).collect();
    assert_eq!(last.as_flattened(), &want[..]);
}

#[test]
fn without_the_option_the_file_has_no_particles_channel() {
    let d = scratch("foxglove-no-cloud");
    let f = d.join("run.mcap");
    let o = sim(&["--turns", "0.1", "-o", f.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r = RunReader::open(&f).unwrap();
    assert!(r.message_counts().contains_key(topics::SCENE));
    assert!(!r.message_counts().contains_key(topics::POINT_CLOUD));
    let o = sim(&[
        "--turns",
        "0.1",
        "--point-cloud-every",
        "-1",
        "-o",
        f.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("point_cloud_every"), "{}", stderr(&o));
}

/// The message descriptor `name` (`package.Message`) from a schema record's FileDescriptorSet.
fn descriptor_of(data: &[u8], name: &str) -> prost_types::DescriptorProto {
    use prost::Message;
    let set = prost_types::FileDescriptorSet::decode(data).unwrap();
    set.file
        .iter()
        .flat_map(|f| {
            f.message_type
                .iter()
                .map(move |m| (format!("{}.{}", f.package(), m.name()), m))
        })
        .find(|(n, _)| n == name)
        .map(|(_, m)| m.clone())
        .unwrap_or_else(|| panic!("{name} is not in its own schema record"))
}

#[test]
fn the_drum_turns_in_the_file_at_omega_t_under_foxglove_schemas() {
    use foxglove::messages as fg;
    use prost::Message;
    let d = scratch("foxglove-tf");
    let f = d.join("run.mcap");
    let o = sim(&[
        "--turns",
        "0.6",
        "--omega",
        "0.5",
        "-o",
        f.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let bytes = std::fs::read(&f).unwrap();
    let summary = mcap::read::Summary::read(&bytes).unwrap().unwrap();
    let mut schema_of = std::collections::BTreeMap::new();
    for ch in summary.channels.values() {
        let s = ch.schema.as_ref().unwrap();
        schema_of.insert(
            ch.topic.clone(),
            (s.name.clone(), s.encoding.clone(), s.data.to_vec()),
        );
    }
    let (name, enc, data) = &schema_of[topics::TF];
    assert_eq!(
        (name.as_str(), enc.as_str()),
        ("foxglove.FrameTransforms", "protobuf")
    );
    let tf = descriptor_of(data, name);
    assert_eq!(tf.field[0].name(), "transforms");
    let one = descriptor_of(data, "foxglove.FrameTransform");
    let fields: Vec<_> = one.field.iter().map(|f| f.name().to_owned()).collect();
    for want in [
        "timestamp",
        "parent_frame_id",
        "child_frame_id",
        "translation",
        "rotation",
    ] {
        assert!(fields.iter().any(|f| f == want), "{fields:?}");
    }
    let (name, _, data) = &schema_of[topics::DRUM];
    assert_eq!(name, "foxglove.SceneUpdate");
    descriptor_of(data, "foxglove.LinePrimitive");

    let r = RunReader::open(&f).unwrap();
    let omega = r.metadata().omega;
    let spt = r.metadata().steps_per_turn;
    let msgs: Vec<_> = r
        .raw_messages(topics::TF, 0, u64::MAX)
        .map(|m| m.unwrap())
        .collect();
    // Turns 0, 1/8, ..., 4/8 and the final 0.6.
    assert_eq!(msgs.len(), 6, "{}", msgs.len());
    for (k, m) in msgs.iter().enumerate() {
        let t = fg::FrameTransforms::decode(&m.data[..]).unwrap();
        let x = &t.transforms[0];
        assert_eq!(
            (x.parent_frame_id.as_str(), x.child_frame_id.as_str()),
            ("cylinder", "drum")
        );
        let ts = x.timestamp.unwrap();
        let ns = ts.total_nanos();
        assert_eq!(ns, m.log_time);
        if k < 5 {
            let step = k as f64 * (0.125 * spt).round();
            assert_eq!(
                m.log_time,
                schemas::time_to_ns(step * r.metadata().dt),
                "{k}"
            );
        }
        // A rotation about -y by Ω t: q = (0, -sin(a/2), 0, cos(a/2)).
        let a = omega * schemas::topics::ns_to_time(m.log_time);
        let q = x.rotation.unwrap();
        assert!(q.x.abs() < 1e-12 && q.z.abs() < 1e-12, "{q:?}");
        assert!(
            (q.y + (a / 2.0).sin()).abs() < 1e-9 && (q.w - (a / 2.0).cos()).abs() < 1e-9,
            "{q:?} at {a}"
        );
    }
    let drums: Vec<_> = r
        .raw_messages(topics::DRUM, 0, u64::MAX)
        .map(|m| m.unwrap())
        .collect();
    assert_eq!(drums.len(), 1);
    let u = fg::SceneUpdate::decode(&drums[0].data[..]).unwrap();
    assert_eq!(u.entities[0].frame_id, "drum");
    assert!(!u.entities[0].lines.is_empty());
}
