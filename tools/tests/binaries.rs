//! The binaries run on small synthetic run files written through the real file format.

use crate::common;
use crate::pdf;
use crate::svg;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

const TURNS: f64 = 300.0;
const VANISH: f64 = 180.0;

fn dir() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
            .join(format!("granrot-tools-bin-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    })
}

/// Run A in miniature: 300 turns, the small band at y = 16 vanishing at turn 180.
fn run_file() -> &'static Path {
    static RUN: OnceLock<PathBuf> = OnceLock::new();
    RUN.get_or_init(|| {
        let p = dir().join("a.mcap");
        common::write_run(&p, TURNS, VANISH, 20.0);
        p
    })
}

fn tool(name: &str, args: &[&str]) -> Output {
    let exe = match name {
        "info" => env!("CARGO_BIN_EXE_granrot-info"),
        "spacetime" => env!("CARGO_BIN_EXE_granrot-spacetime"),
        "bands" => env!("CARGO_BIN_EXE_granrot-bands"),
        "merges" => env!("CARGO_BIN_EXE_granrot-merges"),
        "profile" => env!("CARGO_BIN_EXE_granrot-profile"),
        "render" => env!("CARGO_BIN_EXE_granrot-render"),
        "scaling" => env!("CARGO_BIN_EXE_granrot-scaling"),
        _ => unreachable!(),
    };
    Command::new(exe).args(args).output().unwrap()
}

