//! The progress display of `granrot-sim` on stderr: a bar on a terminal, a plain line every
//! ~10 s otherwise (a log file or a batch job's output), nothing with `--quiet`. An
//! [`Observer`] that only reads [`Observer::progress`], so the run loop drives it like the
//! file and the live view.

use crate::run::Observer;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use model::Real;
use std::io::IsTerminal;

/// Progress on stderr: a bar on a terminal, a plain line every ~10 s otherwise.
pub struct Progress {
    bar: Option<ProgressBar>,
    plain: bool,
    last_line: f64,
    last_step: u64,
    n: usize,
    spt: f64,
    first: u64,
}

impl Progress {
    pub fn new(quiet: bool, n: usize, spt: f64, first: u64, total: u64) -> Self {
        let tty = std::io::stderr().is_terminal();
        let bar = (!quiet && tty).then(|| {
            let b =
                ProgressBar::with_draw_target(Some(total - first), ProgressDrawTarget::stderr());
            b.set_style(
                ProgressStyle::with_template("{bar:30.cyan/blue} {percent:>3}% {msg}")
                    .expect("valid template"),
            );
            b
        });
        Self {
            bar,
            plain: !quiet && !tty,
            last_line: -1e9,
            last_step: u64::MAX,
            n,
            spt,
            first,
        }
    }

    fn report(&mut self, step: u64, total: u64, wall: f64) {
        let done = step - self.first;
        let rate = if wall > 0.0 { done as f64 / wall } else { 0.0 };
        let eta = if rate > 0.0 {
            (total - step) as f64 / rate
        } else {
            0.0
        };
        let msg = format!(
            "turn {:.2}/{:.2}  {:.1} turns/min  {:.2} M particle-steps/s  ETA {}",
            step as f64 / self.spt,
            total as f64 / self.spt,
            60.0 * rate / self.spt,
            rate * self.n as f64 / 1e6,
            hms(eta)
        );
        if let Some(b) = &self.bar {
            b.set_position(done);
            b.set_message(msg);
        } else if self.plain
            && step != self.last_step
            && (wall - self.last_line >= 10.0 || step == total)
        {
            cmdline::note!("granrot-sim: {msg}");
            self.last_line = wall;
            self.last_step = step;
        }
    }

    pub fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

/// Seconds as h:mm:ss.
pub fn hms(s: f64) -> String {
    let s = s.max(0.0) as u64;
    format!("{}:{:02}:{:02}", s / 3600, s / 60 % 60, s % 60)
}

impl<R: Real> Observer<R> for Progress {
    fn progress(&mut self, step: u64, total: u64, wall: f64) {
        self.report(step, total, wall);
    }
}
