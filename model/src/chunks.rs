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
//! What a task computes never depends on which thread computes it, and results come back in
//! task order, so trajectories stay bit-identical for any number of threads.

use std::cell::Cell;
use std::hint::spin_loop;
use std::panic::{AssertUnwindSafe, catch_unwind, resume_unwind};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};

/// Particles per task of a pass (`run`); fixed, so that the work split never depends on the
/// thread count.
pub const CHUNK: usize = 256;

/// `work(index, task)` for every task, shared among the threads of the current [`Team`] (in
/// this thread alone outside one); the outputs in task order.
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
    let threads = team.threads;
    let inputs: Vec<Mutex<Option<T>>> = tasks.into_iter().map(|t| Mutex::new(Some(t))).collect();
    let outputs: Vec<Mutex<Option<O>>> = (0..n).map(|_| Mutex::new(None)).collect();
    let homes: Vec<Home> = (0..threads)
        .map(|k| Home::new(k * n / threads, (k + 1) * n / threads))
        .collect();
    let one = |c: usize| {
        let task = lock(&inputs[c]).take().expect("each task is claimed once");
        *lock(&outputs[c]) = Some(work(c, task));
    };
    team.each(&|k| {
        while let Some(c) = homes[k].front() {
            one(c);
        }
        for other in 1..threads {
            let home = &homes[(k + other) % threads];
            while let Some(c) = home.back() {
                one(c);
            }
        }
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
}

/// The job of one pass, called once on every thread of the team with the thread's index.
type Job<'a> = dyn Fn(usize) + Sync + 'a;

/// Threads that stay awake between the passes of [`Team::scope`] (see [`Idle`]).
pub(crate) struct Team {
    threads: usize,
    /// Bumped once per pass; helpers start the pass when they see it change.
    pass: AtomicU64,
    job: Mutex<Option<JobRef>>,
    /// Helpers done with the current pass.
    done: AtomicUsize,
    panicked: AtomicBool,
    stop: AtomicBool,
    /// Helpers that gave up waiting awake and are parked (see [`Idle`]).
    parked: AtomicUsize,
    helpers: Mutex<Vec<std::thread::Thread>>,
}

/// A job borrowed for one pass. `Team::each` does not return before every helper is done with
/// it, which is what makes the erased lifetime sound.
#[derive(Clone, Copy)]
struct JobRef(*const Job<'static>);

// SAFETY: the pointee is `Sync`, and it is only called while `Team::each` keeps it alive.
unsafe impl Send for JobRef {}

impl Team {
    /// Runs `body` on this thread with `threads - 1` helpers; [`run`] inside it shares its
    /// tasks among all `threads`.
    pub(crate) fn scope<R>(threads: usize, body: impl FnOnce() -> R) -> R {
        let threads = threads.max(1);
        let team = Team {
            threads,
            pass: AtomicU64::new(0),
            job: Mutex::new(None),
            done: AtomicUsize::new(0),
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

    /// A helper's loop: wait for a pass, do its part, report.
    fn help(&self, k: usize) {
        let mut seen = 0;
        loop {
            let mut now = self.pass.load(Ordering::Acquire);
            let mut idle = Idle::default();
            while now == seen {
                if self.stop.load(Ordering::SeqCst) {
                    return;
                }
                if idle.wait() {
                    // Announce, then look again: `each` bumps `pass` before it reads `parked`
                    // (all SeqCst), so either this sees the new pass or `each` unparks us.
                    self.parked.fetch_add(1, Ordering::SeqCst);
                    if self.pass.load(Ordering::SeqCst) == seen && !self.stop.load(Ordering::SeqCst)
                    {
                        std::thread::park_timeout(std::time::Duration::from_millis(100));
                    }
                    self.parked.fetch_sub(1, Ordering::SeqCst);
                }
                now = self.pass.load(Ordering::SeqCst);
            }
            seen = now;
            let job = lock(&self.job).expect("a pass has a job");
            // SAFETY: `each` keeps the job alive until `done` counts this helper.
            let f = unsafe { &*job.0 };
            if catch_unwind(AssertUnwindSafe(|| f(k))).is_err() {
                self.panicked.store(true, Ordering::Release);
            }
            self.done.fetch_add(1, Ordering::AcqRel);
        }
    }

    /// Calls `job(k)` on every thread `k` of the team (this one is 0) and returns when all
    /// are done; a panic in any of them is raised here after all are done.
    fn each(&self, job: &Job<'_>) {
        // SAFETY: only the lifetime is erased; see `JobRef`.
        let erased: *const Job<'static> = unsafe { std::mem::transmute(job as *const Job<'_>) };
        *lock(&self.job) = Some(JobRef(erased));
        self.done.store(0, Ordering::Release);
        self.pass.fetch_add(1, Ordering::SeqCst);
        if self.parked.load(Ordering::SeqCst) > 0 {
            self.wake();
        }
        let mine = catch_unwind(AssertUnwindSafe(|| job(0)));
        let mut idle = Idle::default();
        while self.done.load(Ordering::Acquire) < self.threads - 1 {
            // The helpers are working, so this thread never parks; it keeps yielding.
            let _ = idle.wait();
        }
        *lock(&self.job) = None;
        if let Err(p) = mine {
            resume_unwind(p);
        }
        if self.panicked.swap(false, Ordering::AcqRel) {
            panic!("a thread of the team panicked");
        }
    }

    fn wake(&self) {
        for t in lock(&self.helpers).iter() {
            t.unpark();
        }
    }
}

/// Waiting between passes: spin for [`SPIN`], then yield the core, and after [`PARK`] say it is
/// time to park. The gaps between the passes of a step are a few to a few tens of
/// microseconds, so the team stays awake through a step; a longer wait (the serial part of a
/// list build, the time between calls to `run_steps`, or a host running more threads than it
/// has cores) parks the helper, so an oversubscribed host does not spend its cores spinning.
#[derive(Default)]
struct Idle {
    spins: u32,
    since: Option<std::time::Instant>,
}

/// How long a waiting thread spins before it yields.
const SPIN: std::time::Duration = std::time::Duration::from_micros(SPIN_US);
/// How long a waiting helper stays awake before it parks.
const PARK: std::time::Duration = std::time::Duration::from_micros(PARK_US);
const SPIN_US: u64 = 50;
const PARK_US: u64 = 200;

impl Idle {
    /// Waits a moment; true once the wait has lasted [`PARK`].
    fn wait(&mut self) -> bool {
        self.spins = self.spins.wrapping_add(1);
        let since = *self.since.get_or_insert_with(std::time::Instant::now);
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
