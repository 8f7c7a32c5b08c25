//! How each pass over the particles is shared among the threads.
//!
//! A pass (kick-drift, pair forces, walls, list build) is cut into tasks of [`CHUNK`]
//! consecutive places, the same cut in every pass. While the engine steps, a [`Team`] of
//! threads stays awake: between passes the helpers spin, then yield, and park only after
//! 200 µs, because on this kind of host a parked thread takes tens of microseconds to wake,
//! and a step has three passes in about a millisecond. (With rayon, whose idle threads sleep
//! after a few microseconds, two threads spent ~15% of their time asleep between passes.)
//!
//! Thread `k` of `T` has a home: the `k`-th of `T` runs of consecutive tasks. It takes its
//! home tasks first, front to back, then helps the other threads from the back of their runs,
//! so a thread mostly touches the same particles pass after pass, and the threads stay
//! balanced when a run costs more or a core is slowed.
//!
//! When the cores are shared (docs/decisions/0012) the team must not cost more than it buys:
//! a helper *joins* a pass only if it gets there while the pass is open, and the calling
//! thread closes the pass once every task is claimed, so a pass never waits for a helper
//! that the scheduler has not run (it waits only for tasks already under way). And the
//! calling thread's [`Governor`] judges the team over windows of 20 ms: from what the
//! helpers bought by its own count (its busy time, their share of the tasks, its waiting)
//! and, when that is in doubt, from the rate of tasks timed alone against the rate on the
//! team; when the team loses, the passes run on the calling thread alone (the helpers park
//! and leave the core to whoever else needs it), and the team is tried again after a wait
//! that doubles while it keeps losing.
//!
//! What a task computes never depends on which thread computes it, and results come back in
//! task order, so trajectories stay bit-identical for any number of threads, and whether a
//! pass ran on the team or on one thread.

use std::cell::{Cell, RefCell};
use std::hint::spin_loop;
use std::panic::{AssertUnwindSafe, catch_unwind, resume_unwind};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// Particles per task of a pass (`run`); fixed, so that the work split never depends on the
/// thread count.
pub const CHUNK: usize = 256;

