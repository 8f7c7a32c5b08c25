//! Every message through a real MCAP file and back.

use crate::common::*;
use prost::Message;
use schemas::reader::RunReader;
use schemas::{RunWriter, WriterOptions, topics};

/// Writes a run with frames every 5 time units, slices and diagnostics every unit and two
/// checkpoints; returns the frame times.
fn write_run(path: &std::path::Path, options: WriterOptions) -> Vec<u64> {
    let options = WriterOptions {
        point_cloud: true,
        ..options
    };
    let mut w = RunWriter::create(path, options, &metadata(), TOML).unwrap();
    let frames = fill(&mut w);
    w.finish().unwrap();
    frames
}

/// The messages of [`write_run`], into any writer.
fn fill<W: std::io::Write>(w: &mut RunWriter<W>) -> Vec<u64> {
    let meta = metadata();
    let p = particles();
    w.write_particles(0.0, &p).unwrap();
    let mut frames = Vec::new();
    for k in 0..=40u64 {
        w.write_slices(&slices(k)).unwrap();
        w.write_diagnostics(&diagnostics(k)).unwrap();
        if k % 5 == 0 {
            let t = k as f64;
            w.write_frame(10 * k, t, t / 25.0, &positions(k), 0.001)
                .unwrap();
            w.write_scene(t, &p.species, &p.diameters, &positions(k), &meta)
                .unwrap();
            w.write_point_cloud(t, &p.species, &positions(k)).unwrap();
            frames.push(k);
        }
        if k == 20 || k == 40 {
            w.write_checkpoint(&checkpoint(k)).unwrap();
        }
    }
    frames
}

fn check_run(reader: &RunReader, frames: &[u64]) {
    assert_eq!(reader.metadata(), &metadata());
    assert_eq!(reader.run_toml(), Some(TOML));
    assert_eq!(reader.particles().unwrap(), Some(particles()));

    let counts = reader.message_counts();
    // Once at the start and again beside each checkpoint.
    assert_eq!(counts[topics::PARTICLES], 1 + counts[topics::CHECKPOINT]);
    assert_eq!(counts[topics::FRAME], frames.len() as u64);
    assert_eq!(counts[topics::SLICES], 41);
    assert_eq!(counts[topics::DIAGNOSTICS], 41);
    assert_eq!(counts[topics::CHECKPOINT], 2);
    assert_eq!(counts[topics::SCENE], frames.len() as u64);
    assert_eq!(counts[topics::POINT_CLOUD], frames.len() as u64);

    let slices_back: Vec<_> = reader.slices().map(Result::unwrap).collect();
    assert_eq!(slices_back.len(), 41);
    for (k, s) in slices_back.iter().enumerate() {
        // NaN != NaN, so compare the encoded bytes.
        assert_eq!(s.encode_to_vec(), slices(k as u64).encode_to_vec());
    }
    assert!(slices_back[3].small_fraction[1].is_nan());
    let diags: Vec<_> = reader.diagnostics().map(Result::unwrap).collect();
    assert_eq!(diags, (0..=40).map(diagnostics).collect::<Vec<_>>());
    let cps: Vec<_> = reader.checkpoints().map(Result::unwrap).collect();
    assert_eq!(cps, vec![checkpoint(20), checkpoint(40)]);
    assert_eq!(reader.last_checkpoint().unwrap(), Some(checkpoint(40)));

    let decoded: Vec<_> = reader.frames().map(Result::unwrap).collect();
    assert_eq!(decoded.len(), frames.len());
    for (frame, &k) in decoded.iter().zip(frames) {
        assert_eq!(frame.step, 10 * k);
        assert_eq!(frame.time, k as f64);
        assert_eq!(frame.precision, 0.001);
        let flat: Vec<f64> = frame.positions.iter().flatten().copied().collect();
        let err = max_error(&positions(k), &flat, Some(12.0));
        assert!(err <= 0.0005 + 1e-12, "frame {k}: error {err}");
        // y is wrapped into the periodic box.
        assert!(
            frame
                .positions
                .iter()
                .all(|p| (-6.0..=6.0005).contains(&p[1]))
        );
    }

    let between: Vec<_> = reader
        .frames_between(9.0, 26.0)
        .map(|f| f.unwrap().step)
        .collect();
    assert_eq!(between, vec![100, 150, 200, 250]);
    assert!(reader.frames_between(41.0, 100.0).next().is_none());
    assert_eq!(reader.time_range(), Some((0.0, 40.0)));
}

