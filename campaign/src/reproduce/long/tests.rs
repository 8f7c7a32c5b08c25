use super::*;
use crate::reproduce::dtcheck::{DT_CHECK_TURNS, DtCheck, DtCheckRun};
use crate::reproduce::{Tier, analysis_of, plan, track_stream};
use tools::synthetic::SyntheticHistory;

/// A history in two pieces, tracked as one (the second piece repeats the first's last
/// snapshots, as a continued run does).
fn eight_to_six(turns: f64) -> (PlannedRun, RunAnalysis, TrackingReport) {
    let h = SyntheticHistory::eight_to_six(turns, 30.0);
    let run = plan(
        Tier::Long,
        None,
        1,
        Some(&["A".to_string()]),
        Path::new("/x"),
    )
    .unwrap()
    .remove(0);
    let n = h.snapshots();
    let (report, _) = track_stream(h.grid, (0.0, h.turn(n - 1)), None, |push| {
        let mut buf = vec![0.0; h.grid.n_slices];
        let mut latest = f64::NEG_INFINITY;
        for piece in [0..n / 2 + 5, n / 2..n] {
            for k in piece {
                let t = h.fill(k, &mut buf);
                if t > latest {
                    latest = t;
                    push(t, &buf)?;
                }
            }
        }
        Ok(())
    })
    .unwrap();
    let a = analysis_of(&report, "A".into(), 4664, 1, 0.0);
    (run, a, report)
}

#[test]
fn a_merge_in_a_run_of_two_pieces_is_listed_and_an_unfinished_run_has_no_verdict() {
    let (run, a, report) = eight_to_six(60.0);
    let (s, m) = summarise(&run, &a, &report, false, 2).unwrap();
    assert_eq!(s.final_count, 6, "{s:?}");
    let merges: Vec<&EventRow> = m.events.iter().filter(|e| e.kind == "merge").collect();
    assert_eq!(merges.len(), 1, "{m:?}");
    // The small band centred at 16 vanished after turn 30.
    assert!(
        (merges[0].position.unwrap() - 16.0).abs() < 2.0,
        "{merges:?}"
    );
    assert!(
        merges[0].turn >= 30.0 && merges[0].turn < 35.0,
        "{merges:?}"
    );
    assert_eq!(merges[0].joined.len(), 2);
    assert_eq!(s.verdict, None);
    let entry = LongEntry {
        run: run.clone(),
        result: Some((s.clone(), m.clone(), Source::Files)),
        pictures: Some(("long/A-spacetime.png".into(), "long/A-bands.png".into())),
    };
    let ctx = LongContext {
        command: "granrot-reproduce --tier long".into(),
        data_dir: "repro-long".into(),
        summary_dir: "docs/repro/long".into(),
        commit: None,
        speed: 5.3e6,
        dt_check: None,
    };
    let text = section(&ctx, std::slice::from_ref(&entry));
    assert!(
        text.contains("| A | in progress: 60 of 4300 turns |"),
        "{text}"
    );
    assert!(text.contains("none yet (in progress)"), "{text}");
    assert!(!text.contains("Verdict: "), "{text}");
    assert!(text.contains("from 2 files"), "{text}");
    assert!(text.contains("](long/A-bands.png)"), "{text}");
    let row = format!("| {:.1} | ", merges[0].turn);
    assert!(text.contains(&row), "{row} not in {text}");
    // Finished, the same history gets the verdict against Table I's 8 -> 6.
    let (s, m) = summarise(&run, &a, &report, true, 2).unwrap();
    assert_eq!(s.verdict.as_deref(), Some("agrees"));
    let text = section(
        &ctx,
        &[LongEntry {
            result: Some((s, m, Source::Files)),
            ..entry.clone()
        }],
    );
    assert!(text.contains("Verdict: agrees."), "{text}");
    assert!(text.contains("1 of 1 runs complete"), "{text}");
    assert!(!text.contains("the paper's 0.005"), "{text}");
    // At twice the paper's dt the run says so, and costs half.
    let (mut s2, m2) = summarise(&run, &a, &report, true, 2).unwrap();
    s2.dt = 0.01;
    let check = DtCheck {
        id: "A".into(),
        seed: 1,
        turns: DT_CHECK_TURNS,
        runs: [(0.005, "long run"), (0.01, "dt check")]
            .map(|(dt, source)| DtCheckRun {
                dt,
                ..DtCheck::run_of(&a, source, &format!("dt-check-A-{dt}.png"))
            })
            .to_vec(),
    };
    let text2 = section(
        &LongContext {
            dt_check: Some(check.markdown(|n| format!("long/{n}"))),
            ..ctx.clone()
        },
        &[LongEntry {
            result: Some((s2, m2, Source::Files)),
            ..entry.clone()
        }],
    );
    assert!(
        text2.contains("at dt = 0.01, 2x the paper's 0.005"),
        "{text2}"
    );
    assert!(
        text2.contains("| A | complete (60 turns) | 4664 | 1 | 0.01 |"),
        "{text2}"
    );
    assert!(text2.contains("### dt check: A's first 300 turns at dt 0.005 and 0.01"));
    assert!(text2.contains("](long/dt-check-A-0.01.png)"), "{text2}");
    let cost = |t: &str| t.split("particle-steps:").next().unwrap().to_string();
    assert_ne!(cost(&text), cost(&text2));
    // At the paper's length, no bands is a disagreement, not "not yet"; 8 agrees within
    // the tolerance but is named beside the paper's 6.
    let mut none = a.clone();
    none.summary.final_count = 0;
    none.segregated = false;
    let (s, _) = summarise(&run, &none, &report, true, 1).unwrap();
    assert_eq!(
        s.verdict.as_deref(),
        Some("disagrees: no bands (paper: bands)")
    );
    let mut eight = a.clone();
    eight.summary.final_count = 8;
    let (s, _) = summarise(&run, &eight, &report, true, 1).unwrap();
    assert_eq!(
        s.verdict.as_deref(),
        Some("agrees within the tolerance (final count 8, the paper's 6)")
    );
}

