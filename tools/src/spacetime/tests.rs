use super::*;

fn grid(n: usize) -> AxialGrid {
    AxialGrid::new(-8.0, 16.0 / n as f64, n, true).unwrap()
}

#[test]
fn averages_snapshots_into_columns() {
    let cfg = SpaceTimeConfig {
        columns: 2,
        rows: 2,
        from_turn: 0.0,
        to_turn: 2.0,
    };
    let mut acc = SpaceTimeAccumulator::new(cfg, grid(4)).unwrap();
    acc.push(0.1, &[1.0, 1.0, 0.0, 0.0]).unwrap();
    acc.push(0.6, &[0.0, 0.0, 0.0, 0.0]).unwrap();
    acc.push(1.5, &[0.2, 0.4, 0.6, f64::NAN]).unwrap();
    acc.push(5.0, &[9.0, 9.0, 9.0, 9.0]).unwrap(); // outside the range
    let m = acc.finish();
    assert_eq!(m.snapshots_pushed, 4);
    assert_eq!(m.snapshots_used, 3);
    assert!((m.value(0, 0) - 0.5).abs() < 1e-12);
    assert!((m.value(0, 1) - 0.0).abs() < 1e-12);
    assert!((m.value(1, 0) - 0.3).abs() < 1e-12);
    // The NaN slice is skipped, not counted as zero.
    assert!((m.value(1, 1) - 0.6).abs() < 1e-12);
}

#[test]
fn axial_resampling_weights_by_overlap() {
    // 3 slices into 2 rows: the middle slice is split half and half.
    let cfg = SpaceTimeConfig {
        columns: 1,
        rows: 2,
        from_turn: 0.0,
        to_turn: 1.0,
    };
    let g = AxialGrid::new(0.0, 1.0, 3, false).unwrap();
    let mut acc = SpaceTimeAccumulator::new(cfg, g).unwrap();
    acc.push(0.5, &[1.0, 0.0, 0.5]).unwrap();
    let m = acc.finish();
    assert!((m.value(0, 0) - (1.0 * 1.0 + 0.0 * 0.5) / 1.5).abs() < 1e-12);
    assert!((m.value(0, 1) - (0.0 * 0.5 + 0.5 * 1.0) / 1.5).abs() < 1e-12);
}

#[test]
fn empty_columns_hold_the_previous_one() {
    let cfg = SpaceTimeConfig {
        columns: 5,
        rows: 1,
        from_turn: 0.0,
        to_turn: 5.0,
    };
    let mut acc = SpaceTimeAccumulator::new(cfg, grid(2)).unwrap();
    acc.push(1.5, &[0.2, 0.2]).unwrap();
    acc.push(3.5, &[0.8, 0.8]).unwrap();
    let m = acc.finish();
    let row: Vec<f64> = (0..5).map(|c| m.value(c, 0)).collect();
    assert_eq!(row, vec![0.2, 0.2, 0.2, 0.8, 0.8]);
}

#[test]
fn picture_size_is_independent_of_run_length() {
    let style = SpaceTimeStyle {
        colormap: Colormap::Gray,
        axes: true,
        title: "t".into(),
    };
    let mut sizes = Vec::new();
    for (turns, n) in [(10.0, 64), (38000.0, 320)] {
        let mut acc = SpaceTimeAccumulator::new(SpaceTimeConfig::new(0.0, turns), grid(n)).unwrap();
        acc.push(0.0, &vec![0.5; n]).unwrap();
        let m = acc.finish();
        let png = m.draw(Format::Png, &style, &Marks::default()).unwrap();
        let (w, h, _) = decode(&png);
        assert_eq!((w, h), m.figure_size(&style, &Marks::default()));
        sizes.push((w, h));
    }
    assert_eq!(sizes[0], sizes[1]);
}

fn decode(png: &[u8]) -> (u32, u32, Vec<u8>) {
    let mut r = png::Decoder::new(std::io::Cursor::new(png))
        .read_info()
        .unwrap();
    let mut buf = vec![0; r.output_buffer_size().unwrap()];
    let info = r.next_frame(&mut buf).unwrap();
    (info.width, info.height, buf)
}

