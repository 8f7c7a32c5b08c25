//! The run loop: advances an [`Engine`] for a configured number of turns and hands
//! snapshots to an [`Observer`] (the MCAP recorder, a test, a benchmark) on the schedule
//! given by [`Schedule`].
//!
//! The schedule is counted in steps from the start of the run (step 0), so a resumed run
//! emits exactly the snapshots the uninterrupted one would have, from the step it resumes
//! at on.

use crate::error::SimError;
use model::Real;
use model::Schedule;
use model::slices::{self, SliceVolumes};
use model::{Checkpoint, Diagnostics, Engine};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

/// Particle-steps per second of one core while the other core runs a job too, from
/// `docs/PERFORMANCE.md` (two one-thread runs side by side on 2 cores: A 7.4-8.0 M, J
/// 5.5-5.7 M, T 4.8 M each), rounded down for the larger drums and for beds that have
/// tumbled long: the speed behind every up-front estimate of a run's time.
pub const NOMINAL_SPEED_PER_CORE: f64 = 4.0e6;

/// A run's expected wall time on `threads` threads at [`NOMINAL_SPEED_PER_CORE`], for
/// people: "40 s", "12 min", "3.4 h", "2.1 days".
pub fn estimated_time(particle_steps: f64, threads: usize) -> String {
    let s = particle_steps / (NOMINAL_SPEED_PER_CORE * threads.max(1) as f64);
    if s < 90.0 {
        format!("{s:.0} s")
    } else if s < 5400.0 {
        format!("{:.0} min", s / 60.0)
    } else if s < 2.0 * 86400.0 {
        format!("{:.1} h", s / 3600.0)
    } else {
        format!("{:.1} days", s / 86400.0)
    }
}

/// Interval of a schedule item in steps (0 = never).
fn every(turns: f64, steps_per_turn: f64) -> u64 {
    if turns <= 0.0 {
        0
    } else {
        ((turns * steps_per_turn).round() as u64).max(1)
    }
}

/// Turns between the drum's `/tf` transforms (45 degrees): Foxglove interpolates a frame
/// between two transforms (spherical, for the rotation), which is exact for a turning at a
/// constant rate when they are less than half a turn apart.
pub const TF_EVERY: f64 = 0.125;

fn due(step: u64, interval: u64) -> bool {
    interval > 0 && step.is_multiple_of(interval)
}

/// Receives the run's snapshots. Every method has a do-nothing default.
pub trait Observer<R: Real> {
    fn particles(&mut self, _e: &Engine<R>) -> Result<(), SimError> {
        Ok(())
    }
    fn frame(&mut self, _e: &Engine<R>) -> Result<(), SimError> {
        Ok(())
    }
    fn slices(&mut self, _e: &Engine<R>, _v: &SliceVolumes) -> Result<(), SimError> {
        Ok(())
    }
    fn diagnostics(
        &mut self,
        _e: &Engine<R>,
        _d: &Diagnostics,
        _rate: f64,
        _wall: f64,
    ) -> Result<(), SimError> {
        Ok(())
    }
    fn checkpoint(&mut self, _e: &Engine<R>, _c: &Checkpoint) -> Result<(), SimError> {
        Ok(())
    }
    fn scene(&mut self, _e: &Engine<R>) -> Result<(), SimError> {
        Ok(())
    }
    fn point_cloud(&mut self, _e: &Engine<R>) -> Result<(), SimError> {
        Ok(())
    }
    /// The drum's orientation (`/tf`), every [`TF_EVERY`] turns, at the start and at the end.
    fn transform(&mut self, _e: &Engine<R>) -> Result<(), SimError> {
        Ok(())
    }
    /// Turns between calls of [`Observer::live`] this observer wants (0: none). Asked once,
    /// when the run starts; a schedule of its own because a live view wants the grains more
    /// often than a file keeps them.
    fn live_every(&self) -> f64 {
        0.0
    }
    /// The state for a live view, every [`Observer::live_every`] turns, at the start and at
    /// the end.
    fn live(&mut self, _e: &Engine<R>) -> Result<(), SimError> {
        Ok(())
    }
    /// Called about every 0.1 s of wall time and once at the end.
    fn progress(&mut self, _step: u64, _total: u64, _wall: f64) {}
    /// Something that happened to the run besides its physics (a viewer's service call, as
    /// [`Control`] carries it out), at the step it took effect.
    fn event(&mut self, _e: &Engine<R>, _kind: &str, _detail: &str) -> Result<(), SimError> {
        Ok(())
    }
}

