use super::*;

fn history(v: &[(f64, usize)]) -> Vec<CountChange> {
    v.iter()
        .map(|&(turn, count)| CountChange { turn, count })
        .collect()
}

#[test]
fn table_entries() {
    let s = BandSummary::from_counts(&history(&[(0.0, 0), (40.0, 8), (2000.0, 6)]), None);
    assert_eq!(
        (s.initial, s.final_count, s.table.as_str()),
        (8, 6, "8 -> 6")
    );
    assert_eq!(s.stable_from_turn, Some(2000.0));
    // Gradual formation, then merges.
    let s = BandSummary::from_counts(
        &history(&[(0.0, 0), (10.0, 4), (20.0, 12), (300.0, 10), (900.0, 6)]),
        None,
    );
    assert_eq!(s.table, "12 -> 6");
    // Never changes after forming.
    let s = BandSummary::from_counts(&history(&[(0.0, 0), (30.0, 8)]), None);
    assert_eq!(s.table, "8");
    assert_eq!(s.stable_from_turn, Some(30.0));
    // Rises again after falling: a range.
    let s = BandSummary::from_counts(
        &history(&[
            (0.0, 2),
            (100.0, 4),
            (200.0, 6),
            (300.0, 4),
            (400.0, 6),
            (500.0, 2),
        ]),
        None,
    );
    assert_eq!(s.table, "2-6");
    // No bands ever.
    let s = BandSummary::from_counts(&history(&[(0.0, 0)]), None);
    assert_eq!(s.table, "-");
    assert_eq!(s.stable_from_turn, None);
}

#[test]
fn rejects_bad_params_and_empty_records() {
    let g = AxialGrid::new(0.0, 1.0, 16, true).unwrap();
    let p = TrackerParams {
        sample_every: 0.0,
        ..TrackerParams::default()
    };
    assert!(BandTracker::new(p, g).is_err());
    let t = BandTracker::new(TrackerParams::default(), g).unwrap();
    assert!(t.finish().is_err());
    let mut t = BandTracker::new(TrackerParams::default(), g).unwrap();
    assert!(t.push(0.0, &[0.5; 15]).is_err());
    assert!(t.push(f64::NAN, &[0.5; 16]).is_err());
}
