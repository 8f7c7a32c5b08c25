//! The study's charts (SVG or PNG), drawn with the tools' chart code ([`tools::chart`]):
//! error against cost per observable, the skin's cost, the frame precision, the stability
//! limit and the energy audit. Log axes are labelled with the values.

use crate::error::Result;
use crate::study::{Errors, Knob, Report, Row};
use tools::chart::{self, Axis, Format, Legend, Marker, Note, Plot, Series};
use tools::raster::Rgb;

const BLUE: Rgb = [40, 90, 200];
const RED: Rgb = [200, 50, 40];
const GREEN: Rgb = [30, 150, 70];
const GREY: Rgb = [150, 150, 150];
const BLACK: Rgb = [0, 0, 0];

/// Pixels of one panel of the error chart, and of the single charts.
const PANEL: (u32, u32) = (470, 340);
const SINGLE: (u32, u32) = (760, 440);

fn cost_axis() -> Axis {
    Axis::log("CPU seconds per turn (1 thread)")
}

/// The dt of each point written beside it.
fn dt_notes(rows: &[&Row], pick: impl Fn(&Row) -> (f64, f64)) -> Vec<Note> {
    rows.iter()
        .map(|r| Note::new(pick(r), (7, -20), format!("{}", r.setting.dt)))
        .collect()
}

/// Error against cost, one panel per observable: the δt curve, f32, the default and the
/// twin's noise floor; then the power balance's residual (which needs no reference) and
/// the legend the panels share.
pub fn error_vs_cost(rep: &Report, format: Format) -> Result<Vec<u8>> {
    let ok = |k: Knob| {
        rep.rows
            .iter()
            .filter(move |r| r.setting.knob == k && r.errors.is_some() && !r.is_reference)
    };
    let costs: Vec<f64> = rep
        .rows
        .iter()
        .filter(|r| r.errors.is_some() && r.cost.cpu_seconds_per_turn > 0.0)
        .map(|r| r.cost.cpu_seconds_per_turn)
        .collect();
    let (xa, xb) = costs
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    // 10% of the span (in log units) either side, at least a tenth of a decade.
    let pad = 10f64.powf(0.1 * (xb / xa).log10().max(1.0));
    let x = if xa.is_finite() {
        cost_axis().range(xa / pad, xb * pad)
    } else {
        cost_axis()
    };
    let mut dts: Vec<&Row> = ok(Knob::Dt).collect();
    dts.sort_by(|a, b| a.setting.dt.total_cmp(&b.setting.dt));
    let cost = |r: &Row| r.cost.cpu_seconds_per_turn;
    let mut panels = Vec::new();
    for (k, name) in Errors::NAMES.iter().enumerate() {
        let pick = |r: &Row| (cost(r), r.errors.map_or(f64::NAN, |e| e.values()[k]));
        let mut s = vec![
            Series::points(
                "dt sweep (f64, skin 0.4; cost falls with dt)",
                BLUE,
                Marker::Circle,
                4,
            )
            .with(dts.iter().map(|r| pick(r)).collect())
            .joined(1),
            Series::points("f32 at the default dt", RED, Marker::Square, 5)
                .with(ok(Knob::Arithmetic).map(pick).collect()),
            Series::points(
                "default (dt 0.005, skin 0.4, f64)",
                BLACK,
                Marker::Diamond,
                6,
            )
            .with(rep.rows.iter().filter(|r| r.is_default).map(pick).collect()),
        ];
        if let (Some(n), Some((a, b))) = (rep.noise, x.range) {
            let y = n.values()[k];
            s.push(
                Series::line("noise floor: twin or 2 std. errors", GREY, 2)
                    .dashed()
                    .with(vec![(a, y), (b, y)]),
            );
        }
        panels.push(Plot {
            title: format!("{name}: relative error"),
            x: x.clone(),
            y: Axis::log("|x - x_ref| / x_ref"),
            notes: dt_notes(&dts, pick),
            series: s,
            legend: Legend::None,
            headroom: 0.1,
            ..Plot::default()
        });
    }
    // The power balance needs no reference: its residual is the integrator's error itself.
    let mut all_dts: Vec<&Row> = rep
        .rows
        .iter()
        .filter(|r| r.setting.knob == Knob::Dt && r.observables.is_some())
        .collect();
    all_dts.sort_by(|a, b| a.setting.dt.total_cmp(&b.setting.dt));
    let res = |r: &Row| {
        (
            cost(r),
            r.observables.map_or(f64::NAN, |o| o.balance_residual.abs()),
        )
    };
    panels.push(Plot {
        title: "power balance |P_wall + P_diss - dE/dt| / P_wall".into(),
        x,
        y: Axis::log("relative residual"),
        notes: dt_notes(&all_dts, res),
        series: vec![
            Series::points("dt sweep, reference included", BLUE, Marker::Circle, 4)
                .with(all_dts.iter().map(|r| res(r)).collect())
                .joined(1),
            Series::points("f32", RED, Marker::Square, 5).with(
                rep.rows
                    .iter()
                    .filter(|r| r.setting.knob == Knob::Arithmetic && r.observables.is_some())
                    .map(res)
                    .collect(),
            ),
            Series::points("default", BLACK, Marker::Diamond, 6)
                .with(rep.rows.iter().filter(|r| r.is_default).map(res).collect()),
        ],
        legend: Legend::None,
        headroom: 0.1,
        ..Plot::default()
    });
    let shared = panels[0].series.clone();
    Ok(chart::draw(format, (4 * PANEL.0, 2 * PANEL.1), |root| {
        let areas = root.split_evenly((2, 4));
        for (area, p) in areas.iter().zip(&panels) {
            chart::draw_plot(area, p)?;
        }
        if let Some(last) = areas.get(panels.len()) {
            let (_, a) = last.split_vertically(50);
            let (_, a) = a.split_horizontally(20);
            chart::legend_box(&a, &shared.iter().collect::<Vec<_>>())?;
        }
        Ok(())
    })?)
}

