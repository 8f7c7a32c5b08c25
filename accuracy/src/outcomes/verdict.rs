//! The study's verdict: each setting's ensemble (mean and seed-to-seed spread of every
//! outcome, and cost), its deviation from the reference ensemble against the band of
//! chance, and the cheapest acceptable setting under the documented rule.

use super::*;

/// Mean and sample standard deviation of the finite values (NaN when none; spread NaN
/// below two).
pub fn mean_sd(v: &[f64]) -> (f64, f64, usize) {
    let f: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    let n = f.len();
    if n == 0 {
        return (f64::NAN, f64::NAN, 0);
    }
    let m = f.iter().sum::<f64>() / n as f64;
    let sd = if n < 2 {
        f64::NAN
    } else {
        (f.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n as f64 - 1.0)).sqrt()
    };
    (m, sd, n)
}

/// One scene at one setting over its seeds.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Ensemble {
    pub scene: Scene,
    pub setting: Setting,
    pub seeds: Vec<u64>,
    /// Runs the stability guard stopped.
    pub unstable: Vec<u64>,
    /// Per outcome: mean, seed-to-seed standard deviation, number of finite values.
    pub mean: Vec<f64>,
    pub spread: Vec<f64>,
    pub defined: Vec<usize>,
    /// Seeds whose band count stayed non-zero for the persistence (an onset).
    pub segregated: Vec<u64>,
    pub cpu_seconds_per_turn: f64,
    pub cpu_spread: f64,
    pub particles: usize,
    /// Outcomes identical seed by seed to the sweep's run at the same dt (skins only).
    pub identical_to_sweep: Option<bool>,
}

/// Groups records into ensembles, in the order of the settings, per scene.
pub fn ensembles(opts: &OutcomeOptions, records: &[RunRecord]) -> Vec<Ensemble> {
    let mut out = Vec::new();
    for &scene in &opts.scenes {
        for s in opts.settings() {
            let rs: Vec<&RunRecord> = records
                .iter()
                .filter(|r| r.scene == scene && r.setting == s)
                .collect();
            if rs.is_empty() {
                continue;
            }
            let vals: Vec<Vec<f64>> = rs
                .iter()
                .filter_map(|r| r.outcomes.as_ref().map(|o| o.values(opts.turns)))
                .collect();
            let k = opts.outcome_names().len();
            let (mut mean, mut spread, mut defined) = (vec![], vec![], vec![]);
            for j in 0..k {
                let col: Vec<f64> = vals.iter().map(|v| v[j]).collect();
                let (m, sd, n) = mean_sd(&col);
                mean.push(m);
                spread.push(sd);
                defined.push(n);
            }
            let cost: Vec<f64> = rs.iter().map(|r| r.cpu_seconds_per_turn).collect();
            let (c, cs, _) = mean_sd(&cost);
            let identical_to_sweep = (s.knob() == Knob::Skin).then(|| {
                rs.iter().all(|r| {
                    records
                        .iter()
                        .find(|q| {
                            q.scene == scene && q.seed == r.seed && q.setting == Setting::f64(s.dt)
                        })
                        .is_none_or(|q| q.outcomes == r.outcomes)
                })
            });
            out.push(Ensemble {
                scene,
                setting: s,
                seeds: rs
                    .iter()
                    .filter(|r| r.outcomes.is_some())
                    .map(|r| r.seed)
                    .collect(),
                unstable: rs
                    .iter()
                    .filter(|r| r.unstable.is_some())
                    .map(|r| r.seed)
                    .collect(),
                mean,
                spread,
                defined,
                segregated: rs
                    .iter()
                    .filter(|r| r.outcomes.as_ref().is_some_and(|o| o.onset_turn.is_some()))
                    .map(|r| r.seed)
                    .collect(),
                cpu_seconds_per_turn: c,
                cpu_spread: cs,
                particles: rs[0].particles,
                identical_to_sweep,
            });
        }
    }
    out
}

/// One outcome of one scene at one setting against the reference ensemble.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Deviation {
    pub outcome: String,
    /// Setting's mean minus the reference's.
    pub deviation: f64,
    /// The band of chance: the pooled seed-to-seed standard deviation.
    pub band: f64,
    pub inside: bool,
}

/// One scene at one setting, judged.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SceneVerdict {
    pub scene: Scene,
    pub deviations: Vec<Deviation>,
    /// None: not judged (too few seeds, or the ensemble is missing); why in `note`.
    pub inside: Option<bool>,
    pub note: String,
}

/// A setting against the rule.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Verdict {
    pub setting: Setting,
    pub is_reference: bool,
    /// Mean CPU seconds per turn over its runs in every scene.
    pub cost: f64,
    pub scenes: Vec<SceneVerdict>,
    /// Stays inside in every scene and the control stays unsegregated (None: not judged).
    pub inside: Option<bool>,
    /// Inside, and so is every setting it builds on.
    pub acceptable: bool,
}

/// The rule's result.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Decision {
    pub verdicts: Vec<Verdict>,
    /// The cheapest acceptable setting.
    pub chosen: Option<Setting>,
    /// The most expensive setting that does not stay inside, and why.
    pub first_change: Option<(Setting, String)>,
}

/// The finest onset shift the slices resolve, turns: their interval (0.1 turn).
pub const ONSET_RESOLUTION_TURNS: f64 = 0.1;

