//! The text of every chart, from the embedded DejaVu Sans and no system font: shaped once
//! with rustybuzz (advances and the font's GPOS kerning, as HarfBuzz in browsers and the
//! PDF's own layout do), then drawn into the PNG from ab_glyph's coverage at the shaped
//! positions, outlined into the SVG, or written as text for the PDF (which embeds the font).
//!
//! A text of plotters size `s` has an em of `s / 1.24` layout pixels (as plotters' SVG
//! backend writes it). Anchors: left, centre or right of the shaped width; the baseline
//! 0.76 em below a top anchor, half the font's x-height below a centre anchor and above a
//! bottom one (plotters' SVG `dy`).

use std::fmt::Write;
use std::sync::OnceLock;

use ab_glyph::{Font, FontRef, GlyphId, PxScale, point};
use plotters::style::FontTransform;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use rustybuzz::ttf_parser;

use crate::error::{Result, ToolsError};

/// The font family name written into the PDF's SVG (the embedded font's own name).
pub const FAMILY: &str = "DejaVu Sans";

/// One face of the embedded font, for shaping, outlines and coverage.
pub struct Face {
    rb: rustybuzz::Face<'static>,
    ab: FontRef<'static>,
    upem: f64,
    x_height: f64,
}

fn load(bytes: &'static [u8]) -> Option<Face> {
    let rb = rustybuzz::Face::from_slice(bytes, 0)?;
    let ab = FontRef::try_from_slice(bytes).ok()?;
    let upem = rb.units_per_em() as f64;
    let x_height = rb.x_height().map(f64::from).unwrap_or(0.5 * upem).max(1.0);
    Some(Face {
        rb,
        ab,
        upem,
        x_height,
    })
}

/// The regular or bold face.
pub fn face(bold: bool) -> Result<&'static Face> {
    static REGULAR: OnceLock<Option<Face>> = OnceLock::new();
    static BOLD: OnceLock<Option<Face>> = OnceLock::new();
    let f = if bold {
        BOLD.get_or_init(|| load(dejavu::sans::bold()))
    } else {
        REGULAR.get_or_init(|| load(dejavu::sans::regular()))
    };
    f.as_ref()
        .ok_or_else(|| ToolsError::Chart("the embedded font does not load".into()))
}

/// A glyph of a shaped text: its id and its origin from the text's origin, layout pixels
/// (y down).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Placed {
    pub id: u16,
    pub x: f64,
    pub y: f64,
}

/// A shaped text.
#[derive(Clone, Debug, PartialEq)]
pub struct Run {
    pub glyphs: Vec<Placed>,
    /// The advance of the whole text, layout pixels.
    pub width: f64,
    /// The em, layout pixels.
    pub em: f64,
    pub bold: bool,
}

/// The em of a text of plotters size `size`.
pub fn em_of(size: f64) -> f64 {
    size / 1.24
}

/// Shapes `text` at an em of `em` layout pixels.
pub fn shape(text: &str, em: f64, bold: bool) -> Result<Run> {
    let f = face(bold)?;
    let mut buf = rustybuzz::UnicodeBuffer::new();
    buf.push_str(text);
    let out = rustybuzz::shape(&f.rb, &[], buf);
    let k = em / f.upem;
    let mut pen = 0.0;
    let mut glyphs = Vec::with_capacity(out.len());
    for (info, pos) in out.glyph_infos().iter().zip(out.glyph_positions()) {
        glyphs.push(Placed {
            id: info.glyph_id as u16,
            x: pen + pos.x_offset as f64 * k,
            y: -pos.y_offset as f64 * k,
        });
        pen += pos.x_advance as f64 * k;
    }
    Ok(Run {
        glyphs,
        width: pen,
        em,
        bold,
    })
}

/// The text's origin (the baseline's start) relative to its anchor point, before rotation.
pub fn origin(run: &Run, anchor: Pos) -> Result<(f64, f64)> {
    let f = face(run.bold)?;
    let ex = f.x_height / f.upem * run.em;
    let dx = match anchor.h_pos {
        HPos::Left => 0.0,
        HPos::Center => -run.width / 2.0,
        HPos::Right => -run.width,
    };
    let dy = match anchor.v_pos {
        VPos::Top => 0.76 * run.em,
        VPos::Center => 0.5 * ex,
        VPos::Bottom => -0.5 * ex,
    };
    Ok((dx, dy))
}

