use super::*;

#[test]
fn a_cost_that_could_not_be_measured_reads_back_as_nan() {
    let cost = Cost {
        particle_steps_per_second: 1e6,
        cpu_particle_steps_per_second: f64::NAN,
        cpu_seconds_per_turn: f64::INFINITY,
        samples: vec![1e6, f64::NAN],
        cpu_samples: vec![f64::NAN],
        ..Cost::default()
    };
    let json = serde_json::to_string(&cost).unwrap();
    assert!(json.contains("null"), "{json}");
    let back: Cost = serde_json::from_str(&json).unwrap();
    assert_eq!(back.particle_steps_per_second, 1e6);
    assert!(back.cpu_particle_steps_per_second.is_nan());
    assert!(back.cpu_seconds_per_turn.is_nan());
    assert_eq!(back.samples[0], 1e6);
    assert!(back.samples[1].is_nan() && back.cpu_samples[0].is_nan());
}

#[test]
fn the_cpu_clock_resolves_far_less_than_a_tick_of_the_old_one() {
    // Spin until the process CPU time changes: its first step is the clock's
    // resolution, which must be well under the 10 ms tick of /proc/self/stat (whose
    // coarseness made short timings unmeasurable). CPU time does not advance while the
    // thread is descheduled, so the step does not depend on the machine's load.
    let c0 = process_cpu_seconds().expect("a CPU clock on this platform");
    let start = std::time::Instant::now();
    let mut c = c0;
    while c == c0 && start.elapsed() < std::time::Duration::from_secs(2) {
        c = process_cpu_seconds().unwrap();
    }
    assert!(c > c0, "CPU time never advanced");
    assert!(c - c0 < 1e-3, "CPU clock step {} s", c - c0);
}

#[test]
fn an_f32_speedup_that_could_not_be_measured_is_none_and_redraws_alike() {
    let opts = StudyOptions::quick();
    let row = |setting: Setting, is_default: bool, cpu_rate: f64| Row {
        setting,
        label: setting.label(),
        is_default,
        is_reference: false,
        cost: Cost {
            cpu_particle_steps_per_second: cpu_rate,
            ..Cost::default()
        },
        observables: None,
        failure: None,
        errors: None,
        identical_to_default: None,
        passes: Some(true),
    };
    let at = |knob, arithmetic| Setting {
        knob,
        dt: opts.default_dt,
        skin: opts.default_skin,
        arithmetic,
        twin: 0,
    };
    let f64_row = row(at(Knob::Dt, Arithmetic::F64), true, 2e5);
    for f32_rate in [f64::NAN, f64::INFINITY] {
        let rows = [
            f64_row.clone(),
            row(at(Knob::Arithmetic, Arithmetic::F32), false, f32_rate),
        ];
        let c = choose(&opts, &rows, &[], &[]);
        assert_eq!(c.f32_speedup, None, "f32 rate {f32_rate}");
        let back: Choice = serde_json::from_str(&serde_json::to_string(&c).unwrap()).unwrap();
        assert_eq!(back.f32_speedup, c.f32_speedup);
    }
    let rows = [
        f64_row.clone(),
        row(at(Knob::Arithmetic, Arithmetic::F32), false, 3e5),
    ];
    assert_eq!(choose(&opts, &rows, &[], &[]).f32_speedup, Some(1.5));
}

#[test]
fn the_noise_floor_takes_each_error_from_the_twin_that_differs_most() {
    let e = |t: f64, s: f64| Errors {
        temperature: t,
        slope: s,
        ..Default::default()
    };
    let m = [e(0.01, 0.05), e(0.03, 0.02), e(0.02, 0.01)]
        .into_iter()
        .reduce(Errors::max)
        .unwrap();
    assert_eq!((m.temperature, m.slope), (0.03, 0.05));
    // Settings and options written before there were several twins read back as twin 1.
    let mut v = serde_json::to_value(StudyOptions::quick()).unwrap();
    v.as_object_mut().unwrap().remove("twins");
    let back: StudyOptions = serde_json::from_value(v).unwrap();
    assert_eq!(back.twins, 1);
    let twins: Vec<String> = StudyOptions::quick()
        .settings()
        .iter()
        .filter(|s| s.knob == Knob::Twin)
        .map(Setting::label)
        .collect();
    assert_eq!(twins.len() as u32, StudyOptions::quick().twins);
    assert!(twins.len() > 1 && twins[1].ends_with("twin 2"), "{twins:?}");
}

#[test]
fn an_observable_that_chance_moves_by_its_own_size_does_not_judge() {
    let tol = Tolerances::default();
    let noise = Errors {
        temperature: 0.02,
        variance_growth: 1.2,
        ..Default::default()
    };
    let e = |t: f64, v: f64| Errors {
        temperature: t,
        variance_growth: v,
        ..Default::default()
    };
    // A variance-growth error of 360% against a reference chance could have put at zero.
    assert!(e(0.01, 3.6).passes(&tol, &noise));
    // The resolved observables still judge.
    assert!(!e(0.06, 0.0).passes(&tol, &noise));
    // Below the mark, the tolerance and the noise factor apply as before.
    let resolved = Errors {
        variance_growth: 0.9,
        ..noise
    };
    assert!(!e(0.01, 3.6).passes(&tol, &resolved));
    assert!(e(0.01, 1.3).passes(&tol, &resolved));
}

#[test]
fn observables_and_errors_that_could_not_be_measured_read_back_as_nan() {
    let o = crate::observe::Observables {
        temperature: 0.25,
        balance_residual: f64::NAN,
        stderr: crate::observe::StdErrors {
            slope_deg: f64::NAN,
            ..Default::default()
        },
        ..Default::default()
    };
    let back: crate::observe::Observables =
        serde_json::from_str(&serde_json::to_string(&o).unwrap()).unwrap();
    assert_eq!(back.temperature, 0.25);
    assert!(back.balance_residual.is_nan() && back.stderr.slope_deg.is_nan());
    let e = Errors {
        max_overlap: f64::NAN,
        ..Default::default()
    };
    let back: Errors = serde_json::from_str(&serde_json::to_string(&e).unwrap()).unwrap();
    assert!(back.max_overlap.is_nan());
}
