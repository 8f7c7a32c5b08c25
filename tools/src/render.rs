//! Software renderer of one configuration: shaded spheres at their true diameters in
//! species colours, the container drawn as an open wire cage.
//!
//! Each particle is splatted as a sphere impostor: its projected disc is filled pixel by
//! pixel with the depth and normal of the sphere's visible cap, kept where it is nearer
//! than what the depth buffer holds, and shaded (ambient + diffuse + a small highlight)
//! from a light above-left of the viewer. The image is cut into strips of rows rendered
//! in parallel, each strip drawing only the particles whose disc reaches it. Cage lines
//! are depth-tested against the particles, so the cage shows in front of the bed and
//! through empty space but not through particles.
//!
//! Views (cylinder axis along y, drawn left to right in the overhead views):
//! - above: orthographic, looking down along the normal of the sloping free surface
//!   (`tilt_deg` = the surface's angle, higher at +x), as the paper's overhead pictures;
//! - below: orthographic, looking straight up;
//! - oblique: perspective from the low (-x) side, raised by `elevation_deg` and turned
//!   by `azimuth_deg` about the vertical towards +y.

use glam::DVec3;
use rayon::prelude::*;
use serde::Serialize;

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};

use crate::chart::{self, Format};
use crate::error::{Result, invalid_param};
use crate::profile::{ProfileParams, SurfaceAccumulator};
use crate::raster::{Raster, Rgb};
use crate::scene::{Container, FrameView, Species};

pub const SMALL_COLOR: Rgb = [44, 78, 168];
pub const BIG_COLOR: Rgb = [236, 196, 112];
pub const BACKGROUND: Rgb = [238, 240, 244];
pub const CAGE_COLOR: Rgb = [110, 110, 118];

const STRIP_ROWS: usize = 16;

/// Where the camera looks from.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum View {
    Above {
        tilt_deg: f64,
    },
    Below,
    Oblique {
        elevation_deg: f64,
        azimuth_deg: f64,
    },
}

/// Which particles are drawn.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum SpeciesFilter {
    #[default]
    All,
    Small,
    Big,
}

impl SpeciesFilter {
    pub fn admits(self, s: Species) -> bool {
        match self {
            SpeciesFilter::All => true,
            SpeciesFilter::Small => s == Species::Small,
            SpeciesFilter::Big => s == Species::Big,
        }
    }
}

/// Most pixels a side of a render (`--width`, `--height`).
pub const MAX_SIDE: usize = 16_384;
/// Most pixels of a render in all (64 Mpixel, e.g. 8,192 x 8,192): the image and its depth
/// buffer take 7 bytes a pixel, the figure around it as many again.
pub const MAX_PIXELS: usize = 64 << 20;

impl RenderParams {
    /// Refuses a size out of bounds before anything is read or allocated: each side in
    /// 8..=[`MAX_SIDE`] and, when the height is given, at most [`MAX_PIXELS`] in all (a
    /// height from the aspect ratio is checked once the camera is fitted).
    pub fn check_size(&self) -> Result<()> {
        if !(8..=MAX_SIDE).contains(&self.width) {
            return Err(invalid_param(
                "width",
                format!("{} must be in 8..={MAX_SIDE} pixels", self.width),
            ));
        }
        if let Some(h) = self.height {
            if !(8..=MAX_SIDE).contains(&h) {
                return Err(invalid_param(
                    "height",
                    format!("{h} must be in 8..={MAX_SIDE} pixels"),
                ));
            }
            check_pixels(self.width, h)?;
        }
        Ok(())
    }
}