#[test]
fn complete_run_round_trips() {
    let dir = scratch("complete");
    let path = dir.join("run.mcap");
    let frames = write_run(&path, WriterOptions::default());
    let reader = RunReader::open(&path).unwrap();
    assert!(reader.is_complete());
    assert_eq!(reader.readable_bytes(), reader.file_size());
    check_run(&reader, &frames);
}

#[test]
fn a_run_written_into_bytes_is_the_file_and_reads_back_from_bytes() {
    let dir = scratch("bytes");
    let path = dir.join("run.mcap");
    // No flush by wall clock, so that both writers close the same chunks.
    let options = WriterOptions {
        flush_interval: None,
        chunk_size: 4096,
        keyframe_interval: 3,
        point_cloud: true,
        ..WriterOptions::default()
    };
    let frames = write_run(&path, options.clone());
    let mut w = RunWriter::new(Vec::new(), options, &metadata(), TOML).unwrap();
    assert_eq!(w.path(), std::path::Path::new(schemas::writer::STREAM));
    assert_eq!(fill(&mut w), frames);
    let bytes = w.finish_into().unwrap();
    assert_eq!(
        bytes,
        std::fs::read(&path).unwrap(),
        "bytes and file differ"
    );

    let from_bytes = RunReader::from_bytes(bytes.clone()).unwrap();
    assert!(from_bytes.is_complete());
    assert_eq!(from_bytes.file_size(), bytes.len() as u64);
    assert_eq!(from_bytes.path(), std::path::Path::new("<bytes>"));
    check_run(&from_bytes, &frames);
    let from_reader = RunReader::from_reader(std::io::Cursor::new(bytes)).unwrap();
    assert!(from_reader.is_complete());
    check_run(&from_reader, &frames);
}

/// A sink that takes `room` bytes and then fails like a full disk.
struct Full {
    room: usize,
}