fn single(plot: &Plot, format: Format) -> Result<Vec<u8>> {
    Ok(chart::draw(format, SINGLE, |root| {
        chart::draw_plot(root, plot)
    })?)
}

/// Turns per hour against the skin (every skin gives the same trajectory).
pub fn skin(rep: &Report, format: Format) -> Result<Vec<u8>> {
    let mut rows: Vec<_> = rep
        .rows
        .iter()
        .filter(|r| r.setting.knob == Knob::Skin || r.is_default)
        .collect();
    rows.sort_by(|a, b| a.setting.skin.total_cmp(&b.setting.skin));
    let pts = |f: &dyn Fn(&&Row) -> bool| {
        rows.iter()
            .filter(|r| f(r))
            .map(|r| (r.setting.skin, r.cost.cpu_turns_per_hour))
            .collect::<Vec<_>>()
    };
    single(
        &Plot {
            title: "neighbour skin: cost only (runs bit-identical for every skin)".into(),
            x: Axis::linear("skin (small-grain diameters)"),
            y: Axis::linear("simulated turns per CPU hour").from_zero(),
            series: vec![
                Series::points("skin sweep (dt 0.005, f64)", GREEN, Marker::Circle, 5)
                    .with(pts(&|_| true))
                    .joined(1),
                Series::points("default skin 0.4", BLACK, Marker::Diamond, 7)
                    .with(pts(&|r| r.is_default)),
            ],
            legend: Legend::LowerRight,
            ..Plot::default()
        },
        format,
    )
}

