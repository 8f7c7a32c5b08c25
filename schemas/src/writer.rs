//! [`RunWriter`]: records one run into an MCAP file (chunked, zstd, message indexes, summary).
//!
//! All schemas and channels are registered when the file is created, followed by the
//! `granrot.run` metadata and the `run.toml` attachment, and that much is flushed to disk at once.
//! The open chunk is written out when it reaches [`WriterOptions::chunk_size`] uncompressed bytes,
//! when [`WriterOptions::flush_interval`] has passed, or on [`RunWriter::flush`], so a killed
//! process loses at most that much; the reader recovers everything before it.
//!
//! Everything runs on the caller's thread (zstd included), so a simulation loop that notices a
//! signal flag can simply call [`RunWriter::finish`] and exit. `finish` must be called: dropping
//! the writer instead flushes the open chunk but leaves the file without its summary, and the
//! reader reports it as truncated.
//!
//! **One writer per file.** The writer holds an advisory exclusive lock (`flock`) on the file
//! for as long as it writes; [`lock_output`] takes it, so a second writer (another
//! `granrot-sim -o` of the same file, by any path) is refused with [`Error::Locked`] before it
//! truncates anything, and [`being_written`] tells readers and `--resume` that a file is not
//! finished. The kernel drops the lock when the process ends, however it ends (SIGKILL and
//! crashes included), so no stale lock is ever left behind.
//!
//! **Any [`Write`]**: [`RunWriter::new`] writes the same bytes into any sink (a `Vec<u8>`, a
//! socket, a pipe), with none of a file's guarantees (no lock, no sync, nothing removed on
//! failure: the sink is the caller's); [`RunWriter::finish_into`] gives the sink back. Every
//! chunk is assembled in memory and written whole, so the sink need not seek and a file and a
//! `Vec<u8>` written from the same calls hold the same bytes.
//!
//! ```no_run
//! # use std::sync::atomic::{AtomicBool, Ordering};
//! # use schemas::{RunMetadata, RunWriter, WriterOptions};
//! # fn run(meta: &RunMetadata, stop: &AtomicBool, xyz: &[f64]) -> schemas::Result<()> {
//! // `stop` is set by a SIGINT/SIGTERM handler; the loop polls it between steps.
//! let mut writer = RunWriter::create("run.mcap", WriterOptions::default(), meta, "")?;
//! for step in 0..1_000_000u64 {
//!     if stop.load(Ordering::Relaxed) {
//!         break;
//!     }
//!     if step % 1000 == 0 {
//!         let time = step as f64 * meta.dt;
//!         let turn = step as f64 / meta.steps_per_turn;
//!         writer.write_frame(step, time, turn, xyz, meta.frame_precision)?;
//!     }
//! }
//! writer.finish() // summary + footer; the file is complete even after a signal
//! # }
//! ```

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use foxglove::Encode;
use foxglove::messages as fg;
use mcap::write::NoSeek;
use prost::Message;

use glam::{DQuat, DVec3};

use crate::cloud::timestamp;
use crate::codec::{self, Layout};
use crate::lock::io_error;
pub use crate::lock::{
    LockedOutput, being_written, check_replaceable, is_mcap_file, lock_output, probe_dir, same_file,
};
use crate::{Error, Result, RunMetadata, descriptor, pb, pose, time_to_ns, topics};

/// How the file is written.
#[derive(Debug, Clone, PartialEq)]
pub struct WriterOptions {
    /// Uncompressed size at which the open chunk is closed and written out; also the most a kill
    /// can lose.
    pub chunk_size: u64,
    /// Close the open chunk on the first write after this much wall-clock time (None: only by
    /// size or [`RunWriter::flush`]).
    pub flush_interval: Option<Duration>,
    /// zstd level of the MCAP chunks (frames are already compressed by the codec).
    pub compression_level: u32,
    /// One keyframe every this many frames, delta frames in between; 1 (the default) writes only
    /// keyframes, which suits frames a turn apart.
    pub keyframe_interval: u32,
    /// Register the `/particles` point cloud channel (needed by [`RunWriter::write_point_cloud`]).
    /// Off by default, so that a file without clouds holds no empty channel; it is registered
    /// with the others at creation rather than on the first cloud, so that a reader of a
    /// damaged file that lost a chunk still knows every channel.
    pub point_cloud: bool,
}

