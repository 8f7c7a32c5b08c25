//! The outcome study: its mechanics on a tiny scene, and the rule on synthetic
//! ensembles.

use accuracy::outcomes::{
    self, Decision, OutcomeOptions, Outcomes, RunId, RunRecord, Scene, Setting, decide, ensembles,
};
use model::Arithmetic;
use std::path::PathBuf;

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("granrot-outcomes-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Two seeds, two dts, both scenes, three turns of an 8-long drum (about 290 grains).
fn tiny() -> OutcomeOptions {
    OutcomeOptions {
        length: 8.0,
        turns: 3.0,
        seeds: vec![1, 2],
        scenes: vec![Scene::A, Scene::F],
        dts: vec![0.005, 0.01],
        f32_dts: Vec::new(),
        skins: vec![],
        count_turns: vec![1.5, 3.0],
        onset_persist: 1.0,
        contrast_turns: 1.0,
    }
}

#[test]
fn a_tiny_study_measures_from_recorded_slices_resumes_and_chooses_by_the_rule() {
    let opts = tiny();
    opts.validate().unwrap();
    let out = scratch("tiny");
    let files = out.join("mcap");
    std::fs::create_dir_all(&files).unwrap();
    let all = |_: &RunId| true;
    let plan = outcomes::pending(&out, &opts, &all);
    assert_eq!(plan.len(), 8);
    for r in &plan {
        let mcap = files.join(r.file_name(&opts).replace(".json", ".mcap"));
        let rec = outcomes::run_one(&opts, r, Some(&mcap), &mut accuracy::study::Silent).unwrap();
        assert!(rec.unstable.is_none(), "{:?}", rec.unstable);
        let o = rec.outcomes.as_ref().unwrap();
        // The outcomes are those of the recorded file's slices, read back through the
        // tools' reader: in-process and from the file agree exactly.
        let from_file = outcomes::outcomes_of_recording(&mcap, &opts).unwrap();
        assert_eq!(*o, from_file, "{}", r.file_name(&opts));
        // 3 turns of slices every 0.1 turn (rounded to steps) from step 0, and the end.
        let cfg = opts.config(r.scene, &r.setting, r.seed);
        let (every, total) = (
            (0.1 * cfg.steps_per_turn()).round() as u64,
            cfg.total_steps(),
        );
        assert_eq!(
            o.snapshots,
            1 + total / every + u64::from(!total.is_multiple_of(every))
        );
        assert!((o.last_turn - 3.0).abs() < 1e-3 && o.first_turn == 0.0);
        assert_eq!(o.counts_at.len(), 2);
        assert!(o.contrast > 0.0 && o.contrast < 0.5, "{}", o.contrast);
        assert!(rec.cpu_seconds > 0.0 && rec.cpu_seconds_per_turn > 0.0);
        assert!(
            rec.particles > 200 && rec.particles < 400,
            "{}",
            rec.particles
        );
        outcomes::save(&out, &opts, &rec).unwrap();
    }
    // Resumable: nothing left to run, and every record reads back as written.
    assert!(outcomes::pending(&out, &opts, &all).is_empty());
    let records = outcomes::load(&out, &opts).unwrap();
    assert_eq!(records.len(), 8);
    // Per setting: a mean and a seed-to-seed spread of every outcome, and a cost.
    let ens = ensembles(&opts, &records);
    assert_eq!(ens.len(), 4);
    for e in &ens {
        assert_eq!(e.seeds, vec![1, 2]);
        let contrast = e.mean.len() - 1;
        assert!(e.mean[contrast] > 0.0);
        assert!(e.spread[contrast].is_finite());
        assert!(e.cpu_seconds_per_turn > 0.0 && e.cpu_spread.is_finite());
    }
    // The larger dt takes half the steps per turn. (What that costs in CPU seconds is
    // measured by the study and compared by its rule, not asserted here: a timing on a
    // shared machine is a benchmark's business, and this test failed on a loaded one.)
    let steps = |s: Setting| {
        records
            .iter()
            .find(|r| r.scene == Scene::A && r.setting == s && r.seed == 1)
            .unwrap()
            .steps
    };
    let (fine, coarse) = (steps(Setting::f64(0.005)), steps(Setting::f64(0.01)));
    assert!(
        fine.abs_diff(2 * coarse) <= 1,
        "{fine} steps at dt 0.005, {coarse} at 0.01"
    );
    // The choice follows the rule: the cheapest setting that stays inside (the reference
    // always does, against itself).
    let dec = decide(&opts, &ens);
    let v01 = dec
        .verdicts
        .iter()
        .find(|v| v.setting == Setting::f64(0.01))
        .unwrap();
    // Scene A's outcomes within their bands; of the control, only no onset is asked.
    let inside = v01
        .scenes
        .iter()
        .filter(|s| s.scene == Scene::A)
        .all(|s| s.deviations.iter().all(|d| d.deviation.abs() <= d.band));
    let segregated_control = ens.iter().any(|e| {
        e.scene == Scene::F && e.setting == Setting::f64(0.01) && !e.segregated.is_empty()
    });
    let expected = if inside && !segregated_control {
        Setting::f64(0.01)
    } else {
        Setting::f64(0.005)
    };
    assert_eq!(dec.chosen, Some(expected));
    use tools::chart::{Figures, Format};
    let figures = Figures::new(&[Format::Svg, Format::Png]);
    let written = outcomes::write_report(&out, &opts, &figures).unwrap();
    let table = std::fs::read_to_string(out.join("table.md")).unwrap();
    assert!(
        table.contains("**Cheapest acceptable setting**: dt "),
        "{table}"
    );
    assert!(table.contains("Every planned run is recorded."));
    assert!(written.iter().any(|p| p.ends_with("outcomes.png")));
    let svg = std::fs::read(out.join("outcomes.svg")).unwrap();
    assert!(svg.starts_with(b"<svg"), "outcomes.svg is an SVG");
    std::fs::remove_dir_all(&out).unwrap();
}

/// A record with these outcome values (count at each count turn, onset None = censored).
#[allow(clippy::too_many_arguments)]
fn rec(
    scene: Scene,
    setting: Setting,
    seed: u64,
    onset: Option<f64>,
    counts: &[usize],
    wavelength: Option<f64>,
    contrast: f64,
    cost: f64,
) -> RunRecord {
    RunRecord {
        scene,
        setting,
        seed,
        length: 64.0,
        turns: 150.0,
        particles: 2288,
        steps: 1,
        cpu_seconds: cost * 150.0,
        wall_seconds: cost * 150.0,
        cpu_seconds_per_turn: cost,
        particle_steps_per_cpu_second: 1.0,
        unstable: None,
        outcomes: Some(Outcomes {
            onset_turn: onset,
            counts_at: [50.0, 100.0, 150.0]
                .into_iter()
                .zip(counts.iter().copied())
                .collect(),
            wavelength,
            contrast,
            table: String::new(),
            final_count: *counts.last().unwrap(),
            counts: vec![],
            first_turn: 0.0,
            last_turn: 150.0,
            snapshots: 1501,
        }),
        finished_unix: 0,
        load_average: None,
    }
}

fn opts(dts: &[f64], f32: bool) -> OutcomeOptions {
    OutcomeOptions {
        dts: dts.to_vec(),
        f32_dts: if f32 { vec![0.005] } else { Vec::new() },
        skins: vec![],
        seeds: (1..=5).collect(),
        ..OutcomeOptions::full()
    }
}

/// Five seeds of scene A around onset 30, 4 bands, wavelength 32, contrast 0.15, and five
/// of the control, mixed; `shift` moves A's values per seed, `cost` per turn.
fn ensemble(setting: Setting, cost: f64, contrast_shift: f64, onset_shift: f64) -> Vec<RunRecord> {
    let mut v = Vec::new();
    for (k, seed) in (1..=5u64).enumerate() {
        let d = [-2.0, -1.0, 0.0, 1.0, 2.0][k];
        v.push(rec(
            Scene::A,
            setting,
            seed,
            Some(30.0 + 4.0 * d + onset_shift),
            &[4, 4, if k == 0 { 3 } else { 4 }],
            Some(32.0 + d),
            0.15 + 0.01 * d + contrast_shift,
            cost,
        ));
        v.push(rec(
            Scene::F,
            setting,
            seed,
            None,
            &[0, 0, 0],
            None,
            0.07 + 0.005 * d,
            cost,
        ));
    }
    v
}

fn dt(x: f64) -> Setting {
    Setting::f64(x)
}

fn decide_on(o: &OutcomeOptions, r: &[RunRecord]) -> Decision {
    decide(o, &ensembles(o, r))
}

#[test]
fn the_rule_takes_the_cheapest_setting_inside_and_names_the_first_outside() {
    let o = opts(&[0.0025, 0.005, 0.01], false);
    let mut r = ensemble(dt(0.0025), 4.0, 0.0, 0.0);
    // dt 0.005: the same within the spread (seed spread of the contrast is 0.0158).
    r.extend(ensemble(dt(0.005), 2.0, 0.005, 1.0));
    // dt 0.01: the contrast moves by twice the spread.
    r.extend(ensemble(dt(0.01), 1.0, 0.03, 0.0));
    let d = decide_on(&o, &r);
    assert_eq!(d.chosen, Some(dt(0.005)));
    let (first, why) = d.first_change.clone().unwrap();
    assert_eq!(first, dt(0.01));
    assert!(why.contains("contrast"), "{why}");
    assert!(!why.contains("onset"), "{why}");
    let v = d.verdicts.iter().find(|v| v.setting == dt(0.01)).unwrap();
    assert_eq!(v.inside, Some(false));
    assert!(!v.acceptable);
    let reference = d.verdicts.iter().find(|v| v.is_reference).unwrap();
    assert!(reference.acceptable);
    assert!((reference.cost - 4.0).abs() < 1e-12);
}

#[test]
fn the_band_is_the_seed_spread_widened_while_the_means_cannot_resolve_it() {
    let o = opts(&[0.0025, 0.005], false);
    let mut r = ensemble(dt(0.0025), 4.0, 0.0, 0.0);
    r.extend(ensemble(dt(0.005), 2.0, 0.0, 0.0));
    let e = ensembles(&o, &r);
    let (a, b) = (&e[0], &e[1]);
    let j = o.outcome_names().len() - 1;
    // Contrast 0.13..0.17 in both: s = 0.0158; 5 seeds each: 2 s sqrt(2/5) = 1.265 s.
    let s = 0.01 * 2.5f64.sqrt();
    assert!((a.spread[j] - s).abs() < 1e-12);
    assert!((outcomes::band_of_chance(a, b, j) - 2.0 * s * 0.4f64.sqrt()).abs() < 1e-12);
    // With ten seeds each the spread itself is the band.
    let mut wide = a.clone();
    wide.defined[j] = 10;
    let mut wide_b = b.clone();
    wide_b.defined[j] = 10;
    assert!((outcomes::band_of_chance(&wide, &wide_b, j) - s).abs() < 1e-12);
}

#[test]
fn a_cheaper_dt_beyond_one_that_changes_an_outcome_is_not_trusted() {
    let o = opts(&[0.0025, 0.005, 0.0075, 0.01], false);
    let mut r = ensemble(dt(0.0025), 4.0, 0.0, 0.0);
    r.extend(ensemble(dt(0.005), 2.0, 0.0, 0.0));
    // 0.0075 delays the onset by 15 turns (spread 6.3); 0.01 happens to land inside.
    r.extend(ensemble(dt(0.0075), 1.4, 0.0, 15.0));
    r.extend(ensemble(dt(0.01), 1.0, 0.0, 0.0));
    let d = decide_on(&o, &r);
    let v = |s| d.verdicts.iter().find(|v| v.setting == s).unwrap();
    assert_eq!(v(dt(0.01)).inside, Some(true));
    assert!(!v(dt(0.01)).acceptable);
    assert_eq!(d.chosen, Some(dt(0.005)));
    assert_eq!(d.first_change.as_ref().unwrap().0, dt(0.0075));
    assert!(d.first_change.unwrap().1.contains("onset turn"));
}

#[test]
fn a_segregating_control_or_an_unstable_run_rejects_a_setting() {
    let o = opts(&[0.0025, 0.005, 0.01], false);
    let mut r = ensemble(dt(0.0025), 4.0, 0.0, 0.0);
    r.extend(ensemble(dt(0.005), 2.0, 0.0, 0.0));
    let mut cheap = ensemble(dt(0.01), 1.0, 0.0, 0.0);
    // One control seed forms bands that persist: not unsegregated, whatever the means say.
    for x in cheap.iter_mut() {
        if x.scene == Scene::F && x.seed == 3 {
            x.outcomes.as_mut().unwrap().onset_turn = Some(120.0);
        }
    }
    r.extend(cheap);
    let d = decide_on(&o, &r);
    assert_eq!(d.chosen, Some(dt(0.005)));
    let (s, why) = d.first_change.unwrap();
    assert_eq!(s, dt(0.01));
    assert!(why.contains("control segregated (seeds [3])"), "{why}");

    let mut r = ensemble(dt(0.0025), 4.0, 0.0, 0.0);
    r.extend(ensemble(dt(0.005), 2.0, 0.0, 0.0));
    let mut cheap = ensemble(dt(0.01), 1.0, 0.0, 0.0);
    cheap[0].outcomes = None;
    cheap[0].unstable = Some("step 9: overlap 45%".into());
    r.extend(cheap);
    let d = decide_on(&o, &r);
    assert_eq!(d.chosen, Some(dt(0.005)));
    assert!(d.first_change.unwrap().1.contains("unstable"));
}

#[test]
fn too_few_seeds_or_a_missing_control_are_not_judged() {
    let o = opts(&[0.0025, 0.005], false);
    let mut r = ensemble(dt(0.0025), 4.0, 0.0, 0.0);
    // dt 0.005: one seed only of A, and no control.
    r.extend(
        ensemble(dt(0.005), 2.0, 0.0, 0.0)
            .into_iter()
            .filter(|x| x.scene == Scene::A && x.seed == 1),
    );
    let d = decide_on(&o, &r);
    let v = d.verdicts.iter().find(|v| v.setting == dt(0.005)).unwrap();
    assert_eq!(v.inside, None);
    assert!(!v.acceptable);
    assert_eq!(d.chosen, Some(dt(0.0025)));
    assert!(d.first_change.is_none());
    // With every seed of A but still no control: A is inside, the setting is not judged.
    let mut r = ensemble(dt(0.0025), 4.0, 0.0, 0.0);
    r.extend(
        ensemble(dt(0.005), 2.0, 0.0, 0.0)
            .into_iter()
            .filter(|x| x.scene == Scene::A),
    );
    let d = decide_on(&o, &r);
    let v = d.verdicts.iter().find(|v| v.setting == dt(0.005)).unwrap();
    assert_eq!(v.scenes[0].inside, Some(true));
    assert_eq!(v.scenes[1].inside, None);
    assert_eq!(v.inside, None);
    assert_eq!(d.chosen, Some(dt(0.0025)));
}

#[test]
fn f32_is_acceptable_only_where_its_dt_is() {
    let o = opts(&[0.0025, 0.005], true);
    let f32 = Setting {
        arithmetic: Arithmetic::F32,
        ..dt(0.005)
    };
    let mut r = ensemble(dt(0.0025), 4.0, 0.0, 0.0);
    r.extend(ensemble(f32, 1.5, 0.0, 0.0));
    // The sweep at 0.005 changes the onset: f32 at that dt is not trusted.
    r.extend(ensemble(dt(0.005), 2.0, 0.0, 20.0));
    let d = decide_on(&o, &r);
    let v = d.verdicts.iter().find(|v| v.setting == f32).unwrap();
    assert_eq!(v.inside, Some(true));
    assert!(!v.acceptable);
    assert_eq!(d.chosen, Some(dt(0.0025)));
    // Once the sweep's 0.005 is inside, the cheaper f32 is the choice.
    let mut r = ensemble(dt(0.0025), 4.0, 0.0, 0.0);
    r.extend(ensemble(f32, 1.5, 0.0, 0.0));
    r.extend(ensemble(dt(0.005), 2.0, 0.0, 0.0));
    assert_eq!(decide_on(&o, &r).chosen, Some(f32));
}

#[test]
fn a_skin_that_changes_an_outcome_is_flagged() {
    let o = OutcomeOptions {
        skins: vec![0.8],
        ..opts(&[0.0025, 0.005], false)
    };
    let skin = Setting {
        skin: 0.8,
        ..dt(0.005)
    };
    let mut r = ensemble(dt(0.0025), 4.0, 0.0, 0.0);
    r.extend(ensemble(dt(0.005), 2.0, 0.0, 0.0));
    r.extend(ensemble(skin, 1.9, 0.0, 0.0));
    let e = ensembles(&o, &r);
    let s = e
        .iter()
        .find(|x| x.setting == skin && x.scene == Scene::A)
        .unwrap();
    assert_eq!(s.identical_to_sweep, Some(true));
    let last = r.len() - 1;
    r[last].outcomes.as_mut().unwrap().contrast += 1e-6;
    let e = ensembles(&o, &r);
    let s = e
        .iter()
        .find(|x| x.setting == skin && x.scene == Scene::F)
        .unwrap();
    assert_eq!(s.identical_to_sweep, Some(false));
    let table = outcomes::markdown(&o, &r);
    assert!(table.contains("**differs from the sweep**"), "{table}");
}

#[test]
fn another_skin_changes_no_outcome_and_f32_runs_the_same_study() {
    let opts = OutcomeOptions {
        scenes: vec![Scene::A],
        seeds: vec![1],
        f32_dts: vec![0.005],
        skins: vec![0.8],
        ..tiny()
    };
    opts.validate().unwrap();
    let run = |setting: Setting| {
        let id = RunId {
            scene: Scene::A,
            setting,
            seed: 1,
        };
        outcomes::run_one(&opts, &id, None, &mut accuracy::study::Silent).unwrap()
    };
    let base = run(dt(0.005));
    let skin = run(Setting {
        skin: 0.8,
        ..dt(0.005)
    });
    // Trajectories do not depend on the rebuild schedule: the same outcomes, bit for bit.
    assert_eq!(base.outcomes, skin.outcomes);
    assert_eq!(base.steps, skin.steps);
    let f32 = run(Setting {
        arithmetic: Arithmetic::F32,
        ..dt(0.005)
    });
    let (b, f) = (base.outcomes.unwrap(), f32.outcomes.unwrap());
    assert_eq!(b.snapshots, f.snapshots);
    // Another arithmetic is another realisation of the flow: close, not equal.
    assert_ne!(b.contrast, f.contrast);
    assert!(
        (b.contrast - f.contrast).abs() < 0.05,
        "{} {}",
        b.contrast,
        f.contrast
    );
}

use crate::svg;

/// The outcome chart as SVG parses with a real SVG parser and holds its panels' titles,
/// axis labels, tick labels and the shared legend as text.
#[test]
fn the_outcome_chart_is_an_svg_with_its_labels_and_ticks() {
    let o = opts(&[0.0025, 0.005, 0.01], false);
    let mut r = ensemble(dt(0.0025), 2.0, 0.0, 0.0);
    r.extend(ensemble(dt(0.005), 1.0, 0.0, 1.0));
    r.extend(ensemble(dt(0.01), 0.5, 0.05, 6.0));
    let ens = ensembles(&o, &r);
    let bytes = accuracy::outcomes::chart::chart_of(&o, &ens, tools::chart::Format::Svg)
        .unwrap()
        .expect("a chart");
    let v = svg::parse(&bytes);
    v.has("CPU core-seconds per turn (1 thread)")
        .has("deviation from the reference")
        .has("1")
        .has("2")
        .has("0.01")
        .mentions("A: onset")
        .has("bar: +- band of chance (the rule)")
        .has("reference (smallest dt, f64)");
}

/// A segregated start: every seed finds its bands at the first snapshot, so the onset has no
/// spread; a shift finer than the slices' interval is no change, a coarser one is.
#[test]
fn an_onset_shift_finer_than_a_snapshot_is_no_change() {
    let o = OutcomeOptions {
        scenes: vec![Scene::A],
        ..opts(&[0.005, 0.01], false)
    };
    let at = |s: Setting, onset: f64| -> Vec<RunRecord> {
        (1..=5u64)
            .map(|seed| {
                rec(
                    Scene::A,
                    s,
                    seed,
                    Some(onset),
                    &[2, 2, 2],
                    Some(64.0),
                    0.4,
                    1.0,
                )
            })
            .collect()
    };
    let judge = |shift: f64| {
        let mut all = at(Setting::f64(0.005), 0.5);
        all.extend(at(Setting::f64(0.01), 0.5 + shift));
        let d = decide(&o, &ensembles(&o, &all));
        d.verdicts
            .iter()
            .find(|v| v.setting == Setting::f64(0.01))
            .unwrap()
            .inside
    };
    assert_eq!(judge(-0.048), Some(true));
    assert_eq!(judge(0.3), Some(false));
}
