//! Running the study: each setting measured from the shared settled state, timed in
//! interleaved repeats, the stability scan and the energy audit; [`run`] does it all.

use super::*;

fn measure_setting(
    opts: &StudyOptions,
    settled: &Settled,
    s: &Setting,
    progress: &mut dyn Progress,
) -> Result<std::result::Result<Measured, String>> {
    let cfg = opts.config(s);
    let sampling = Sampling {
        turns: opts.measure_turns,
        sample_turns: opts.sample_turns,
        keep_frames: opts.keep_frames,
        perturb: if s.knob == Knob::Twin {
            1e-9 * f64::from(s.twin.max(1))
        } else {
            0.0
        },
        power_turns: opts.power_turns,
    };
    let mut tick = |k| progress.advance(k);
    let r = match s.arithmetic {
        Arithmetic::F64 => observe::measure::<f64>(settled, &cfg, sampling, &mut tick),
        Arithmetic::F32 => observe::measure::<f32>(settled, &cfg, sampling, &mut tick),
    };
    match r {
        Ok(m) => Ok(Ok(m?)),
        Err(e @ ModelError::Unstable { .. }) => Ok(Err(e.to_string())),
        Err(e) => Err(e.into()),
    }
}

/// CPU time of this process so far (user + system), if known: `CLOCK_PROCESS_CPUTIME_ID`
/// (nanoseconds) on Unix. The study's engine runs on one thread and nothing else works
/// meanwhile, so CPU time measures the cost on a loaded machine better than wall time.
///
/// (It read `/proc/self/stat` before, in ticks of 1/100 s: the quick study's timed segments
/// sometimes took less than one tick, and their rates could not be measured.)
pub fn process_cpu_seconds() -> Option<f64> {
    #[cfg(unix)]
    {
        let mut ts = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: `ts` is a valid, writable timespec; the call writes nothing else.
        if unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) } == 0 {
            return Some(ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9);
        }
    }
    None
}

/// Particle-steps per second of wall time and of CPU time.
fn time_setting(opts: &StudyOptions, settled: &Settled, s: &Setting) -> Result<(f64, f64)> {
    let cfg = opts.config(s);
    let mut ck = settled.checkpoint.clone();
    fn go<R: model::Real>(
        cfg: &RunConfig,
        st: &Settled,
        ck: &mut model::Checkpoint,
        steps: u64,
    ) -> Result<(f64, f64)> {
        ck.arithmetic = R::NAME;
        ck.step = 0;
        let mut e = Engine::<R>::from_checkpoint(cfg, &st.species, &st.diameters, ck)?;
        let (t, cpu) = (Instant::now(), process_cpu_seconds());
        let ps = steps as f64 * e.len() as f64;
        match e.run_steps(steps) {
            Ok(()) => Ok((
                ps / t.elapsed().as_secs_f64(),
                // With no CPU time resolved the rate is unknown, not infinite.
                match (process_cpu_seconds(), cpu) {
                    (Some(c), Some(c0)) if c > c0 => ps / (c - c0),
                    _ => f64::NAN,
                },
            )),
            Err(ModelError::Unstable { .. }) => Ok((f64::NAN, f64::NAN)),
            Err(err) => Err(err.into()),
        }
    }
    match s.arithmetic {
        Arithmetic::F64 => go::<f64>(&cfg, settled, &mut ck, opts.timing_steps),
        Arithmetic::F32 => go::<f32>(&cfg, settled, &mut ck, opts.timing_steps),
    }
}

/// The engine from the settled bed's positions and velocities under `cfg` (forces
/// evaluated afresh, so a changed force law starts consistent).
fn from_settled(cfg: &RunConfig, st: &Settled) -> Result<Engine<f64>> {
    Ok(Engine::<f64>::with_particles(
        cfg,
        &st.species,
        &st.diameters,
        &st.checkpoint.positions,
        &st.checkpoint.velocities,
        &st.checkpoint.angular_velocities,
    )?)
}