/// The rotation of a text in degrees (clockwise on screen, as SVG's `rotate`).
pub fn degrees(t: &FontTransform) -> i32 {
    match t {
        FontTransform::Rotate90 => 90,
        FontTransform::Rotate180 => 180,
        FontTransform::Rotate270 => 270,
        _ => 0,
    }
}

/// An offset from the anchor turned by `deg` (multiples of 90) about it.
fn turn((x, y): (f64, f64), deg: i32) -> (f64, f64) {
    match deg {
        90 => (-y, x),
        180 => (-x, -y),
        270 => (y, -x),
        _ => (x, y),
    }
}

/// Draws `run` anchored at `at` (PNG pixels, `run` at PNG scale), turned by `deg`, calling
/// `put(x, y, coverage)` for every covered pixel: each glyph's coverage is computed at its
/// exact shaped position (no rounding of the pen, each glyph's own bounds kept).
pub fn raster(
    run: &Run,
    anchor: Pos,
    at: (f64, f64),
    deg: i32,
    mut put: impl FnMut(i32, i32, f32),
) -> Result<()> {
    let f = face(run.bold)?;
    let (ox, oy) = origin(run, anchor)?;
    // ab_glyph scales by the font's height (ascent - descent), not its em.
    let height = f.ab.height_unscaled() as f64;
    let scale = PxScale::from((run.em * height / f.upem) as f32);
    for g in &run.glyphs {
        // In the text's own frame, with the anchor at the origin.
        let glyph = GlyphId(g.id)
            .with_scale_and_position(scale, point((ox + g.x) as f32, (oy + g.y) as f32));
        let Some(outline) = f.ab.outline_glyph(glyph) else {
            continue;
        };
        let b = outline.px_bounds();
        outline.draw(|x, y, c| {
            if c <= 0.0 {
                return;
            }
            // The pixel's centre in the text's frame, turned about the anchor.
            let centre = (
                b.min.x as f64 + x as f64 + 0.5,
                b.min.y as f64 + y as f64 + 0.5,
            );
            let (dx, dy) = turn(centre, deg);
            put(
                (at.0 + dx).floor() as i32,
                (at.1 + dy).floor() as i32,
                c.min(1.0),
            );
        });
    }
    Ok(())
}

struct PathData<'a> {
    d: &'a mut String,
    x: f64,
    y: f64,
    k: f64,
}

impl PathData<'_> {
    fn pt(&mut self, x: f32, y: f32) {
        let (x, y) = (self.x + x as f64 * self.k, self.y - y as f64 * self.k);
        let _ = write!(self.d, "{} {} ", num(x), num(y));
    }
}

impl ttf_parser::OutlineBuilder for PathData<'_> {
    fn move_to(&mut self, x: f32, y: f32) {
        self.d.push('M');
        self.pt(x, y);
    }
    fn line_to(&mut self, x: f32, y: f32) {
        self.d.push('L');
        self.pt(x, y);
    }
    fn quad_to(&mut self, x1: f32, y1: f32, x: f32, y: f32) {
        self.d.push('Q');
        self.pt(x1, y1);
        self.pt(x, y);
    }
    fn curve_to(&mut self, x1: f32, y1: f32, x2: f32, y2: f32, x: f32, y: f32) {
        self.d.push('C');
        self.pt(x1, y1);
        self.pt(x2, y2);
        self.pt(x, y);
    }
    fn close(&mut self) {
        self.d.push('Z');
    }
}

/// A coordinate with two decimals at most.
fn num(v: f64) -> String {
    let s = format!("{v:.2}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.into() }
}

fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// How an SVG carries its text.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// Each text as the outlines of its glyphs (what every reader sees, with no font),
    /// over the same text in transparent ink (to search, select and read aloud).
    Outline,
    /// Each text as text in DejaVu Sans (the PDF's input: the converter embeds the font).
    Text,
}

