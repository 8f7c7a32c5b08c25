//! What the study writes: `results.json` (everything), `settings.csv` (one row per
//! setting), `table.md` (the tables of docs/ACCURACY.md) and the charts (PNG, SVG or both).
//! Everything is computed before the first file is written, and each file is written under
//! a temporary name and renamed, so an interrupted write leaves no half file.

use crate::error::{AccuracyError, Result};
use crate::study::Report;
use crate::study::charts;
use cmdline::Table;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use tools::chart::{Figures, Format};

fn fmt(x: f64, digits: usize) -> String {
    if !x.is_finite() {
        return "-".into();
    }
    if x != 0.0 && (x.abs() < 1e-3 || x.abs() >= 1e5) {
        format!("{x:.*e}", digits.saturating_sub(1))
    } else {
        format!("{x:.*}", digits)
    }
}

fn err(x: f64) -> String {
    if !x.is_finite() {
        "-".into()
    } else if x == 0.0 {
        "0".into()
    } else {
        format!("{x:.1e}")
    }
}

/// The observables' columns of the cost and the error tables.
const OBSERVABLES: [&str; 6] = ["T", "E_rot", "slope", "max ov", "mean ov", "var'"];

/// The markdown tables.
pub fn markdown(rep: &Report) -> String {
    let o = &rep.options;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Scene: {} ({} grains, D = {}, periodic), settled {} turns at dt {} (f64), then each \
         setting runs {} turns from that state, sampled every {} turn. One thread. Load \
         average {}. Study wall time {:.0} s.\n",
        o.scene.name,
        rep.particles,
        o.scene.diameter,
        o.settle_turns,
        o.default_dt,
        o.measure_turns,
        o.sample_turns,
        rep.load_average.as_deref().unwrap_or("unknown"),
        rep.wall_seconds
    );
    let _ = writeln!(
        s,
        "**Cost and observables** (cost: median of {} interleaved timings of {} steps each; \
         T = granular temperature, E_rot per grain, slope in degrees, overlaps relative, \
         var' = growth per turn of the axial concentration variance, P in energy per time):\n",
        o.repeats, o.timing_steps
    );
    let mut cost = Table::plain(
        [
            "setting",
            "M p-steps/s wall",
            "turns/h wall",
            "M p-steps/s CPU",
            "turns/h CPU",
        ]
        .into_iter()
        .chain(OBSERVABLES)
        .chain(["P_wall", "-P_diss/P_wall", "balance residual"]),
    );
    for r in &rep.rows {
        let mut label = r.label.clone();
        if r.is_default {
            label.push_str(" **(default)**");
        }
        if r.is_reference {
            label.push_str(" (reference)");
        }
        let c = &r.cost;
        let mut row = vec![
            label,
            fmt(c.particle_steps_per_second / 1e6, 2),
            fmt(c.turns_per_hour, 0),
            fmt(c.cpu_particle_steps_per_second / 1e6, 2),
            fmt(c.cpu_turns_per_hour, 0),
        ];
        match (&r.observables, &r.failure) {
            (Some(v), _) => row.extend([
                fmt(v.temperature, 4),
                fmt(v.rotational_energy, 4),
                fmt(v.slope_deg, 2),
                fmt(v.max_overlap, 3),
                fmt(v.mean_overlap, 4),
                fmt(v.variance_growth, 5),
                fmt(v.wall_power, 1),
                fmt(-v.dissipation / v.wall_power, 3),
                fmt(v.balance_residual, 3),
            ]),
            // The observables' cells stay empty.
            (None, f) => row.push(format!("stopped: {}", f.as_deref().unwrap_or("?"))),
        }
        cost.row(row);
    }
    s.push_str(&cost.markdown());
    s.push_str("\n**Relative errors against the reference** (smallest dt, f64); *twin* is the largest difference between the default setting and each of its twins (one grain 1e-9, 2e-9, ... faster at the start), the standard errors come from 5 consecutive blocks of the reference's samples; *pass* = every error within its tolerance or within ");
    let _ = write!(
        s,
        "{}x the noise, the larger of twin and standard errors:\n\n",
        o.tolerances.noise_factor
    );
    let mut errors = Table::plain(
        ["setting"]
            .into_iter()
            .chain(OBSERVABLES)
            .chain(["bit-identical to default", "pass"]),
    );
    let t = &o.tolerances;
    errors.row([
        "*tolerance*".to_string(),
        t.temperature.to_string(),
        t.rotational_energy.to_string(),
        t.slope.to_string(),
        t.max_overlap.to_string(),
        t.mean_overlap.to_string(),
        t.variance_growth.to_string(),
    ]);
    for (name, e) in [
        ("twin", rep.twin),
        ("2 std. errors of the reference", rep.reference_stderr),
        ("noise (larger of the two)", rep.noise),
    ] {
        if let Some(n) = e {
            let mut row = vec![format!("*{name}*")];
            row.extend(n.values().iter().map(|&x| err(x)));
            errors.row(row);
        }
    }
    let yes_no = |b: Option<bool>| b.map_or("", |b| if b { "yes" } else { "no" }).to_string();
    for r in &rep.rows {
        let Some(e) = r.errors else { continue };
        let mut row = vec![format!(
            "{}{}",
            r.label,
            if r.is_default { " **(default)**" } else { "" }
        )];
        row.extend(e.values().iter().map(|&x| err(x)));
        row.extend([yes_no(r.identical_to_default), yes_no(r.passes)]);
        errors.row(row);
    }
    s.push_str(&errors.markdown());
    if let Some(d) = rep.twin_divergence {
        let _ = writeln!(
            s,
            "\nThe twins' largest coordinate difference from the default run at the end, the least over the twins: {} ({}).\n",
            err(d),
            if d > 0.1 {
                "the trajectories have decorrelated, so the twins measure chance"
            } else {
                "the trajectories have not all decorrelated yet, so the twins underestimate chance; the standard errors bound it"
            }
        );
    }
    s.push_str("\n**Contact time of the WCA force** (head-on, two d = 1 grains, γ_n = ");
    let _ = writeln!(s, "{}):\n", o.scene.gamma_n);
    let mut contacts = Table::plain([
        "impact speed",
        "t_c",
        "restitution",
        "closest r/d",
        "steps per contact at dt 0.005",
    ]);
    for c in &rep.collisions {
        contacts.row([
            c.speed.to_string(),
            format!("{:.3}", c.contact_time),
            format!("{:.2}", c.restitution),
            format!("{:.3}", c.closest),
            format!("{:.0}", c.contact_time / 0.005),
        ]);
    }
    s.push_str(&contacts.markdown());
    if let Some(l) = rep.leapfrog_estimate {
        let _ = writeln!(
            s,
            "\nLeapfrog is stable while ω dt < 2, ω = √(k/μ): at the reference run's largest overlap, {:.3}, \
             the WCA stiffness -df/dr is {:.0}, and for two d = 1 grains (μ = 1/2) the bound is dt < {:.4}.",
            l.overlap, l.stiffness, l.dt_limit
        );
    }
    let _ = writeln!(
        s,
        "\n**Stability scan** (from the settled bed: driven {} turns with the guard loosened to 0.99; \
         undriven and damped {} turn times; energies in units of the bed's kinetic energy at the \
         start; t_c at the fastest impact speed listed):\n",
        o.stability_turns, o.audit_turns
    );
    let mut stability = Table::plain([
        "dt",
        "t_c/dt",
        "overlap at ω dt = 2",
        "driven max overlap",
        "driven stopped",
        "undriven net dE",
        "undriven largest rise",
        "guard (0.4) passes",
        "energy grows",
        "usable",
    ]);
    let yes_no = |b: bool| if b { "yes" } else { "no" }.to_string();
    for r in &rep.stability {
        stability.row([
            r.dt.to_string(),
            format!("{:.1}", r.steps_per_contact),
            format!("{:.3}", r.critical_overlap),
            format!("{:.3}", r.driven_max_overlap),
            r.driven_failure.as_deref().unwrap_or("no").to_string(),
            r.undriven_failure
                .as_deref()
                .map_or_else(|| fmt(r.undriven_net, 3), |f| format!("stopped: {f}")),
            fmt(r.undriven_largest_rise, 3),
            yes_no(r.guard_passes),
            yes_no(r.energy_grows),
            if r.usable { "yes" } else { "**no**" }.to_string(),
        ]);
    }
    s.push_str(&stability.markdown());
    let _ = writeln!(
        s,
        "\n**Energy audit** (dissipation off, drum still, from the settled bed, {} turn time(s) = {:.2} time units):\n",
        o.audit_turns,
        o.audit_turns * std::f64::consts::TAU / o.scene.omega.abs()
    );
    let mut audit = Table::plain([
        "dt",
        "max abs(E(t)-E(0)) per grain",
        "net drift per grain per turn",
    ]);
    for a in &rep.audit {
        match &a.failure {
            None => audit.row([
                a.dt.to_string(),
                err(a.worst_per_grain),
                err(a.drift_per_grain_per_turn),
            ]),
            Some(f) => audit.row([a.dt.to_string(), format!("stopped: {f}")]),
        };
    }
    s.push_str(&audit.markdown());
    if let Some(f) = rep.drift_fit {
        let _ = writeln!(
            s,
            "\nFitted exponent (dt <= {}, {} points): **{:.2} ± {:.2}**.",
            o.audit_fit_max_dt, f.points, f.exponent, f.exponent_stderr
        );
    }
    let _ = writeln!(
        s,
        "\n**Frame precision** ({} frames: {} of the default run and one segregated start; band counts of the exact frames {:?}):\n",
        rep.precision.first().map_or(0, |p| p.frames),
        rep.precision
            .first()
            .map_or(0, |p| p.frames.saturating_sub(1)),
        rep.precision_band_counts
    );
    let mut precision = Table::plain([
        "precision",
        "keyframe bytes/particle",
        "encode ns/particle",
        "max position error",
        "max abs(dc)",
        "rms dc",
        "band count changes",
        "slope change (deg)",
    ]);
    for p in &rep.precision {
        precision.row([
            format!(
                "{}{}",
                p.precision,
                if p.precision == o.default_precision {
                    " **(default)**"
                } else {
                    ""
                }
            ),
            format!("{:.2}", p.bytes_per_particle),
            format!("{:.0}", p.encode_ns_per_particle),
            err(p.max_position_error),
            err(p.max_concentration_change),
            err(p.rms_concentration_change),
            p.band_count_mismatches.to_string(),
            err(p.slope_change_deg),
        ]);
    }
    s.push_str(&precision.markdown());
    let c = &rep.choice;
    let _ = writeln!(
        s,
        "\n**Chosen by the tolerances** (dt at most 1/{} of the first unusable dt; a skin or f32 only when more than {}x faster by CPU time): dt {}, skin {}, arithmetic {} (f32 passes: {}, speed-up {}), \
         precision {}; stability: largest usable dt {}, first unusable {}.",
        o.stability_margin,
        crate::study::SPEED_NOISE,
        c.dt.map_or("none".into(), |x| x.to_string()),
        c.skin,
        c.arithmetic.name(),
        c.f32_passes.map_or("-", |p| if p { "yes" } else { "no" }),
        c.f32_speedup.map_or("-".into(), |x| format!("{x:.2}x")),
        c.precision.map_or("none".into(), |x| x.to_string()),
        c.stability_limit.map_or("none".into(), |x| x.to_string()),
        c.first_unusable
            .map_or("none (all usable)".into(), |x| x.to_string()),
    );
    s
}

