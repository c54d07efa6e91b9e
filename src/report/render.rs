//! Rendered particle pictures without ParaView (Issue 12; like S2 figs. 2, 4 and 8): spheres projected onto a
//! view plane as filled circles of their radius, coloured by a value through the viridis colormap, painted
//! back-to-front by depth (painter's algorithm), with wall outlines as polylines and a colour bar drawn as
//! rectangles on the right, and a scale bar of a 1-2-5 length in the bottom margin. Numbers are drawn in a 5 × 7
//! pixel font ([`text`]): the colour range at the two ends of the colour bar (top and bottom margins, right-aligned
//! to it) and the scale bar's length beside the bar; the Markdown next to the image names the coloured quantity
//! and its unit ([`Picture::scale_bar_label`]).
//!
//! Mapping: pixel = margin + (u − u₀)·s horizontally, y = H − bottom − (v − v₀)·s (v upwards), with one scale
//! s (px/m) for both axes chosen so the view box fits the plot area. [`render_rgb`] is pure (RGB bytes);
//! [`write_png`] encodes them and writes the file atomically (temp sibling + rename).
pub mod text;

use super::ReportError;
use plotters::prelude::*;
use std::path::Path;

/// A sphere projected onto the view: (u, v) in the picture plane, `depth` increasing away from the viewer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Disc {
    pub u: f64,
    pub v: f64,
    pub depth: f64,
    pub radius: f64,
    pub value: f64,
}

/// One picture: view box, discs, outlines and the colour range.
#[derive(Debug, Clone, PartialEq)]
pub struct Picture {
    /// Width in pixels; the height follows from the view box's aspect ratio.
    pub width: u32,
    /// View box [u₀, u₁, v₀, v₁] (m).
    pub bounds: [f64; 4],
    pub discs: Vec<Disc>,
    /// Polylines in (u, v) (m), drawn black over the discs.
    pub outlines: Vec<Vec<[f64; 2]>>,
    /// Values mapped to the ends of the colormap; values outside are clamped; lo == hi maps all to the low end.
    pub value_range: (f64, f64),
}

/// Left and right margin of the plot area (px); the top and bottom margins hold the numbers
/// ([`Picture::margins`]).
pub const MARGIN: u32 = 8;
/// Width of the colour bar and the gap before it (px).
pub const BAR: u32 = 14;
const BAR_GAP: u32 = 10;
/// Gap between the scale bar's end and its label (px).
const SCALE_LABEL_GAP: i64 = 8;

/// Viridis (matplotlib, van der Walt & Smith 2015) sampled at 0, 0.1, …, 1; linear in between.
const VIRIDIS: [(u8, u8, u8); 11] = [
    (68, 1, 84),
    (72, 36, 117),
    (65, 68, 135),
    (49, 104, 142),
    (42, 120, 142),
    (33, 145, 140),
    (34, 168, 132),
    (68, 191, 112),
    (122, 209, 81),
    (189, 223, 38),
    (253, 231, 37),
];