#[test]
fn the_chart_holds_every_cell_pixel_for_pixel() {
    let cfg = SpaceTimeConfig {
        columns: 50,
        rows: 40,
        from_turn: 0.0,
        to_turn: 5.0,
    };
    let mut acc = SpaceTimeAccumulator::new(cfg, grid(8)).unwrap();
    for k in 0..50 {
        let c: Vec<f64> = (0..8).map(|i| ((i * 7 + k) % 11) as f64 / 10.0).collect();
        acc.push(k as f64 * 0.1, &c).unwrap();
    }
    let m = acc.finish();
    let style = SpaceTimeStyle {
        axes: true,
        title: "cells".into(),
        ..SpaceTimeStyle::default()
    };
    let (w, _, px) = decode(&m.draw(Format::Png, &style, &Marks::default()).unwrap());
    let img = m.image(style.colormap);
    let (x0, y0) = (
        PLOT_LEFT as usize,
        (chart::title_height() + chart::PLOT_TOP) as usize,
    );
    for y in 0..40 {
        for x in 0..50 {
            let o = ((y0 + y) * w as usize + x0 + x) * 3;
            assert_eq!(
                img.get(x, y).unwrap(),
                [px[o], px[o + 1], px[o + 2]],
                "cell {x},{y}"
            );
        }
    }
    // The bare picture is exactly the cells.
    let bare = SpaceTimeStyle {
        axes: false,
        ..style
    };
    let (bw, bh, bpx) = decode(&m.draw(Format::Png, &bare, &Marks::default()).unwrap());
    assert_eq!((bw, bh), (50, 40));
    assert_eq!(bpx, img.data());
}

#[test]
fn dark_is_small_and_bottom_is_low_y() {
    let cfg = SpaceTimeConfig {
        columns: 4,
        rows: 4,
        from_turn: 0.0,
        to_turn: 1.0,
    };
    let mut acc = SpaceTimeAccumulator::new(cfg, grid(4)).unwrap();
    // Small particles in the lowest slice only.
    acc.push(0.5, &[1.0, 0.0, 0.0, 0.0]).unwrap();
    let img = acc.finish().image(Colormap::Gray);
    let bottom = img.get(0, 3).unwrap();
    let top = img.get(0, 0).unwrap();
    assert!(
        bottom[0] < 50 && top[0] > 200,
        "bottom {bottom:?} top {top:?}"
    );
}

#[test]
fn rejects_bad_input() {
    assert!(SpaceTimeAccumulator::new(SpaceTimeConfig::new(5.0, 5.0), grid(4)).is_err());
    let mut acc = SpaceTimeAccumulator::new(SpaceTimeConfig::new(0.0, 1.0), grid(4)).unwrap();
    assert!(acc.push(0.5, &[0.0; 3]).is_err());
}

/// The rotated axis titles (y on the left, the colour bar's on the right) keep clear of the
/// figure's edges: plotters draws them flush with their label areas, where their glyphs were
/// cut. Checked on the short picture (the long tier's), where the short titles are used, and
/// on a tall one.
#[test]
fn no_text_touches_the_figures_left_or_right_edge() {
    for (rows, cols) in [(64, 300), (256, 800)] {
        let cfg = SpaceTimeConfig {
            columns: cols,
            rows,
            from_turn: 0.0,
            to_turn: 100.0,
        };
        let mut acc = SpaceTimeAccumulator::new(cfg, grid(16)).unwrap();
        acc.push(0.0, &[0.5; 16]).unwrap();
        let m = acc.finish();
        let style = SpaceTimeStyle {
            axes: true,
            title: "edges".into(),
            ..SpaceTimeStyle::default()
        };
        let (w, h, px) = decode(&m.draw(Format::Png, &style, &Marks::default()).unwrap());
        for x in [0, 1, w as usize - 2, w as usize - 1] {
            for y in 0..h as usize {
                let o = (y * w as usize + x) * 3;
                assert!(
                    px[o..o + 3].iter().all(|&v| v > 200),
                    "ink at column {x}, row {y} of a {w} x {h} figure ({rows} rows)"
                );
            }
        }
    }
}
