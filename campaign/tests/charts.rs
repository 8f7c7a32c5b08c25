//! The campaign's charts as SVG parse with a real SVG parser and hold their titles, axis
//! labels and tick labels as text: the long tier's band-count chart from the committed
//! summary of run A, and the sweep's phase diagram over the 16-run example.

#[path = "../../tools/tests/common/pdf.rs"]
mod pdf;
#[path = "../../tools/tests/common/svg.rs"]
mod svg;

use std::collections::BTreeMap;
use std::path::Path;

use campaign::collect::{Row, phase_diagram};
use campaign::reproduce::long;
use campaign::sweep::{Plan, value_text};
use tools::chart::Format;

#[test]
fn the_band_count_chart_is_an_svg_with_its_labels_and_ticks() {
    let (s, _) = long::load(Path::new("../docs/repro/long"), "A")
        .unwrap()
        .expect("docs/repro/long/A-bands.json");
    let v = svg::parse(&long::count_chart(&s, Format::Svg).unwrap());
    v.has("time (turns)")
        .has("bands")
        .has("granrot")
        .has("0")
        .mentions("run A: bands against turns")
        .mentions("paper");
    // The count axis reaches the largest count of the run (the summary is the committed one,
    // so its counts change as the run goes on; the axis must follow). The time axis's ticks
    // are thousands of turns, far above twice any band count.
    let most = s.counts.iter().map(|c| c.count).max().unwrap();
    let ticks: Vec<usize> = v
        .texts
        .iter()
        .filter_map(|t| t.trim().parse().ok())
        .collect();
    assert!(
        ticks
            .iter()
            .any(|&t| t > 0 && (most..=2 * most).contains(&t)),
        "no tick at or above {most} bands in {:?}",
        v.texts
    );
}

#[test]
fn the_phase_diagram_is_an_svg_with_its_labels_and_cells() {
    let plan = Plan::load(Path::new("../examples/sweep/gamma-a32.toml"), None, None).unwrap();
    let rows: Vec<Row> = plan
        .points
        .iter()
        .map(|p| {
            let values: BTreeMap<String, String> = p
                .values
                .iter()
                .map(|(k, v)| (k.clone(), value_text(v)))
                .collect();
            let seg = values.get("gamma_bw").is_some_and(|v| v == "10");
            Row {
                index: p.index,
                run: p.name.clone(),
                grid_point: p.grid_point,
                seed: p.seed,
                values,
                state: "complete".into(),
                last_turn: Some(p.turns),
                segregated: Some(seg),
                initial_bands: Some(if seg { 4 } else { 0 }),
                final_bands: Some(if seg { 2 } else { 0 }),
                bands: Some(if seg { "4 -> 2" } else { "-" }.into()),
                onset_turn: None,
                wavelength: None,
                table1: None,
                table1_bands: None,
                table1_length: None,
            }
        })
        .collect();
    let chart = phase_diagram(&plan, &rows, "gamma_bw", "gamma_sw", Format::Svg).unwrap();
    svg::parse(&chart)
        .has("gamma_bw")
        .has("gamma_sw")
        .has("2")
        .has("10")
        .has("4 -> 2")
        .has("bands at the end")
        .mentions("gamma_bb = 2")
        .mentions("band formation over gamma_bw and gamma_sw");
}

/// The band-count chart at `--size column` as SVG and PDF: a column-wide page, no text under
/// 7 pt, fonts outlined (SVG) or embedded (PDF).
#[test]
fn the_band_count_chart_prints_at_column_size_with_texts_of_at_least_7_pt() {
    use tools::chart::{Print, Size, with_print};
    let (s, _) = long::load(Path::new("../docs/repro/long"), "A")
        .unwrap()
        .expect("docs/repro/long/A-bands.json");
    let column = Print {
        size: Some(Size::Column),
        ..Print::default()
    };
    let width = (tools::chart::COLUMN_IN * 72.0) as f32;
    with_print(column, || {
        svg::parse(&long::count_chart(&s, Format::Svg).unwrap()).printed(width, 7.0);
        pdf::parse(&long::count_chart(&s, Format::Pdf).unwrap()).printed(width, 7.0);
    });
}