/// Slice-concentration change against bytes per particle for the frame precision.
pub fn precision(rep: &Report, format: Format) -> Result<Vec<u8>> {
    let p = |f: &dyn Fn(f64) -> bool| {
        rep.precision
            .iter()
            .filter(|r| f(r.precision))
            .map(|r| (r.bytes_per_particle, r.max_concentration_change))
            .collect::<Vec<_>>()
    };
    let def = rep.options.default_precision;
    single(
        &Plot {
            title: "frame precision 1e-4 .. 0.1: largest change of a slice concentration".into(),
            x: Axis::log("keyframe bytes per particle"),
            y: Axis::log("max |c - c_exact|"),
            series: vec![
                Series::points("precision sweep", BLUE, Marker::Circle, 5)
                    .with(p(&|_| true))
                    .joined(1),
                Series::points("default precision 0.001", BLACK, Marker::Diamond, 7)
                    .with(p(&|x| x == def)),
            ],
            legend: Legend::UpperRight,
            ..Plot::default()
        },
        format,
    )
}

/// Largest overlap of the driven bed against δt, with the guard's bound.
pub fn stability(rep: &Report, format: Format) -> Result<Vec<u8>> {
    let pts = |f: &dyn Fn(&crate::study::StabilityRow) -> bool| {
        rep.stability
            .iter()
            .filter(|r| f(r))
            .map(|r| (r.dt, r.driven_max_overlap))
            .collect::<Vec<_>>()
    };
    let dts: Vec<f64> = rep.stability.iter().map(|r| r.dt).collect();
    let (a, b) = (
        dts.iter().copied().fold(f64::INFINITY, f64::min),
        dts.iter().copied().fold(0.0, f64::max),
    );
    let bound = rep.options.scene.max_overlap;
    single(
        &Plot {
            title: "largest overlap in steady rotation against dt (guard loosened to 0.99)".into(),
            x: Axis::linear("dt (time units)"),
            y: Axis::linear("max relative overlap 1 - r/d").from_zero(),
            series: vec![
                Series::points("completed", BLUE, Marker::Circle, 5)
                    .with(pts(&|r| r.driven_failure.is_none())),
                Series::points(
                    "stopped (escape / non-finite / >99%): overlap until then",
                    RED,
                    Marker::Cross,
                    6,
                )
                .with(pts(&|r| r.driven_failure.is_some())),
                Series::line("guard bound max_overlap", GREY, 2)
                    .dashed()
                    .with(vec![(a, bound), (b, bound)]),
                Series::line(
                    "overlap at which leapfrog is unstable (omega dt = 2, d = 1 pair)",
                    GREEN,
                    2,
                )
                .with(
                    rep.stability
                        .iter()
                        .map(|r| (r.dt, r.critical_overlap))
                        .collect(),
                ),
            ],
            headroom: 0.9,
            ..Plot::default()
        },
        format,
    )
}

/// Largest energy error with dissipation off against δt, with the fitted power law.
pub fn energy(rep: &Report, format: Format) -> Result<Vec<u8>> {
    let pts: Vec<(f64, f64)> = rep
        .audit
        .iter()
        .filter(|a| a.failure.is_none())
        .map(|a| (a.dt, a.worst_per_grain))
        .collect();
    let mut s = vec![
        Series::points("max |E(t) - E(0)| per grain", BLUE, Marker::Circle, 5).with(pts.clone()),
    ];
    if let Some(f) = rep.drift_fit {
        let (a, b) = pts
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                (a.min(p.0), b.max(p.0))
            });
        let law = |x: f64| f.prefactor * x.powf(f.exponent);
        s.push(
            Series::line(
                format!(
                    "fit dt <= {}: exponent {:.2}",
                    rep.options.audit_fit_max_dt, f.exponent
                ),
                RED,
                2,
            )
            .with(vec![(a, law(a)), (b, law(b))]),
        );
    }
    single(
        &Plot {
            title: "energy error over one turn time, dissipation off, still drum".into(),
            x: Axis::log("dt (time units)"),
            y: Axis::log("max |dE| per grain (reduced units)"),
            series: s,
            ..Plot::default()
        },
        format,
    )
}
