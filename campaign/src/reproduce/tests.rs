use super::*;
use crate::reproduce::report::block_start;

#[test]
fn paper_band_column_parses() {
    assert_eq!(paper_counts("8->6"), Some((8, 6)));
    assert_eq!(paper_counts("2-6"), Some((2, 6)));
    assert_eq!(paper_counts("8"), Some((8, 8)));
    assert_eq!(paper_counts("-"), None);
}

#[test]
fn rules_classify_table_one_as_the_paper_does() {
    let rule = |id: &str| Rule::of(&presets::find(id).unwrap());
    for id in ["A", "B", "C", "D", "L", "M"] {
        assert_eq!(rule(id), Rule::WallFavoursBig, "{id}");
    }
    for id in ["E", "N"] {
        assert_eq!(rule(id), Rule::EqualWallsBigRougher, "{id}");
    }
    assert_eq!(rule("W"), Rule::EqualWallsBigNotRougher);
    for id in ["F", "G", "H"] {
        assert_eq!(rule(id), Rule::WallFavoursSmall, "{id}");
    }
    // The paper's outcome column agrees with the rule for every quick-tier run.
    for id in QUICK_RUNS {
        let p = presets::find(id).unwrap();
        assert_eq!(
            paper_counts(&p.paper_bands).is_some(),
            Rule::of(&p).predicts_bands(),
            "{id}"
        );
    }
}

fn analysis(id: &str, bands: usize) -> RunAnalysis {
    RunAnalysis {
        id: id.into(),
        particles: 0,
        first_turn: 0.0,
        last_turn: 40.0,
        seed: 1,
        dt: 0.005,
        wall_seconds: 0.0,
        summary: BandSummary {
            initial: bands,
            final_count: bands,
            min: bands,
            max: bands,
            table: bands.to_string(),
            stable_from_turn: None,
            final_wavelength: None,
        },
        onset_turn: None,
        segregated: bands > 0,
    }
}

#[test]
fn verdicts_follow_the_papers_outcome_column() {
    let judge =
        |id: &str, bands: usize| Verdict::judge(&presets::find(id).unwrap(), &analysis(id, bands));
    // A: 8 -> 6 in the paper; 4 to 10 agree.
    assert_eq!(judge("A", 8), Verdict::Agrees);
    assert_eq!(judge("A", 4), Verdict::Agrees);
    assert_eq!(judge("A", 10), Verdict::Agrees);
    assert_eq!(judge("A", 12), Verdict::CountDiffers);
    assert_eq!(judge("A", 2), Verdict::CountDiffers);
    assert_eq!(judge("A", 0), Verdict::NoBands);
    assert_eq!(judge("F", 0), Verdict::Agrees);
    assert_eq!(judge("F", 2), Verdict::SpuriousBands);
    // W starts segregated and the paper sees it mix.
    assert_eq!(judge("W", 2), Verdict::NotMixedYet);
    assert_eq!(judge("W", 0), Verdict::Agrees);
    assert_eq!(judge("V", 2), Verdict::Agrees);
}

#[test]
fn blocks_are_replaced_in_place_and_kept_across_a_rewrite() {
    let one = splice(
        "# Report\n\ntext\n",
        long::BLOCK,
        "## Long\n\nA in progress\n",
    );
    assert!(one.starts_with("# Report\n\ntext\n\n<!-- granrot-reproduce: long tier -->\n## Long"));
    let two = splice(&one, seeds::BLOCK, "## Seeds");
    let three = splice(&two, long::BLOCK, "## Long\n\nA complete");
    assert!(!three.contains("in progress"), "{three}");
    assert_eq!(
        three.matches(&block_start(long::BLOCK)).count(),
        1,
        "{three}"
    );
    // The long block stays before the seed block it preceded.
    assert!(three.find("## Long").unwrap() < three.find("## Seeds").unwrap());
    assert_eq!(
        block_body(&three, long::BLOCK),
        Some("## Long\n\nA complete")
    );
    assert_eq!(block_body(&three, "other"), None);
    // A tier's report rewritten from scratch keeps both blocks.
    let rewritten = keep_blocks(&three, "# New report\n");
    assert!(rewritten.starts_with("# New report\n"));
    assert_eq!(block_body(&rewritten, seeds::BLOCK), Some("## Seeds"));
    assert_eq!(
        block_body(&rewritten, long::BLOCK),
        Some("## Long\n\nA complete")
    );
}