fn check_pixels(width: usize, height: usize) -> Result<()> {
    match width.checked_mul(height) {
        Some(n) if n <= MAX_PIXELS => Ok(()),
        _ => Err(invalid_param(
            "width/height",
            format!(
                "{width} x {height} pixels is more than the {MAX_PIXELS} (64 Mpixel) a render may have; lower --width or --height"
            ),
        )),
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct RenderParams {
    pub width: usize,
    /// None: chosen from the view's aspect ratio.
    pub height: Option<usize>,
    pub view: View,
    pub species: SpeciesFilter,
    pub cage: bool,
}

impl Default for RenderParams {
    fn default() -> Self {
        RenderParams {
            width: 1024,
            height: None,
            view: View::Above { tilt_deg: 0.0 },
            species: SpeciesFilter::All,
            cage: true,
        }
    }
}

/// A camera fitted to the container: projects world points to pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    right: DVec3,
    up: DVec3,
    forward: DVec3,
    /// Perspective: the eye position; orthographic: None.
    eye: Option<DVec3>,
    /// Pixels per length unit (orthographic) or focal length in pixels (perspective).
    focal: f64,
    /// Pixel position of the projection origin.
    cx: f64,
    cy: f64,
    pub width: usize,
    pub height: usize,
}

/// A projected point: pixel coordinates, depth along the view and pixels per length unit
/// at that depth.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Projected {
    pub x: f64,
    pub y: f64,
    pub depth: f64,
    pub pixels_per_unit: f64,
}

impl Camera {
    pub fn new(container: &Container, params: &RenderParams) -> Result<Camera> {
        params.check_size()?;
        let (forward, right, eye) = match params.view {
            View::Above { tilt_deg } => {
                if !(tilt_deg.is_finite() && tilt_deg.abs() < 80.0) {
                    return Err(invalid_param("tilt", "must be within +-80 degrees"));
                }
                let t = tilt_deg.to_radians();
                (DVec3::new(t.sin(), 0.0, -t.cos()), DVec3::Y, None)
            }
            View::Below => (DVec3::Z, DVec3::Y, None),
            View::Oblique {
                elevation_deg,
                azimuth_deg,
            } => {
                if !(elevation_deg.is_finite() && (0.0..=89.0).contains(&elevation_deg)) {
                    return Err(invalid_param("elevation", "must be in [0, 89] degrees"));
                }
                if !(azimuth_deg.is_finite() && azimuth_deg.abs() <= 80.0) {
                    return Err(invalid_param("azimuth", "must be within +-80 degrees"));
                }
                let (e, a) = (elevation_deg.to_radians(), azimuth_deg.to_radians());
                let f = DVec3::new(e.cos() * a.cos(), e.cos() * a.sin(), -e.sin());
                let r = f.cross(DVec3::Z).normalize();
                // Far enough that the near end of the cylinder is not distorted much.
                let dist = 0.9 * container.length.max(container.diameter) + container.diameter;
                (f, r, Some(-dist * f))
            }
        };
        let up = right.cross(forward);
        let mut cam = Camera {
            right,
            up,
            forward,
            eye,
            focal: 1.0,
            cx: 0.0,
            cy: 0.0,
            width: params.width,
            height: 0,
        };
        // Fit the container outline (its two end circles) into the image with a margin.
        let (r, hl) = (container.radius(), container.length / 2.0);
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for end in [-hl, hl] {
            for k in 0..96 {
                let a = k as f64 / 96.0 * std::f64::consts::TAU;
                let p = cam.project(DVec3::new(r * a.cos(), end, r * a.sin()));
                x0 = x0.min(p.x);
                x1 = x1.max(p.x);
                y0 = y0.min(p.y);
                y1 = y1.max(p.y);
            }
        }
        let margin = 0.04;
        let avail_w = params.width as f64 * (1.0 - 2.0 * margin);
        let height = params.height.unwrap_or_else(|| {
            let h = avail_w * (y1 - y0) / (x1 - x0) / (1.0 - 2.0 * margin);
            (h.round() as usize).clamp(64, MAX_SIDE)
        });
        check_pixels(params.width, height)?;
        let avail_h = height as f64 * (1.0 - 2.0 * margin);
        let f = (avail_w / (x1 - x0)).min(avail_h / (y1 - y0));
        cam.focal = f;
        cam.cx = params.width as f64 / 2.0 - f * (x0 + x1) / 2.0;
        cam.cy = height as f64 / 2.0 - f * (y0 + y1) / 2.0;
        cam.height = height;
        Ok(cam)
    }

