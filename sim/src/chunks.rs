//! How each pass over the particles is shared among the threads.
//!
//! A pass (kick-drift, pair forces, gather, list build) is cut into tasks of [`CHUNK`]
//! consecutive places, the same cut in every pass. While the engine steps, a [`Team`] of
//! threads stays awake: between passes the helpers spin (then yield) instead of sleeping,
//! because on this kind of host a sleeping thread takes tens of microseconds to wake, and a
//! step has three passes in about a millisecond. (With rayon, whose idle threads sleep after a
//! few microseconds, two threads spent ~15% of their time asleep between passes.)
//!
//! Thread `k` of `T` has a home: the `k`-th of `T` runs of consecutive tasks. It takes its
//! home tasks first, front to back, then helps the other threads from the back of their runs,
//! so a thread mostly touches the same particles pass after pass, and the threads stay
//! balanced when a run costs more or a core is slowed.
//!
//! What a task computes never depends on which thread computes it, and results come back in
//! task order, so trajectories stay bit-identical for any number of threads.
//!
//! [`CHUNK`]: crate::neighbor::CHUNK

use std::cell::Cell;
use std::hint::spin_loop;
use std::panic::{AssertUnwindSafe, catch_unwind, resume_unwind};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};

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

/// Threads that stay awake between passes for the length of [`Team::scope`].
pub(crate) struct Team {
    threads: usize,
    /// Bumped once per pass; helpers start the pass when they see it change.
    pass: AtomicU64,
    job: Mutex<Option<JobRef>>,
    /// Helpers done with the current pass.
    done: AtomicUsize,
    panicked: AtomicBool,
    stop: AtomicBool,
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
                s.spawn(move || team.help(k));
            }
            struct Stop<'a>(&'a Team);
            impl Drop for Stop<'_> {
                fn drop(&mut self) {
                    self.0.stop.store(true, Ordering::Release);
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
                if self.stop.load(Ordering::Acquire) {
                    return;
                }
                idle.wait();
                now = self.pass.load(Ordering::Acquire);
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
        self.pass.fetch_add(1, Ordering::AcqRel);
        let mine = catch_unwind(AssertUnwindSafe(|| job(0)));
        let mut idle = Idle::default();
        while self.done.load(Ordering::Acquire) < self.threads - 1 {
            idle.wait();
        }
        *lock(&self.job) = None;
        if let Err(p) = mine {
            resume_unwind(p);
        }
        if self.panicked.swap(false, Ordering::AcqRel) {
            panic!("a thread of the team panicked");
        }
    }
}

/// Waiting without sleeping: spin a little, then yield the core (so that a host running more
/// threads than cores still makes progress) but never block.
#[derive(Default)]
struct Idle(u32);

impl Idle {
    fn wait(&mut self) {
        if self.0 < 1 << 12 {
            self.0 += 1;
            spin_loop();
        } else {
            std::thread::yield_now();
        }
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