/// The SVG of `text` anchored at `at` (layout pixels), turned by `deg`, in `fill` (CSS
/// colour) with `opacity`.
#[allow(clippy::too_many_arguments)]
pub fn svg(
    text: &str,
    size: f64,
    bold: bool,
    anchor: Pos,
    at: (i32, i32),
    deg: i32,
    fill: &str,
    opacity: f64,
    mode: Mode,
    glyphs: &mut Glyphs,
) -> Result<String> {
    let run = shape(text, em_of(size), bold)?;
    let (ox, oy) = origin(&run, anchor)?;
    let (x, y) = (at.0 as f64 + ox, at.1 as f64 + oy);
    let turn = if deg == 0 {
        String::new()
    } else {
        format!(" transform=\"rotate({deg}, {}, {})\"", at.0, at.1)
    };
    let weight = if bold { " font-weight=\"bold\"" } else { "" };
    let opacity = if opacity < 1.0 {
        format!(" opacity=\"{}\"", num(opacity))
    } else {
        String::new()
    };
    let text_el = |extra: &str| {
        format!(
            "<text x=\"{}\" y=\"{}\" font-family=\"{FAMILY}\" font-size=\"{}\"{weight}{extra}>{}</text>",
            num(x),
            num(y),
            num(run.em),
            escape(text)
        )
    };
    match mode {
        Mode::Text => Ok(format!(
            "<g fill=\"{fill}\"{opacity}{turn}>{}</g>\n",
            text_el("")
        )),
        Mode::Outline => {
            // Each glyph drawn once in the document's <defs> (font units, y up) and placed
            // here by reference: a chart repeats a few dozen glyphs hundreds of times.
            let f = face(bold)?;
            let k = run.em / f.upem;
            let mut uses = String::new();
            for g in &run.glyphs {
                glyphs.0.insert((bold, g.id));
                let _ = write!(
                    uses,
                    "<use href=\"#{}\" x=\"{}\" y=\"{}\"/>",
                    glyph_id(bold, g.id),
                    num(g.x / k),
                    num(g.y / k)
                );
            }
            Ok(format!(
                "<g fill=\"{fill}\"{opacity}{turn}><g transform=\"translate({} {}) scale({})\">{uses}</g>{}</g>\n",
                num(x),
                num(y),
                k,
                text_el(" fill-opacity=\"0\"")
            ))
        }
    }
}

/// The glyphs an outlined SVG uses (bold or not, glyph id), to be defined once.
#[derive(Debug, Default)]
pub struct Glyphs(std::collections::BTreeSet<(bool, u16)>);

impl Glyphs {
    /// The `<defs>` element that defines every glyph used: its outline in font units,
    /// y pointing down as SVG's does. Empty when no text was drawn.
    pub fn defs(&self) -> Result<String> {
        if self.0.is_empty() {
            return Ok(String::new());
        }
        let mut out = String::from("<defs>");
        for &(bold, id) in &self.0 {
            let f = face(bold)?;
            let mut d = String::new();
            let mut b = PathData {
                d: &mut d,
                x: 0.0,
                y: 0.0,
                k: 1.0,
            };
            f.rb.outline_glyph(ttf_parser::GlyphId(id), &mut b);
            let _ = write!(
                out,
                "<path id=\"{}\" d=\"{}\"/>",
                glyph_id(bold, id),
                d.trim_end()
            );
        }
        out.push_str("</defs>\n");
        Ok(out)
    }
}