    /// Projects a world point. Points behind a perspective camera get a negative depth.
    pub fn project(&self, p: DVec3) -> Projected {
        match self.eye {
            None => Projected {
                x: self.cx + self.focal * p.dot(self.right),
                y: self.cy - self.focal * p.dot(self.up),
                depth: p.dot(self.forward),
                pixels_per_unit: self.focal,
            },
            Some(eye) => {
                let q = p - eye;
                let depth = q.dot(self.forward);
                let inv = if depth > 1e-9 { 1.0 / depth } else { 0.0 };
                Projected {
                    x: self.cx + self.focal * q.dot(self.right) * inv,
                    y: self.cy - self.focal * q.dot(self.up) * inv,
                    depth,
                    pixels_per_unit: self.focal * inv,
                }
            }
        }
    }
}

#[derive(Clone, Copy, Debug)]
struct Splat {
    x: f32,
    y: f32,
    r: f32,
    depth: f32,
    radius: f32,
    color: Rgb,
}

/// Camera-space direction towards the light (x right, y up, z towards the viewer).
const LIGHT: [f32; 3] = [-0.36, 0.52, 0.775];

/// Renders a frame. Returns the image and the camera used (for locating points in it).
pub fn render(
    container: &Container,
    frame: &FrameView,
    params: &RenderParams,
) -> Result<(Raster, Camera)> {
    frame.check()?;
    let cam = Camera::new(container, params)?;
    let (w, h) = (cam.width, cam.height);
    let splats: Vec<Splat> = (0..frame.len())
        .into_par_iter()
        .filter_map(|i| {
            let s = frame.species[i];
            if !params.species.admits(s) {
                return None;
            }
            let p = frame.positions[i];
            let d = frame.diameters[i];
            if !(p.iter().all(|v| v.is_finite()) && d.is_finite() && d > 0.0) {
                return None;
            }
            let q = cam.project(DVec3::from_array(p));
            if q.depth <= 0.0 && cam.eye.is_some() {
                return None;
            }
            let r = 0.5 * d * q.pixels_per_unit;
            if q.x + r < 0.0 || q.y + r < 0.0 || q.x - r > w as f64 || q.y - r > h as f64 {
                return None;
            }
            Some(Splat {
                x: q.x as f32,
                y: q.y as f32,
                r: r as f32,
                depth: q.depth as f32,
                radius: (0.5 * d) as f32,
                color: match s {
                    Species::Small => SMALL_COLOR,
                    Species::Big => BIG_COLOR,
                },
            })
        })
        .collect();

    let strips = h.div_ceil(STRIP_ROWS);
    let mut buckets: Vec<Vec<u32>> = vec![Vec::new(); strips];
    for (k, s) in splats.iter().enumerate() {
        let a = ((s.y - s.r).floor().max(0.0) as usize / STRIP_ROWS).min(strips - 1);
        let b = ((s.y + s.r).ceil().max(0.0) as usize / STRIP_ROWS).min(strips - 1);
        for bucket in &mut buckets[a..=b] {
            bucket.push(k as u32);
        }
    }

    let mut img = Raster::new(w, h, BACKGROUND);
    let mut depth = vec![f32::INFINITY; w * h];
    img.data_mut()
        .par_chunks_mut(STRIP_ROWS * w * 3)
        .zip(depth.par_chunks_mut(STRIP_ROWS * w))
        .zip(buckets.par_iter())
        .enumerate()
        .for_each(|(strip, ((pixels, zbuf), bucket))| {
            let y_base = strip * STRIP_ROWS;
            let rows = zbuf.len() / w;
            for &k in bucket {
                draw_splat(&splats[k as usize], pixels, zbuf, w, y_base, rows);
            }
        });
    if params.cage {
        draw_cage(&mut img, &depth, &cam, container);
    }
    Ok((img, cam))
}