/// Viridis colour of `t` ∈ [0, 1] (clamped; NaN maps to 0).
pub fn viridis(t: f64) -> RGBColor {
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
    let h = t * 10.0;
    let k = (h.floor() as usize).min(9);
    let f = h - k as f64;
    let (a, b) = (VIRIDIS[k], VIRIDIS[k + 1]);
    let mix = |x: u8, y: u8| (x as f64 + f * (y as f64 - x as f64)).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

impl Picture {
    /// Pixel scale of the 5 × 7 font: 2 on pictures at least 400 px wide, else 1.
    pub fn text_scale(&self) -> u32 {
        if self.width >= 400 { 2 } else { 1 }
    }

    /// Top and bottom margins (px): one row of numbers above the plot (the colour bar's top value), and the scale
    /// bar with a row of numbers below it (its length, the colour bar's bottom value).
    pub fn margins(&self) -> (u32, u32) {
        let k = self.text_scale();
        (text::GLYPH_H * k + 4, text::GLYPH_H * k + 6)
    }

    /// Pixel scale s (px/m) and the picture height.
    pub fn layout(&self) -> (f64, u32) {
        let [u0, u1, v0, v1] = self.bounds;
        let plot_w = self.width.saturating_sub(2 * MARGIN + BAR + BAR_GAP).max(16) as f64;
        let s = plot_w / (u1 - u0).max(f64::MIN_POSITIVE);
        let (top, bottom) = self.margins();
        let h = ((v1 - v0) * s).ceil().max(16.0) as u32 + top + bottom;
        (s, h)
    }

    /// Length of the scale bar (m): the largest 1, 2 or 5 × 10^k not above a quarter of the view width.
    pub fn scale_bar_m(&self) -> f64 {
        let span = 0.25 * (self.bounds[1] - self.bounds[0]);
        let base = 10f64.powf(span.log10().floor());
        [5.0, 2.0, 1.0]
            .into_iter()
            .map(|m| m * base)
            .find(|&l| l <= span * (1.0 + 1e-12))
            .unwrap_or(base)
    }

    /// The scale bar's length for a caption, e.g. "scale bar (bottom left) 5 mm".
    pub fn scale_bar_label(&self) -> String {
        format!("scale bar (bottom left) {}", self.scale_bar_text())
    }

    /// The scale bar's length with its unit, as drawn beside the bar, e.g. "5 mm".
    pub fn scale_bar_text(&self) -> String {
        let l = self.scale_bar_m();
        let (v, unit) = if l >= 1.0 {
            (l, "m")
        } else if l >= 1e-3 {
            (l * 1e3, "mm")
        } else {
            (l * 1e6, "µm")
        };
        format!("{} {unit}", (v * 1e6).round() / 1e6)
    }

    /// Normalised colour coordinate of `value`.
    pub fn colour_of(&self, value: f64) -> RGBColor {
        let (lo, hi) = self.value_range;
        viridis(if hi > lo { (value - lo) / (hi - lo) } else { 0.0 })
    }
}

fn plot_err(e: impl std::fmt::Display) -> ReportError {
    ReportError::Plot {
        plot: "particle render".into(),
        message: e.to_string(),
    }
}

/// Top row of the numbers in the bottom margin of a picture of height `h` with font scale `k`.
fn label_row(h: u32, k: u32) -> u32 {
    h - text::GLYPH_H * k - 2
}

/// Renders `p` into RGB bytes (row-major, 3 per pixel); returns (width, height, bytes).
pub fn render_rgb(p: &Picture) -> Result<(u32, u32, Vec<u8>), ReportError> {
    let [u0, u1, v0, v1] = p.bounds;
    if !(p.width >= 64 && p.width <= 8192 && u1 > u0 && v1 > v0 && p.bounds.iter().all(|b| b.is_finite())) {
        return Err(plot_err(format!(
            "bad picture layout: width {} px, bounds {:?}",
            p.width, p.bounds
        )));
    }
    let (s, h) = p.layout();
    let (top_margin, bottom_margin) = p.margins();
    let k = p.text_scale();
    if h > 8192 {
        return Err(plot_err(format!("picture height {h} px exceeds 8192")));
    }
    let w = p.width;
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let px = |u: f64, v: f64| {
            (
                (MARGIN as f64 + (u - u0) * s).round() as i32,
                (h as f64 - bottom_margin as f64 - (v - v0) * s).round() as i32,
            )
        };
        let mut order: Vec<usize> = (0..p.discs.len()).collect();
        order.sort_by(|&a, &b| p.discs[b].depth.total_cmp(&p.discs[a].depth));
        for k in order {
            let d = &p.discs[k];
            let r = (d.radius * s).round().max(1.0) as i32;
            let c = p.colour_of(d.value);
            let edge = RGBColor(c.0 / 2, c.1 / 2, c.2 / 2);
            root.draw(&Circle::new(px(d.u, d.v), r, c.filled())).map_err(plot_err)?;
            if r >= 3 {
                root.draw(&Circle::new(px(d.u, d.v), r, edge.stroke_width(1)))
                    .map_err(plot_err)?;
            }
        }
        for line in &p.outlines {
            let pts: Vec<(i32, i32)> = line.iter().map(|q| px(q[0], q[1])).collect();
            root.draw(&PathElement::new(pts, BLACK.stroke_width(2)))
                .map_err(plot_err)?;
        }
        // Colour bar: low end at the bottom.
        let (x0, x1) = ((w - MARGIN - BAR) as i32, (w - MARGIN) as i32);
        let (top, bottom) = (top_margin as i32, (h - bottom_margin) as i32);
        let n = (bottom - top).max(1);
        for k in 0..n {
            let t = (k as f64 + 0.5) / n as f64;
            let y = bottom - k;
            root.draw(&Rectangle::new([(x0, y - 1), (x1, y)], viridis(t).filled()))
                .map_err(plot_err)?;
        }
        root.draw(&Rectangle::new([(x0, top), (x1, bottom)], BLACK.stroke_width(1)))
            .map_err(plot_err)?;
        // Scale bar in the bottom margin: a 3 px bar with end ticks, starting at the plot area's left edge.
        let len = (p.scale_bar_m() * s).round() as i32;
        let (bx, by) = (
            MARGIN as i32,
            label_row(h, k) as i32 + (text::GLYPH_H * k / 2) as i32 - 1,
        );
        // (Filled rectangles cover [x0, x1) × [y0, y1): the bar spans pixels bx ..= bx + len.)
        root.draw(&Rectangle::new([(bx, by - 1), (bx + len + 1, by + 2)], BLACK.filled()))
            .map_err(plot_err)?;
        for tx in [bx, bx + len] {
            root.draw(&Rectangle::new([(tx, by - 3), (tx + 1, by + 4)], BLACK.filled()))
                .map_err(plot_err)?;
        }
        root.present().map_err(plot_err)?;
    }
    // Numbers: the colour range at the ends of the bar, and the scale bar's length beside it when it fits.
    let black = [0, 0, 0];
    // Each on a white box: spheres at the edge of the view reach into the margins.
    let right = (w - MARGIN) as i64;
    let (lo, hi) = (text::number(p.value_range.0), text::number(p.value_range.1));
    let bottom_row = label_row(h, k) as i64;
    let label = |buf: &mut [u8], x: i64, y: i64, s: &str| {
        text::clear(buf, (w, h), (x, y), s, k);
        text::draw(buf, (w, h), (x, y), s, k, black);
    };
    label(&mut buf, right - text::width(&hi, k) as i64, 1, &hi);
    let lo_x = right - text::width(&lo, k) as i64;
    label(&mut buf, lo_x, bottom_row, &lo);
    let scale = p.scale_bar_text();
    let scale_x = MARGIN as i64 + (p.scale_bar_m() * s).round() as i64 + SCALE_LABEL_GAP * k as i64;
    if scale_x + (text::width(&scale, k) as i64) < lo_x - SCALE_LABEL_GAP {
        label(&mut buf, scale_x, bottom_row, &scale);
    }
    Ok((w, h, buf))
}