#[test]
fn summaries_survive_a_round_trip_and_the_chart_is_small() {
    let (run, a, report) = eight_to_six(40.0);
    let (s, m) = summarise(&run, &a, &report, false, 1).unwrap();
    let dir = std::env::temp_dir().join(format!("granrot-long-{}", std::process::id()));
    store(&dir, &s, &m, &Figures::new(&[Format::Png, Format::Svg])).unwrap();
    assert_eq!(load(&dir, "A").unwrap(), Some((s.clone(), m)));
    assert_eq!(load(&dir, "L").unwrap(), None);
    let png = std::fs::metadata(dir.join("A-bands.png")).unwrap().len();
    assert!(png < 300_000, "{png} bytes");
    let svg = std::fs::read_to_string(dir.join("A-bands.svg")).unwrap();
    assert!(svg.contains("<svg"), "{svg:.80}");
    // The step chart goes from 0 bands to 8 and then 6.
    let counts: Vec<usize> = s.counts.iter().map(|c| c.count).collect();
    assert_eq!(counts.last(), Some(&6), "{counts:?}");
    assert!(counts.contains(&8), "{counts:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_chart_shows_the_count_where_it_meets_the_papers_line() {
    let (run, a, report) = eight_to_six(40.0);
    let (mut s, _) = summarise(&run, &a, &report, true, 1).unwrap();
    s.planned_turns = s.last_turn;
    // From turn ~32 to 40 granrot's 6 lies on the paper's final 6: still drawn, in blue.
    let png = count_chart(&s, Format::Png).unwrap();
    let mut reader = png::Decoder::new(std::io::Cursor::new(png))
        .read_info()
        .unwrap();
    let mut px = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut px).unwrap();
    let (w, h) = (info.width as usize, info.height as usize);
    let blue_right = (w * 9 / 10..w)
        .flat_map(|x| (0..h).map(move |y| (x, y)))
        .filter(|&(x, y)| px[(y * w + x) * 3..(y * w + x) * 3 + 3] == [30, 90, 200])
        .count();
    assert!(
        blue_right > 10,
        "{blue_right} blue pixels in the last tenth"
    );
}