/// `work(index, task)` for every task, shared among the threads of the current [`Team`] (in
/// this thread alone outside one, or while the team's helpers buy too little); the outputs
/// in task order.
pub(crate) fn run<T, O, F>(tasks: Vec<T>, work: F) -> Vec<O>
where
    T: Send,
    O: Send,
    F: Fn(usize, T) -> O + Sync,
{
    let team = CURRENT.with(|c| c.get());
    let n = tasks.len();
    // SAFETY: CURRENT is set only by `Team::scope`, for the calling thread, while the team
    // it points to is alive on that thread's stack.
    let team = match unsafe { team.as_ref() } {
        Some(t) if t.threads > 1 && n > 1 => t,
        _ => {
            return tasks
                .into_iter()
                .enumerate()
                .map(|(c, t)| work(c, t))
                .collect();
        }
    };
    let start = Instant::now();
    if !GOVERNOR.with(|g| g.borrow_mut().team(start)) {
        let out = tasks
            .into_iter()
            .enumerate()
            .map(|(c, t)| work(c, t))
            .collect();
        GOVERNOR.with(|g| g.borrow_mut().alone(Instant::now(), n));
        return out;
    }
    let threads = team.threads;
    let inputs: Vec<Mutex<Option<T>>> = tasks.into_iter().map(|t| Mutex::new(Some(t))).collect();
    let outputs: Vec<Mutex<Option<O>>> = (0..n).map(|_| Mutex::new(None)).collect();
    let homes: Vec<Home> = (0..threads)
        .map(|k| Home::new(k * n / threads, (k + 1) * n / threads))
        .collect();
    let helped = AtomicUsize::new(0);
    let one = |k: usize, c: usize| {
        let task = lock(&inputs[c]).take().expect("each task is claimed once");
        *lock(&outputs[c]) = Some(work(c, task));
        if k > 0 {
            helped.fetch_add(1, Ordering::Relaxed);
        }
    };
    let waited = team.each(&|k| {
        while let Some(c) = homes[k].front() {
            one(k, c);
        }
        for other in 1..threads {
            let home = &homes[(k + other) % threads];
            while let Some(c) = home.back() {
                one(k, c);
            }
        }
    });
    let wall = start.elapsed();
    GOVERNOR.with(|g| {
        g.borrow_mut().record(
            Instant::now(),
            Pass {
                tasks: n,
                helped: helped.into_inner(),
                wall,
                waited,
            },
        )
    });
    outputs
        .into_iter()
        .map(|o| {
            o.into_inner()
                .unwrap_or_else(|e| e.into_inner())
                .expect("every task was run")
        })
        .collect()
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

thread_local! {
    static CURRENT: Cell<*const Team> = const { Cell::new(std::ptr::null()) };
    /// What the team bought this thread lately; kept across teams, because an engine starts
    /// a team per call to `run_steps`, and the cores' sharing outlives a call.
    static GOVERNOR: RefCell<Governor> = RefCell::new(Governor::default());
}

/// The job of one pass, called once on every thread of the team with the thread's index.
type Job<'a> = dyn Fn(usize) + Sync + 'a;

/// The low bits of [`Team::state`]: helpers that joined the current pass.
const JOINED: u64 = 0x7fff;
/// Set once the current pass takes no more helpers.
const CLOSED: u64 = 0x8000;
/// The pass number sits above the bits of [`JOINED`] and [`CLOSED`].
const PASS: u32 = 16;

/// Threads that stay awake between the passes of [`Team::scope`] (see [`Idle`]).
pub(crate) struct Team {
    threads: usize,
    /// The pass number (bumped once per pass, `<< PASS`), whether the pass is closed, and how
    /// many helpers joined it. A helper joins by one compare-and-swap on an open pass it has
    /// not seen; the calling thread closes the pass when no task is left to claim.
    state: AtomicU64,
    job: Mutex<Option<JobRef>>,
    /// Helpers that joined the current pass and are done with it.
    left: AtomicUsize,
    panicked: AtomicBool,
    stop: AtomicBool,
    /// Helpers that gave up waiting awake and are parked (see [`Idle`]).
    parked: AtomicUsize,
    helpers: Mutex<Vec<std::thread::Thread>>,
}

/// A job borrowed for one pass. `Team::each` does not return before every helper that joined
/// the pass is done with it, and a helper calls it only after joining an open pass, which is
/// what makes the erased lifetime sound.
#[derive(Clone, Copy)]
struct JobRef(*const Job<'static>);

// SAFETY: the pointee is `Sync`, and it is only called while `Team::each` keeps it alive.
unsafe impl Send for JobRef {}

impl Team {
    /// Runs `body` on this thread with `threads - 1` helpers; [`run`] inside it shares its
    /// tasks among all `threads`.
    pub(crate) fn scope<R>(threads: usize, body: impl FnOnce() -> R) -> R {
        let threads = threads.clamp(1, JOINED as usize);
        let team = Team {
            threads,
            state: AtomicU64::new(0),
            job: Mutex::new(None),
            left: AtomicUsize::new(0),
            panicked: AtomicBool::new(false),
            stop: AtomicBool::new(false),
            parked: AtomicUsize::new(0),
            helpers: Mutex::new(Vec::new()),
        };
        let previous = CURRENT.with(|c| c.replace(&team));
        struct Restore(*const Team);
        impl Drop for Restore {
            fn drop(&mut self) {
                CURRENT.with(|c| c.set(self.0));
            }
        }
        let _restore = Restore(previous);
        if threads == 1 {
            return body();
        }
        std::thread::scope(|s| {
            for k in 1..threads {
                let team = &team;
                let h = s.spawn(move || team.help(k));
                lock(&team.helpers).push(h.thread().clone());
            }
            struct Stop<'a>(&'a Team);
            impl Drop for Stop<'_> {
                fn drop(&mut self) {
                    self.0.stop.store(true, Ordering::SeqCst);
                    self.0.wake();
                }
            }
            let _stop = Stop(&team);
            body()
        })
    }

    /// A helper's loop: wait for an open pass, join it, do its part, report.
    fn help(&self, k: usize) {
        let mut seen = 0;
        let mut idle = Idle::default();
        loop {
            if self.stop.load(Ordering::SeqCst) {
                return;
            }
            let s = self.state.load(Ordering::SeqCst);
            let pass = s >> PASS;
            if pass == seen || s & CLOSED != 0 {
                // Nothing new, or a pass that closed before this thread got there.
                seen = pass;
                if idle.wait() {
                    // Announce, then look again: `each` bumps the pass before it reads
                    // `parked` (all SeqCst), so either this sees the new pass or `each`
                    // unparks us.
                    self.parked.fetch_add(1, Ordering::SeqCst);
                    if self.state.load(Ordering::SeqCst) >> PASS == seen
                        && !self.stop.load(Ordering::SeqCst)
                    {
                        std::thread::park_timeout(Duration::from_millis(100));
                    }
                    self.parked.fetch_sub(1, Ordering::SeqCst);
                }
                continue;
            }
            if self
                .state
                .compare_exchange(s, s + 1, Ordering::SeqCst, Ordering::SeqCst)
                .is_err()
            {
                continue;
            }
            seen = pass;
            let job = lock(&self.job).expect("an open pass has a job");
            // SAFETY: `each` keeps the job alive until `left` counts this helper.
            let f = unsafe { &*job.0 };
            if catch_unwind(AssertUnwindSafe(|| f(k))).is_err() {
                self.panicked.store(true, Ordering::Release);
            }
            self.left.fetch_add(1, Ordering::AcqRel);
            idle = Idle::default();
        }
    }

    /// Calls `job(0)` on this thread and `job(k)` on every helper `k` that joins before this
    /// thread is done with its part (which includes claiming every task left), and returns
    /// when all who joined are done, with the time it waited for them; a panic in any of them
    /// is raised here after all are done.
    fn each(&self, job: &Job<'_>) -> Duration {
        // SAFETY: only the lifetime is erased; see `JobRef`.
        let erased: *const Job<'static> = unsafe { std::mem::transmute(job as *const Job<'_>) };
        *lock(&self.job) = Some(JobRef(erased));
        self.left.store(0, Ordering::SeqCst);
        let next = ((self.state.load(Ordering::SeqCst) >> PASS) + 1) << PASS;
        self.state.store(next, Ordering::SeqCst);
        if self.parked.load(Ordering::SeqCst) > 0 {
            self.wake();
        }
        let mine = catch_unwind(AssertUnwindSafe(|| job(0)));
        let joined = (self.state.fetch_or(CLOSED, Ordering::SeqCst) & JOINED) as usize;
        let mut waited = Duration::ZERO;
        if self.left.load(Ordering::Acquire) < joined {
            let t = Instant::now();
            let mut idle = Idle::default();
            while self.left.load(Ordering::Acquire) < joined {
                // The helpers are working, so this thread never parks; it keeps yielding.
                let _ = idle.wait();
            }
            waited = t.elapsed();
        }
        *lock(&self.job) = None;
        if let Err(p) = mine {
            resume_unwind(p);
        }
        if self.panicked.swap(false, Ordering::AcqRel) {
            panic!("a thread of the team panicked");
        }
        waited
    }

    fn wake(&self) {
        for t in lock(&self.helpers).iter() {
            t.unpark();
        }
    }
}