impl std::io::Write for Full {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if self.room == 0 {
            return Err(std::io::Error::from(std::io::ErrorKind::StorageFull));
        }
        let n = buf.len().min(self.room);
        self.room -= n;
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

#[test]
fn a_sink_that_fills_up_is_an_io_error_naming_the_stream() {
    for room in [0, 100, 5_000, 50_000] {
        let options = WriterOptions {
            flush_interval: None,
            chunk_size: 4096,
            ..WriterOptions::default()
        };
        let written =
            RunWriter::new(Full { room }, options, &metadata(), TOML).and_then(|mut w| {
                for k in 0..200 {
                    w.write_diagnostics(&diagnostics(k))?;
                    w.write_frame(10 * k, k as f64, 0.0, &positions(k), 0.001)?;
                }
                w.finish()
            });
        let Err(schemas::Error::Io { path, cause }) = written else {
            panic!("room {room}: {written:?}");
        };
        assert_eq!(path, std::path::Path::new(schemas::writer::STREAM));
        assert_eq!(cause.kind(), std::io::ErrorKind::StorageFull, "room {room}");
    }
}

#[test]
fn delta_frames_round_trip_with_small_chunks() {
    let dir = scratch("delta");
    let path = dir.join("run.mcap");
    let options = WriterOptions {
        keyframe_interval: 3,
        chunk_size: 2048,
        ..WriterOptions::default()
    };
    let frames = write_run(&path, options);
    let reader = RunReader::open(&path).unwrap();
    assert!(reader.is_complete());
    check_run(&reader, &frames);
    // Frames 5 and 10 (steps 50, 100) are deltas to the keyframe at step 0; 15 is a keyframe.
    let codecs: Vec<_> = reader
        .raw_messages(topics::FRAME, 0, u64::MAX)
        .map(|m| schemas::pb::ParticleFrame::decode(&m.unwrap().data[..]).unwrap())
        .map(|f| (f.step, f.codec(), f.reference_step))
        .take(4)
        .collect();
    use schemas::pb::FrameCodec::{Delta, Key};
    assert_eq!(
        codecs,
        vec![
            (0, Key, 0),
            (50, Delta, 0),
            (100, Delta, 0),
            (150, Key, 150)
        ]
    );
    // Starting in the middle of a keyframe group still finds the keyframe.
    let mid: Vec<_> = reader
        .frames_between(10.0, 10.0)
        .map(Result::unwrap)
        .collect();
    assert_eq!(mid.len(), 1);
    let flat: Vec<f64> = mid[0].positions.iter().flatten().copied().collect();
    assert!(max_error(&positions(10), &flat, Some(12.0)) <= 0.0005 + 1e-12);
}

#[test]
fn scene_and_point_cloud_decode_as_foxglove_messages() {
    use foxglove::messages::{PointCloud, SceneUpdate};
    let dir = scratch("scene");
    let path = dir.join("run.mcap");
    write_run(&path, WriterOptions::default());
    let reader = RunReader::open(&path).unwrap();
    let raw = reader
        .raw_messages(topics::SCENE, 0, u64::MAX)
        .next()
        .unwrap()
        .unwrap();
    let scene = SceneUpdate::decode(&raw.data[..]).unwrap();
    let ids: Vec<_> = scene.entities.iter().map(|e| e.id.as_str()).collect();
    assert_eq!(ids, ["small", "big", "cylinder"]);
    let p = particles();
    assert_eq!(scene.entities[0].spheres.len(), N / 2);
    assert_eq!(scene.entities[1].spheres.len(), N / 2);
    let first_big = &scene.entities[1].spheres[0];
    assert_eq!(first_big.size.unwrap().x, p.diameters[1]);
    assert_eq!(first_big.pose.unwrap().position.unwrap().x, positions(0)[3]);
    let cyl = &scene.entities[2].cylinders[0];
    assert_eq!(cyl.size.unwrap().z, 12.0);

    let raw = reader
        .raw_messages(topics::POINT_CLOUD, 0, u64::MAX)
        .next()
        .unwrap()
        .unwrap();
    let cloud = PointCloud::decode(&raw.data[..]).unwrap();
    assert_eq!(cloud.data.len(), cloud.point_stride as usize * N);
    assert_eq!(cloud.fields.len(), 4);

    let clouds: Vec<_> = reader.point_clouds().map(Result::unwrap).collect();
    assert_eq!(clouds.len(), 9);
    for (k, cloud) in clouds.iter().enumerate() {
        let (xyz, species) = schemas::cloud::points(cloud).unwrap();
        let want: Vec<f32> = positions(5 * k as u64).iter().map(|&c| c as f32).collect();
        assert_eq!(xyz.as_flattened(), &want[..]);
        let want: Vec<u8> = p.species.iter().map(|&s| s as u8).collect();
        assert_eq!(species, want);
    }
}

#[test]
fn without_the_option_there_is_no_point_cloud_channel() {
    let dir = scratch("no-cloud");
    let path = dir.join("run.mcap");
    let meta = metadata();
    let mut w = RunWriter::create(&path, WriterOptions::default(), &meta, TOML).unwrap();
    let p = particles();
    assert!(w.write_point_cloud(0.0, &p.species, &positions(0)).is_err());
    w.write_particles(0.0, &p).unwrap();
    w.finish().unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert!(
        summary
            .channels
            .values()
            .all(|c| c.topic != topics::POINT_CLOUD)
    );
    let reader = RunReader::open(&path).unwrap();
    assert!(!reader.message_counts().contains_key(topics::POINT_CLOUD));
    assert_eq!(reader.point_clouds().count(), 0);
}

#[test]
fn schemas_and_channels_follow_the_format() {
    let dir = scratch("schemas");
    let path = dir.join("run.mcap");
    write_run(&path, WriterOptions::default());
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let mut found: Vec<(String, String, String)> = summary
        .channels
        .values()
        .map(|c| {
            let s = c.schema.as_ref().unwrap();
            assert_eq!(s.encoding, "protobuf");
            assert_eq!(c.message_encoding, "protobuf");
            if s.name.starts_with("granrot.") {
                assert_eq!(&s.data[..], schemas::descriptor::FILE_DESCRIPTOR_SET);
            }
            (c.topic.clone(), s.name.clone(), s.encoding.clone())
        })
        .collect();
    found.sort();
    let topics_and_names: Vec<_> = found
        .iter()
        .map(|(t, n, _)| (t.as_str(), n.as_str()))
        .collect();
    assert_eq!(
        topics_and_names,
        [
            ("/drum", "foxglove.SceneUpdate"),
            ("/granrot/checkpoint", "granrot.v1.Checkpoint"),
            ("/granrot/diagnostics", "granrot.v1.Diagnostics"),
            ("/granrot/events", "granrot.v1.Event"),
            ("/granrot/frame", "granrot.v1.ParticleFrame"),
            ("/granrot/particles", "granrot.v1.Particles"),
            ("/granrot/slices", "granrot.v1.SliceConcentrations"),
            ("/particles", "foxglove.PointCloud"),
            ("/scene", "foxglove.SceneUpdate"),
            ("/tf", "foxglove.FrameTransforms"),
        ]
    );
    // Message log time is simulated time in ns.
    let stats = summary.stats.unwrap();
    assert_eq!(stats.message_end_time, 40_000_000_000);
    let attachment = &summary.attachment_indexes[0];
    assert_eq!(attachment.name, "run.toml");
    assert_eq!(attachment.media_type, "application/toml");
    assert_eq!(summary.metadata_indexes[0].name, "granrot.run");
}

#[test]
fn info_summarizes_a_run() {
    let dir = scratch("info");
    let path = dir.join("run.mcap");
    write_run(&path, WriterOptions::default());
    let info = schemas::info::summarize(&path).unwrap();
    assert!(info.complete);
    assert_eq!(info.particle_count, N as u64);
    assert_eq!(info.message_counts[topics::FRAME], 9);
    let expected_turns = 40.0 * 0.25 / (2.0 * std::f64::consts::PI);
    assert!((info.span_turns - expected_turns).abs() < 1e-9);
    let per = info.bytes_per_particle_per_frame.unwrap();
    assert!(per > 1.0 && per < 12.0, "{per}");
    let text = info.to_string();
    assert!(
        text.contains("complete") && text.contains("/granrot/frame"),
        "{text}"
    );
}

#[test]
fn writer_rejects_mismatched_arrays() {
    let dir = scratch("reject");
    let mut w = RunWriter::create(
        dir.join("r.mcap"),
        WriterOptions {
            point_cloud: true,
            ..WriterOptions::default()
        },
        &metadata(),
        "",
    )
    .unwrap();
    let p = particles();
    assert!(
        w.write_scene(
            0.0,
            &p.species,
            &p.diameters[1..],
            &positions(0),
            &metadata()
        )
        .is_err()
    );
    assert!(
        w.write_point_cloud(0.0, &p.species[1..], &positions(0))
            .is_err()
    );
    assert!(
        w.write_frame(0, 0.0, 0.0, &positions(0)[1..], 0.001)
            .is_err()
    );
    assert!(
        w.write_particles(
            0.0,
            &schemas::pb::Particles {
                species: vec![0],
                diameters: vec![]
            }
        )
        .is_err()
    );
    w.finish().unwrap();
}