fn glyph_id(bold: bool, id: u16) -> String {
    format!("{}{id}", if bold { "gb" } else { "g" })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An outlined text refers to its glyphs, each defined once, in font units.
    #[test]
    fn outlined_text_uses_glyphs_defined_once() {
        let mut glyphs = Glyphs::default();
        let mut texts = String::new();
        for t in ["0.0125", "0.015", "turns"] {
            texts += &svg(
                t,
                12.0,
                false,
                Pos::new(HPos::Left, VPos::Top),
                (10, 20),
                0,
                "#000",
                1.0,
                Mode::Outline,
                &mut glyphs,
            )
            .unwrap();
        }
        let defs = glyphs.defs().unwrap();
        let ids: Vec<&str> = defs
            .split("id=\"")
            .skip(1)
            .map(|s| &s[..s.find('"').unwrap()])
            .collect();
        let uses: Vec<&str> = texts
            .split("href=\"#")
            .skip(1)
            .map(|s| &s[..s.find('"').unwrap()])
            .collect();
        assert_eq!(uses.len(), 6 + 5 + 5, "{texts}");
        // "0.0125" + "0.015" + "turns": 0 . 1 2 5 t u r n s
        assert_eq!(ids.len(), 10, "{defs}");
        for u in &uses {
            assert!(ids.contains(u), "{u} not defined in {defs}");
        }
        let mut unique = ids.clone();
        unique.dedup();
        assert_eq!(unique.len(), ids.len());
        assert!(
            texts.contains("fill-opacity=\"0\">0.0125</text>"),
            "{texts}"
        );
    }

    #[test]
    fn shaping_follows_the_fonts_advances_and_kerning() {
        let f = face(false).unwrap();
        let run = shape("AV", 1000.0, false).unwrap();
        let adv = |c: char| {
            let id = f.rb.glyph_index(c).unwrap();
            f.rb.glyph_hor_advance(id).unwrap() as f64 * 1000.0 / f.upem
        };
        // DejaVu Sans kerns A-V: the V starts before A's advance ends.
        assert!(run.glyphs[1].x < adv('A') - 10.0, "{run:?}");
        let plain = shape("tim", 1000.0, false).unwrap();
        assert!((plain.glyphs[2].x - adv('t') - adv('i')).abs() < 1e-6);
        assert_eq!(num(-0.001), "0");
        assert_eq!(num(12.5), "12.5");
    }

    /// The raster text against the font's own metrics: each glyph's ink starts where its
    /// advance-accumulated pen plus its left bearing puts it, and its top where its bounding
    /// box's top lies above the common baseline (plotters' own raster text dropped the
    /// bearings and truncated the pen and each glyph's height: "tim e", a raised "u").
    #[test]
    fn raster_glyphs_sit_at_the_fonts_advances_and_bearings() {
        for (text, bold) in [
            ("time (turns)", false),
            ("run turns", true),
            ("tUrns", true),
        ] {
            let f = face(bold).unwrap();
            let em = 60.0;
            let k = em / f.upem;
            let run = shape(text, em, bold).unwrap();
            let (w, h) = (run.width.ceil() as i32 + 40, 120);
            let mut cov = vec![0f32; (w * h) as usize];
            // Baseline at y = 80: anchor at the top, 0.76 em above it.
            let at = (20.0, 80.0 - 0.76 * em);
            raster(&run, Pos::new(HPos::Left, VPos::Top), at, 0, |x, y, c| {
                if (0..w).contains(&x) && (0..h).contains(&y) {
                    let i = (y * w + x) as usize;
                    cov[i] = (cov[i] + c).min(1.0);
                }
            })
            .unwrap();
            let mut pen = 0.0;
            for (g, c) in run.glyphs.iter().zip(text.chars()) {
                let id = f.rb.glyph_index(c).unwrap();
                assert_eq!(g.id, id.0, "{text}: glyph of {c:?}");
                // The reference: the font's advances, accumulated.
                let reference_x = pen;
                pen += f.rb.glyph_hor_advance(id).unwrap() as f64 * k;
                assert!(
                    (g.x - reference_x).abs() < 0.02 * em,
                    "{text}: {c:?} shaped at {} px, the advances put it at {reference_x}",
                    g.x
                );
                let Some(bb) = f.rb.glyph_bounding_box(id) else {
                    continue;
                };
                let left = 20.0 + g.x + bb.x_min as f64 * k;
                let right = 20.0 + g.x + bb.x_max as f64 * k;
                let top = 80.0 - bb.y_max as f64 * k;
                let bottom = 80.0 - bb.y_min as f64 * k;
                let inked = |x: i32, y: i32| cov[(y * w + x) as usize] >= 0.5;
                let rows = (top.floor() as i32).max(0)..(bottom.ceil() as i32).min(h);
                let cols = (left.round() as i32 - 3).max(0)..(right.round() as i32 + 3).min(w);
                let first_col = cols
                    .clone()
                    .find(|&x| rows.clone().any(|y| inked(x, y)))
                    .unwrap_or(-1);
                assert!(
                    (first_col as f64 - left).abs() <= 1.0,
                    "{text}: {c:?} inked from x = {first_col}, its bearing puts it at {left:.2}"
                );
                let inner = (left.ceil() as i32)..(right.floor() as i32);
                let first_row = ((top.round() as i32 - 3).max(0)..h)
                    .find(|&y| inner.clone().any(|x| inked(x, y)))
                    .unwrap_or(-1);
                assert!(
                    (first_row as f64 - top).abs() <= 1.0,
                    "{text}: {c:?} inked from y = {first_row}, its box puts its top at {top:.2}"
                );
            }
        }
    }
}
