//! Reads a chart's SVG with a real SVG parser (usvg), the text laid out with the charts'
//! embedded font: the texts it holds and the number of embedded images. Shared by the chart
//! tests of the tools, the accuracy study and the campaign (included by path).

/// What a parsed SVG holds.
pub struct Svg {
    pub texts: Vec<String>,
    pub images: usize,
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
    };
    walk(tree.root(), &mut svg);
    svg
}

fn walk(g: &usvg::Group, out: &mut Svg) {
    for n in g.children() {
        match n {
            usvg::Node::Group(g) => walk(g, out),
            usvg::Node::Text(t) => out
                .texts
                .push(t.chunks().iter().map(|c| c.text()).collect::<String>()),
            usvg::Node::Image(_) => out.images += 1,
            usvg::Node::Path(_) => {}
        }
    }
}
