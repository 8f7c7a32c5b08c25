//! The study's PNG charts, drawn with the project's chart code ([`tools::plot::chart`]).
//! Log axes take log10 of the values and are labelled with the values ([`Scale::Log10`]).

use crate::error::Result;
use crate::study::{Errors, Knob, Report};
use tools::plot::{
    ChartSpec, FitLine, MARGIN_BOTTOM, MARGIN_LEFT, MARGIN_RIGHT, MARGIN_TOP, PlotArea, Scale,
    Series, chart,
};
use tools::raster::{Raster, Rgb};

const BLUE: Rgb = [40, 90, 200];
const RED: Rgb = [200, 50, 40];
const GREEN: Rgb = [30, 150, 70];
const GREY: Rgb = [150, 150, 150];
const BLACK: Rgb = [0, 0, 0];

fn lg(x: f64) -> f64 {
    if x > 0.0 { x.log10() } else { f64::NAN }
}

fn series(label: &str, color: Rgb, r: f64, points: Vec<(f64, f64)>) -> Series {
    Series {
        label: label.into(),
        color,
        marker_radius: r,
        points,
    }
}

/// `series` plus an invisible one that leaves room above the data for the legend.
fn with_headroom(mut s: Vec<Series>) -> Vec<Series> {
    let ys: Vec<f64> = s
        .iter()
        .flat_map(|x| x.points.iter())
        .filter(|p| p.0.is_finite() && p.1.is_finite())
        .map(|p| p.1)
        .collect();
    let (a, b) = ys
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &y| {
            (a.min(y), b.max(y))
        });
    let x = s
        .iter()
        .flat_map(|x| x.points.iter())
        .map(|p| p.0)
        .find(|x| x.is_finite());
    if let (true, Some(x)) = (a.is_finite(), x) {
        let span = (b - a).max(0.2);
        s.push(series(
            "",
            [255, 255, 255],
            0.0,
            vec![(x, b + 0.25 * span * s.len() as f64 / 4.0)],
        ));
    }
    s
}

/// The plot area [`chart`] uses for `series` (same margins, x range, 5% y padding).
fn area_of(w: usize, h: usize, x_range: (f64, f64), series: &[Series]) -> PlotArea {
    let (ya, yb) = series
        .iter()
        .flat_map(|s| s.points.iter())
        .filter(|p| p.0.is_finite() && p.1.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.1), b.max(p.1))
        });
    let (ya, yb) = if ya.is_finite() && yb > ya {
        (ya, yb)
    } else {
        (ya - 1.0, ya + 1.0)
    };
    let pad = 0.05 * (yb - ya);
    PlotArea {
        x0: MARGIN_LEFT,
        y0: MARGIN_TOP,
        width: w as i64 - MARGIN_LEFT - MARGIN_RIGHT,
        height: h as i64 - MARGIN_TOP - MARGIN_BOTTOM,
        x_range,
        y_range: (ya - pad, yb + pad),
    }
}

/// Writes `text` beside each point (pixel offsets chosen to clear the marker).
fn label_points(img: &mut Raster, area: &PlotArea, pts: &[((f64, f64), String)]) {
    for ((x, y), t) in pts {
        if x.is_finite() && y.is_finite() {
            img.text(
                area.px(*x).round() as i64 + 6,
                area.py(*y).round() as i64 - 10,
                t,
                1,
                [60, 60, 60],
            );
        }
    }
}