/// Renders `p` and writes it as a PNG to `target` atomically (a `.png` temp sibling, then rename).
pub fn write_png(target: &Path, p: &Picture) -> Result<(u32, u32), ReportError> {
    let (w, h, rgb) = render_rgb(p)?;
    let name = target
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let dir = target.parent().unwrap_or_else(|| Path::new("."));
    let tmp = dir.join(format!(".{name}.tmp-{}.png", std::process::id()));
    let result = (|| {
        {
            let mut backend = BitMapBackend::new(&tmp, (w, h));
            backend.blit_bitmap((0, 0), (w, h), &rgb).map_err(plot_err)?;
            backend.present().map_err(plot_err)?;
        }
        std::fs::rename(&tmp, target).map_err(plot_err)?;
        crate::core::atomic::sync_dir(dir).map_err(plot_err)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map(|()| (w, h))
}

/// Maps a point to (u, v, depth).
type Projection<'a> = dyn Fn(&[f64; 3]) -> (f64, f64, f64) + 'a;

/// Side (x–y) and front (z–y) views of a box [0, L] (S2 figs. 2 and 4): the side view looks along −z (depth
/// = L_z − z), the front view along +x (depth = x). `x`, `radius`, `value` are per sphere.
pub fn box_views(
    x: &[[f64; 3]],
    radius: &[f64],
    value: &[f64],
    length: [f64; 3],
    value_range: (f64, f64),
    width: u32,
) -> [Picture; 2] {
    let rect = |a: f64, b: f64| vec![vec![[0.0, 0.0], [a, 0.0], [a, b], [0.0, b], [0.0, 0.0]]];
    let discs = |f: &Projection<'_>| {
        x.iter()
            .zip(radius)
            .zip(value)
            .map(|((p, &r), &val)| {
                let (u, v, depth) = f(p);
                Disc {
                    u,
                    v,
                    depth,
                    radius: r,
                    value: val,
                }
            })
            .collect()
    };
    let [lx, ly, lz] = length;
    [
        Picture {
            width,
            bounds: [0.0, lx, 0.0, ly],
            discs: discs(&|p| (p[0], p[1], lz - p[2])),
            outlines: rect(lx, ly),
            value_range,
        },
        Picture {
            width,
            bounds: [0.0, lz, 0.0, ly],
            discs: discs(&|p| (p[2], p[1], p[0])),
            outlines: rect(lz, ly),
            value_range,
        },
    ]
}

#[cfg(test)]
mod tests;