impl Default for WriterOptions {
    fn default() -> Self {
        Self {
            chunk_size: 512 * 1024,
            flush_interval: Some(Duration::from_secs(30)),
            compression_level: 3,
            keyframe_interval: 1,
            point_cloud: false,
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct Channels {
    particles: u16,
    frame: u16,
    slices: u16,
    diagnostics: u16,
    checkpoint: u16,
    scene: u16,
    point_cloud: Option<u16>,
    tf: u16,
    drum: u16,
    events: u16,
}

/// The previous keyframe, kept for delta frames.
struct Keyframe {
    step: u64,
    precision: f64,
    positions: Vec<f64>,
    frames_since: u32,
}

/// Writes one granrot run into a file (the default, [`RunWriter::create`]) or any other
/// [`Write`] ([`RunWriter::new`]); see the module docs for the durability rules.
pub struct RunWriter<W: Write = File> {
    // Always Some until finish() or Drop takes it.
    mcap: Option<mcap::Writer<NoSeek<BufWriter<W>>>>,
    /// The file's path, or [`STREAM`] for another sink; errors name it.
    path: PathBuf,
    channels: Channels,
    sequences: BTreeMap<u16, u32>,
    options: WriterOptions,
    last_flush: Instant,
    periodic_y: Option<(f64, f64)>,
    keyframe: Option<Keyframe>,
    /// How the sink is made durable at the end: a regular file's `sync_all`; nothing for a
    /// device (it need not support fsync) or a sink other than a file.
    sync: Option<fn(&W) -> std::io::Result<()>>,
    /// The encoded particles message, written again beside every checkpoint: a resume and
    /// the tools then survive the loss of the first chunk, which holds the first copy.
    particles: Option<Vec<u8>>,
}

fn bad_input(msg: String) -> Error {
    Error::Input(msg)
}

/// An MCAP error, with the file's path and the OS's reason when it is an I/O error (a full
/// disk reads "No space left on device", not only "I/O error from writing").
fn mcap_error(path: &Path, e: mcap::McapError) -> Error {
    match e {
        mcap::McapError::Io(cause) => Error::Io {
            path: path.to_owned(),
            cause,
        },
        other => Error::Mcap(other),
    }
}

/// What errors of a [`RunWriter::new`] name in place of a path.
pub const STREAM: &str = "<stream>";

impl RunWriter<File> {
    /// Creates (truncating) the file at `path` and writes everything known up front: schemas,
    /// channels, the `granrot.run` metadata record and the `run.toml` attachment.
    pub fn create(
        path: impl AsRef<Path>,
        options: WriterOptions,
        metadata: &RunMetadata,
        run_toml: &str,
    ) -> Result<Self> {
        Self::create_locked(lock_output(path)?, options, metadata, run_toml)
    }

    /// As [`RunWriter::create`], in a file already locked by [`lock_output`]. A regular file
    /// is truncated and, if writing the header fails (a full disk, say), removed rather than
    /// left empty or cut; a device is written into as it is (never truncated, never removed:
    /// a failed `-o ./null` must leave the node in place).
    pub fn create_locked(
        out: LockedOutput,
        options: WriterOptions,
        metadata: &RunMetadata,
        run_toml: &str,
    ) -> Result<Self> {
        let path = out.path.clone();
        if options.keyframe_interval == 0 {
            out.abandon();
            return Err(bad_input("keyframe_interval must be at least 1".into()));
        }
        let metadata_map = match metadata.to_map() {
            Ok(m) => m,
            Err(e) => {
                out.abandon();
                return Err(e);
            }
        };
        let regular = out.regular;
        // Only a regular file this writer may replace is removed on failure: what is there
        // is the caller's to overwrite (`granrot-sim -o` replaces a run file), a device is not.
        let removing = |e: Error| {
            if regular {
                let _ = std::fs::remove_file(&path);
            }
            e
        };
        let file = out.file;
        if regular {
            file.set_len(0).map_err(io_error(&path)).map_err(removing)?;
        }
        Self::start(
            file,
            path.clone(),
            options,
            metadata,
            &metadata_map,
            run_toml,
        )
        .map(|mut w| {
            w.sync = regular.then_some(File::sync_all as fn(&File) -> std::io::Result<()>);
            w
        })
        .map_err(removing)
    }
}

impl<W: Write> RunWriter<W> {
    /// Writes a run into `out` (a `Vec<u8>`, a socket, ...), the same bytes as
    /// [`RunWriter::create`] writes into a file, with none of a file's guarantees: no lock,
    /// no sync, and on an error what was written stays in `out`. [`Self::finish_into`] gives
    /// `out` back; errors name it [`STREAM`].
    pub fn new(
        out: W,
        options: WriterOptions,
        metadata: &RunMetadata,
        run_toml: &str,
    ) -> Result<Self> {
        if options.keyframe_interval == 0 {
            return Err(bad_input("keyframe_interval must be at least 1".into()));
        }
        let metadata_map = metadata.to_map()?;
        Self::start(
            out,
            PathBuf::from(STREAM),
            options,
            metadata,
            &metadata_map,
            run_toml,
        )
    }

    fn start(
        file: W,
        path: PathBuf,
        options: WriterOptions,
        metadata: &RunMetadata,
        metadata_map: &BTreeMap<String, String>,
        run_toml: &str,
    ) -> Result<Self> {
        let with_path = |e: mcap::McapError| mcap_error(&path, e);
        let mut mcap = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_level(options.compression_level)
            // No worker threads: the writer must be callable from a plain signal-aware loop.
            .compression_threads(0)
            .chunk_size(Some(options.chunk_size))
            .profile("")
            .library(format!("granrot-schemas {}", env!("CARGO_PKG_VERSION")))
            // Each chunk is assembled in memory and written whole, so no sink has to seek
            // (and a file holds the bytes a `Vec<u8>` would).
            .disable_seeking(true)
            .create(NoSeek::new(BufWriter::new(file)))
            .map_err(with_path)?;

        // Every record goes through the buffered file, so any of them may be the one that
        // meets a full disk: each error names the path and the OS's reason.
        let mut granrot_channel = |name: &str, topic: &str| -> Result<u16> {
            let schema = mcap
                .add_schema(name, topics::ENCODING, descriptor::FILE_DESCRIPTOR_SET)
                .map_err(with_path)?;
            mcap.add_channel(schema, topic, topics::ENCODING, &BTreeMap::new())
                .map_err(with_path)
        };
        let particles = granrot_channel(descriptor::PARTICLES, topics::PARTICLES)?;
        let frame = granrot_channel(descriptor::PARTICLE_FRAME, topics::FRAME)?;
        let slices = granrot_channel(descriptor::SLICE_CONCENTRATIONS, topics::SLICES)?;
        let diagnostics = granrot_channel(descriptor::DIAGNOSTICS, topics::DIAGNOSTICS)?;
        let checkpoint = granrot_channel(descriptor::CHECKPOINT, topics::CHECKPOINT)?;
        let events = granrot_channel(descriptor::EVENT, topics::EVENTS)?;
        let mut foxglove_channel = |schema: Option<foxglove::Schema>, topic: &str| -> Result<u16> {
            let schema = schema.ok_or_else(|| Error::Missing(format!("schema for {topic}")))?;
            let id = mcap
                .add_schema(&schema.name, &schema.encoding, &schema.data)
                .map_err(with_path)?;
            mcap.add_channel(id, topic, topics::ENCODING, &BTreeMap::new())
                .map_err(with_path)
        };
        let scene = foxglove_channel(<fg::SceneUpdate as Encode>::get_schema(), topics::SCENE)?;
        let point_cloud = if options.point_cloud {
            Some(foxglove_channel(
                <fg::PointCloud as Encode>::get_schema(),
                topics::POINT_CLOUD,
            )?)
        } else {
            None
        };
        let tf = foxglove_channel(<fg::FrameTransforms as Encode>::get_schema(), topics::TF)?;
        let drum = foxglove_channel(<fg::SceneUpdate as Encode>::get_schema(), topics::DRUM)?;

        mcap.write_metadata(&mcap::records::Metadata {
            name: topics::RUN_METADATA.into(),
            metadata: metadata_map.clone(),
        })
        .map_err(with_path)?;
        mcap.attach(&mcap::Attachment {
            log_time: 0,
            create_time: 0,
            name: topics::RUN_TOML.into(),
            media_type: topics::RUN_TOML_MEDIA_TYPE.into(),
            data: Cow::Borrowed(run_toml.as_bytes()),
        })
        .map_err(with_path)?;
        // The second place the run's parameters are read from when a byte of the first is
        // damaged (the reader falls back to it).
        mcap.write_metadata(&mcap::records::Metadata {
            name: topics::RUN_METADATA_COPY.into(),
            metadata: crate::metadata::copy_record(metadata_map, run_toml),
        })
        .map_err(with_path)?;
        mcap.flush().map_err(with_path)?;

        Ok(Self {
            mcap: Some(mcap),
            path,
            channels: Channels {
                particles,
                frame,
                slices,
                diagnostics,
                checkpoint,
                scene,
                point_cloud,
                tf,
                drum,
                events,
            },
            sequences: BTreeMap::new(),
            options,
            last_flush: Instant::now(),
            periodic_y: periodic_y(metadata),
            keyframe: None,
            sync: None,
            particles: None,
        })
    }

    /// Path of the file being written ([`STREAM`] for a [`RunWriter::new`]).
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn mcap(&mut self) -> Result<&mut mcap::Writer<NoSeek<BufWriter<W>>>> {
        self.mcap.as_mut().ok_or(Error::Finished)
    }

    fn write_raw(&mut self, channel: u16, time: f64, data: &[u8]) -> Result<()> {
        let sequence = self.sequences.entry(channel).or_insert(0);
        *sequence = sequence.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: *sequence,
            log_time: time_to_ns(time),
            publish_time: time_to_ns(time),
        };
        let path = self.path.clone();
        self.mcap()?
            .write_to_known_channel(&header, data)
            .map_err(|e| mcap_error(&path, e))?;
        if let Some(interval) = self.options.flush_interval
            && self.last_flush.elapsed() >= interval
        {
            self.flush()?;
        }
        Ok(())
    }

    /// Species and diameters of every particle, at the start (and again, by the writer, with
    /// every checkpoint).
    pub fn write_particles(&mut self, time: f64, particles: &pb::Particles) -> Result<()> {
        if particles.species.len() != particles.diameters.len() {
            return Err(bad_input(format!(
                "{} species but {} diameters",
                particles.species.len(),
                particles.diameters.len()
            )));
        }
        let encoded = Message::encode_to_vec(particles);
        self.write_raw(self.channels.particles, time, &encoded)?;
        self.particles = Some(encoded);
        Ok(())
    }

    /// Encodes positions (xyz interleaved, particle-id order) with the frame codec and writes
    /// them; returns the size of the written message in bytes.
    ///
    /// With `keyframe_interval > 1`, frames between keyframes are deltas; a change of particle
    /// count or precision forces a keyframe.
    pub fn write_frame(
        &mut self,
        step: u64,
        time: f64,
        turn: f64,
        xyz: &[f64],
        precision: f64,
    ) -> Result<usize> {
        let interval = self.options.keyframe_interval;
        let reference = self.keyframe.as_ref().filter(|k| {
            k.frames_since + 1 < interval
                && k.positions.len() == xyz.len()
                && k.precision == precision
        });
        let (encoded, reference_step) = match reference {
            Some(key) => (
                codec::encode_delta(xyz, precision, self.periodic_y, &key.positions)?,
                key.step,
            ),
            None => (
                codec::encode_positions(xyz, precision, self.periodic_y)?,
                step,
            ),
        };
        match encoded.layout {
            Layout::Key if interval > 1 => {
                self.keyframe = Some(Keyframe {
                    step,
                    precision,
                    positions: codec::decode_positions(&encoded.data)?,
                    frames_since: 0,
                });
            }
            Layout::Key => {}
            Layout::Delta => {
                if let Some(key) = &mut self.keyframe {
                    key.frames_since += 1;
                }
            }
        }
        let message = pb::ParticleFrame {
            step,
            time,
            turn,
            precision,
            count: encoded.count,
            codec: match encoded.layout {
                Layout::Key => pb::FrameCodec::Key,
                Layout::Delta => pb::FrameCodec::Delta,
            } as i32,
            reference_step,
            data: encoded.data,
        };
        let message = Message::encode_to_vec(&message);
        self.write_raw(self.channels.frame, time, &message)?;
        Ok(message.len())
    }

    /// Axial concentrations; log time is `slices.time`.
    pub fn write_slices(&mut self, slices: &pb::SliceConcentrations) -> Result<()> {
        self.write_raw(
            self.channels.slices,
            slices.time,
            &Message::encode_to_vec(slices),
        )
    }

    /// Diagnostics; log time is `diagnostics.time`.
    pub fn write_diagnostics(&mut self, diagnostics: &pb::Diagnostics) -> Result<()> {
        self.write_raw(
            self.channels.diagnostics,
            diagnostics.time,
            &Message::encode_to_vec(diagnostics),
        )
    }

    /// Full state for restarts; log time is `checkpoint.time`. Flushes the chunk afterwards so a
    /// written checkpoint survives a kill. The particles message (if written) goes with it
    /// again, in the same chunk, so every checkpoint is resumable on its own.
    pub fn write_checkpoint(&mut self, checkpoint: &pb::Checkpoint) -> Result<()> {
        if let Some(particles) = self.particles.take() {
            let written = self.write_raw(self.channels.particles, checkpoint.time, &particles);
            self.particles = Some(particles);
            written?;
        }
        self.write_raw(
            self.channels.checkpoint,
            checkpoint.time,
            &Message::encode_to_vec(checkpoint),
        )?;
        self.flush()
    }

    /// A `foxglove.SceneUpdate` for Foxglove's 3D panel: one entity per species holding all its
    /// spheres (each its own diameter, a species colour) and one entity with the cylinder.
    pub fn write_scene(
        &mut self,
        time: f64,
        species: &[u32],
        diameters: &[f64],
        xyz: &[f64],
        metadata: &RunMetadata,
    ) -> Result<()> {
        check_particle_arrays(species.len(), Some(diameters.len()), xyz.len())?;
        let update = scene_update(time, species, diameters, xyz, metadata);
        self.write_raw(self.channels.scene, time, &Message::encode_to_vec(&update))
    }

    /// A `foxglove.PointCloud` of all particles ([`crate::cloud`]: f32 x, y, z and a u8
    /// species field, 13 B each), drawn with a fixed on-screen point size; a twentieth of
    /// [`Self::write_scene`]'s size, so it can follow every frame. Needs
    /// [`WriterOptions::point_cloud`]; returns the message's size in bytes.
    pub fn write_point_cloud(&mut self, time: f64, species: &[u32], xyz: &[f64]) -> Result<usize> {
        let channel = self.channels.point_cloud.ok_or_else(|| {
            bad_input(
                "the /particles channel was not registered (WriterOptions::point_cloud)".into(),
            )
        })?;
        check_particle_arrays(species.len(), None, xyz.len())?;
        let bytes = Message::encode_to_vec(&crate::cloud::point_cloud(time, species, xyz));
        self.write_raw(channel, time, &bytes)?;
        Ok(bytes.len())
    }

    /// The drum's frame at `time` ([`crate::drum::frame_transforms`]) on `/tf`.
    pub fn write_transform(&mut self, time: f64, omega: f64) -> Result<()> {
        let m = crate::drum::frame_transforms(time, omega);
        self.write_raw(self.channels.tf, time, &Message::encode_to_vec(&m))
    }

    /// The drum's outline ([`crate::drum::outline`]) on `/drum`, once at the start.
    pub fn write_drum(&mut self, time: f64, metadata: &RunMetadata) -> Result<()> {
        let m = crate::drum::outline(time, metadata);
        self.write_raw(self.channels.drum, time, &Message::encode_to_vec(&m))
    }

    /// An event ([`pb::Event`]) on `/granrot/events`; flushed at once, so that a run's
    /// history is on disk as it happens.
    pub fn write_event(&mut self, event: &pb::Event) -> Result<()> {
        self.write_raw(
            self.channels.events,
            event.time,
            &Message::encode_to_vec(event),
        )?;
        self.flush()
    }

    /// Closes the open chunk and flushes it to the operating system.
    pub fn flush(&mut self) -> Result<()> {
        let path = self.path.clone();
        self.mcap()?.flush().map_err(|e| mcap_error(&path, e))?;
        self.last_flush = Instant::now();
        Ok(())
    }

    /// Writes the last chunk, the summary (indexes, statistics) and the footer, and syncs the
    /// file to disk.
    pub fn finish(self) -> Result<()> {
        self.finish_into().map(drop)
    }

    /// As [`Self::finish`], and gives the sink back (the bytes of a `Vec<u8>`).
    pub fn finish_into(mut self) -> Result<W> {
        let mut mcap = self.mcap.take().ok_or(Error::Finished)?;
        mcap.finish().map_err(|e| mcap_error(&self.path, e))?;
        let out = mcap
            .into_inner()
            .into_inner()
            .into_inner()
            .map_err(|e| Error::Io {
                path: self.path.clone(),
                cause: e.into_error(),
            })?;
        if let Some(sync) = self.sync {
            sync(&out).map_err(io_error(&self.path))?;
        }
        Ok(out)
    }
}

impl<W: Write> Drop for RunWriter<W> {
    fn drop(&mut self) {
        if let Some(mut mcap) = self.mcap.take() {
            // Keep what was written readable, but do not pretend the run ended properly: no
            // summary or footer, so readers report the file as truncated.
            let _ = mcap.flush();
            drop(mcap.into_inner());
        }
    }
}

/// The periodic box `(y_min, L)` the frames of a run wrap y into, if its ends are periodic.
pub fn periodic_y(metadata: &RunMetadata) -> Option<(f64, f64)> {
    metadata
        .periodic
        .then(|| (metadata.y_min(), metadata.length))
}

fn check_particle_arrays(species: usize, diameters: Option<usize>, xyz: usize) -> Result<()> {
    if xyz != 3 * species || diameters.is_some_and(|d| d != species) {
        return Err(bad_input(format!(
            "{species} species, {diameters:?} diameters and {xyz} coordinates do not match"
        )));
    }
    Ok(())
}

/// Colour of species 0 (small) and 1 (big); unknown species are grey.
fn species_colour(species: u32) -> fg::Color {
    let (r, g, b) = match species {
        0 => (0.16, 0.32, 0.75),
        1 => (0.95, 0.62, 0.12),
        _ => (0.5, 0.5, 0.5),
    };
    fg::Color { r, g, b, a: 1.0 }
}

fn vector(x: f64, y: f64, z: f64) -> fg::Vector3 {
    pose::vector(DVec3::new(x, y, z))
}

/// The `/scene` update [`RunWriter::write_scene`] writes: one entity per species holding all
/// its spheres and one with the cylinder (also what `granrot-sim --live` serves). The caller
/// checks that the array lengths match.
pub fn scene_update(
    time: f64,
    species: &[u32],
    diameters: &[f64],
    xyz: &[f64],
    metadata: &RunMetadata,
) -> fg::SceneUpdate {
    let entity = |id: &str, spheres, cylinders| fg::SceneEntity {
        timestamp: Some(timestamp(time)),
        frame_id: topics::FRAME_ID.into(),
        id: id.into(),
        lifetime: None,
        frame_locked: false,
        metadata: Vec::new(),
        spheres,
        cylinders,
        ..Default::default()
    };
    let mut entities = Vec::new();
    for (kind, name) in [(0u32, "small"), (1, "big")] {
        let spheres = (0..species.len())
            .filter(|&i| species[i] == kind)
            .map(|i| fg::SpherePrimitive {
                pose: Some(pose::pose(
                    DVec3::new(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]),
                    DQuat::IDENTITY,
                )),
                size: Some(vector(diameters[i], diameters[i], diameters[i])),
                color: Some(species_colour(kind)),
            })
            .collect();
        entities.push(entity(name, spheres, Vec::new()));
    }
    let cylinder = fg::CylinderPrimitive {
        pose: Some(pose::pose(DVec3::ZERO, pose::drum_axis())),
        size: Some(vector(
            metadata.diameter,
            metadata.diameter,
            metadata.length,
        )),
        bottom_scale: 1.0,
        top_scale: 1.0,
        color: Some(fg::Color {
            r: 0.6,
            g: 0.6,
            b: 0.6,
            a: 0.15,
        }),
    };
    entities.push(entity("cylinder", Vec::new(), vec![cylinder]));
    fg::SceneUpdate {
        deletions: Vec::new(),
        entities,
    }
}