fn draw_splat(
    s: &Splat,
    pixels: &mut [u8],
    zbuf: &mut [f32],
    w: usize,
    y_base: usize,
    rows: usize,
) {
    let x0 = (s.x - s.r).floor().max(0.0) as usize;
    let x1 = ((s.x + s.r).ceil() as usize).min(w);
    let y0 = ((s.y - s.r).floor().max(y_base as f32) as usize).max(y_base);
    let y1 = ((s.y + s.r).ceil() as usize).min(y_base + rows);
    // Discs smaller than a pixel still cover the pixel holding their centre.
    let r = s.r.max(0.5);
    let inv_r = 1.0 / r;
    let half_vec = {
        let hv = [LIGHT[0], LIGHT[1], LIGHT[2] + 1.0];
        let n = (hv[0] * hv[0] + hv[1] * hv[1] + hv[2] * hv[2]).sqrt();
        [hv[0] / n, hv[1] / n, hv[2] / n]
    };
    for py in y0..y1 {
        let dy = (s.y - (py as f32 + 0.5)) * inv_r;
        for px in x0..x1 {
            let dx = (px as f32 + 0.5 - s.x) * inv_r;
            let rr = dx * dx + dy * dy;
            if rr > 1.0 {
                continue;
            }
            let nz = (1.0 - rr).sqrt();
            let z = s.depth - s.radius * nz;
            let k = (py - y_base) * w + px;
            if z >= zbuf[k] {
                continue;
            }
            zbuf[k] = z;
            let diffuse = (dx * LIGHT[0] + dy * LIGHT[1] + nz * LIGHT[2]).max(0.0);
            let spec = (dx * half_vec[0] + dy * half_vec[1] + nz * half_vec[2])
                .max(0.0)
                .powi(24)
                * 0.3;
            let shade = 0.28 + 0.72 * diffuse;
            let o = k * 3;
            for c in 0..3 {
                let v = s.color[c] as f32 * shade + 255.0 * spec;
                pixels[o + c] = v.clamp(0.0, 255.0) as u8;
            }
        }
    }
}

/// Rings at both ends and along the axis, and lines along the cylinder's length.
fn draw_cage(img: &mut Raster, depth: &[f32], cam: &Camera, c: &Container) {
    let (r, hl) = (c.radius(), c.length / 2.0);
    let n_rings = ((c.length / c.diameter.max(c.length / 8.0)).round() as usize).max(1);
    let mut segments: Vec<(DVec3, DVec3)> = Vec::new();
    let at = |a: f64, y: f64| DVec3::new(r * a.cos(), y, r * a.sin());
    let around = 96;
    for k in 0..=n_rings {
        let y = -hl + c.length * k as f64 / n_rings as f64;
        for j in 0..around {
            let (a, b) = (
                j as f64 / around as f64 * std::f64::consts::TAU,
                (j + 1) as f64 / around as f64 * std::f64::consts::TAU,
            );
            segments.push((at(a, y), at(b, y)));
        }
    }
    for j in 0..16 {
        let a = j as f64 / 16.0 * std::f64::consts::TAU;
        segments.push((at(a, -hl), at(a, hl)));
    }
    let (w, h) = (img.width(), img.height());
    for (a, b) in segments {
        let (pa, pb) = (cam.project(a), cam.project(b));
        if pa.depth <= 0.0 && cam.eye.is_some() {
            continue;
        }
        let len = ((pb.x - pa.x).powi(2) + (pb.y - pa.y).powi(2)).sqrt();
        let steps = ((len * 2.0).ceil() as usize).clamp(1, 1 << 16);
        for s in 0..=steps {
            let t = s as f64 / steps as f64;
            let p = cam.project(a.lerp(b, t));
            let (x, y) = (p.x.floor(), p.y.floor());
            if x < 0.0 || y < 0.0 || x >= w as f64 || y >= h as f64 {
                continue;
            }
            let (x, y) = (x as usize, y as usize);
            // A little slack so that lines touching a particle's surface are not lost.
            if (p.depth as f32) < depth[y * w + x] + 0.05 {
                img.put(x as i64, y as i64, CAGE_COLOR);
            }
        }
    }
}