/// What one pass on the team cost, as the calling thread saw it.
#[derive(Clone, Copy, Debug)]
struct Pass {
    tasks: usize,
    /// Tasks the helpers ran.
    helped: usize,
    /// The whole pass.
    wall: Duration,
    /// Waiting for helpers at its end, all tasks claimed.
    waited: Duration,
}

/// The team buys less than this by the estimate of [`Governor::record`] (its speed over what
/// the calling thread alone would do in the same time): the calling thread runs the passes
/// alone at once. Two threads alone on two cores measure ~1.9 by this estimate.
const WORTH: f64 = 1.15;
/// Below this estimate the team may still be losing (the estimate takes the calling
/// thread's speed for what it would be alone, and on a shared host that thread gets more of
/// a core once its helpers park): the governor then times a window alone now and then.
const DOUBT: f64 = 1.6;
/// Passes alone replace a team in doubt if they reach this share of its rate (the team must
/// buy more than ~11% to keep a second core busy)...
const ALONE_IF: f64 = 0.9;
/// ...and a team replaces passes alone if it beats their rate by this much.
const TEAM_IF: f64 = 1.25;
/// The rates are measured over windows of this much time...
const WINDOW: Duration = Duration::from_millis(20);
/// ...and the mode that runs is tried against the other after this long, doubled after each
/// trial it wins, up to [`LONGEST`], so that trials cost ~1% of the time.
const FIRST: Duration = Duration::from_millis(100);
const LONGEST: Duration = Duration::from_millis(3200);