/// A request to the running loop (the live view's services).
#[derive(Clone, Debug, PartialEq)]
pub enum Request {
    Pause,
    Resume,
    /// Take this many steps, then stay paused (only while paused).
    Step(u64),
    /// Write a checkpoint at the next step boundary.
    Checkpoint,
    /// End the run as SIGINT does: checkpoint, complete file, exit status 130.
    Stop,
}

impl Request {
    fn kind(&self) -> &'static str {
        match self {
            Request::Pause => "pause",
            Request::Resume => "resume",
            Request::Step(_) => "step",
            Request::Checkpoint => "checkpoint",
            Request::Stop => "stop",
        }
    }
}

/// The run loop's side of the live view's services: requests queue here and the loop carries
/// them out between steps (a batch of steps in flight ends at the next step: `halt`).
/// Pausing only splits the stepping into more calls, on which no trajectory depends, so a
/// paused and resumed run is the unpaused one bit for bit.
#[derive(Debug, Default)]
pub struct Control {
    /// Ends the batch in flight at the next step boundary: set with every request, and by
    /// SIGINT/SIGTERM (the binary registers it beside its stop flag).
    pub halt: Arc<AtomicBool>,
    queue: Mutex<Vec<(Request, String)>>,
    wake: Condvar,
    paused: AtomicBool,
    step: AtomicU64,
}

impl Control {
    /// Queues `r` (with `who` for the event's detail, e.g. "client 3").
    pub fn request(&self, r: Request, who: &str) {
        if let Ok(mut q) = self.queue.lock() {
            q.push((r, who.to_string()));
        }
        self.halt.store(true, Ordering::SeqCst);
        self.wake.notify_all();
    }

    /// Whether the run is paused, and its step (as of the last batch).
    pub fn state(&self) -> (bool, u64) {
        (
            self.paused.load(Ordering::Relaxed),
            self.step.load(Ordering::Relaxed),
        )
    }

    fn take(&self) -> Vec<(Request, String)> {
        self.queue
            .lock()
            .map(|mut q| std::mem::take(&mut *q))
            .unwrap_or_default()
    }

    /// Waits (paused) until a request comes, `stop` is set, or 50 ms pass.
    fn idle(&self, stop: &AtomicBool) {
        if let Ok(q) = self.queue.lock()
            && q.is_empty()
            && !stop.load(Ordering::Relaxed)
        {
            let _ = self.wake.wait_timeout(q, Duration::from_millis(50));
        }
    }
}

/// What the loop does with the requests taken at a step boundary.
struct Steering {
    paused: bool,
    budget: u64,
    stop: bool,
    /// The step of the latest live state handed over (none is handed twice).
    shown: Option<u64>,
}

impl Steering {
    fn apply<R: Real>(
        &mut self,
        c: &Control,
        e: &Engine<R>,
        obs: &mut dyn Observer<R>,
    ) -> Result<(), SimError> {
        c.halt.store(false, Ordering::SeqCst);
        for (r, who) in c.take() {
            let detail = match &r {
                Request::Pause if self.paused => format!("{who}: already paused"),
                Request::Resume if !self.paused => format!("{who}: not paused"),
                Request::Step(_) if !self.paused => format!("{who}: not paused, no steps taken"),
                Request::Step(n) => {
                    self.budget += n;
                    format!("{who}: {n} steps")
                }
                Request::Pause => {
                    self.paused = true;
                    self.budget = 0;
                    format!("{who}: paused")
                }
                Request::Resume => {
                    self.paused = false;
                    format!("{who}: resumed")
                }
                Request::Checkpoint => format!("{who}: checkpoint written"),
                Request::Stop => {
                    self.stop = true;
                    format!("{who}: stopping as on SIGINT")
                }
            };
            obs.event(e, r.kind(), &detail)?;
            if r == Request::Checkpoint {
                obs.checkpoint(e, &e.checkpoint())?;
            }
            if r == Request::Pause && self.shown != Some(e.step_count()) {
                // The viewer sees the state it paused at.
                obs.live(e)?;
                self.shown = Some(e.step_count());
            }
        }
        c.paused.store(self.paused, Ordering::Relaxed);
        c.step.store(e.step_count(), Ordering::Relaxed);
        Ok(())
    }
}