/// Error against cost, one panel per observable: the δt curve, f32, the default, the
/// reference's cost and the twin's noise floor.
pub fn error_vs_cost(rep: &Report) -> Result<Raster> {
    let (w, h) = (460usize, 320usize);
    let mut img = Raster::new(4 * w, 2 * h, [255, 255, 255]);
    let ok = |k: Knob| {
        rep.rows
            .iter()
            .filter(move |r| r.setting.knob == k && r.errors.is_some() && !r.is_reference)
    };
    let xs: Vec<f64> = rep
        .rows
        .iter()
        .filter(|r| r.errors.is_some())
        .map(|r| lg(r.cost.cpu_seconds_per_turn))
        .filter(|x| x.is_finite())
        .collect();
    let (xa, xb) = xs
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    let pad = 0.05 * (xb - xa).max(0.1);
    for (k, name) in Errors::NAMES.iter().enumerate() {
        let pick = |r: &crate::study::Row| {
            (
                lg(r.cost.cpu_seconds_per_turn),
                lg(r.errors.map_or(f64::NAN, |e| e.values()[k])),
            )
        };
        let mut dts: Vec<&crate::study::Row> = ok(Knob::Dt).collect();
        dts.sort_by(|a, b| a.setting.dt.total_cmp(&b.setting.dt));
        let mut s = vec![series(
            "dt sweep (f64, skin 0.4; cost falls with dt)",
            BLUE,
            3.5,
            dts.iter().map(|r| pick(r)).collect(),
        )];
        s.push(series(
            "f32 at the default dt",
            RED,
            4.5,
            ok(Knob::Arithmetic).map(pick).collect(),
        ));
        s.push(series(
            "default (dt 0.005, skin 0.4, f64)",
            BLACK,
            6.0,
            rep.rows.iter().filter(|r| r.is_default).map(pick).collect(),
        ));
        if let Some(n) = rep.noise {
            let y = lg(n.values()[k]);
            s.push(series(
                "noise floor: twin or 2 std. errors",
                GREY,
                0.0,
                vec![(xa - pad, y), (xb + pad, y)],
            ));
        }
        let labels: Vec<((f64, f64), String)> = dts
            .iter()
            .map(|r| (pick(r), format!("{}", r.setting.dt)))
            .collect();
        let s = with_headroom(s);
        let title = format!("{name}: relative error");
        let mut panel = chart(
            &ChartSpec {
                width: w,
                height: h,
                title: &title,
                x_title: "CPU seconds per turn (1 thread)",
                y_title: "|x - x_ref| / x_ref",
                x_range: Some((xa - pad, xb + pad)),
                scales: (Scale::Log10, Scale::Log10),
            },
            &s,
            &[],
        );
        label_points(
            &mut panel,
            &area_of(w, h, (xa - pad, xb + pad), &s),
            &labels,
        );
        img.blit(&panel, (k % 4 * w) as i64, (k / 4 * h) as i64);
    }
    // The power balance needs no reference: its residual is the integrator's error itself.
    let mut dts: Vec<&crate::study::Row> = rep
        .rows
        .iter()
        .filter(|r| r.setting.knob == Knob::Dt && r.observables.is_some())
        .collect();
    dts.sort_by(|a, b| a.setting.dt.total_cmp(&b.setting.dt));
    let res = |r: &crate::study::Row| {
        (
            lg(r.cost.cpu_seconds_per_turn),
            lg(r.observables.map_or(f64::NAN, |o| o.balance_residual.abs())),
        )
    };
    let labels: Vec<((f64, f64), String)> = dts
        .iter()
        .map(|r| (res(r), format!("{}", r.setting.dt)))
        .collect();
    let ps = with_headroom(vec![
        series(
            "dt sweep, reference included",
            BLUE,
            3.5,
            dts.iter().map(|r| res(r)).collect(),
        ),
        series(
            "f32 at the default dt",
            RED,
            4.5,
            rep.rows
                .iter()
                .filter(|r| r.setting.knob == Knob::Arithmetic && r.observables.is_some())
                .map(res)
                .collect(),
        ),
        series(
            "default",
            BLACK,
            6.0,
            rep.rows.iter().filter(|r| r.is_default).map(res).collect(),
        ),
    ]);
    let mut panel = chart(
        &ChartSpec {
            width: w,
            height: h,
            title: "power balance: |P_wall + P_diss - dE/dt| / P_wall",
            x_title: "CPU seconds per turn (1 thread)",
            y_title: "relative residual",
            x_range: Some((xa - pad, xb + pad)),
            scales: (Scale::Log10, Scale::Log10),
        },
        &ps,
        &[],
    );
    label_points(
        &mut panel,
        &area_of(w, h, (xa - pad, xb + pad), &ps),
        &labels,
    );
    img.blit(&panel, (2 * w) as i64, h as i64);
    Ok(img)
}