#[test]
fn the_long_tier_is_five_runs_at_the_papers_lengths_and_any_other_on_request() {
    let dir = Path::new("/nonexistent");
    let runs = plan(Tier::Long, None, 1, None, dir).unwrap();
    let got: Vec<(String, f64)> = runs
        .iter()
        .map(|r| (r.preset.id.clone(), r.turns))
        .collect();
    let want = [
        ("A", 4300.0),
        ("L", 1600.0),
        ("M", 3500.0),
        ("N", 3800.0),
        ("W", 3900.0),
    ];
    assert_eq!(got, want.map(|(i, t)| (i.to_string(), t)));
    let b = plan(Tier::Long, None, 1, Some(&["B".to_string()]), dir).unwrap();
    assert_eq!(b[0].turns, 5800.0);
    let named = ["C", "X", "T"].map(String::from);
    let more = plan(Tier::Long, None, 1, Some(&named), dir).unwrap();
    let got: Vec<(&str, f64)> = more
        .iter()
        .map(|r| (r.preset.id.as_str(), r.turns))
        .collect();
    assert_eq!(got, [("C", 500.0), ("X", 5400.0), ("T", 2500.0)]);
    assert!(plan(Tier::Long, None, 1, Some(&["Z".to_string()]), dir).is_err());
}

#[test]
fn a_run_at_another_dt_passes_it_on_and_costs_accordingly() {
    let dir = Path::new("/nonexistent");
    let mut runs = plan(Tier::Long, None, 1, Some(&["M".to_string()]), dir).unwrap();
    let paper = runs[0].particle_steps();
    set_dt(&mut runs, 0.01).unwrap();
    let args = &runs[0].spec.args;
    assert_eq!(&args[args.len() - 2..], ["--dt", "0.01"]);
    // Half the steps per turn at twice the step.
    assert!((runs[0].particle_steps() / paper - 0.5).abs() < 1e-3);
    for bad in [0.0, -0.01, f64::NAN, f64::INFINITY] {
        assert!(set_dt(&mut runs, bad).is_err(), "{bad}");
    }
}

#[test]
fn plan_refuses_unknown_runs_and_bad_turns() {
    let dir = Path::new("/nonexistent");
    assert!(plan(Tier::Quick, Some(0.0), 1, None, dir).is_err());
    assert!(plan(Tier::Quick, None, 1, Some(&["T".to_string()]), dir).is_err());
    let ids = |v: &[PlannedRun]| v.iter().map(|r| r.preset.id.clone()).collect::<String>();
    let only: Vec<String> = ["W", "a", "F"].iter().map(|s| s.to_string()).collect();
    assert_eq!(
        ids(&plan(Tier::Quick, None, 1, Some(&only), dir).unwrap()),
        "WAF"
    );
    let runs = plan(Tier::Quick, Some(2.0), 7, Some(&["a".to_string()]), dir).unwrap();
    assert_eq!(runs.len(), 1);
    assert_eq!(runs[0].particles, 4664);
    assert_eq!(runs[0].spec.output, dir.join("A.mcap"));
    assert!(runs[0].spec.args.contains(&"7".to_string()));
    assert_eq!(plan(Tier::Full, None, 1, None, dir).unwrap().len(), 24);
}

#[test]
fn wall_times_read_in_one_unit_per_range() {
    use super::report::hours_minutes;
    assert_eq!(hours_minutes(42.0), "42 s");
    assert_eq!(hours_minutes(504.0), "8 min");
    assert_eq!(hours_minutes(624.0), "10 min");
    assert_eq!(hours_minutes(3570.0), "1h00");
    assert_eq!(hours_minutes(3844.0), "1h04");
}

