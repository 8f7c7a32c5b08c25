//! The Foxglove layout for a run (`granrot-info RUN --foxglove-layout` for a file,
//! `granrot-sim --live --layout FILE` for a live view): a 3D view of the grains and the
//! turning drum beside plots of the small-particle fraction at three slices and of the
//! kinetic energy, both against turns, with the slices chosen for the run's own length and
//! only the topics the run has. Here rather than in the tools so that the simulator writes
//! the live layout without linking the tools.
//!
//! A layout is what Foxglove's *Layouts -> Import from file* reads: `configById` (panel id ->
//! settings, the id's prefix before `!` naming the panel type) and `layout` (a tree of splits
//! whose leaves are panel ids). Panel titles go in `foxglovePanelTitle`, the key Foxglove
//! reads (the Plot panel's own `title` is deprecated). Plots use the message field `turn` as
//! their x-axis (`xAxisVal: "custom"`), so that they read in the paper's unit whatever the
//! time step, instead of seconds of log time.

use crate::{Error, Result, RunMetadata, cloud, topics};
use serde_json::{Value, json};

/// Where the three plotted slices sit along the axis, as fractions of the length: near both
/// ends and in the middle (16, 64 and 112 of the 128 slices of preset A), so that a band
/// pattern growing from the ends and one in the bulk both show.
pub const SLICE_FRACTIONS: [f64; 3] = [0.125, 0.5, 0.875];

/// Species colours of the point cloud's gradient (small, big): those of the `/scene`
/// spheres, so both views read alike.
const SPECIES_GRADIENT: [&str; 2] = ["#2952bf", "#f29e1f"];

/// The slices of a run with `count` slices that the layout plots: one per
/// [`SLICE_FRACTIONS`], without repeats on a drum of fewer than three slices.
pub fn plotted_slices(count: usize) -> Vec<usize> {
    let mut out: Vec<usize> = SLICE_FRACTIONS
        .iter()
        .map(|f| ((f * count as f64).floor() as usize).min(count.saturating_sub(1)))
        .collect();
    out.dedup();
    out
}

/// Number of axial slices of a run, from its metadata (`slice_width` divides the length).
pub fn slice_count(meta: &RunMetadata) -> Result<usize> {
    let n = meta.length / meta.slice_width;
    if !(n.is_finite() && n >= 0.5) {
        return Err(Error::Input(format!(
            "run metadata: length {} and slice width {} give no slices",
            meta.length, meta.slice_width
        )));
    }
    Ok(n.round() as usize)
}

fn plot_path(value: String, label: String) -> Value {
    json!({ "value": value, "enabled": true, "timestampMethod": "receiveTime", "label": label })
}

fn plot(title: &str, topic: &str, paths: Vec<Value>, y_range: Option<(f64, f64)>) -> Value {
    let mut p = json!({
        "foxglovePanelTitle": title,
        "paths": paths,
        "xAxisVal": "custom",
        "xAxisPath": { "value": format!("{topic}.turn"), "enabled": true },
        "showXAxisLabels": true,
        "showYAxisLabels": true,
        "showLegend": true,
        "legendDisplay": "floating",
        "isSynced": true,
    });
    if let Some((lo, hi)) = y_range {
        p["minYValue"] = json!(lo);
        p["maxYValue"] = json!(hi);
    }
    p
}