/// An observer that records nothing.
pub struct Nothing;
impl<R: Real> Observer<R> for Nothing {}

/// Hands every snapshot to each of its observers in turn (the file, the live view, the
/// progress display); the first error stops the run. [`Observer::live_every`] is the shortest
/// interval any of them asks for.
pub struct Fanout<'a, R: Real>(pub Vec<&'a mut dyn Observer<R>>);

impl<R: Real> Observer<R> for Fanout<'_, R> {
    fn particles(&mut self, e: &Engine<R>) -> Result<(), SimError> {
        self.0.iter_mut().try_for_each(|o| o.particles(e))
    }
    fn frame(&mut self, e: &Engine<R>) -> Result<(), SimError> {
        self.0.iter_mut().try_for_each(|o| o.frame(e))
    }
    fn slices(&mut self, e: &Engine<R>, v: &SliceVolumes) -> Result<(), SimError> {
        self.0.iter_mut().try_for_each(|o| o.slices(e, v))
    }
    fn diagnostics(
        &mut self,
        e: &Engine<R>,
        d: &Diagnostics,
        rate: f64,
        wall: f64,
    ) -> Result<(), SimError> {
        self.0
            .iter_mut()
            .try_for_each(|o| o.diagnostics(e, d, rate, wall))
    }
    fn checkpoint(&mut self, e: &Engine<R>, c: &Checkpoint) -> Result<(), SimError> {
        self.0.iter_mut().try_for_each(|o| o.checkpoint(e, c))
    }
    fn scene(&mut self, e: &Engine<R>) -> Result<(), SimError> {
        self.0.iter_mut().try_for_each(|o| o.scene(e))
    }
    fn point_cloud(&mut self, e: &Engine<R>) -> Result<(), SimError> {
        self.0.iter_mut().try_for_each(|o| o.point_cloud(e))
    }
    fn transform(&mut self, e: &Engine<R>) -> Result<(), SimError> {
        self.0.iter_mut().try_for_each(|o| o.transform(e))
    }
    fn live_every(&self) -> f64 {
        self.0
            .iter()
            .map(|o| o.live_every())
            .filter(|&t| t > 0.0)
            .fold(0.0, |a: f64, t| if a > 0.0 { a.min(t) } else { t })
    }
    fn live(&mut self, e: &Engine<R>) -> Result<(), SimError> {
        self.0.iter_mut().try_for_each(|o| o.live(e))
    }
    fn progress(&mut self, step: u64, total: u64, wall: f64) {
        for o in &mut self.0 {
            o.progress(step, total, wall);
        }
    }
    fn event(&mut self, e: &Engine<R>, kind: &str, detail: &str) -> Result<(), SimError> {
        self.0.iter_mut().try_for_each(|o| o.event(e, kind, detail))
    }
}

/// How a run ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Outcome {
    pub steps: u64,
    pub wall_seconds: f64,
    pub interrupted: bool,
}

impl Outcome {
    pub fn particle_steps_per_second(&self, n: usize) -> f64 {
        if self.wall_seconds > 0.0 {
            self.steps as f64 * n as f64 / self.wall_seconds
        } else {
            0.0
        }
    }
}

/// The slice volumes of the engine's current state.
pub fn slice_snapshot<R: Real>(e: &Engine<R>, width: f64) -> SliceVolumes {
    let cfg = e.config();
    let xyz = e.positions_xyz();
    slices::slice_volumes(
        xyz.chunks_exact(3).map(|p| p[1]),
        e.species(),
        e.diameters(),
        cfg.length,
        width,
        cfg.periodic(),
    )
}