fn ok(out: &Output) -> String {
    assert!(
        out.status.success(),
        "failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout.clone()).unwrap()
}

fn json(out: &Output) -> serde_json::Value {
    serde_json::from_str(&ok(out)).unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Decodes a PNG into (width, height, RGB bytes).
fn decode(path: &Path) -> (u32, u32, Vec<u8>) {
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = dec.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

#[test]
fn info_lists_the_tools_that_apply() {
    let out = ok(&tool("info", &[s(run_file())]));
    assert!(out.contains("complete"), "{out}");
    for t in [
        "granrot-spacetime",
        "granrot-bands",
        "granrot-merges",
        "granrot-profile",
        "granrot-render",
    ] {
        assert!(out.contains(t), "{t} missing from\n{out}");
    }
    let v = json(&tool("info", &[s(run_file()), "--json"]));
    assert_eq!(v["message_counts"]["/granrot/slices"], 3000);
    assert!((v["span_turns"].as_f64().unwrap() - 299.9).abs() < 0.01);
}

#[test]
fn spacetime_picture_has_the_same_size_for_runs_of_any_length() {
    let short = dir().join("short.mcap");
    common::write_run(&short, 40.0, 1000.0, 20.0);
    let (a, b) = (dir().join("st-long.png"), dir().join("st-short.png"));
    let csv = dir().join("st.csv");
    ok(&tool(
        "spacetime",
        &[s(run_file()), "-o", s(&a), "--csv", s(&csv), "--axes"],
    ));
    ok(&tool(
        "spacetime",
        &[s(&short), "-o", s(&b), "--axes", "--colormap", "viridis"],
    ));
    let (wa, ha, pa) = decode(&a);
    let (wb, hb, _) = decode(&b);
    assert_eq!((wa, ha), (wb, hb));
    assert!(std::fs::metadata(&a).unwrap().len() < 300_000);
    let text = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(text.lines().count(), 1 + 256);
    assert_eq!(text.lines().next().unwrap().split(',').count(), 1 + 800);
    // Without axes the image is exactly the cell grid; dark (small) at the band y = -48.
    let plain = dir().join("st-plain.png");
    let v = json(&tool(
        "spacetime",
        &[s(run_file()), "-o", s(&plain), "--no-axes", "--json"],
    ));
    assert_eq!(v["png"]["width"], 800);
    let (w, h, px) = decode(&plain);
    assert_eq!((w, h), (800, 256));
    // Row of y = -48 is 1/8 of the way up from the bottom.
    let row = (h as f64 * (1.0 - 16.0 / 128.0)) as usize;
    let dark = px[(row * w as usize + 10) * 3];
    let row_big = (h as f64 * (1.0 - 32.0 / 128.0)) as usize;
    let light = px[(row_big * w as usize + 10) * 3];
    assert!(dark < 80 && light > 180, "dark {dark} light {light}");
    assert!(pa.len() == (wa * ha * 3) as usize);
}

#[test]
fn bands_report_eight_to_six_stable_from_the_merge() {
    let v = json(&tool("bands", &[s(run_file()), "--json"]));
    let sum = &v["summary"];
    assert_eq!(sum["table"], "8 -> 6");
    let stable = sum["stable_from_turn"].as_f64().unwrap();
    assert!((stable - VANISH).abs() <= 1.0, "{stable}");
    let w = sum["final_wavelength"].as_f64();
    assert!(w.is_some());
    let csv = ok(&tool("bands", &[s(run_file()), "--csv"]));
    assert!(csv.starts_with("turn,id,species,centre,width,purity\n"));
    assert!(csv.lines().count() > 100);
    let human = ok(&tool("bands", &[s(run_file())]));
    assert!(human.contains("bands        8 -> 6"), "{human}");
}

/// The report's sampled table and its list of count changes tell one story: each sampled
/// row's band count is the count the change list gives at that turn.
#[test]
fn bands_report_table_agrees_with_its_count_changes() {
    let human = ok(&tool("bands", &[s(run_file())]));
    let mut rows = Vec::new();
    let mut changes = Vec::new();
    // Two tables under their headings: rows start with the turn, then the accepted count.
    let mut section = "";
    for line in human.lines() {
        if line.starts_with("over time") {
            section = "timeline";
        } else if line.starts_with("band count changes") {
            section = "changes";
        } else if line.starts_with("final bands") {
            section = "";
        }
        let words: Vec<&str> = line.split_whitespace().collect();
        let (Some(Ok(turn)), Some(Ok(count))) = (
            words.first().map(|w| w.parse::<f64>()),
            words.get(1).map(|w| w.parse::<usize>()),
        ) else {
            continue;
        };
        match section {
            "timeline" => rows.push((turn, count)),
            "changes" => changes.push((turn, count)),
            _ => {}
        }
    }
    assert!(rows.len() >= 10 && changes.len() >= 2, "{human}");
    for (turn, count) in rows {
        let expected = changes
            .iter()
            .take_while(|c| c.0 <= turn)
            .last()
            .map_or(0, |c| c.1);
        assert_eq!(count, expected, "row at turn {turn}: {human}");
    }
}

#[test]
fn merges_find_the_one_merge_and_mark_it() {
    let overlay = dir().join("overlay.png");
    let out = ok(&tool(
        "merges",
        &[s(run_file()), "--csv", "--overlay", s(&overlay)],
    ));
    let rows: Vec<&str> = out
        .lines()
        .skip(1)
        .filter(|l| !l.starts_with("formation"))
        .collect();
    assert_eq!(rows.len(), 1, "{out}");
    let f: Vec<&str> = rows[0].split(',').collect();
    assert_eq!(f[0], "merge");
    let turn: f64 = f[1].parse().unwrap();
    let position: f64 = f[3].parse().unwrap();
    assert!(
        (turn - VANISH).abs() <= 1.0 && (position - 16.0).abs() < 1.0,
        "{}",
        rows[0]
    );
    assert_eq!(f[6].split(';').count(), 2);
    let (_, _, px) = decode(&overlay);
    // The merge marker's red is present.
    assert!(px.chunks(3).any(|p| p == [220, 30, 30]));
}

#[test]
fn profile_recovers_the_bed_slope() {
    let png = dir().join("profile.png");
    let csv = dir().join("profile.csv");
    let v = json(&tool(
        "profile",
        &[s(run_file()), "-o", s(&png), "--csv", s(&csv), "--json"],
    ));
    assert_eq!(v["profile"]["frames"], 10);
    for sp in ["fit_small", "fit_big", "fit_all"] {
        let a = v["profile"][sp]["angle_deg"].as_f64().unwrap();
        // The synthetic bed is a coarse lattice (spacing 1.35), so column tops step.
        assert!((a - common::BED_ANGLE).abs() < 1.5, "{sp}: {a}");
    }
    assert!(
        std::fs::read_to_string(&csv)
            .unwrap()
            .starts_with("x,small,big,all")
    );
    let (w, h, _) = decode(&png);
    assert_eq!((w, h), (760, 520));
}

fn species_pixels(px: &[u8]) -> (usize, usize) {
    let small = px
        .chunks(3)
        .filter(|p| p[2] as i32 > p[0] as i32 + 40)
        .count();
    let big = px
        .chunks(3)
        .filter(|p| p[0] as i32 > p[2] as i32 + 40)
        .count();
    (small, big)
}

#[test]
fn render_draws_the_species_asked_for() {
    let all = dir().join("all.png");
    let small = dir().join("small.png");
    ok(&tool(
        "render",
        &[s(run_file()), "--turn", "100", "-o", s(&all)],
    ));
    let v = json(&tool(
        "render",
        &[
            s(run_file()),
            "--turn",
            "100",
            "-o",
            s(&small),
            "--species",
            "small",
            "--view",
            "below",
            "--json",
        ],
    ));
    assert!((v["turn"].as_f64().unwrap() - 100.0).abs() < 1e-9);
    let (w, _, px) = decode(&all);
    assert_eq!(w, 1024);
    let (s_all, b_all) = species_pixels(&px);
    assert!(s_all > 1000 && b_all > 1000, "{s_all} {b_all}");
    let (_, _, px) = decode(&small);
    let (s_only, b_only) = species_pixels(&px);
    assert!(s_only > 1000 && b_only == 0, "{s_only} {b_only}");
    let oblique = dir().join("oblique.png");
    ok(&tool(
        "render",
        &[
            s(run_file()),
            "-o",
            s(&oblique),
            "--view",
            "oblique",
            "--width",
            "400",
            "--height",
            "300",
        ],
    ));
    assert_eq!(decode(&oblique).0, 400);
}

#[test]
fn errors_are_one_line_and_write_nothing() {
    let bad = dir().join("garbage.mcap");
    std::fs::write(&bad, b"\x89MCAP0\r\n this is not a run").unwrap();
    let out_png = dir().join("never.png");
    for (t, args) in [
        ("bands", vec![s(&bad)]),
        ("spacetime", vec![s(&bad), "-o", s(&out_png)]),
        ("render", vec![s(&bad), "-o", s(&out_png)]),
        ("profile", vec![s(&bad), "-o", s(&out_png)]),
        ("merges", vec!["/nonexistent/run.mcap"]),
        ("info", vec![s(&bad)]),
    ] {
        let out = tool(t, &args);
        // A missing input is refused before any work (2); a file that does not decode
        // fails while reading (1).
        let code = if args[0].starts_with("/nonexistent") {
            2
        } else {
            1
        };
        assert_eq!(out.status.code(), Some(code), "{t}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.lines().count(), 1, "{t}: {err}");
        assert!(err.starts_with(&format!("granrot-{t}: error: ")), "{err}");
        assert!(out.stdout.is_empty());
    }
    assert!(!out_png.exists());
    let out = tool("bands", &["--no-such-option"]);
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(String::from_utf8_lossy(&out.stderr).lines().count(), 1);
}

#[test]
fn a_truncated_file_is_analysed_up_to_its_last_chunk() {
    let bytes = std::fs::read(run_file()).unwrap();
    let cut = dir().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let out = ok(&tool("bands", &[s(&cut)]));
    assert!(out.contains("file truncated"), "{out}");
    let info = ok(&tool("info", &[s(&cut)]));
    assert!(info.contains("TRUNCATED"), "{info}");
}

#[test]
fn help_explains_method_and_units() {
    for t in ["spacetime", "bands", "merges", "profile", "render", "info"] {
        let out = ok(&tool(t, &["--help"]));
        assert!(out.contains("Usage"), "{t}");
        if t != "info" {
            assert!(
                out.contains("turn") || out.contains("diameter"),
                "{t} help lacks units"
            );
        }
    }
    let bands = ok(&tool("bands", &["--help"]));
    for opt in [
        "--window",
        "--smoothing",
        "--threshold",
        "--min-width",
        "--persistence",
    ] {
        assert!(bands.contains(opt), "{opt}");
    }
}

/// Every chart kind of the tools, written as SVG, parses with a real SVG parser and holds
/// its title, axis labels with units, tick labels and (space-time) colour-bar ticks as text.
#[test]
fn every_chart_kind_is_an_svg_with_its_labels_and_ticks() {
    let read = |p: &Path| svg::parse(&std::fs::read(p).unwrap());
    let st = dir().join("chart-st.svg");
    ok(&tool("spacetime", &[s(run_file()), "-o", s(&st)]));
    let v = read(&st);
    v.has("time (turns)")
        .has("axial y (small diameters)")
        .has("small-grain fraction")
        .mentions("small-grain fraction, turns 0")
        .has("100")
        .has("-40");
    for t in ["0.0", "0.2", "0.4", "0.6", "0.8", "1.0"] {
        v.has(t);
    }
    // The heat map and the colour bar, embedded pixel for pixel.
    assert_eq!(v.images, 2);

    let ev = dir().join("chart-events.svg");
    ok(&tool("merges", &[s(run_file()), "--overlay", s(&ev)]));
    read(&ev)
        .has("merge")
        .has("birth")
        .has("drift")
        .has("time (turns)")
        .has("1.0")
        .mentions("band events");

    let pr = dir().join("chart-profile.svg");
    ok(&tool("profile", &[s(run_file()), "-o", s(&pr)]));
    read(&pr)
        .has("x across the drum (small diameters)")
        .has("surface height z (small diameters)")
        .mentions("fit small: ")
        .mentions("\u{b0}")
        .has("0")
        .mentions("free surface, 10 frames");

    let r = dir().join("chart-render.svg");
    ok(&tool(
        "render",
        &[s(run_file()), "--turn", "100", "-o", s(&r)],
    ));
    let v = read(&r);
    v.mentions("turn 100").mentions("small-grain diameters");
    assert_eq!(v.images, 1);

    let rows: Vec<tools::scaling::BenchRow> = tools::scaling::parse(
        r#"[{"scene":"A","particles":4664,"threads":1,"ns_per_particle_step":300}]"#,
        "one.json",
    )
    .unwrap();
    let one = tools::scaling::chart(&rows, "one scene", tools::chart::Format::Svg).unwrap();
    let v = svg::parse(&one);
    v.has("particles N (thousands)")
        .has("wall time per step (ms)")
        .has("ns per particle-step")
        .has("one scene");
    // One point: both axes start at zero, no negative ticks.
    assert!(v.texts.iter().all(|t| !t.starts_with('-')), "{:?}", v.texts);

    // Any other extension is refused before any work, naming the supported ones.
    let out = tool("spacetime", &[s(run_file()), "-o", "/tmp/granrot-x.jpg"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(".svg, .png or .pdf") && err.lines().count() == 1,
        "{err}"
    );
}

/// Every chart kind of the tools at `--size column`, as SVG and as PDF, read back with real
/// parsers: the page is a column (3.4 in) wide, every text on it is at least 7 pt, the SVG's
/// visible text is outlined (nothing depends on the reader's fonts) and the PDF embeds its
/// fonts; the PNG is 300 dpi, stated in its pHYs chunk.
#[test]
fn every_chart_kind_prints_at_column_size_with_texts_of_at_least_7_pt() {
    let bench = dir().join("print-bench.json");
    std::fs::write(
        &bench,
        r#"[{"scene":"A","particles":4664,"threads":1,"ns_per_particle_step":124},
            {"scene":"T","particles":62244,"threads":1,"ns_per_particle_step":229},
            {"scene":"A","particles":4664,"threads":2,"ns_per_particle_step":82}]"#,
    )
    .unwrap();
    let kinds: [(&str, &str, &[&str]); 5] = [
        ("spacetime", "-o", &[]),
        ("merges", "--overlay", &[]),
        ("profile", "-o", &[]),
        ("render", "-o", &["--turn", "100"]),
        ("scaling", "-o", &[]),
    ];
    let column_pt = (3.4 * 72.0) as f32;
    for (kind, flag, extra) in kinds {
        for ext in ["svg", "pdf", "png"] {
            let out = dir().join(format!("print-{kind}.{ext}"));
            let input = if kind == "scaling" {
                s(&bench)
            } else {
                s(run_file())
            };
            let mut args = vec![input, flag, s(&out), "--size", "column"];
            args.extend_from_slice(extra);
            ok(&tool(kind, &args));
            let bytes = std::fs::read(&out).unwrap();
            let least = match ext {
                "svg" => svg::parse(&bytes).printed(column_pt, 7.0),
                "pdf" => pdf::parse(&bytes).printed(column_pt, 7.0),
                _ => {
                    let d = png::Decoder::new(std::io::Cursor::new(bytes));
                    let r = d.read_info().unwrap();
                    let info = r.info();
                    let dims = info.pixel_dims.expect("pHYs");
                    assert_eq!((dims.xppu, dims.yppu), (11811, 11811), "{kind}: 300 dpi");
                    assert!(
                        (info.width as f64 - 1020.0).abs() <= 2.0,
                        "{kind}: {}",
                        info.width
                    );
                    continue;
                }
            };
            eprintln!("{kind}.{ext}: least text {least:.2} pt");
        }
    }
}