/// The layout of a run described by `meta` that has messages on `topics` (the 3D panel
/// lists only those of `/scene`, `/particles` and `/drum` among them). With `/particles`
/// clouds they are shown, coloured by species, and `/scene` is hidden so that the two do
/// not overlap (without clouds `/scene` is shown); the drum's outline (`/drum`, in the frame
/// `/tf` turns) is shown with either.
pub fn foxglove_layout(meta: &RunMetadata, topics: &[&str]) -> Result<Value> {
    let has = |t: &str| topics.contains(&t);
    let point_cloud = has(topics::POINT_CLOUD);
    let count = slice_count(meta)?;
    let y_min = -meta.length / 2.0;
    let slices: Vec<Value> = plotted_slices(count)
        .into_iter()
        .map(|k| {
            let y = y_min + (k as f64 + 0.5) * meta.slice_width;
            plot_path(
                format!("{}.small_fraction[{k}]", topics::SLICES),
                format!("slice {k} (y = {})", crate::info::rounded(y, 4)),
            )
        })
        .collect();
    let energy = [
        ("kinetic_translational", "translational"),
        ("kinetic_rotational", "rotational"),
    ]
    .iter()
    .map(|(field, label)| plot_path(format!("{}.{field}", topics::DIAGNOSTICS), (*label).into()))
    .collect();
    // Far enough back that the whole drum fits the 45-degree view.
    let distance = (0.75 * meta.length + 2.0 * meta.diameter).round();
    let cloud_settings = json!({
        "visible": point_cloud,
        "pointSize": 4,
        "pointShape": "circle",
        "colorMode": "gradient",
        "colorField": cloud::FIELDS[3].0,
        "gradient": SPECIES_GRADIENT,
        "minValue": 0,
        "maxValue": 1,
    });
    let mut view_topics = serde_json::Map::new();
    if has(topics::SCENE) {
        view_topics.insert(topics::SCENE.into(), json!({ "visible": !point_cloud }));
    }
    if point_cloud {
        view_topics.insert(topics::POINT_CLOUD.into(), cloud_settings);
    }
    if has(topics::DRUM) {
        view_topics.insert(topics::DRUM.into(), json!({ "visible": true }));
    }
    let view = json!({
        "foxglovePanelTitle": format!("Run {}: grains in the drum", meta.name),
        "cameraState": {
            "distance": distance,
            "perspective": true,
            "phi": 55,
            "thetaOffset": 30,
            "fovy": 45,
            "near": 0.5,
            "far": 5000,
            "target": [0, 0, 0],
            "targetOffset": [0, 0, 0],
            "targetOrientation": [0, 0, 0, 1]
        },
        "followMode": "follow-none",
        "followTf": topics::FRAME_ID,
        "scene": { "enableStats": false, "backgroundColor": "#202020" },
        "transforms": {},
        "topics": view_topics,
        "layers": { "grid": { "layerId": "foxglove.Grid", "visible": false } },
        "publish": { "type": "point" }
    });
    Ok(json!({
        "configById": {
            "3D!granrot": view,
            "Plot!slices": plot(
                "Small-particle fraction at three axial slices, against turns",
                topics::SLICES,
                slices,
                Some((0.0, 1.0)),
            ),
            "Plot!energy": plot(
                "Kinetic energy, against turns",
                topics::DIAGNOSTICS,
                energy,
                None,
            ),
        },
        "globalVariables": {},
        "userNodes": {},
        "linkedGlobalVariables": [],
        "playbackConfig": { "speed": 1 },
        "layout": {
            "first": "3D!granrot",
            "second": {
                "first": "Plot!slices",
                "second": "Plot!energy",
                "direction": "column",
                "splitPercentage": 55
            },
            "direction": "row",
            "splitPercentage": 62
        }
    }))
}

/// [`foxglove_layout`] of a run as the JSON text of a layout file (pretty, ending in a
/// newline); `topics` are those the run has messages on.
pub fn layout_text(meta: &RunMetadata, topics: &[&str]) -> Result<String> {
    let layout = foxglove_layout(meta, topics)?;
    let text =
        serde_json::to_string_pretty(&layout).map_err(|e| Error::Input(format!("layout: {e}")))?;
    Ok(text + "\n")
}

/// The panel ids at the leaves of a layout tree (`layout`), left to right.
pub fn panel_ids(tree: &Value) -> Vec<String> {
    match tree {
        Value::String(id) => vec![id.clone()],
        Value::Object(split) => ["first", "second"]
            .iter()
            .filter_map(|k| split.get(*k))
            .flat_map(panel_ids)
            .collect(),
        _ => Vec::new(),
    }
}

/// Every message path of a layout's plots (series and x-axes), e.g.
/// `/granrot/slices.small_fraction[16]`.
pub fn message_paths(layout: &Value) -> Vec<String> {
    let mut out = Vec::new();
    let Some(panels) = layout["configById"].as_object() else {
        return out;
    };
    for config in panels.values() {
        if let Some(paths) = config["paths"].as_array() {
            out.extend(
                paths
                    .iter()
                    .filter_map(|p| p["value"].as_str().map(str::to_owned)),
            );
        }
        if let Some(x) = config["xAxisPath"]["value"].as_str() {
            out.push(x.to_owned());
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn three_slices_across_any_axis() {
        assert_eq!(plotted_slices(128), [16, 64, 112]);
        assert_eq!(plotted_slices(12), [1, 6, 10]);
        assert_eq!(plotted_slices(2), [0, 1]);
        assert_eq!(plotted_slices(1), [0]);
        for n in 1..300 {
            let s = plotted_slices(n);
            assert!(s.iter().all(|&k| k < n) && s.windows(2).all(|w| w[0] < w[1]));
            assert_eq!(s.len(), n.min(3));
        }
    }
}