#[test]
fn on_a_cluster_each_run_gets_threads_from_its_size_one_array_per_count() {
    assert_eq!(cluster::threads_for(0), 1);
    assert_eq!(cluster::threads_for(2_500), 1);
    assert_eq!(cluster::threads_for(4_664), 2);
    assert_eq!(cluster::threads_for(27_392), 11);
    assert_eq!(cluster::threads_for(10_000_000), cluster::MAX_THREADS);
    let data = std::env::temp_dir().join(format!("granrot-cluster-{}", std::process::id()));
    let only: Vec<String> = ["A", "J", "B"].iter().map(|s| s.to_string()).collect();
    let runs = plan(Tier::Full, None, 1, Some(&only), &cluster::runs_dir(&data)).unwrap();
    let options = crate::sweep::SlurmOptions::default();
    let by_size = cluster::plan("t", &data, &runs, 0, 5e6, options.clone()).unwrap();
    let threads: Vec<usize> = by_size
        .points
        .iter()
        .map(|p| by_size.threads_of(p))
        .collect();
    assert_eq!(threads, [2, 11, 2]);
    let arrays = crate::slurm::arrays(&by_size, &[0, 1, 2]);
    let groups: Vec<(usize, Vec<usize>)> = arrays
        .iter()
        .map(|a| (a.threads, a.indices.clone()))
        .collect();
    assert_eq!(groups, [(2, vec![0, 2]), (11, vec![1])]);
    // Each array's time limit is its own slowest run's on its threads: J's on 11 threads
    // is not A's.
    assert_ne!(arrays[0].time, arrays[1].time);
    // --threads N sets every run's, in one array.
    let fixed = cluster::plan("t", &data, &runs, 3, 5e6, options).unwrap();
    assert!(fixed.points.iter().all(|p| fixed.threads_of(p) == 3));
    assert_eq!(crate::slurm::arrays(&fixed, &[0, 1, 2]).len(), 1);
    let _ = std::fs::remove_dir_all(&data);
}

#[test]
fn on_a_cluster_each_run_keeps_its_kinds_dt_and_gets_the_skin_of_its_step() {
    let data = std::env::temp_dir().join(format!("granrot-cluster-dt-{}", std::process::id()));
    let only: Vec<String> = ["C", "J"].iter().map(|s| s.to_string()).collect();
    let mut runs = plan(
        Tier::Full,
        Some(2.0),
        1,
        Some(&only),
        &cluster::runs_dir(&data),
    )
    .unwrap();
    let ensembles =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/accuracy-outcomes");
    let steps = super::set_kind_dt(&mut runs, &ensembles).unwrap();
    // J's ten seeds reject dt 0.01: the paper's step; C is A's kind, which allows more.
    assert_eq!(steps[1].dt, 0.005, "{:?}", steps[1]);
    assert!(steps[0].dt > 0.005, "{:?}", steps[0]);
    for (r, k) in runs.iter().zip(&steps) {
        assert_eq!(r.preset.config.dt, k.dt);
        assert_eq!(
            r.spec.args[r.spec.args.len() - 2..],
            ["--dt".to_string(), k.dt.to_string()]
        );
    }
    let p = cluster::plan("t", &data, &runs, 0, 5e6, Default::default()).unwrap();
    for (point, k) in p.points.iter().zip(&steps) {
        assert_eq!(point.config.dt, k.dt);
        assert_eq!(
            point.config.skin,
            model::RunConfig::skin_for(k.dt),
            "{}",
            point.name
        );
    }
    // A folder without the ensembles is refused, not read as "nothing judged".
    let e = super::set_kind_dt(&mut runs, std::path::Path::new("/nonexistent")).unwrap_err();
    assert!(e.to_string().contains("--ensembles DIR"), "{e}");
    let _ = std::fs::remove_dir_all(&data);
}