/// One CSV row per setting.
pub fn csv(rep: &Report) -> String {
    let mut t = Table::plain([
        "knob",
        "dt",
        "skin",
        "arithmetic",
        "default",
        "reference",
        "particle_steps_per_second",
        "turns_per_hour",
        "cpu_particle_steps_per_second",
        "cpu_turns_per_hour",
        "temperature",
        "rotational_energy",
        "slope_deg",
        "max_overlap",
        "mean_overlap",
        "variance_growth",
        "wall_power",
        "dissipation",
        "energy_rate",
        "err_temperature",
        "err_rotational_energy",
        "err_slope",
        "err_max_overlap",
        "err_mean_overlap",
        "err_variance_growth",
        "failure",
    ]);
    for r in &rep.rows {
        let o = r.observables.unwrap_or_default();
        let e = r.errors.unwrap_or_default().values();
        let v = [
            r.cost.particle_steps_per_second,
            r.cost.turns_per_hour,
            r.cost.cpu_particle_steps_per_second,
            r.cost.cpu_turns_per_hour,
            o.temperature,
            o.rotational_energy,
            o.slope_deg,
            o.max_overlap,
            o.mean_overlap,
            o.variance_growth,
            o.wall_power,
            o.dissipation,
            o.energy_rate,
        ];
        let mut row = vec![
            format!("{:?}", r.setting.knob),
            r.setting.dt.to_string(),
            r.setting.skin.to_string(),
            format!("{:?}", r.setting.arithmetic),
            r.is_default.to_string(),
            r.is_reference.to_string(),
        ];
        row.extend(v.iter().chain(e.iter()).map(|x| x.to_string()));
        row.push(r.failure.clone().unwrap_or_default());
        t.row(row);
    }
    t.csv()
}