/// The band of chance of outcome `j` between the reference ensemble `r` and `e`: the pooled
/// seed-to-seed standard deviation, at least twice the standard error of the difference of
/// the two means (module documentation).
pub fn band_of_chance(r: &Ensemble, e: &Ensemble, j: usize) -> f64 {
    // A spread of one defined value is unknown; it counts as no spread.
    let sd = |x: f64| if x.is_finite() { x } else { 0.0 };
    let pooled = ((sd(r.spread[j]).powi(2) + sd(e.spread[j]).powi(2)) / 2.0).sqrt();
    let (nr, ne) = (r.defined[j].max(1) as f64, e.defined[j].max(1) as f64);
    pooled.max(2.0 * pooled * (1.0 / nr + 1.0 / ne).sqrt())
}

fn judge_scene(
    names: &[String],
    reference: Option<&Ensemble>,
    e: Option<&Ensemble>,
    control: bool,
    scene: Scene,
) -> SceneVerdict {
    let not = |note: String| SceneVerdict {
        scene,
        deviations: vec![],
        inside: None,
        note,
    };
    let (Some(r), Some(e)) = (reference, e) else {
        return not("not run".into());
    };
    if !e.unstable.is_empty() {
        return SceneVerdict {
            scene,
            deviations: vec![],
            inside: Some(false),
            note: format!("unstable (seeds {:?})", e.unstable),
        };
    }
    if r.seeds.len() < MIN_SEEDS || e.seeds.len() < MIN_SEEDS {
        return not(format!(
            "{} and {} seeds; at least {MIN_SEEDS} each are needed",
            r.seeds.len(),
            e.seeds.len()
        ));
    }
    let mut devs = Vec::new();
    let mut notes = Vec::new();
    for (j, name) in names.iter().enumerate() {
        if !r.mean[j].is_finite() {
            // Not defined in the reference (the control's wavelength): nothing to keep.
            continue;
        }
        let d = e.mean[j] - r.mean[j];
        // An onset is seen no finer than the slices' interval: a shift below it (a segregated
        // start's bands, found at the first snapshot by every seed, land a few steps apart
        // at another dt) is no change, even where the seeds agree exactly.
        let floor = if j == 0 { ONSET_RESOLUTION_TURNS } else { 0.0 };
        let band = band_of_chance(r, e, j).max(floor);
        let inside = d.abs() <= band;
        if !inside && !control {
            notes.push(format!(
                "{name} {:+.3} beyond ±{:.3}",
                if d.is_finite() { d } else { f64::NAN },
                band
            ));
        }
        devs.push(Deviation {
            outcome: name.clone(),
            deviation: d,
            band,
            inside,
        });
    }
    if control && !e.segregated.is_empty() {
        notes.push(format!("control segregated (seeds {:?})", e.segregated));
    }
    SceneVerdict {
        scene,
        inside: Some(notes.is_empty()),
        deviations: devs,
        note: notes.join("; "),
    }
}

/// Applies the rule of the module documentation to the ensembles.
pub fn decide(opts: &OutcomeOptions, ens: &[Ensemble]) -> Decision {
    let names = opts.outcome_names();
    let reference = opts.reference();
    let find = |scene: Scene, s: &Setting| ens.iter().find(|e| e.scene == scene && e.setting == *s);
    let mut verdicts: Vec<Verdict> = Vec::new();
    for s in opts.settings() {
        let scenes: Vec<SceneVerdict> = opts
            .scenes
            .iter()
            .map(|&sc| {
                judge_scene(
                    &names,
                    find(sc, &reference),
                    find(sc, &s),
                    sc.is_control(),
                    sc,
                )
            })
            .collect();
        let inside = if scenes.iter().any(|v| v.inside == Some(false)) {
            Some(false)
        } else if scenes.iter().all(|v| v.inside == Some(true)) {
            Some(true)
        } else {
            None
        };
        let costs: Vec<f64> = opts
            .scenes
            .iter()
            .filter_map(|&sc| find(sc, &s))
            .flat_map(|e| std::iter::repeat_n(e.cpu_seconds_per_turn, e.seeds.len().max(1)))
            .collect();
        verdicts.push(Verdict {
            setting: s,
            is_reference: s == reference,
            cost: mean_sd(&costs).0,
            scenes,
            inside,
            acceptable: false,
        });
    }
    // Acceptable: inside, and every setting it builds on inside too.
    let inside_of = |v: &[Verdict], s: &Setting| {
        v.iter()
            .find(|x| x.setting == *s)
            .is_some_and(|x| x.inside == Some(true))
    };
    let snapshot = verdicts.clone();
    for v in &mut verdicts {
        let s = v.setting;
        let base_ok = match s.knob() {
            Knob::Dt => snapshot
                .iter()
                .filter(|x| x.setting.knob() == Knob::Dt && x.setting.dt < s.dt)
                .all(|x| x.inside == Some(true)),
            _ => {
                inside_of(&snapshot, &Setting::f64(s.dt))
                    && snapshot
                        .iter()
                        .filter(|x| x.setting.knob() == Knob::Dt && x.setting.dt < s.dt)
                        .all(|x| x.inside == Some(true))
            }
        };
        v.acceptable = v.inside == Some(true) && base_ok;
    }
    let chosen = verdicts
        .iter()
        .filter(|v| v.acceptable && v.cost.is_finite())
        .min_by(|a, b| a.cost.total_cmp(&b.cost))
        .map(|v| v.setting);
    let first_change = verdicts
        .iter()
        .filter(|v| v.inside == Some(false))
        .max_by(|a, b| a.cost.total_cmp(&b.cost))
        .map(|v| {
            let why = v
                .scenes
                .iter()
                .filter(|s| s.inside == Some(false))
                .map(|s| format!("{}: {}", s.scene.id(), s.note))
                .collect::<Vec<_>>()
                .join("; ");
            (v.setting, why)
        });
    Decision {
        verdicts,
        chosen,
        first_change,
    }
}