/// How the passes run: on the team, or on the calling thread alone.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Mode {
    Team,
    Alone,
}

/// Decides whether the next pass runs on the team or on the calling thread alone, from the
/// rate of tasks each mode achieved over its last [`WINDOW`] and, on the team, from the
/// estimate of what the helpers bought ([`Governor::record`]).
#[derive(Debug)]
struct Governor {
    /// The mode that runs between trials, and the one running now (the other during a trial).
    incumbent: Mode,
    now: Mode,
    /// The incumbent's rate (tasks per second) over its last full window.
    incumbent_rate: f64,
    /// The next trial of the other mode; the wait before the one after, if it loses.
    trial_at: Option<Instant>,
    backoff: Duration,
    /// The current window: when it started, its tasks, and on the team the estimate's sums.
    start: Option<Instant>,
    tasks: usize,
    helped: usize,
    wall: Duration,
    waited: Duration,
    /// Tests of the sharing itself keep the team regardless.
    always: bool,
}

impl Default for Governor {
    fn default() -> Self {
        Governor {
            incumbent: Mode::Team,
            now: Mode::Team,
            incumbent_rate: 0.0,
            trial_at: None,
            backoff: FIRST,
            start: None,
            tasks: 0,
            helped: 0,
            wall: Duration::ZERO,
            waited: Duration::ZERO,
            always: false,
        }
    }
}

impl Governor {
    /// Whether the pass starting `now` runs on the team.
    fn team(&mut self, now: Instant) -> bool {
        self.start.get_or_insert(now);
        self.always || self.now == Mode::Team
    }

    /// Adds a pass run alone.
    fn alone(&mut self, now: Instant, tasks: usize) {
        self.tasks += tasks;
        self.close(now);
    }

    /// Adds a pass run on the team. The calling thread ran `tasks - helped` of the tasks in
    /// `wall - waited`, so alone it would have taken about `(wall - waited) tasks / (tasks -
    /// helped)`; the team's estimated gain is that over `wall`.
    fn record(&mut self, now: Instant, p: Pass) {
        self.tasks += p.tasks;
        self.helped += p.helped;
        self.wall += p.wall;
        self.waited += p.waited;
        self.close(now);
    }

