//! Line plots rendered to SVG strings with plotters.
use super::ReportError;
use plotters::prelude::*;

/// One named series of (x, y) points.
#[derive(Debug, Clone)]
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64)>,
}

/// Axis scaling.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scale {
    Linear,
    Log,
}

/// A line chart specification.
#[derive(Debug, Clone)]
pub struct LineChart {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub x_scale: Scale,
    pub y_scale: Scale,
    pub series: Vec<Series>,
    /// Draw markers instead of lines (scatter, e.g. Pareto plots).
    pub markers: bool,
    /// Series drawn as markers over the others (e.g. measurements over model curves), colour k matching series k.
    pub overlay: Vec<Series>,
    /// Shaded bands (x, lo, hi) drawn under the lines, band k in the colour of series k (empty: none).
    pub bands: Vec<Vec<(f64, f64, f64)>>,
}

const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

fn bounds(vals: impl Iterator<Item = f64>, scale: Scale) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in vals.filter(|v| v.is_finite() && (scale == Scale::Linear || *v > 0.0)) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return if scale == Scale::Log { (1e-3, 1.0) } else { (0.0, 1.0) };
    }
    if hi <= lo {
        return if scale == Scale::Log {
            (lo / 2.0, lo * 2.0)
        } else {
            (lo - 0.5 - lo.abs() * 0.1, hi + 0.5 + hi.abs() * 0.1)
        };
    }
    match scale {
        Scale::Linear => {
            let pad = 0.05 * (hi - lo);
            (lo - pad, hi + pad)
        }
        Scale::Log => (lo / 1.25, hi * 1.25),
    }
}

/// Log-axis tick positions: the 1-2-5 (or, over less than a decade, the 1…9) multiples of the powers of ten inside
/// the range, thinned to at most 12 (plotters itself labels only decades). Linear axes keep plotters' own ticks.
pub fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
    if !(lo.is_finite() && hi.is_finite() && hi > lo && lo > 0.0) {
        return vec![];
    }
    let (e0, e1) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
    let pick = |mults: &[f64]| -> Vec<f64> {
        (e0..=e1)
            .flat_map(|e| mults.iter().map(move |m| m * 10f64.powi(e)))
            .filter(|v| *v >= lo * (1.0 - 1e-12) && *v <= hi * (1.0 + 1e-12))
            .collect()
    };
    let mut t = pick(&[1.0, 2.0, 5.0]);
    if t.len() < 3 {
        t = pick(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]);
    }
    if t.len() > 12 {
        t = pick(&[1.0]);
    }
    t
}

/// A tick label with at most 3 significant digits and no float noise (`1e-5`, not `9.999999999999999e-6`).
pub fn tick_label(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if (1e-3..1e5).contains(&a) {
        let digits = (2 - a.log10().floor() as i32).max(0) as usize;
        let s = format!("{v:.digits$}");
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    } else {
        let e = a.log10().floor() as i32;
        let m = v / 10f64.powi(e);
        let ms = format!("{m:.2}");
        let ms = ms.trim_end_matches('0').trim_end_matches('.');
        format!("{ms}e{e}")
    }
}

/// Width of the legend panel to the right of the plot (px).
pub const LEGEND_WIDTH: u32 = 210;

/// Draws `pts` as the marker shape of series `k` (circle, triangle, cross, square by colour cycle).
macro_rules! draw_markers {
    ($ctx:expr, $pts:expr, $k:expr, $style:expr, $err:expr) => {{
        let (pts, style) = ($pts, $style);
        match ($k / PALETTE.len()) % 4 {
            0 => $ctx
                .draw_series(pts.iter().map(|&p| Circle::new(p, 4, style)))
                .map(|_| ()),
            1 => $ctx
                .draw_series(pts.iter().map(|&p| TriangleMarker::new(p, 5, style)))
                .map(|_| ()),
            2 => $ctx
                .draw_series(pts.iter().map(|&p| Cross::new(p, 4, style)))
                .map(|_| ()),
            _ => $ctx
                .draw_series(
                    pts.iter()
                        .map(|&p| EmptyElement::at(p) + Rectangle::new([(-4, -4), (4, 4)], style)),
                )
                .map(|_| ()),
        }
        .map_err(|e| $err(e.to_string()))?;
    }};
}