/// Written as every tool writes (tools::output: a temporary file renamed into place, never
/// over a run file or another user's file).
fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    tools::output::write_atomic(path, bytes).map_err(|e| AccuracyError::Write {
        path: path.display().to_string(),
        why: e.to_string(),
    })
}

/// A study's `results.json`, as [`write_all`] wrote it.
pub fn read_results(path: &Path) -> Result<Report> {
    let err = |why: String| AccuracyError::Read {
        path: path.display().to_string(),
        why,
    };
    let bytes = std::fs::read(path).map_err(|e| err(e.to_string()))?;
    serde_json::from_slice(&bytes).map_err(|e| {
        err(format!(
            "not the results.json of a granrot-accuracy study of this version ({e})"
        ))
    })
}

/// The study's charts: file stem and drawing.
type Chart = (&'static str, fn(&Report, Format) -> Result<Vec<u8>>);

const CHARTS: [Chart; 5] = [
    ("accuracy-error-vs-cost", charts::error_vs_cost),
    ("accuracy-skin", charts::skin),
    ("accuracy-precision", charts::precision),
    ("accuracy-stability", charts::stability),
    ("accuracy-energy", charts::energy),
];

/// Write every output of the study into `dir` (created if missing), the charts in each of
/// `figures`' formats; returns the paths.
pub fn write_all(rep: &Report, dir: &Path, figures: &Figures) -> Result<Vec<PathBuf>> {
    let json = serde_json::to_vec_pretty(rep).map_err(|e| AccuracyError::Write {
        path: "results.json".into(),
        why: e.to_string(),
    })?;
    let mut files: Vec<(String, Vec<u8>)> = vec![
        ("results.json".into(), json),
        ("settings.csv".into(), csv(rep).into_bytes()),
        ("table.md".into(), markdown(rep).into_bytes()),
    ];
    // Everything is drawn before the first file is written.
    for (stem, chart) in CHARTS {
        for &f in figures.formats() {
            files.push((format!("{stem}.{}", f.extension()), chart(rep, f)?));
        }
    }
    std::fs::create_dir_all(dir).map_err(|e| AccuracyError::Write {
        path: dir.display().to_string(),
        why: e.to_string(),
    })?;
    let mut out = Vec::new();
    for (name, bytes) in files {
        let p = dir.join(name);
        write_atomic(&p, &bytes)?;
        out.push(p);
    }
    Ok(out)
}
