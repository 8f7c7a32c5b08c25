//! Reads a chart's SVG with a real SVG parser (usvg), the text laid out with the charts'
//! embedded font: the texts it holds, their sizes on the page, the page size and the number
//! of embedded images. Shared by the chart
//! tests of the tools, the accuracy study and the campaign (included by path).

// Shared by several test crates (by path), each using a part of it.
#![allow(dead_code)]

/// What a parsed SVG holds.
pub struct Svg {
    pub texts: Vec<String>,
    pub images: usize,
    /// The page, points (usvg's size in CSS pixels, 96 per inch).
    pub page_pt: (f32, f32),
    /// Each text span's size on the page, points (its font size under every transform).
    pub sizes_pt: Vec<f32>,
    /// Text spans drawn in visible ink (which would need the reader's fonts).
    pub visible_texts: usize,
    /// Paths (lines, marks, and the outlines of outlined texts).
    pub paths: usize,
}

impl Svg {
    /// Panics unless a text node reads exactly `t`.
    pub fn has(&self, t: &str) -> &Svg {
        assert!(
            self.texts.iter().any(|x| x.trim() == t),
            "no text {t:?} in {:?}",
            self.texts
        );
        self
    }

    /// Panics unless a text node contains `t`.
    pub fn mentions(&self, t: &str) -> &Svg {
        assert!(
            self.texts.iter().any(|x| x.contains(t)),
            "no text containing {t:?} in {:?}",
            self.texts
        );
        self
    }
}

impl Svg {
    /// Panics unless the page is `width_pt` wide (within a point), every text on it is at
    /// least `least_pt`, and no text is drawn in visible ink (all outlined, so nothing
    /// depends on the reader's fonts); returns the smallest text size.
    pub fn printed(&self, width_pt: f32, least_pt: f32) -> f32 {
        assert!(
            (self.page_pt.0 - width_pt).abs() < 1.0,
            "page {:?} pt, not {width_pt} wide",
            self.page_pt
        );
        assert_eq!(
            self.visible_texts, 0,
            "texts needing a font: {:?}",
            self.texts
        );
        assert!(self.paths > self.texts.len(), "no outlines");
        least(&self.sizes_pt, least_pt)
    }
}

/// The smallest of `sizes` (points), panicking if there are none or one is under `least_pt`.
pub fn least(sizes: &[f32], least_pt: f32) -> f32 {
    assert!(!sizes.is_empty(), "no text");
    let min = sizes.iter().copied().fold(f32::INFINITY, f32::min);
    assert!(
        min >= least_pt - 1e-3,
        "a text of {min} pt, under {least_pt} pt"
    );
    min
}

/// Parses `bytes` (panicking with the parser's error if it is not SVG).
pub fn parse(bytes: &[u8]) -> Svg {
    let mut db = usvg::fontdb::Database::new();
    db.load_font_data(tools::chart::font_data().to_vec());
    db.set_sans_serif_family("DejaVu Sans");
    let fonts = usvg::FontdbResolver::new(move || db);
    let resolvers = usvg::Resolvers {
        font: &fonts,
        ..usvg::Resolvers::default()
    };
    let tree = usvg::Tree::from_data(bytes, &usvg::Options::default(), &resolvers)
        .unwrap_or_else(|e| panic!("not a valid SVG: {e}"));
    let mut svg = Svg {
        texts: Vec::new(),
        images: 0,
        page_pt: (tree.size().width() * 0.75, tree.size().height() * 0.75),
        sizes_pt: Vec::new(),
        visible_texts: 0,
        paths: 0,
    };
    walk(tree.root(), &mut svg);
    svg
}

fn walk(g: &usvg::Group, out: &mut Svg) {
    for n in g.children() {
        match n {
            usvg::Node::Group(g) => walk(g, out),
            usvg::Node::Text(t) => {
                out.texts
                    .push(t.chunks().iter().map(|c| c.text()).collect::<String>());
                let m = t.abs_transform();
                // The transform's scale (rotations keep it); CSS pixels to points.
                let scale = (m.sx * m.sy - m.kx * m.ky).abs().sqrt() * 0.75;
                for span in t.chunks().iter().flat_map(|c| c.spans()) {
                    out.sizes_pt.push(span.font_size().get() * scale);
                    if span.fill().is_some_and(|f| f.opacity().get() > 0.0) {
                        out.visible_texts += 1;
                    }
                }
            }
            usvg::Node::Image(_) => out.images += 1,
            usvg::Node::Path(_) => out.paths += 1,
        }
    }
}