fn stability_row(
    opts: &StudyOptions,
    st: &Settled,
    dt: f64,
    t_c: f64,
    progress: &mut dyn Progress,
) -> Result<StabilityRow> {
    let driven = RunConfig {
        dt,
        max_overlap: 0.99,
        ..opts.scene.clone()
    };
    let steps = (opts.stability_turns * driven.steps_per_turn()).round() as u64;
    // Steps (and the time in the guard's message) counted from the settled state.
    let mut ck = st.checkpoint.clone();
    ck.step = 0;
    let mut e = Engine::<f64>::from_checkpoint(&driven, &st.species, &st.diameters, &ck)?;
    let (mut ov, mut failure) = (0.0f64, None);
    let mut done = 0;
    for _ in 0..steps {
        match e.run_steps(1) {
            Ok(()) => ov = ov.max(e.last_max_overlap()),
            Err(err @ ModelError::Unstable { .. }) => {
                failure = Some(err.to_string());
                break;
            }
            Err(err) => return Err(err.into()),
        }
        done += 1;
        if done % 500 == 0 {
            progress.advance(500);
        }
    }
    progress.advance(steps - steps.min(done / 500 * 500));
    let undriven = RunConfig {
        dt,
        omega: 1e-9,
        max_overlap: 0.99,
        ..opts.scene.clone()
    };
    let turn_time = std::f64::consts::TAU / opts.scene.omega.abs();
    let usteps = (opts.audit_turns * turn_time / dt).round() as u64;
    let mut u = from_settled(&undriven, st)?;
    let k0 = u.diagnostics().kinetic_translational + u.diagnostics().kinetic_rotational;
    let (mut net, mut rise, mut ufail) = (f64::NAN, f64::NAN, None);
    match audit::energy_trace(&mut u, usteps, ((0.05 / dt).round() as u64).max(1)) {
        Ok(t) => {
            net = t.net / k0;
            rise = t.largest_rise / k0;
        }
        Err(err @ ModelError::Unstable { .. }) => ufail = Some(err.to_string()),
        Err(err) => return Err(err.into()),
    }
    progress.advance(usteps);
    let guard_passes = failure.is_none() && ov <= opts.scene.max_overlap;
    let energy_grows = ufail.is_some() || !(net <= 0.0 && rise <= 0.01);
    Ok(StabilityRow {
        dt,
        steps_per_contact: t_c / dt,
        critical_overlap: contact_time::critical_overlap(1.0, 0.5, dt),
        driven_max_overlap: ov,
        driven_failure: failure,
        undriven_net: net,
        undriven_largest_rise: rise,
        undriven_failure: ufail,
        guard_passes,
        energy_grows,
        usable: guard_passes && !energy_grows,
    })
}

fn audit_row(
    opts: &StudyOptions,
    st: &Settled,
    dt: f64,
    progress: &mut dyn Progress,
) -> Result<AuditRow> {
    let cfg = audit::conservative(RunConfig {
        dt,
        max_overlap: 0.99,
        ..opts.scene.clone()
    });
    let turn_time = std::f64::consts::TAU / opts.scene.omega.abs();
    let steps = (opts.audit_turns * turn_time / dt).round() as u64;
    let mut e = from_settled(&cfg, st)?;
    let n = e.len() as f64;
    let r = audit::energy_trace(&mut e, steps, ((0.02 / dt).round() as u64).max(1));
    progress.advance(steps);
    Ok(match r {
        Ok(t) => AuditRow {
            dt,
            worst_per_grain: t.worst / n,
            drift_per_grain_per_turn: t.net / n / opts.audit_turns,
            failure: None,
        },
        Err(err @ ModelError::Unstable { .. }) => AuditRow {
            dt,
            worst_per_grain: f64::NAN,
            drift_per_grain_per_turn: f64::NAN,
            failure: Some(err.to_string()),
        },
        Err(err) => return Err(err.into()),
    })
}

