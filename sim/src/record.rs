//! Recording a run into one MCAP file through the `schemas` writer: particles once, then
//! frames, slice concentrations, diagnostics, Foxglove scenes and point clouds and
//! checkpoints on the run loop's schedule; and reading a file back to resume it.

use crate::error::SimError;
use crate::run::Observer;
use model::Real;
use model::RunConfig;
use model::slices::SliceVolumes;
use model::{Checkpoint, Diagnostics, Engine};
use schemas::reader::RunReader;
use schemas::writer::{RunWriter, WriterOptions};
use schemas::{ResumeLink, RunMetadata, pb};
use std::path::Path;

fn out(e: schemas::Error) -> SimError {
    SimError::Output(e.to_string())
}

/// The file-level description of a run, for tools that do not link the simulator.
pub fn metadata(cfg: &RunConfig, n: usize) -> RunMetadata {
    let mut extra = std::collections::BTreeMap::new();
    extra.insert("ends".into(), format!("{:?}", cfg.ends).to_lowercase());
    extra.insert("init".into(), format!("{:?}", cfg.init).to_lowercase());
    extra.insert("density".into(), cfg.density.to_string());
    for (k, v) in [
        ("gamma_bb", cfg.gamma_bb),
        ("gamma_ss", cfg.gamma_ss),
        ("gamma_bw", cfg.gamma_bw),
        ("gamma_sw", cfg.gamma_sw),
    ] {
        extra.insert(k.into(), v.to_string());
    }
    extra.insert("turns".into(), cfg.turns.to_string());
    extra.insert(
        "arithmetic".into(),
        format!("{:?}", cfg.arithmetic).to_lowercase(),
    );
    RunMetadata {
        name: cfg.name.clone(),
        n_particles: n as u64,
        length: cfg.length,
        diameter: cfg.diameter,
        periodic: cfg.periodic(),
        omega: cfg.omega,
        dt: cfg.dt,
        big_diameter: cfg.big,
        seed: cfg.seed,
        steps_per_turn: cfg.steps_per_turn(),
        slice_width: cfg.length
            / model::slices::slice_count(cfg.length, cfg.record.slice_width) as f64,
        frame_precision: cfg.record.precision,
        granrot_version: schemas::VERSION.into(),
        extra,
    }
}

/// An [`Observer`] that writes everything to an MCAP file.
pub struct Recorder {
    writer: Option<RunWriter>,
    meta: RunMetadata,
    precision: f64,
    /// Bytes of frame messages written, and how many, for the closing summary.
    pub frame_bytes: u64,
    pub frames: u64,
    /// With `--live`: what slow viewers lost so far, for the diagnostics' `live_lost`.
    live_losses: Option<crate::live::Losses>,
}

impl Recorder {
    pub fn create(path: &Path, cfg: &RunConfig, n: usize) -> Result<Self, SimError> {
        Self::create_locked(
            schemas::writer::lock_output(path).map_err(out)?,
            cfg,
            n,
            None,
        )
    }

    /// As [`Recorder::create`], in an output already locked with
    /// [`schemas::writer::lock_output`] (taken before the engine is set up, so that a
    /// second writer of the same file is refused before any work). A resumed run passes the
    /// link to the file it continues, so that readers find and check the chain.
    pub fn create_locked(
        file: schemas::writer::LockedOutput,
        cfg: &RunConfig,
        n: usize,
        resumed: Option<&ResumeLink>,
    ) -> Result<Self, SimError> {
        let mut meta = metadata(cfg, n);
        if let Some(link) = resumed {
            link.insert_into(&mut meta.extra);
        }
        let toml = match toml::to_string(cfg) {
            Ok(t) => t,
            Err(e) => {
                file.abandon();
                return Err(SimError::Output(e.to_string()));
            }
        };
        let options = WriterOptions {
            point_cloud: cfg.record.point_cloud_every > 0.0,
            keyframe_interval: cfg.record.keyframe_every,
            ..WriterOptions::default()
        };
        let writer = RunWriter::create_locked(file, options, &meta, &toml).map_err(out)?;
        Ok(Self {
            writer: Some(writer),
            meta,
            precision: cfg.record.precision,
            frame_bytes: 0,
            frames: 0,
            live_losses: None,
        })
    }

    /// Counts in every diagnostics record (`live_lost`) what the live view's slow viewers
    /// have lost so far; only those records change, never the trajectory's.
    pub fn count_live_losses(&mut self, losses: crate::live::Losses) {
        self.live_losses = Some(losses);
    }

    /// Writes events made elsewhere (how the live view ended, [`crate::live::LiveReport::events`]).
    pub fn write_events(&mut self, events: &[pb::Event]) -> Result<(), SimError> {
        let w = self.w()?;
        events
            .iter()
            .try_for_each(|e| w.write_event(e).map_err(out))
    }

    fn w(&mut self) -> Result<&mut RunWriter, SimError> {
        self.writer
            .as_mut()
            .ok_or_else(|| SimError::Output("recorder already finished".into()))
    }

