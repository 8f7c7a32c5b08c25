//! Reads a chart's PDF with a real PDF parser (lopdf): the page size, the size on the page
//! of every text shown (the text operators' font size under the text and graphics
//! transforms, into form XObjects), and whether every font is embedded.

// Shared by several test crates (by path), each using a part of it.
#![allow(dead_code)]

use lopdf::content::Content;
use lopdf::{Document, Object, ObjectId};

/// What a parsed one-page PDF holds.
pub struct Pdf {
    pub page_pt: (f32, f32),
    /// Size on the page of each text-showing operator, points.
    pub sizes_pt: Vec<f32>,
    /// Fonts used, and how many of them carry an embedded font file.
    pub fonts: usize,
    pub embedded_fonts: usize,
}

type M = [f32; 6];

fn mul(a: &M, b: &M) -> M {
    [
        a[0] * b[0] + a[1] * b[2],
        a[0] * b[1] + a[1] * b[3],
        a[2] * b[0] + a[3] * b[2],
        a[2] * b[1] + a[3] * b[3],
        a[4] * b[0] + a[5] * b[2] + b[4],
        a[4] * b[1] + a[5] * b[3] + b[5],
    ]
}

fn num(o: &Object) -> f32 {
    o.as_float()
        .or_else(|_| o.as_i64().map(|v| v as f32))
        .unwrap_or(f32::NAN)
}

fn matrix(ops: &[Object]) -> M {
    let mut m = [0.0; 6];
    for (k, o) in ops.iter().take(6).enumerate() {
        m[k] = num(o);
    }
    m
}

fn dict_of(doc: &Document, o: &Object) -> Option<lopdf::Dictionary> {
    match o {
        Object::Dictionary(d) => Some(d.clone()),
        Object::Reference(id) => doc.get_dictionary(*id).ok().cloned(),
        _ => None,
    }
}

/// Walks a content stream with its resources under the transform `ctm`.
fn walk(doc: &Document, content: &[u8], resources: &lopdf::Dictionary, ctm: M, out: &mut Pdf) {
    let content = Content::decode(content).expect("content stream decodes");
    let mut stack = vec![ctm];
    let mut tm: M = [1.0, 0.0, 0.0, 1.0, 0.0, 0.0];
    let mut size = 0.0f32;
    for op in &content.operations {
        let top = *stack.last().unwrap();
        match op.operator.as_str() {
            "q" => stack.push(top),
            "Q" => {
                stack.pop();
            }
            "cm" => *stack.last_mut().unwrap() = mul(&matrix(&op.operands), &top),
            "BT" => tm = [1.0, 0.0, 0.0, 1.0, 0.0, 0.0],
            "Tm" => tm = matrix(&op.operands),
            "Td" | "TD" => {
                let t = [
                    1.0,
                    0.0,
                    0.0,
                    1.0,
                    num(&op.operands[0]),
                    num(&op.operands[1]),
                ];
                tm = mul(&t, &tm);
            }
            "Tf" => size = num(&op.operands[1]),
            "Tj" | "TJ" | "'" | "\"" => {
                let m = mul(&tm, &top);
                let scale = (m[0] * m[3] - m[1] * m[2]).abs().sqrt();
                out.sizes_pt.push(size * scale);
            }
            "Do" => {
                let name = op.operands[0].as_name().expect("XObject name");
                let xobjects = resources
                    .get(b"XObject")
                    .ok()
                    .and_then(|o| dict_of(doc, o))
                    .expect("XObject resources");
                let id: ObjectId = xobjects
                    .get(name)
                    .and_then(Object::as_reference)
                    .expect("XObject reference");
                let stream = doc.get_object(id).and_then(Object::as_stream).unwrap();
                if stream.dict.get(b"Subtype").and_then(Object::as_name).ok() == Some(b"Form") {
                    let m = stream
                        .dict
                        .get(b"Matrix")
                        .and_then(Object::as_array)
                        .map(|a| matrix(a))
                        .unwrap_or([1.0, 0.0, 0.0, 1.0, 0.0, 0.0]);
                    let res = stream
                        .dict
                        .get(b"Resources")
                        .ok()
                        .and_then(|o| dict_of(doc, o))
                        .unwrap_or_else(|| resources.clone());
                    let data = stream
                        .decompressed_content()
                        .unwrap_or(stream.content.clone());
                    walk(doc, &data, &res, mul(&m, &top), out);
                }
            }
            _ => {}
        }
    }
}

impl Pdf {
    /// Panics unless the page is `width_pt` wide (within a point), every text on it is at
    /// least `least_pt` and every font is embedded; returns the smallest text size.
    pub fn printed(&self, width_pt: f32, least_pt: f32) -> f32 {
        assert!(
            (self.page_pt.0 - width_pt).abs() < 1.0,
            "page {:?} pt, not {width_pt} wide",
            self.page_pt
        );
        assert!(
            self.fonts > 0 && self.embedded_fonts == self.fonts,
            "{} of {} fonts embedded",
            self.embedded_fonts,
            self.fonts
        );
        assert!(!self.sizes_pt.is_empty(), "no text");
        let min = self.sizes_pt.iter().copied().fold(f32::INFINITY, f32::min);
        assert!(
            min >= least_pt - 1e-3,
            "a text of {min} pt, under {least_pt} pt"
        );
        min
    }
}

/// Parses a one-page PDF (panicking with the parser's error if it is not one).
pub fn parse(bytes: &[u8]) -> Pdf {
    let doc = Document::load_mem(bytes).unwrap_or_else(|e| panic!("not a valid PDF: {e}"));
    let pages = doc.get_pages();
    assert_eq!(pages.len(), 1, "one page");
    let page_id = *pages.values().next().unwrap();
    let page = doc.get_dictionary(page_id).unwrap();
    let mb = page.get(b"MediaBox").and_then(Object::as_array).unwrap();
    let mut out = Pdf {
        page_pt: (num(&mb[2]) - num(&mb[0]), num(&mb[3]) - num(&mb[1])),
        sizes_pt: Vec::new(),
        fonts: 0,
        embedded_fonts: 0,
    };
    let resources = page
        .get(b"Resources")
        .ok()
        .and_then(|o| dict_of(&doc, o))
        .unwrap_or_default();
    let content = doc.get_page_content(page_id);
    walk(
        &doc,
        &content,
        &resources,
        [1.0, 0.0, 0.0, 1.0, 0.0, 0.0],
        &mut out,
    );
    for (_, obj) in doc.objects.iter() {
        let Ok(d) = obj.as_dict() else { continue };
        if d.get(b"Type").and_then(Object::as_name).ok() == Some(b"FontDescriptor") {
            out.fonts += 1;
            if ["FontFile", "FontFile2", "FontFile3"]
                .iter()
                .any(|k| d.has(k.as_bytes()))
            {
                out.embedded_fonts += 1;
            }
        }
    }
    out
}