/// Renders the chart to an SVG document: the plot `width` × `height` px, plus a legend panel on the right when
/// a series has a label (so the legend never covers data). Ticks are [`ticks`] labelled by [`tick_label`];
/// series cycle 8 colours, then solid/dashed lines and 4 marker shapes.
pub fn render_svg(chart: &LineChart, width: u32, height: u32) -> Result<String, ReportError> {
    let err = |e: String| ReportError::Plot {
        plot: chart.title.clone(),
        message: e,
    };
    let legend: Vec<(usize, &Series, bool)> = chart
        .series
        .iter()
        .enumerate()
        .map(|(k, s)| (k, s, false))
        .chain(chart.overlay.iter().enumerate().map(|(k, s)| (k, s, true)))
        .filter(|(_, s, _)| !s.label.is_empty())
        .collect();
    let legend_w = if legend.is_empty() { 0 } else { LEGEND_WIDTH };
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (width + legend_w, height)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
        let (plot_area, legend_area) = root.split_horizontally(width);
        let xs = chart
            .series
            .iter()
            .chain(&chart.overlay)
            .flat_map(|s| s.points.iter().map(|p| p.0));
        let ys = chart
            .series
            .iter()
            .chain(&chart.overlay)
            .flat_map(|s| s.points.iter().map(|p| p.1))
            .chain(chart.bands.iter().flatten().flat_map(|b| [b.1, b.2]));
        let (x0, x1) = bounds(xs, chart.x_scale);
        let (y0, y1) = bounds(ys, chart.y_scale);
        let mut builder = ChartBuilder::on(&plot_area);
        builder
            .caption(&chart.title, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70);
        let fmt = |v: &f64| tick_label(*v);
        macro_rules! draw {
            ($ctx:expr) => {{
                let mut ctx = $ctx;
                ctx.configure_mesh()
                    .x_desc(chart.x_label.as_str())
                    .y_desc(chart.y_label.as_str())
                    .x_label_formatter(&fmt)
                    .y_label_formatter(&fmt)
                    .draw()
                    .map_err(|e| err(e.to_string()))?;
                for (k, b) in chart.bands.iter().enumerate() {
                    let color = PALETTE[k % PALETTE.len()];
                    let ok = |v: &&(f64, f64, f64)| v.0.is_finite() && v.1.is_finite() && v.2.is_finite();
                    let pts: Vec<(f64, f64)> = b
                        .iter()
                        .filter(ok)
                        .map(|v| (v.0, v.1))
                        .chain(b.iter().rev().filter(ok).map(|v| (v.0, v.2)))
                        .collect();
                    if pts.len() >= 3 {
                        ctx.draw_series(std::iter::once(Polygon::new(pts, color.mix(0.18).filled())))
                            .map_err(|e| err(e.to_string()))?;
                    }
                }
                for (k, s) in chart.series.iter().enumerate() {
                    let color = PALETTE[k % PALETTE.len()];
                    let pts: Vec<(f64, f64)> = s
                        .points
                        .iter()
                        .copied()
                        .filter(|(x, y)| x.is_finite() && y.is_finite())
                        .collect();
                    if chart.markers {
                        draw_markers!(ctx, &pts, k, color.filled(), err);
                    } else if (k / PALETTE.len()) % 2 == 1 {
                        ctx.draw_series(DashedLineSeries::new(pts, 8, 5, color.stroke_width(2)))
                            .map_err(|e| err(e.to_string()))?;
                    } else {
                        ctx.draw_series(LineSeries::new(pts, color.stroke_width(2)))
                            .map_err(|e| err(e.to_string()))?;
                    }
                }
                for (k, s) in chart.overlay.iter().enumerate() {
                    let color = PALETTE[k % PALETTE.len()];
                    let pts: Vec<(f64, f64)> = s
                        .points
                        .iter()
                        .copied()
                        .filter(|(x, y)| x.is_finite() && y.is_finite())
                        .collect();
                    draw_markers!(ctx, &pts, k, color.stroke_width(2), err);
                }
            }};
        }
        match (chart.x_scale, chart.y_scale) {
            (Scale::Linear, Scale::Linear) => draw!(
                builder
                    .build_cartesian_2d(x0..x1, y0..y1)
                    .map_err(|e| err(e.to_string()))?
            ),
            (Scale::Log, Scale::Linear) => draw!(
                builder
                    .build_cartesian_2d((x0..x1).log_scale().with_key_points(log_ticks(x0, x1)), y0..y1)
                    .map_err(|e| err(e.to_string()))?
            ),
            (Scale::Linear, Scale::Log) => draw!(
                builder
                    .build_cartesian_2d(x0..x1, (y0..y1).log_scale().with_key_points(log_ticks(y0, y1)))
                    .map_err(|e| err(e.to_string()))?
            ),
            (Scale::Log, Scale::Log) => draw!(
                builder
                    .build_cartesian_2d(
                        (x0..x1).log_scale().with_key_points(log_ticks(x0, x1)),
                        (y0..y1).log_scale().with_key_points(log_ticks(y0, y1))
                    )
                    .map_err(|e| err(e.to_string()))?
            ),
        }
        // Legend panel: one row per labelled series, its line or marker and its label.
        for (row, (k, s, overlay)) in legend.iter().enumerate() {
            let y = 40 + 20 * row as i32;
            if y > height as i32 - 10 {
                break;
            }
            let color = PALETTE[k % PALETTE.len()];
            let r = if *overlay || chart.markers {
                let style = if *overlay {
                    color.stroke_width(2)
                } else {
                    color.filled()
                };
                match (k / PALETTE.len()) % 4 {
                    0 => legend_area.draw(&Circle::new((18, y), 4, style)),
                    1 => legend_area.draw(&TriangleMarker::new((18, y), 5, style)),
                    2 => legend_area.draw(&Cross::new((18, y), 4, style)),
                    _ => legend_area.draw(&Rectangle::new([(14, y - 4), (22, y + 4)], style)),
                }
            } else if (k / PALETTE.len()) % 2 == 1 {
                legend_area
                    .draw(&PathElement::new(vec![(6, y), (14, y)], color.stroke_width(2)))
                    .and_then(|_| legend_area.draw(&PathElement::new(vec![(20, y), (30, y)], color.stroke_width(2))))
            } else {
                legend_area.draw(&PathElement::new(vec![(6, y), (30, y)], color.stroke_width(2)))
            };
            r.map_err(|e| err(e.to_string()))?;
            legend_area
                .draw(&Text::new(s.label.clone(), (38, y - 7), ("sans-serif", 13)))
                .map_err(|e| err(e.to_string()))?;
        }
        root.present().map_err(|e| err(e.to_string()))?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn renders_an_svg_with_the_series() {
        let chart = LineChart {
            title: "d50".into(),
            x_label: "t [s]".into(),
            y_label: "d50 [m]".into(),
            x_scale: Scale::Linear,
            y_scale: Scale::Log,
            series: vec![Series {
                label: "c0".into(),
                points: vec![(0.0, 1e-4), (1.0, 2e-4), (2.0, 4e-4)],
            }],
            markers: false,
            bands: Vec::new(),
            overlay: Vec::new(),
        };
        let svg = render_svg(&chart, 640, 400).unwrap();
        assert!(svg.starts_with("<svg") || svg.contains("<svg"));
        assert!(svg.contains("polyline") || svg.contains("path"));
        assert!(svg.contains("d50"));
    }

    /// The texts of an SVG document.
    fn texts(svg: &str) -> Vec<String> {
        let doc = roxmltree::Document::parse(svg).unwrap();
        doc.descendants()
            .filter(|n| n.has_tag_name("text"))
            .map(|n| n.text().unwrap_or("").trim().to_string())
            .collect()
    }

    #[test]
    fn narrow_log_axes_get_readable_numbered_ticks_and_the_legend_sits_outside() {
        // A d50 between 0.6 and 0.8 mm: less than a decade on a log axis.
        let series = (0..3)
            .map(|c| Series {
                label: format!("compartment {c}"),
                points: (0..10).map(|t| (t as f64, 6e-4 + 2e-5 * (t + c) as f64)).collect(),
            })
            .collect();
        let chart = LineChart {
            title: "d50".into(),
            x_label: "t [s]".into(),
            y_label: "d50 [m]".into(),
            x_scale: Scale::Linear,
            y_scale: Scale::Log,
            series,
            markers: false,
            bands: Vec::new(),
            overlay: vec![Series {
                label: "measured".into(),
                points: vec![(1.0, 7e-4)],
            }],
        };
        let svg = render_svg(&chart, 640, 400).unwrap();
        let t = texts(&svg);
        for want in ["6e-4", "7e-4", "8e-4", "0", "2", "4", "6", "8"] {
            assert!(t.iter().any(|x| x == want), "tick {want} missing from {t:?}");
        }
        // Every label is short: no float noise like 9.999999999999999e-6.
        assert!(t.iter().all(|x| x.len() <= 16), "{t:?}");
        // One legend row per series (3 lines + 1 overlay), in the panel right of the 640 px plot.
        let doc = roxmltree::Document::parse(&svg).unwrap();
        let legend: Vec<f64> = doc
            .descendants()
            .filter(|n| {
                let x = n.text().unwrap_or("").trim();
                n.has_tag_name("text") && (x.starts_with("compartment") || x == "measured")
            })
            .map(|n| n.attribute("x").unwrap().parse::<f64>().unwrap())
            .collect();
        assert_eq!(legend.len(), 4, "{t:?}");
        assert!(legend.iter().all(|x| *x > 640.0), "{legend:?}");
    }

    #[test]
    fn tick_labels_round_away_float_noise() {
        assert_eq!(tick_label(9.999999999999999e-6), "1e-5");
        assert_eq!(tick_label(2.5e-5), "2.5e-5");
        assert_eq!(tick_label(0.30000000000000004), "0.3");
        assert_eq!(tick_label(1500.0), "1500");
        assert_eq!(tick_label(0.001), "0.001");
        assert_eq!(tick_label(-0.25), "-0.25");
        assert_eq!(log_ticks(1e-4, 1e-1).len(), 10);
        let labels: Vec<String> = log_ticks(6e-4, 9e-4).into_iter().map(tick_label).collect();
        assert_eq!(labels, ["6e-4", "7e-4", "8e-4", "9e-4"]);
    }
}

