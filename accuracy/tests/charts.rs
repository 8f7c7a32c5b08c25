//! The study's charts, drawn from the quick study (about a second) as SVG, parse with a
//! real SVG parser and hold their titles, axis labels with units and tick labels as text.

use crate::pdf;
use crate::svg;

use accuracy::study::charts;
use accuracy::study::{self, Silent, StudyOptions};
use tools::chart::Format;

#[test]
fn every_study_chart_is_an_svg_with_its_labels_and_ticks() {
    let rep = study::run(&StudyOptions::quick(), &mut Silent).unwrap();
    let parse = |b: Vec<u8>| svg::parse(&b);
    parse(charts::error_vs_cost(&rep, Format::Svg).unwrap())
        .has("granular temperature: relative error")
        .has("CPU seconds per turn (1 thread)")
        .has("|x - x_ref| / x_ref")
        .has("0.1")
        .has("default (dt 0.005, skin 0.4, f64)");
    parse(charts::skin(&rep, Format::Svg).unwrap())
        .has("skin (small-grain diameters)")
        .has("simulated turns per CPU hour")
        .has("0");
    parse(charts::precision(&rep, Format::Svg).unwrap())
        .has("keyframe bytes per particle")
        .has("max |c - c_exact|");
    parse(charts::stability(&rep, Format::Svg).unwrap())
        .has("dt (time units)")
        .has("max relative overlap 1 - r/d")
        .has("0.0");
    parse(charts::energy(&rep, Format::Svg).unwrap())
        .has("dt (time units)")
        .has("max |dE| per grain (reduced units)")
        .mentions("exponent");
}

/// Every study chart at `--size column` as SVG and PDF: a column-wide page, no text under
/// 7 pt, fonts outlined (SVG) or embedded (PDF).
#[test]
fn every_study_chart_prints_at_column_size_with_texts_of_at_least_7_pt() {
    use tools::chart::{Print, Size, with_print};
    let rep = study::run(&StudyOptions::quick(), &mut Silent).unwrap();
    let column = Print {
        size: Some(Size::Column),
        ..Print::default()
    };
    let width = (tools::chart::COLUMN_IN * 72.0) as f32;
    type Chart = fn(&study::Report, Format) -> accuracy::error::Result<Vec<u8>>;
    let kinds: [(&str, Chart); 5] = [
        ("error_vs_cost", charts::error_vs_cost),
        ("skin", charts::skin),
        ("precision", charts::precision),
        ("stability", charts::stability),
        ("energy", charts::energy),
    ];
    for (name, draw) in kinds {
        with_print(column, || {
            let least = svg::parse(&draw(&rep, Format::Svg).unwrap()).printed(width, 7.0);
            let least_pdf = pdf::parse(&draw(&rep, Format::Pdf).unwrap()).printed(width, 7.0);
            eprintln!("{name}: least text {least:.2} pt (SVG), {least_pdf:.2} pt (PDF)");
        });
    }
}
