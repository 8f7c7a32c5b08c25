//! Benchmark of every analysis on long synthetic inputs, streamed: time and peak heap.
//!
//! `cargo bench -p granrot-tools --bench analysis -- [--snapshots N] [--slices N]
//! [--particles N]` (defaults 400000 snapshots x 320 slices, 60000 particles). The slice
//! history is generated snapshot by snapshot (a periodic run with eight bands of which one
//! vanishes half-way, slowly drifting), so neither the generator nor the analyses hold it.
//! Peak heap is measured by a counting allocator, reset before each analysis.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use model::Rng;
use tools::merges::{EventParams, detect_events};
use tools::profile::{ProfileParams, SurfaceAccumulator};
use tools::render::{RenderParams, View, render};
use tools::scene::{AxialGrid, Container, FrameView, Species};
use tools::spacetime::{SpaceTimeAccumulator, SpaceTimeConfig};
use tools::synthetic::SyntheticHistory;
use tools::tracking::{BandTracker, TrackerParams};

struct Counting;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // SAFETY: forwarded unchanged to the system allocator.
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            let now = LIVE.fetch_add(layout.size(), Ordering::Relaxed) + layout.size();
            PEAK.fetch_max(now, Ordering::Relaxed);
        }
        p
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.dealloc(ptr, layout) };
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

fn measure<T>(name: &str, f: impl FnOnce() -> T) -> T {
    let base = LIVE.load(Ordering::Relaxed);
    PEAK.store(base, Ordering::Relaxed);
    let t = Instant::now();
    let out = f();
    let secs = t.elapsed().as_secs_f64();
    let peak = PEAK.load(Ordering::Relaxed).saturating_sub(base);
    println!(
        "{name:<44} {secs:>8.3} s   peak heap {:>9.2} MiB",
        peak as f64 / (1 << 20) as f64
    );
    out
}

fn history(snapshots: usize, slices: usize) -> SyntheticHistory {
    let length = 128.0;
    let grid =
        AxialGrid::new(-length / 2.0, length / slices as f64, slices, true).expect("valid grid");
    let turns = snapshots as f64 / 10.0;
    SyntheticHistory {
        grid,
        drift_speed: 0.0005,
        seed: 11,
        ..SyntheticHistory::eight_to_six(turns, turns / 2.0)
    }
}

fn bed(n: usize) -> (Container, Vec<[f64; 3]>, Vec<f64>, Vec<Species>) {
    // Run T's cylinder (L = 320, D = 32) about half full with a tilted surface.
    let c = Container::new(320.0, 32.0, false).expect("valid container");
    let mut rng = Rng::new(5);
    let (mut p, mut d, mut s) = (Vec::new(), Vec::new(), Vec::new());
    while p.len() < n {
        let x = (2.0 * rng.uniform() - 1.0) * 15.0;
        let z = (2.0 * rng.uniform() - 1.0) * 15.0;
        let y = (rng.uniform() - 0.5) * 318.0;
        if x * x + z * z > 15.0 * 15.0 || z > 0.3 * x {
            continue;
        }
        let big = rng.uniform() < 0.5;
        p.push([x, y, z]);
        d.push(if big { 1.3 } else { 1.0 });
        s.push(if big { Species::Big } else { Species::Small });
    }
    (c, p, d, s)
}

fn main() {
    let mut snapshots = 400_000usize;
    let mut slices = 320usize;
    let mut particles = 60_000usize;
    let args: Vec<String> = std::env::args().collect();
    let mut i = 1;
    while i < args.len() {
        let value = args.get(i + 1).and_then(|v| v.parse().ok());
        match (args[i].as_str(), value) {
            ("--snapshots", Some(v)) => snapshots = v,
            ("--slices", Some(v)) => slices = v,
            ("--particles", Some(v)) => particles = v,
            // `cargo bench` adds --bench; anything else unknown is ignored too.
            _ => {
                i += 1;
                continue;
            }
        }
        i += 2;
    }
    let h = history(snapshots, slices);
    println!(
        "synthetic record: {} snapshots x {} slices ({} turns), {} particles",
        h.snapshots(),
        slices,
        h.turns,
        particles
    );

    measure("generate only (baseline)", || {
        let mut sum = 0.0;
        h.for_each(|_, c| sum += c[0]);
        sum
    });
    let matrix = measure("spacetime (generate + accumulate 800x256)", || {
        let mut acc =
            SpaceTimeAccumulator::new(SpaceTimeConfig::new(0.0, h.turns), h.grid).expect("config");
        h.for_each(|t, c| acc.push(t, c).expect("push"));
        acc.finish()
    });
    measure("spacetime chart with axes, PNG", || {
        let style = tools::spacetime::SpaceTimeStyle {
            axes: true,
            title: "bench".into(),
            ..Default::default()
        };
        matrix
            .draw(tools::chart::Format::Png, &style, &Default::default())
            .expect("png")
            .len()
    });
    let report = measure("bands (generate + track, 1-turn windows)", || {
        let params = TrackerParams {
            sample_every: h.turns / 400.0,
            ..TrackerParams::default()
        };
        let mut t = BandTracker::new(params, h.grid).expect("params");
        h.for_each(|turn, c| t.push(turn, c).expect("push"));
        t.finish().expect("report")
    });
    let events = measure("merges (events from the tracking report)", || {
        detect_events(&report, &EventParams::default()).expect("events")
    });
    println!(
        "  -> bands {}, {} tracks, {} events",
        report.summary().table,
        report.tracks.len(),
        events.len()
    );

    let (c, p, d, s) = bed(particles);
    let frame = FrameView {
        positions: &p,
        diameters: &d,
        species: &s,
    };
    measure("profile (10 frames)", || {
        let mut acc = SurfaceAccumulator::new(c, ProfileParams::default()).expect("params");
        for _ in 0..10 {
            acc.add_frame(&frame).expect("frame");
        }
        acc.finish().fit_all.map(|f| f.angle_deg)
    });
    for (name, view) in [
        ("render above 1024x1024", View::Above { tilt_deg: 16.7 }),
        ("render below 1024x1024", View::Below),
        (
            "render oblique 1024x1024",
            View::Oblique {
                elevation_deg: 35.0,
                azimuth_deg: 25.0,
            },
        ),
    ] {
        let params = RenderParams {
            width: 1024,
            height: Some(1024),
            view,
            ..RenderParams::default()
        };
        let img = measure(name, || render(&c, &frame, &params).expect("render").0);
        let png = measure("  PNG encoding", || img.to_png(None).expect("png"));
        println!(
            "  -> {} x {} px, PNG {} bytes",
            img.width(),
            img.height(),
            png.len()
        );
    }
    if let Ok(status) = std::fs::read_to_string("/proc/self/status")
        && let Some(line) = status.lines().find(|l| l.starts_with("VmHWM"))
    {
        println!(
            "process peak resident memory: {}",
            line.trim_start_matches("VmHWM:").trim()
        );
    }
}