/// Turns per hour against the skin (every skin gives the same trajectory).
pub fn skin(rep: &Report) -> Raster {
    let mut rows: Vec<_> = rep
        .rows
        .iter()
        .filter(|r| r.setting.knob == Knob::Skin || r.is_default)
        .collect();
    rows.sort_by(|a, b| a.setting.skin.total_cmp(&b.setting.skin));
    let pts = |f: &dyn Fn(&&crate::study::Row) -> bool| {
        rows.iter()
            .filter(|r| f(r))
            .map(|r| (r.setting.skin, r.cost.cpu_turns_per_hour))
            .collect::<Vec<_>>()
    };
    chart(
        &ChartSpec {
            width: 640,
            height: 360,
            title: "neighbour skin: cost only (runs bit-identical for every skin)",
            x_title: "skin (length units)",
            y_title: "simulated turns per CPU hour",
            x_range: None,
            scales: (Scale::Linear, Scale::Linear),
        },
        &[
            series("skin sweep (dt 0.005, f64)", GREEN, 4.0, pts(&|_| true)),
            series("default skin 0.4", BLACK, 6.0, pts(&|r| r.is_default)),
        ],
        &[],
    )
}

/// Slice-concentration change against bytes per particle for the frame precision.
pub fn precision(rep: &Report) -> Raster {
    let p = |f: &dyn Fn(f64) -> bool| {
        rep.precision
            .iter()
            .filter(|r| f(r.precision))
            .map(|r| (lg(r.bytes_per_particle), lg(r.max_concentration_change)))
            .collect::<Vec<_>>()
    };
    let def = rep.options.default_precision;
    chart(
        &ChartSpec {
            width: 640,
            height: 360,
            title: "frame precision 1e-4 .. 0.1: largest change of a slice concentration",
            x_title: "keyframe bytes per particle",
            y_title: "max |c - c_exact|",
            x_range: None,
            scales: (Scale::Log10, Scale::Log10),
        },
        &[
            series("precision sweep", BLUE, 4.0, p(&|_| true)),
            series("default precision 0.001", BLACK, 6.0, p(&|x| x == def)),
        ],
        &[],
    )
}

/// Largest overlap of the driven bed against δt, with the guard's bound.
pub fn stability(rep: &Report) -> Raster {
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
    chart(
        &ChartSpec {
            width: 640,
            height: 360,
            title: "largest overlap in steady rotation against dt (guard loosened to 0.99)",
            x_title: "dt",
            y_title: "max relative overlap 1 - r/d",
            x_range: None,
            scales: (Scale::Linear, Scale::Linear),
        },
        &[
            series("completed", BLUE, 4.0, pts(&|r| r.driven_failure.is_none())),
            series(
                "stopped (escape / non-finite / >99%): overlap until then",
                RED,
                4.0,
                pts(&|r| r.driven_failure.is_some()),
            ),
            series(
                "guard bound max_overlap",
                GREY,
                0.0,
                vec![(a, bound), (b, bound)],
            ),
            series(
                "overlap at which leapfrog is unstable (omega dt = 2, d = 1 pair)",
                GREEN,
                0.0,
                rep.stability
                    .iter()
                    .map(|r| (r.dt, r.critical_overlap))
                    .collect(),
            ),
        ],
        &[],
    )
}

/// Largest energy error with dissipation off against δt, with the fitted power law.
pub fn energy(rep: &Report) -> Raster {
    let pts: Vec<(f64, f64)> = rep
        .audit
        .iter()
        .filter(|a| a.failure.is_none())
        .map(|a| (lg(a.dt), lg(a.worst_per_grain)))
        .collect();
    let mut lines = Vec::new();
    let mut s = vec![series(
        "max |E(t) - E(0)| per grain",
        BLUE,
        4.0,
        pts.clone(),
    )];
    if let Some(f) = rep.drift_fit {
        let (a, b) = pts
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                (a.min(p.0), b.max(p.0))
            });
        lines.push(FitLine {
            color: RED,
            slope: f.exponent,
            intercept: f.prefactor.log10(),
            x_from: a,
            x_to: b,
        });
        s.push(series(
            &format!(
                "fit dt <= {}: exponent {:.2}",
                rep.options.audit_fit_max_dt, f.exponent
            ),
            RED,
            0.0,
            Vec::new(),
        ));
    }
    chart(
        &ChartSpec {
            width: 640,
            height: 360,
            title: "energy error over one turn time, dissipation off, still drum",
            x_title: "dt",
            y_title: "max |dE| per grain",
            x_range: None,
            scales: (Scale::Log10, Scale::Log10),
        },
        &s,
        &lines,
    )
}