    /// At the end of a window, judges it: a trial that ends hands over to the mode that did
    /// better; a team that loses by its own estimate steps aside at once; a team in doubt, or
    /// passes alone, are tried against the other mode when the trial is due.
    fn close(&mut self, now: Instant) {
        let start = *self.start.get_or_insert(now);
        let span = now.saturating_duration_since(start);
        if span < WINDOW || self.always {
            return;
        }
        let rate = self.tasks as f64 / span.as_secs_f64();
        let gain = (self.now == Mode::Team).then(|| {
            let mine = (self.tasks - self.helped).max(1) as f64;
            let busy = self.wall.saturating_sub(self.waited).as_secs_f64();
            busy * self.tasks as f64 / mine / self.wall.as_secs_f64().max(1e-9)
        });
        if self.now != self.incumbent {
            let wins = match self.now {
                Mode::Alone => rate >= ALONE_IF * self.incumbent_rate,
                Mode::Team => {
                    rate >= TEAM_IF * self.incumbent_rate && gain.is_some_and(|g| g >= WORTH)
                }
            };
            if wins {
                self.incumbent = self.now;
                self.incumbent_rate = rate;
                self.backoff = FIRST;
            } else {
                self.now = self.incumbent;
                self.backoff = (2 * self.backoff).min(LONGEST);
            }
            self.trial_at = Some(now + self.backoff);
        } else if gain.is_some_and(|g| g < WORTH) {
            (self.incumbent, self.now) = (Mode::Alone, Mode::Alone);
            self.incumbent_rate = rate / gain.unwrap_or(1.0).max(0.1);
            self.backoff = FIRST;
            self.trial_at = Some(now + self.backoff);
        } else {
            self.incumbent_rate = rate;
            let doubt = gain.is_none_or(|g| g < DOUBT);
            match self.trial_at {
                None => self.trial_at = Some(now + self.backoff),
                Some(t) if doubt && now >= t => {
                    self.now = match self.incumbent {
                        Mode::Team => Mode::Alone,
                        Mode::Alone => Mode::Team,
                    };
                }
                Some(_) => {}
            }
        }
        self.start = Some(now);
        (self.tasks, self.helped) = (0, 0);
        (self.wall, self.waited) = (Duration::ZERO, Duration::ZERO);
    }
}

/// Waiting between passes: spin for [`SPIN`], then yield the core, and after [`PARK`] say it is
/// time to park. The gaps between the passes of a step are a few to a few tens of
/// microseconds, so the team stays awake through a step; a longer wait (the serial part of a
/// list build, the time between calls to `run_steps`, passes run alone by the [`Governor`],
/// or a host running more threads than it has cores) parks the helper, so an oversubscribed
/// host does not spend its cores spinning.
#[derive(Default)]
struct Idle {
    spins: u32,
    since: Option<Instant>,
}

/// How long a waiting thread spins before it yields.
const SPIN: Duration = Duration::from_micros(SPIN_US);
/// How long a waiting helper stays awake before it parks.
const PARK: Duration = Duration::from_micros(PARK_US);
const SPIN_US: u64 = 50;
const PARK_US: u64 = 200;

impl Idle {
    /// Waits a moment; true once the wait has lasted [`PARK`].
    fn wait(&mut self) -> bool {
        self.spins = self.spins.wrapping_add(1);
        let since = *self.since.get_or_insert_with(Instant::now);
        // Reading the clock costs about as much as a few dozen spins.
        if !self.spins.is_multiple_of(32) {
            spin_loop();
            return false;
        }
        let waited = since.elapsed();
        if waited < SPIN {
            spin_loop();
            return false;
        }
        std::thread::yield_now();
        waited > PARK
    }
}

/// The unclaimed tasks `front..back` of one thread's home, packed in one word so that a claim
/// from either end is one compare-and-swap.
struct Home(AtomicU64);

impl Home {
    fn new(front: usize, back: usize) -> Self {
        Home(AtomicU64::new(pack(front, back)))
    }

    /// Claims the first unclaimed task, for the home's own thread.
    fn front(&self) -> Option<usize> {
        self.claim(|f, b| (f < b).then_some((f, pack(f + 1, b))))
    }

    /// Claims the last unclaimed task, for a helping thread.
    fn back(&self) -> Option<usize> {
        self.claim(|f, b| (f < b).then_some((b - 1, pack(f, b - 1))))
    }

    fn claim(&self, take: impl Fn(usize, usize) -> Option<(usize, u64)>) -> Option<usize> {
        let mut now = self.0.load(Ordering::Acquire);
        loop {
            let (f, b) = unpack(now);
            let (task, next) = take(f, b)?;
            match self
                .0
                .compare_exchange_weak(now, next, Ordering::AcqRel, Ordering::Acquire)
            {
                Ok(_) => return Some(task),
                Err(seen) => now = seen,
            }
        }
    }
}