pub(crate) fn load_average() -> Option<String> {
    let s = std::fs::read_to_string("/proc/loadavg").ok()?;
    Some(s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
}

/// Run the whole study.
pub fn run(opts: &StudyOptions, progress: &mut dyn Progress) -> Result<Report> {
    opts.validate()?;
    let t0 = Instant::now();
    let load_before = load_average();
    progress.start(opts.planned_steps());
    progress.stage("settling");
    let settle_cfg = RunConfig {
        dt: opts.default_dt,
        skin: opts.default_skin,
        ..opts.scene.clone()
    };
    let settle_steps = (opts.settle_turns * settle_cfg.steps_per_turn()).round() as u64;
    let settled = model::settle::<f64>(&settle_cfg, settle_steps)?;
    progress.advance(settle_steps);
    let particles = settled.species.len();

    let settings = opts.settings();
    let ref_dt = opts.reference_dt();
    let mut measured = Vec::new();
    for s in &settings {
        progress.stage(&format!("measuring {}", s.label()));
        measured.push(measure_setting(opts, &settled, s, progress)?);
    }

    progress.stage("timing (interleaved)");
    let mut samples = vec![Vec::new(); settings.len()];
    let mut cpu_samples = vec![Vec::new(); settings.len()];
    for r in 0..opts.repeats {
        // Forward, then backward: a drift of the machine's load does not favour one end.
        let order: Vec<usize> = if r % 2 == 0 {
            (0..settings.len()).collect()
        } else {
            (0..settings.len()).rev().collect()
        };
        for k in order {
            let (wall, cpu) = time_setting(opts, &settled, &settings[k])?;
            samples[k].push(wall);
            cpu_samples[k].push(cpu);
            progress.advance(opts.timing_steps);
        }
    }

    let is_ref = |s: &Setting| s.knob == Knob::Dt && s.dt == ref_dt;
    let is_default =
        |s: &Setting| s.knob == Knob::Dt && s.dt == opts.default_dt && s.skin == opts.default_skin;
    let reference = settings
        .iter()
        .zip(&measured)
        .find(|(s, _)| is_ref(s))
        .and_then(|(_, m)| m.as_ref().ok())
        .map(|m| m.observables);
    let default_run = settings
        .iter()
        .zip(&measured)
        .find(|(s, _)| is_default(s))
        .and_then(|(_, m)| m.as_ref().ok());
    let twins: Vec<&Measured> = settings
        .iter()
        .zip(&measured)
        .filter(|(s, _)| s.knob == Knob::Twin)
        .filter_map(|(_, m)| m.as_ref().ok())
        .collect();
    // The largest difference any twin shows: one twin alone can land close to the default
    // by chance and understate the noise.
    let twin_errors = default_run.zip(reference).and_then(|(d, r)| {
        twins
            .iter()
            .map(|t| Errors::between(&t.observables, &d.observables, &r))
            .reduce(Errors::max)
    });
    // The least decorrelated twin says whether all of them measure chance.
    let twin_divergence = default_run.and_then(|d| {
        let n = particles;
        twins
            .iter()
            .map(|t| {
                t.final_state[..n]
                    .iter()
                    .zip(&d.final_state[..n])
                    .flat_map(|(a, b)| {
                        let mut dy = (a[1] - b[1]).abs();
                        if opts.scene.periodic() {
                            dy = dy.min((dy - opts.scene.length).abs());
                        }
                        [(a[0] - b[0]).abs(), dy, (a[2] - b[2]).abs()]
                    })
                    .fold(0.0, f64::max)
            })
            .reduce(f64::min)
    });
    let reference_stderr = reference.map(|r| {
        let e = &r.stderr;
        let rel = |se: f64, x: f64| 2.0 * se / x.abs();
        Errors {
            temperature: rel(e.temperature, r.temperature),
            rotational_energy: rel(e.rotational_energy, r.rotational_energy),
            slope: rel(e.slope_deg, r.slope_deg),
            max_overlap: f64::NAN,
            mean_overlap: rel(e.mean_overlap, r.mean_overlap),
            variance_growth: rel(e.variance_growth, r.variance_growth),
        }
    });
    let noise = twin_errors.map(|t| {
        let se = reference_stderr.map_or([f64::NAN; 6], |e| e.values());
        let v = t.values();
        let m = |k: usize| {
            if se[k].is_finite() {
                v[k].max(se[k])
            } else {
                v[k]
            }
        };
        Errors {
            temperature: m(0),
            rotational_energy: m(1),
            slope: m(2),
            max_overlap: m(3),
            mean_overlap: m(4),
            variance_growth: m(5),
        }
    });
    let mut rows = Vec::new();
    for (((s, m), samp), cpu) in settings.iter().zip(&measured).zip(samples).zip(cpu_samples) {
        let ps = fit::median(&samp);
        let cps = fit::median(&cpu);
        let spt = opts.config(s).steps_per_turn();
        let cost = Cost {
            particle_steps_per_second: ps,
            turns_per_hour: 3600.0 * ps / (particles as f64 * spt),
            seconds_per_turn: particles as f64 * spt / ps,
            cpu_particle_steps_per_second: cps,
            cpu_turns_per_hour: 3600.0 * cps / (particles as f64 * spt),
            cpu_seconds_per_turn: particles as f64 * spt / cps,
            samples: samp,
            cpu_samples: cpu,
        };
        let (observables, failure) = match m {
            Ok(m) => (Some(m.observables), None),
            Err(f) => (None, Some(f.clone())),
        };
        let errors = match (observables, reference) {
            (Some(o), Some(r)) if !is_ref(s) => Some(Errors::of(&o, &r)),
            (Some(_), Some(_)) => Some(Errors::default()),
            _ => None,
        };
        let identical_to_default = match (s.knob, m, default_run) {
            (Knob::Skin, Ok(m), Some(d)) => Some(m.final_state == d.final_state),
            _ => None,
        };
        let passes = match (errors, noise) {
            (Some(e), Some(n)) => Some(e.passes(&opts.tolerances, &n)),
            (None, _) => Some(false),
            _ => None,
        };
        rows.push(Row {
            setting: *s,
            label: s.label(),
            is_default: is_default(s),
            is_reference: is_ref(s),
            cost,
            observables,
            failure,
            errors,
            identical_to_default,
            passes,
        });
    }

    progress.stage("contact time");
    let collisions: Vec<Collision> = opts
        .impact_speeds
        .iter()
        .map(|&v| contact_time::collision(1.0, opts.scene.gamma_n, v))
        .collect();
    let t_c_fast = collisions
        .iter()
        .map(|c| c.contact_time)
        .fold(f64::INFINITY, f64::min);

    let leapfrog_estimate = reference.map(|r| {
        let k = contact_time::stiffness(1.0, 1.0 - r.max_overlap);
        LeapfrogEstimate {
            overlap: r.max_overlap,
            stiffness: k,
            dt_limit: contact_time::leapfrog_limit(k, 0.5),
        }
    });
    let mut stability = Vec::new();
    for &dt in &opts.stability_dts {
        progress.stage(&format!("stability dt {dt}"));
        stability.push(stability_row(opts, &settled, dt, t_c_fast, progress)?);
    }
    let mut audit_rows = Vec::new();
    for &dt in &opts.audit_dts {
        progress.stage(&format!("energy audit dt {dt}"));
        audit_rows.push(audit_row(opts, &settled, dt, progress)?);
    }
    let (fx, fy): (Vec<f64>, Vec<f64>) = audit_rows
        .iter()
        .filter(|a| a.failure.is_none() && a.dt <= opts.audit_fit_max_dt)
        .map(|a| (a.dt, a.worst_per_grain))
        .unzip();
    let drift_fit = fit::power_law(&fx, &fy);

    progress.stage("frame precision");
    let mut frames = default_run.map(|m| m.frames.clone()).unwrap_or_default();
    // A segregated start of the same scene: a profile that has bands to count.
    let seg = model::initial_state(&RunConfig {
        init: InitialState::Segregated,
        ..opts.scene.clone()
    });
    let (pspecies, pdiam) = if frames.is_empty() {
        (seg.species.clone(), seg.diameters.clone())
    } else {
        (settled.species.clone(), settled.diameters.clone())
    };
    let mut precision_rows =
        precision::study(&opts.scene, &pspecies, &pdiam, &frames, &opts.precisions)?;
    let seg_rows = precision::study(
        &opts.scene,
        &seg.species,
        &seg.diameters,
        std::slice::from_ref(&seg.positions),
        &opts.precisions,
    )?;
    // Merge: concentrations and bands over both sets of frames, bytes and slope from the run.
    for (r, g) in precision_rows.iter_mut().zip(&seg_rows) {
        if r.frames == 0 {
            *r = *g;
            continue;
        }
        let nr = r.frames as f64;
        r.max_concentration_change = r.max_concentration_change.max(g.max_concentration_change);
        r.rms_concentration_change = ((r.rms_concentration_change.powi(2) * nr
            + g.rms_concentration_change.powi(2))
            / (nr + 1.0))
            .sqrt();
        r.band_count_mismatches += g.band_count_mismatches;
        r.max_position_error = r.max_position_error.max(g.max_position_error);
        r.frames += 1;
    }
    let mut band_counts = Vec::new();
    for f in &frames {
        band_counts.push(precision::band_count(&opts.scene, &pspecies, &pdiam, f)?);
    }
    frames.clear();
    band_counts.push(precision::band_count(
        &opts.scene,
        &seg.species,
        &seg.diameters,
        &seg.positions,
    )?);

    let choice = choose(opts, &rows, &stability, &precision_rows);
    Ok(Report {
        options: opts.clone(),
        particles,
        steps_per_turn_default: settle_cfg.steps_per_turn(),
        settle_seconds: settled.settle_seconds,
        rows,
        noise,
        twin: twin_errors,
        reference_stderr,
        twin_divergence,
        stability,
        collisions,
        leapfrog_estimate,
        audit: audit_rows,
        drift_fit,
        precision: precision_rows,
        precision_band_counts: band_counts,
        choice,
        wall_seconds: t0.elapsed().as_secs_f64(),
        load_average: match (load_before, load_average()) {
            (Some(a), Some(b)) => Some(format!("{a} at the start, {b} at the end")),
            _ => None,
        },
    })
}