    /// Write the summary and footer; a file is complete only after this.
    pub fn finish(mut self) -> Result<(), SimError> {
        match self.writer.take() {
            Some(w) => w.finish().map_err(out),
            None => Ok(()),
        }
    }

    fn stamp<R: Real>(e: &Engine<R>) -> (u64, f64, f64) {
        (e.step_count(), e.time(), e.turn())
    }
}

/// The `/granrot/events` message of an event at the engine's step.
pub fn event_message<R: Real>(e: &Engine<R>, kind: &str, detail: &str) -> pb::Event {
    pb::Event {
        step: e.step_count(),
        time: e.time(),
        turn: e.turn(),
        kind: kind.into(),
        detail: detail.into(),
        ..pb::Event::default()
    }
}

/// The `/granrot/particles` message of an engine: species and diameter per particle id.
pub fn particles_message<R: Real>(e: &Engine<R>) -> pb::Particles {
    pb::Particles {
        species: e.species().iter().map(|&s| s as u32).collect(),
        diameters: e.diameters().to_vec(),
    }
}

/// The `/granrot/slices` message of the engine's current state (slice volumes `v`).
pub fn slices_message<R: Real>(e: &Engine<R>, v: &SliceVolumes) -> pb::SliceConcentrations {
    let (step, time, turn) = Recorder::stamp(e);
    pb::SliceConcentrations {
        step,
        time,
        turn,
        y_min: v.y_min,
        slice_width: v.slice_width,
        small_fraction: v.small_fraction(),
        small_volume: v.small_volume.clone(),
        big_volume: v.big_volume.clone(),
    }
}

/// The `/granrot/diagnostics` message: `d` of the engine's current state, with the speed
/// `rate` (particle-steps/s) and the `wall` seconds since the run started.
pub fn diagnostics_message<R: Real>(
    e: &Engine<R>,
    d: &Diagnostics,
    rate: f64,
    wall: f64,
) -> pb::Diagnostics {
    let (step, time, turn) = Recorder::stamp(e);
    pb::Diagnostics {
        step,
        time,
        turn,
        kinetic_translational: d.kinetic_translational,
        kinetic_rotational: d.kinetic_rotational,
        potential: d.potential,
        max_overlap: d.max_overlap,
        mean_overlap: d.mean_overlap,
        contacts: d.contacts,
        rebuilds: e.rebuilds(),
        particle_steps_per_second: rate,
        wall_seconds: wall,
        live_lost: 0,
    }
}

fn flat(v: &[[f64; 3]]) -> Vec<f64> {
    v.iter().flatten().copied().collect()
}

/// The checkpoint message of an engine checkpoint.
pub fn checkpoint_message(c: &Checkpoint, dt: f64, steps_per_turn: f64) -> pb::Checkpoint {
    pb::Checkpoint {
        step: c.step,
        time: c.step as f64 * dt,
        turn: c.step as f64 / steps_per_turn,
        positions: flat(&c.positions),
        velocities: flat(&c.velocities),
        angular_velocities: flat(&c.angular_velocities),
        accelerations: flat(&c.accelerations),
        angular_accelerations: flat(&c.angular_accelerations),
        rng_state: vec![c.rng_state],
        rebuilds: c.rebuilds,
        arithmetic: c.arithmetic.to_string(),
        reference_positions: flat(&c.reference_positions),
    }
}

impl<R: Real> Observer<R> for Recorder {
    /// With the drum's outline (`/drum`) at step 0 only: a resumed piece continues a chain
    /// whose first piece has it, and the chain reads as the uninterrupted run.
    fn particles(&mut self, e: &Engine<R>) -> Result<(), SimError> {
        let t = e.time();
        let meta = self.meta.clone();
        let w = self.w()?;
        w.write_particles(t, &particles_message(e)).map_err(out)?;
        if e.step_count() == 0 {
            w.write_drum(t, &meta).map_err(out)?;
        }
        Ok(())
    }

    fn event(&mut self, e: &Engine<R>, kind: &str, detail: &str) -> Result<(), SimError> {
        let msg = event_message(e, kind, detail);
        self.w()?.write_event(&msg).map_err(out)
    }

    fn transform(&mut self, e: &Engine<R>) -> Result<(), SimError> {
        let omega = self.meta.omega;
        self.w()?.write_transform(e.time(), omega).map_err(out)
    }

    fn frame(&mut self, e: &Engine<R>) -> Result<(), SimError> {
        let (step, time, turn) = Self::stamp(e);
        let xyz = e.positions_xyz();
        let precision = self.precision;
        let bytes = self
            .w()?
            .write_frame(step, time, turn, &xyz, precision)
            .map_err(out)?;
        self.frame_bytes += bytes as u64;
        self.frames += 1;
        Ok(())
    }

    fn slices(&mut self, e: &Engine<R>, v: &SliceVolumes) -> Result<(), SimError> {
        self.w()?.write_slices(&slices_message(e, v)).map_err(out)
    }