/// One bar pair of a tornado chart: the label and the change at the low and at the high level.
#[derive(Debug, Clone)]
pub struct TornadoBar {
    pub label: String,
    pub low: f64,
    pub high: f64,
}

/// A tornado chart (one-factor sensitivities): per factor, a bar from 0 to the change at the low level and one to
/// the change at the high level, largest range on top; x in the changes' unit.
pub fn render_tornado_svg(title: &str, x_label: &str, bars: &[TornadoBar], width: u32) -> Result<String, ReportError> {
    let err = |e: String| ReportError::Plot {
        plot: title.to_string(),
        message: e,
    };
    let mut bars: Vec<&TornadoBar> = bars
        .iter()
        .filter(|b| b.low.is_finite() || b.high.is_finite())
        .collect();
    let range = |b: &TornadoBar| (b.high.max(b.low) - b.high.min(b.low)).abs();
    bars.sort_by(|a, b| range(a).total_cmp(&range(b)));
    let n = bars.len().max(1);
    let height = 90 + 40 * n as u32;
    let vals = bars.iter().flat_map(|b| [b.low, b.high, 0.0]).filter(|v| v.is_finite());
    let (x0, x1) = bounds(vals, Scale::Linear);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (width + LEGEND_WIDTH, height)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
        let (plot_area, legend_area) = root.split_horizontally(width);
        let names: Vec<String> = bars.iter().map(|b| b.label.clone()).collect();
        let mut ctx = ChartBuilder::on(&plot_area)
            .caption(title, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(200)
            .build_cartesian_2d(x0..x1, (0..2 * n).into_segmented())
            .map_err(|e| err(e.to_string()))?;
        let fmt_x = |v: &f64| tick_label(*v);
        let fmt_y = |v: &SegmentValue<usize>| match v {
            SegmentValue::CenterOf(i) if i % 2 == 0 => names.get(i / 2).cloned().unwrap_or_default(),
            _ => String::new(),
        };
        ctx.configure_mesh()
            .disable_y_mesh()
            .x_desc(x_label)
            .x_label_formatter(&fmt_x)
            .y_label_formatter(&fmt_y)
            .y_labels(2 * n)
            .draw()
            .map_err(|e| err(e.to_string()))?;
        // Factor i has rows 2i (low level) and 2i + 1 (high level); its name labels row 2i.
        for (i, b) in bars.iter().enumerate() {
            for (r, v, color) in [(2 * i, b.low, PALETTE[0]), (2 * i + 1, b.high, PALETTE[1])] {
                if v.is_finite() {
                    ctx.draw_series(std::iter::once(Rectangle::new(
                        [
                            (0.0_f64.min(v), SegmentValue::Exact(r)),
                            (0.0_f64.max(v), SegmentValue::Exact(r + 1)),
                        ],
                        color.filled(),
                    )))
                    .map_err(|e| err(e.to_string()))?;
                }
            }
        }
        for (row, (label, color)) in [("low level", PALETTE[0]), ("high level", PALETTE[1])]
            .iter()
            .enumerate()
        {
            let y = 40 + 20 * row as i32;
            legend_area
                .draw(&Rectangle::new([(8, y - 5), (28, y + 5)], color.filled()))
                .map_err(|e| err(e.to_string()))?;
            legend_area
                .draw(&Text::new(label.to_string(), (38, y - 7), ("sans-serif", 13)))
                .map_err(|e| err(e.to_string()))?;
        }
        root.present().map_err(|e| err(e.to_string()))?;
    }
    Ok(svg)
}
