//! The chart of the outcome study ([`crate::outcomes`]): for each scene and each outcome
//! defined in its reference ensemble, the deviation of a setting's ensemble mean from the
//! reference's against the setting's cost, with the band of chance drawn twice: shaded
//! across the panel, ± the reference's seed-to-seed spread; as a grey bar at each setting,
//! ± the band the rule compares with ([`crate::outcomes::band_of_chance`]; a point whose bar
//! does not reach zero changes the outcome). The control's panels are drawn the same way,
//! though the rule asks of the control only that it stays unsegregated.

use crate::error::Result;
use crate::outcomes::{Ensemble, Knob, OutcomeOptions, decide};
use tools::chart::{self, Axis, Band, Bar, Format, Legend, Marker, Note, Plot, Series};
use tools::raster::Rgb;

const BLUE: Rgb = [40, 90, 200];
const RED: Rgb = [200, 50, 40];
const GREEN: Rgb = [30, 150, 70];
const BLACK: Rgb = [0, 0, 0];
const BAND: Rgb = [226, 226, 226];
const BAR: Rgb = [140, 140, 140];

/// Pixels of one panel.
const PANEL: (u32, u32) = (470, 340);

/// The chart in `format`; None when no setting besides the reference has an ensemble yet.
pub fn chart_of(
    opts: &OutcomeOptions,
    ens: &[Ensemble],
    format: Format,
) -> Result<Option<Vec<u8>>> {
    let names = opts.outcome_names();
    let reference = opts.reference();
    let dec = decide(opts, ens);
    let cost_of = |e: &Ensemble| {
        dec.verdicts
            .iter()
            .find(|v| v.setting == e.setting)
            .map_or(f64::NAN, |v| v.cost)
    };
    let xs: Vec<f64> = ens
        .iter()
        .map(cost_of)
        .filter(|x| x.is_finite() && *x > 0.0)
        .collect();
    if ens.iter().all(|e| e.setting == reference) || xs.is_empty() {
        return Ok(None);
    }
    let (xa, xb) = xs
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    let pad = 10f64.powf(0.08 * (xb / xa).log10().max(0.2));
    // More room on the right: the reference's label stands beside it.
    let x = Axis::log("CPU core-seconds per turn (1 thread)").range(xa / pad, xb * pad.powf(2.5));
    let mut panels = Vec::new();
    for &scene in &opts.scenes {
        let Some(r) = ens
            .iter()
            .find(|e| e.scene == scene && e.setting == reference)
        else {
            continue;
        };
        let of_scene: Vec<&Ensemble> = ens.iter().filter(|e| e.scene == scene).collect();
        for (j, name) in names.iter().enumerate() {
            if !r.mean[j].is_finite() {
                continue;
            }
            let sd = |x: f64| if x.is_finite() { x } else { 0.0 };
            let pt = |e: &Ensemble| (cost_of(e), e.mean[j] - r.mean[j]);
            let pooled = |e: &Ensemble| crate::outcomes::band_of_chance(r, e, j);
            // An outcome that no setting moves and no seed varies (the control's band
            // counts, a censored onset) has nothing to show: the table lists it.
            if of_scene.iter().all(|e| pt(e).1 == 0.0 && pooled(e) == 0.0) {
                continue;
            }
            let mut dts: Vec<&&Ensemble> = of_scene
                .iter()
                .filter(|e| e.setting.knob() == Knob::Dt)
                .collect();
            dts.sort_by(|a, b| a.setting.dt.total_cmp(&b.setting.dt));
            let band_ref = sd(r.spread[j]);
            let of_knob = |k: Knob| -> Vec<(f64, f64)> {
                of_scene
                    .iter()
                    .filter(|e| e.setting.knob() == k)
                    .map(|e| pt(e))
                    .collect()
            };
            panels.push(Plot {
                title: format!(
                    "{}{}: {name} (mean - ref., n = {})",
                    scene.id(),
                    if scene.is_control() { " control" } else { "" },
                    r.seeds.len()
                ),
                x: x.clone(),
                y: Axis::linear("deviation from the reference"),
                series: vec![
                    Series::points("dt sweep (f64, skin 0.4)", BLUE, Marker::Circle, 4)
                        .with(dts.iter().map(|e| pt(e)).collect()),
                    Series::points("f32 (at its dt)", RED, Marker::Square, 5)
                        .with(of_knob(Knob::Arithmetic)),
                    Series::points("other skin at dt 0.005", GREEN, Marker::Triangle, 5)
                        .with(of_knob(Knob::Skin)),
                    Series::points("reference (smallest dt, f64)", BLACK, Marker::Diamond, 6)
                        .with(vec![pt(r)]),
                ],
                bars: of_scene
                    .iter()
                    .map(|e| {
                        let (x, d) = pt(e);
                        Bar {
                            x,
                            lo: d - pooled(e),
                            hi: d + pooled(e),
                            color: BAR,
                        }
                    })
                    .collect(),
                bands: vec![Band {
                    lo: -band_ref,
                    hi: band_ref,
                    color: BAND,
                }],
                notes: dts
                    .iter()
                    .map(|e| Note::new(pt(e), (7, 2), format!("{}", e.setting.dt)))
                    .collect(),
                legend: Legend::None,
                headroom: 0.05,
            });
        }
    }
    if panels.is_empty() {
        return Ok(None);
    }
    let mut legend = panels[0].series.clone();
    legend.push(Series::line("bar: +- band of chance (the rule)", BAR, 2));
    legend.push(Series::line("shaded: +- reference seed spread", BAND, 0));
    let slots = panels.len() + 1;
    let cols = 4usize.min(slots);
    let rows = slots.div_ceil(cols);
    let png = chart::draw(
        format,
        (cols as u32 * PANEL.0, rows as u32 * PANEL.1),
        |root| {
            let areas = root.split_evenly((rows, cols));
            for (area, p) in areas.iter().zip(&panels) {
                chart::draw_plot(area, p)?;
            }
            let (_, a) = areas[panels.len()].split_vertically(50);
            let (_, a) = a.split_horizontally(20);
            chart::legend_box(&a, &legend.iter().collect::<Vec<_>>())
        },
    )?;
    Ok(Some(png))
}