    fn diagnostics(
        &mut self,
        e: &Engine<R>,
        d: &Diagnostics,
        rate: f64,
        wall: f64,
    ) -> Result<(), SimError> {
        let mut msg = diagnostics_message(e, d, rate, wall);
        msg.live_lost = self.live_losses.as_ref().map_or(0, |l| l.total());
        self.w()?.write_diagnostics(&msg).map_err(out)
    }

    fn checkpoint(&mut self, e: &Engine<R>, c: &Checkpoint) -> Result<(), SimError> {
        let msg = checkpoint_message(c, e.config().dt, e.config().steps_per_turn());
        self.w()?.write_checkpoint(&msg).map_err(out)
    }

    fn scene(&mut self, e: &Engine<R>) -> Result<(), SimError> {
        let species: Vec<u32> = e.species().iter().map(|&s| s as u32).collect();
        let xyz = e.positions_xyz();
        let t = e.time();
        let meta = self.meta.clone();
        self.w()?
            .write_scene(t, &species, e.diameters(), &xyz, &meta)
            .map_err(out)
    }

    fn point_cloud(&mut self, e: &Engine<R>) -> Result<(), SimError> {
        let species: Vec<u32> = e.species().iter().map(|&s| s as u32).collect();
        let xyz = e.positions_xyz();
        let t = e.time();
        self.w()?
            .write_point_cloud(t, &species, &xyz)
            .map(drop)
            .map_err(out)
    }
}

/// What a file holds to continue its run: configuration, particles and last checkpoint.
pub struct ResumePoint {
    pub config: RunConfig,
    pub species: Vec<u8>,
    pub diameters: Vec<f64>,
    pub checkpoint: Checkpoint,
    /// The link the continued file records to the checkpoint it starts from.
    pub link: ResumeLink,
}

fn triples(v: &[f64], what: &str, n: usize) -> Result<Vec<[f64; 3]>, SimError> {
    if v.len() != 3 * n {
        return Err(resume_error(format!(
            "checkpoint {what} hold {} values, expected {}",
            v.len(),
            3 * n
        )));
    }
    Ok(v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect())
}

/// Read the last checkpoint of a granrot file (complete or cut short).
pub fn resume_point(path: &Path) -> Result<ResumePoint, SimError> {
    let bad = |m: String| resume_error(format!("{}: {m}", path.display()));
    // The reader's errors already name the file.
    if schemas::writer::being_written(path) {
        return Err(bad(
            "another process is still writing this file; resume it once that run has stopped"
                .into(),
        ));
    }
    let r = RunReader::open(path).map_err(|e| resume_error(e.to_string()))?;
    let toml = r
        .run_toml()
        .ok_or_else(|| bad("no run.toml attachment; not a granrot-sim file?".into()))?;
    let config =
        RunConfig::merge_toml(&RunConfig::default(), toml).map_err(|e| bad(e.to_string()))?;
    // The checkpoint first: a run killed before its first one has nothing to resume, which
    // is what the user needs to hear (not which message is missing).
    let raw = r
        .last_checkpoint_raw()
        .map_err(|e| bad(e.to_string()))?
        .ok_or_else(|| {
            bad("holds no checkpoint (the run stopped before its first one was written), so there is nothing to resume; start the run again without --resume".into())
        })?;
    // Written again beside every checkpoint, so a lost first chunk does not lose it.
    let p = r
        .particles()
        .map_err(|e| bad(e.to_string()))?
        .ok_or_else(|| bad("no particles message".into()))?;
    let ck = schemas::reader::decode_checkpoint(&raw).map_err(|e| bad(e.to_string()))?;
    let link = ResumeLink::new(path, ck.step, &raw.data);
    let n = p.species.len();
    if p.diameters.len() != n {
        return Err(bad("particles message is inconsistent".into()));
    }
    let arithmetic: &'static str = match ck.arithmetic.as_str() {
        "f32" => "f32",
        "f64" => "f64",
        o => return Err(bad(format!("unknown arithmetic {o:?}"))),
    };
    let checkpoint = Checkpoint {
        step: ck.step,
        positions: triples(&ck.positions, "positions", n)?,
        velocities: triples(&ck.velocities, "velocities", n)?,
        angular_velocities: triples(&ck.angular_velocities, "angular velocities", n)?,
        accelerations: triples(&ck.accelerations, "accelerations", n)?,
        angular_accelerations: triples(&ck.angular_accelerations, "angular accelerations", n)?,
        rng_state: ck.rng_state.first().copied().unwrap_or(0),
        rebuilds: ck.rebuilds,
        arithmetic,
        // Absent in older files: the list is then built at the checkpoint's positions.
        reference_positions: if ck.reference_positions.is_empty() {
            Vec::new()
        } else {
            triples(&ck.reference_positions, "reference positions", n)?
        },
    };
    Ok(ResumePoint {
        config,
        species: p.species.iter().map(|&s| s.min(1) as u8).collect(),
        diameters: p.diameters,
        checkpoint,
        link,
    })
}

/// A run file that cannot continue the run: the model's refusal to resume, so that the
/// binary reports it as bad input like any other checkpoint that does not fit.
fn resume_error(m: String) -> SimError {
    SimError::Model(model::ModelError::Resume(m))
}