/// A length for the scale bar: 1, 2 or 5 times a power of ten, at most `max` units.
fn bar_length(max: f64) -> f64 {
    let mag = 10f64.powf(max.log10().floor());
    [5.0, 2.0, 1.0]
        .into_iter()
        .map(|m| m * mag)
        .find(|&l| l <= max)
        .unwrap_or(mag)
}

/// Height of the caption strip under a figure's image (label and scale bar), layout pixels.
pub const CAPTION: u32 = (chart::LABEL_SIZE * 2.0) as u32;

/// The render parameters and the layout of a figure printed as `print` says, with the
/// caption strip under the image when `caption`: the image is rendered at the PNG's
/// resolution of the page (in the screen layout: as asked, the strip added below).
pub fn printed(
    container: &Container,
    params: &RenderParams,
    print: &chart::Print,
    caption: bool,
) -> Result<(RenderParams, chart::Layout)> {
    let cam = Camera::new(container, params)?;
    let strip = if caption { CAPTION } else { 0 };
    let layout = print.layout((cam.width as u32, cam.height as u32 + strip))?;
    let image_h = layout.canvas.1.saturating_sub(strip).max(1);
    let mut p = *params;
    p.width = layout.pixels.0 as usize;
    p.height = Some(((image_h as f64 * layout.scale).round() as usize).max(1));
    Ok((p, layout))
}

/// The rendered image in `format` over a caption strip ([`CAPTION`]) holding the label (run
/// and turn) at the left and a scale bar in small-grain diameters at the right, so that
/// neither covers a grain. In the oblique view the bar holds at the depth of the cylinder's
/// axis (nearer things are larger). The image is rendered at the PNG's resolution of
/// `layout` ([`printed`]).
pub fn figure(
    img: &Raster,
    cam: &Camera,
    label: &str,
    format: Format,
    layout: &chart::Layout,
) -> Result<Vec<u8>> {
    let (w, h) = layout.canvas;
    let strip = CAPTION.min(h.saturating_sub(1));
    let image_h = h - strip;
    // The camera's pixels are the image's; the label and bar are laid out on the canvas.
    let per_unit = cam.project(DVec3::ZERO).pixels_per_unit * w as f64 / img.width().max(1) as f64;
    chart::draw_layout(format, layout, |root| {
        img.blit_over(root, (0, 0), (w, image_h))?;
        let size = chart::LABEL_SIZE;
        let ink = chart::INK;
        let cy = image_h as i32 + strip as i32 / 2;
        root.draw(&Text::new(
            label.to_string(),
            (10, cy),
            chart::text_at(size, ink, HPos::Left, VPos::Center),
        ))?;
        if per_unit.is_finite() && per_unit > 0.0 {
            let units = bar_length(0.25 * w as f64 / per_unit);
            let len = (units * per_unit).round() as i32;
            let text = format!(
                "{} small-grain diameter{}",
                units,
                if units == 1.0 { "" } else { "s" }
            );
            let x1 = w as i32 - 10;
            let x0 = x1 - len;
            root.draw(&Rectangle::new(
                [(x0, cy - 3), (x1, cy + 3)],
                chart::color(ink).filled(),
            ))?;
            root.draw(&Text::new(
                text,
                (x0 - 8, cy),
                chart::text_at(size, ink, HPos::Right, VPos::Center),
            ))?;
        }
        Ok(())
    })
}