/// Emit diagnostics with the particle-steps/s since the previous ones (`since` = their step
/// and wall time, updated here).
fn diagnostics<R: Real>(
    e: &Engine<R>,
    obs: &mut dyn Observer<R>,
    since: &mut (u64, f64),
    wall: f64,
) -> Result<(), SimError> {
    let s = e.step_count();
    let dt = wall - since.1;
    let rate = if dt > 0.0 {
        (s - since.0) as f64 * e.len() as f64 / dt
    } else {
        0.0
    };
    obs.diagnostics(e, &e.diagnostics(), rate, wall)?;
    *since = (s, wall);
    Ok(())
}

/// Run until `end_step` (absolute), emitting snapshots; `stop` ends the run early at a step
/// boundary (SIGINT), still writing a final checkpoint.
pub fn run<R: Real>(
    e: &mut Engine<R>,
    rec: &Schedule,
    end_step: u64,
    obs: &mut dyn Observer<R>,
    stop: &AtomicBool,
) -> Result<Outcome, SimError> {
    run_with(e, rec, end_step, obs, stop, None)
}

/// [`run`], steered by `control` (the live view's pause, step, checkpoint and stop).
pub fn run_with<R: Real>(
    e: &mut Engine<R>,
    rec: &Schedule,
    end_step: u64,
    obs: &mut dyn Observer<R>,
    stop: &AtomicBool,
    control: Option<&Control>,
) -> Result<Outcome, SimError> {
    let spt = e.config().steps_per_turn();
    let (fr, sl, dg, ck, sc, pc) = (
        every(rec.frame_every, spt),
        every(rec.slice_every, spt),
        every(rec.diag_every, spt),
        every(rec.checkpoint_every, spt),
        every(rec.scene_every, spt),
        every(rec.point_cloud_every, spt),
    );
    // The live view's schedule only splits the stepping into more calls; a trajectory does
    // not depend on how its steps are grouped, so the file and checkpoints keep their bits.
    let lv = every(obs.live_every(), spt);
    let tf = every(TF_EVERY, spt);
    let start = Instant::now();
    let first = e.step_count();
    let mut last_progress = 0.0;
    let mut since_diag = (first, 0.0f64);
    let emit = |e: &Engine<R>,
                obs: &mut dyn Observer<R>,
                since_diag: &mut (u64, f64),
                wall: f64,
                fresh: bool|
     -> Result<(), SimError> {
        let s = e.step_count();
        if fresh || due(s, fr) {
            obs.frame(e)?;
        }
        if fresh || due(s, sl) {
            obs.slices(e, &slice_snapshot(e, rec.slice_width))?;
        }
        if fresh || due(s, dg) {
            diagnostics(e, obs, since_diag, wall)?;
        }
        if (fresh && sc > 0) || due(s, sc) {
            obs.scene(e)?;
        }
        if (fresh && pc > 0) || due(s, pc) {
            obs.point_cloud(e)?;
        }
        if fresh || due(s, tf) {
            obs.transform(e)?;
        }
        if !fresh && due(s, ck) && s != end_step {
            obs.checkpoint(e, &e.checkpoint())?;
        }
        Ok(())
    };
    obs.particles(e)?;
    // A resumed run records what the uninterrupted run recorded at its first step (the
    // scheduled items), so that its pieces join without a gap: a reader of the chain takes
    // each piece up to the step the next one starts at (schemas::chain).
    emit(e, obs, &mut since_diag, 0.0, first == 0)?;
    if lv > 0 {
        obs.live(e)?;
    }
    let mut interrupted = false;
    let halt = control.map_or(stop, |c| c.halt.as_ref());
    let mut steer = Steering {
        paused: false,
        budget: 0,
        stop: false,
        shown: (lv > 0).then_some(first),
    };
    while e.step_count() < end_step {
        if stop.load(Ordering::Relaxed) {
            interrupted = true;
            break;
        }
        if let Some(c) = control {
            steer.apply(c, e, obs)?;
            if steer.stop {
                interrupted = true;
                break;
            }
            if steer.paused && steer.budget == 0 {
                c.idle(stop);
                continue;
            }
        }
        // Advance to the next scheduled snapshot in one call (fewer pool entries).
        let s = e.step_count();
        let mut next = end_step;
        for iv in [fr, sl, dg, ck, sc, pc, lv, tf] {
            if let Some(k) = s.checked_div(iv) {
                next = next.min((k + 1) * iv);
            }
        }
        let mut next = next.min(s + 200);
        if steer.paused {
            next = next.min(s + steer.budget);
        }
        // Stops within a step of a signal or a request; the loop's head then acts on it.
        let taken = e.run_steps_until(next - s, halt)?;
        if taken == 0 {
            // Halted before a step: nothing new to record (at a scheduled step everything
            // would be recorded twice); the loop's head acts on the signal or request.
            continue;
        }
        if steer.paused {
            steer.budget -= taken;
        }
        let wall = start.elapsed().as_secs_f64();
        emit(e, obs, &mut since_diag, wall, false)?;
        if due(e.step_count(), lv) || (steer.paused && steer.budget == 0 && taken > 0) {
            // On the schedule, or the steps asked for are done: the viewer sees where
            // they led.
            obs.live(e)?;
            steer.shown = Some(e.step_count());
        }
        if wall - last_progress > 0.1 {
            obs.progress(e.step_count(), end_step, wall);
            last_progress = wall;
        }
    }
    // The final state is always recorded, also when the end is off the schedule.
    let s = e.step_count();
    let wall = start.elapsed().as_secs_f64();
    if s > first {
        if !due(s, fr) {
            obs.frame(e)?;
        }
        if !due(s, sl) {
            obs.slices(e, &slice_snapshot(e, rec.slice_width))?;
        }
        if !due(s, dg) {
            diagnostics(e, obs, &mut since_diag, wall)?;
        }
        // Like the frames, so that playback ends on the final state.
        if pc > 0 && !due(s, pc) {
            obs.point_cloud(e)?;
        }
        if !due(s, tf) {
            obs.transform(e)?;
        }
        if lv > 0 && steer.shown != Some(s) {
            obs.live(e)?;
        }
    }
    obs.checkpoint(e, &e.checkpoint())?;
    let wall = start.elapsed().as_secs_f64();
    obs.progress(e.step_count(), end_step, wall);
    Ok(Outcome {
        steps: e.step_count() - first,
        wall_seconds: wall,
        interrupted,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use model::RunConfig;

    /// The events and checkpoints a run loop hands over, with their steps.
    #[derive(Default)]
    struct Log {
        events: Vec<(u64, String)>,
        checkpoints: Vec<u64>,
    }

    impl<R: Real> Observer<R> for Log {
        fn event(&mut self, e: &Engine<R>, kind: &str, _detail: &str) -> Result<(), SimError> {
            self.events.push((e.step_count(), kind.to_string()));
            Ok(())
        }
        fn checkpoint(&mut self, _e: &Engine<R>, c: &Checkpoint) -> Result<(), SimError> {
            self.checkpoints.push(c.step);
            Ok(())
        }
    }

    /// Bit-exact compare of two states (NaN-safe, -0 != +0).
    fn bits(c: &Checkpoint) -> Vec<u64> {
        [&c.positions, &c.velocities, &c.angular_velocities]
            .iter()
            .flat_map(|v| v.iter().flatten().map(|x| x.to_bits()))
            .collect()
    }

    /// Pausing, stepping while paused, a checkpoint asked for and resuming change nothing of
    /// the trajectory: the state at the end is the unpaused run's, bit for bit; each request
    /// is carried out at the step it was made at and handed on as an event.
    #[test]
    fn a_paused_stepped_and_resumed_run_is_the_unpaused_one_bit_for_bit() {
        let cfg = RunConfig {
            length: 12.0,
            diameter: 10.0,
            density: 0.3,
            threads: 2,
            turns: 0.25,
            ..RunConfig::default()
        };
        let total = cfg.total_steps();
        let stop = AtomicBool::new(false);
        let mut plain = Engine::<f64>::new(&cfg).unwrap();
        run(&mut plain, &cfg.record, total, &mut Nothing, &stop).unwrap();

        let mut steered = Engine::<f64>::new(&cfg).unwrap();
        let control = Arc::new(Control::default());
        control.request(Request::Pause, "test");
        let viewer = {
            let c = Arc::clone(&control);
            std::thread::spawn(move || {
                let wait_for = |step: u64| {
                    let start = Instant::now();
                    while c.state() != (true, step) {
                        assert!(start.elapsed() < Duration::from_secs(30), "{:?}", c.state());
                        std::thread::sleep(Duration::from_millis(5));
                    }
                };
                wait_for(0);
                c.request(Request::Step(37), "test");
                wait_for(37);
                c.request(Request::Checkpoint, "test");
                c.request(Request::Step(5), "test");
                wait_for(42);
                c.request(Request::Resume, "test");
            })
        };
        let mut log = Log::default();
        let out = run_with(
            &mut steered,
            &cfg.record,
            total,
            &mut log,
            &stop,
            Some(&control),
        )
        .unwrap();
        viewer.join().unwrap();
        assert!(!out.interrupted);
        assert_eq!(steered.step_count(), total);
        assert!(bits(&plain.checkpoint()) == bits(&steered.checkpoint()));
        assert_eq!(plain.checkpoint(), steered.checkpoint());
        let kinds: Vec<(u64, &str)> = log.events.iter().map(|(s, k)| (*s, k.as_str())).collect();
        assert_eq!(
            kinds,
            [
                (0, "pause"),
                (0, "step"),
                (37, "checkpoint"),
                (37, "step"),
                (42, "resume")
            ]
        );
        // The one asked for and the final one, nothing recorded twice.
        assert_eq!(log.checkpoints, [37, total]);
    }

    /// The stop service ends the run as SIGINT does: interrupted, with the final checkpoint.
    #[test]
    fn the_stop_request_ends_the_run_like_a_signal() {
        let cfg = RunConfig {
            length: 12.0,
            diameter: 10.0,
            density: 0.3,
            threads: 1,
            turns: 1.0,
            ..RunConfig::default()
        };
        let mut e = Engine::<f64>::new(&cfg).unwrap();
        let control = Control::default();
        control.request(Request::Stop, "test");
        let mut log = Log::default();
        let stop = AtomicBool::new(false);
        let out = run_with(
            &mut e,
            &cfg.record,
            cfg.total_steps(),
            &mut log,
            &stop,
            Some(&control),
        )
        .unwrap();
        assert!(out.interrupted);
        assert_eq!(out.steps, 0);
        assert_eq!(log.events, [(0, "stop".to_string())]);
        assert_eq!(log.checkpoints, [0]);
    }

    /// A stop flag set while a batch of steps runs ends the run within a step, not at the
    /// batch's end: a drum of ~30,000 grains on one thread takes several ms a step, so the
    /// first batch the loop hands the engine (200 steps: nothing is scheduled earlier) lasts
    /// about a second, and the flag comes 30 ms into it.
    #[test]
    fn a_stop_flag_ends_the_run_within_a_step_not_a_batch() {
        let cfg = RunConfig {
            length: 150.0,
            diameter: 24.0,
            threads: 1,
            turns: 1.0,
            ..RunConfig::default()
        };
        let mut e = Engine::<f64>::new(&cfg).unwrap();
        let stop = Arc::new(AtomicBool::new(false));
        let setter = {
            let stop = Arc::clone(&stop);
            std::thread::spawn(move || {
                std::thread::sleep(std::time::Duration::from_millis(30));
                stop.store(true, Ordering::Relaxed);
            })
        };
        let out = run(&mut e, &cfg.record, cfg.total_steps(), &mut Nothing, &stop).unwrap();
        setter.join().unwrap();
        assert!(out.interrupted);
        assert!(
            out.steps < 200,
            "stopped after {} steps: the flag was read only between batches",
            out.steps
        );
    }
}