fn pack(front: usize, back: usize) -> u64 {
    (front as u64) | ((back as u64) << 32)
}

fn unpack(w: u64) -> (usize, usize) {
    ((w & 0xffff_ffff) as usize, (w >> 32) as usize)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The tests of the sharing itself must not depend on how busy the host is.
    fn keep_the_team() {
        GOVERNOR.with(|g| g.borrow_mut().always = true);
    }

    fn pass(tasks: usize, helped: usize, wall_us: u64, waited_us: u64) -> Pass {
        Pass {
            tasks,
            helped,
            wall: Duration::from_micros(wall_us),
            waited: Duration::from_micros(waited_us),
        }
    }

    /// Runs passes of 20 tasks from `now` until `until` in a world where a pass costs
    /// `team` on the team and `alone_us` alone; gives each pass's start and mode.
    fn simulate(
        g: &mut Governor,
        now: &mut Instant,
        until: Instant,
        team: Pass,
        alone_us: u64,
    ) -> Vec<(Instant, Mode)> {
        let mut log = Vec::new();
        while *now < until {
            let at = *now;
            if g.team(at) {
                *now += team.wall;
                g.record(*now, team);
                log.push((at, Mode::Team));
            } else {
                *now += Duration::from_micros(alone_us);
                g.alone(*now, team.tasks);
                log.push((at, Mode::Alone));
            }
        }
        log
    }

    /// When each run of passes in a mode other than `usual` started, and how long it lasted.
    fn excursions(log: &[(Instant, Mode)], usual: Mode) -> Vec<(Instant, Duration)> {
        let mut out: Vec<(Instant, Duration)> = Vec::new();
        let mut open: Option<Instant> = None;
        for &(t, m) in log {
            match (m == usual, open) {
                (false, None) => open = Some(t),
                (true, Some(s)) => {
                    out.push((s, t - s));
                    open = None;
                }
                _ => {}
            }
        }
        out
    }

    #[test]
    fn a_team_on_free_cores_is_never_set_aside() {
        let mut g = Governor::default();
        let mut now = Instant::now();
        let until = now + Duration::from_secs(5);
        // Half the tasks on the helper, little waiting: an estimated gain of 1.9.
        let log = simulate(&mut g, &mut now, until, pass(20, 10, 500, 25), 950);
        assert!(log.iter().all(|&(_, m)| m == Mode::Team));
    }

    #[test]
    fn a_collapsed_team_steps_aside_at_once_and_is_tried_again_ever_less_often() {
        let mut g = Governor::default();
        let t0 = Instant::now();
        let mut now = t0;
        // A helper the scheduler keeps off the core: it takes a quarter of the tasks, and the
        // calling thread waits a third of the pass for tasks it holds (estimated gain 0.89);
        // alone, the pass takes 400 µs.
        let log = simulate(
            &mut g,
            &mut now,
            t0 + Duration::from_secs(8),
            pass(20, 5, 600, 200),
            400,
        );
        assert_eq!(log[0].1, Mode::Team);
        let first_alone = log.iter().find(|&&(_, m)| m == Mode::Alone).unwrap().0;
        assert!(first_alone - t0 <= WINDOW + Duration::from_millis(1));
        let trials = excursions(
            &log[log.iter().position(|&(t, _)| t == first_alone).unwrap()..],
            Mode::Alone,
        );
        let gaps: Vec<u128> = trials
            .windows(2)
            .map(|w| (w[1].0 - w[0].0).as_millis())
            .collect();
        // Each trial is one window on the team, then twice the wait of the one before.
        for (gap, want) in gaps.iter().zip([200, 400, 800, 1600, 3200]) {
            assert!(gap.abs_diff(want + 20) <= 3, "{gaps:?}");
        }
        assert!(gaps.len() >= 4, "{gaps:?}");
        for (_, d) in &trials {
            assert!(*d <= WINDOW + Duration::from_millis(1), "{trials:?}");
        }
    }

    #[test]
    fn a_team_in_doubt_is_timed_against_passes_alone_and_loses_to_them() {
        let mut g = Governor::default();
        let t0 = Instant::now();
        let mut now = t0;
        // Estimated gain 1.31, but alone the thread gets more of the core: 500 µs alone
        // against 600 µs on the team.
        let log = simulate(
            &mut g,
            &mut now,
            t0 + Duration::from_secs(4),
            pass(20, 6, 600, 50),
            500,
        );
        let late: Vec<_> = log
            .iter()
            .filter(|&&(t, _)| t - t0 > Duration::from_millis(500))
            .collect();
        let alone = late.iter().filter(|&&&(_, m)| m == Mode::Alone).count();
        assert!(alone * 100 >= 95 * late.len(), "{alone} of {}", late.len());
        // The cores come free: the next trial of the team wins it back for good.
        let log = simulate(
            &mut g,
            &mut now,
            t0 + Duration::from_secs(12),
            pass(20, 10, 500, 25),
            950,
        );
        let back = log.iter().position(|&(_, m)| m == Mode::Team).unwrap();
        assert!(log[back..].iter().all(|&(_, m)| m == Mode::Team));
    }

    #[test]
    fn every_task_runs_once_and_outputs_come_back_in_task_order() {
        for threads in [1, 2, 3, 5] {
            Team::scope(threads, || {
                for n in [0, 1, 2, 7, 64] {
                    let tasks: Vec<usize> = (0..n).map(|c| 10 * c).collect();
                    let out = run(tasks, |c, t| (c, t + 1));
                    let want: Vec<(usize, usize)> = (0..n).map(|c| (c, 10 * c + 1)).collect();
                    assert_eq!(out, want, "{threads} threads, {n} tasks");
                }
            });
        }
    }

    #[test]
    fn the_work_is_shared_among_the_team() {
        keep_the_team();
        let seen = Mutex::new(std::collections::HashSet::new());
        Team::scope(2, || {
            let tasks: Vec<usize> = (0..64).collect();
            run(tasks, |_, _| {
                lock(&seen).insert(std::thread::current().id());
                std::thread::sleep(std::time::Duration::from_millis(2));
            });
        });
        assert_eq!(lock(&seen).len(), 2);
    }

    #[test]
    fn a_parked_helper_is_woken_by_the_next_pass() {
        keep_the_team();
        Team::scope(2, || {
            for gap_us in [0, 50, 150, 400, 3000, 20000] {
                // Longer than PARK from 400 µs on: the helper parks in the gap.
                std::thread::sleep(std::time::Duration::from_micros(gap_us));
                let seen = Mutex::new(std::collections::HashSet::new());
                // 16 ms of work, far less than the 100 ms a parked helper waits unless woken.
                run((0..32).collect(), |_, _: usize| {
                    lock(&seen).insert(std::thread::current().id());
                    std::thread::sleep(std::time::Duration::from_micros(500));
                });
                assert_eq!(lock(&seen).len(), 2, "after a gap of {gap_us} µs");
            }
        });
    }

    #[test]
    fn a_panic_in_a_task_reaches_the_caller_and_the_team_ends() {
        let r = catch_unwind(|| {
            Team::scope(2, || {
                run((0..8).collect(), |c, _: usize| {
                    if c == 7 {
                        panic!("task 7");
                    }
                })
            })
        });
        assert!(r.is_err());
    }

    #[test]
    fn a_home_is_claimed_from_both_ends_without_overlap() {
        let h = Home::new(3, 7);
        assert_eq!(h.front(), Some(3));
        assert_eq!(h.back(), Some(6));
        assert_eq!(h.back(), Some(5));
        assert_eq!(h.front(), Some(4));
        assert_eq!(h.front(), None);
        assert_eq!(h.back(), None);
    }
}