/// Angle of the free surface of a frame in degrees (positive when higher at +x), for the
/// overhead view along the surface normal; None when no slope can be fitted.
pub fn surface_tilt(container: &Container, frame: &FrameView) -> Result<Option<f64>> {
    let mut acc = SurfaceAccumulator::new(*container, ProfileParams::default())?;
    acc.add_frame(frame)?;
    Ok(acc.finish().fit_all.map(|f| f.angle_deg))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene() -> (Container, Vec<[f64; 3]>, Vec<f64>, Vec<Species>) {
        let c = Container::new(32.0, 16.0, true).unwrap();
        // A small sphere resting on a big one at y = -8, a lone big one at y = +8.
        let pos = vec![[0.0, -8.0, -3.0], [0.0, -8.0, -4.5], [2.0, 8.0, -4.0]];
        let dia = vec![1.0, 1.3, 1.3];
        let sp = vec![Species::Small, Species::Big, Species::Big];
        (c, pos, dia, sp)
    }

    fn color_at(img: &Raster, cam: &Camera, p: [f64; 3]) -> Rgb {
        let q = cam.project(DVec3::from_array(p));
        img.get(q.x as usize, q.y as usize).unwrap()
    }

    fn is_small(c: Rgb) -> bool {
        c[2] > c[0] + 40
    }
    fn is_big(c: Rgb) -> bool {
        c[0] > c[2] + 40
    }

    #[test]
    fn pixel_colours_match_the_species_placed_there() {
        let (c, pos, dia, sp) = scene();
        let f = FrameView {
            positions: &pos,
            diameters: &dia,
            species: &sp,
        };
        let params = RenderParams {
            width: 256,
            cage: false,
            ..RenderParams::default()
        };
        let (img, cam) = render(&c, &f, &params).unwrap();
        // From above the small sphere hides the big one under it.
        assert!(is_small(color_at(&img, &cam, pos[0])));
        assert!(is_big(color_at(&img, &cam, pos[2])));
        // Empty space is background.
        assert_eq!(color_at(&img, &cam, [0.0, 0.0, -4.0]), BACKGROUND);
        // From below, the big sphere is in front.
        let below = RenderParams {
            view: View::Below,
            ..params
        };
        let (img, cam) = render(&c, &f, &below).unwrap();
        assert!(is_big(color_at(&img, &cam, pos[0])));
        // Only the small particles: the big ones are gone.
        let small_only = RenderParams {
            species: SpeciesFilter::Small,
            ..below
        };
        let (img, cam) = render(&c, &f, &small_only).unwrap();
        assert!(is_small(color_at(&img, &cam, pos[0])));
        assert_eq!(color_at(&img, &cam, pos[2]), BACKGROUND);
    }

    #[test]
    fn oblique_view_sees_the_particles_and_the_cage() {
        let (c, pos, dia, sp) = scene();
        let f = FrameView {
            positions: &pos,
            diameters: &dia,
            species: &sp,
        };
        let params = RenderParams {
            width: 320,
            height: Some(240),
            view: View::Oblique {
                elevation_deg: 35.0,
                azimuth_deg: 20.0,
            },
            ..RenderParams::default()
        };
        let (img, cam) = render(&c, &f, &params).unwrap();
        assert_eq!((img.width(), img.height()), (320, 240));
        assert!(is_big(color_at(&img, &cam, pos[2])));
        let cage = img.data().chunks(3).filter(|p| *p == CAGE_COLOR).count();
        assert!(cage > 500, "cage pixels {cage}");
    }

    #[test]
    fn overhead_height_follows_the_aspect_ratio() {
        let c = Container::new(128.0, 16.0, true).unwrap();
        let f = FrameView {
            positions: &[],
            diameters: &[],
            species: &[],
        };
        let (img, _) = render(&c, &f, &RenderParams::default()).unwrap();
        // 128 x 16 seen from above, plus margins.
        assert!(img.height() > 120 && img.height() < 150, "{}", img.height());
    }

    #[test]
    fn rejects_bad_parameters() {
        let (c, pos, dia, sp) = scene();
        let f = FrameView {
            positions: &pos,
            diameters: &dia,
            species: &sp,
        };
        let p = RenderParams {
            width: 2,
            ..RenderParams::default()
        };
        assert!(render(&c, &f, &p).is_err());
        let p = RenderParams {
            view: View::Above { tilt_deg: 95.0 },
            ..RenderParams::default()
        };
        assert!(render(&c, &f, &p).is_err());
    }
}
