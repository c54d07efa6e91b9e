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

/// Renders the chart to an SVG document.
pub fn render_svg(chart: &LineChart, width: u32, height: u32) -> Result<String, ReportError> {
    let err = |e: String| ReportError::Plot {
        plot: chart.title.clone(),
        message: e,
    };
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
        let xs = chart.series.iter().flat_map(|s| s.points.iter().map(|p| p.0));
        let xs = xs.chain(chart.overlay.iter().flat_map(|s| s.points.iter().map(|p| p.0)));
        let ys = chart
            .series
            .iter()
            .chain(&chart.overlay)
            .flat_map(|s| s.points.iter().map(|p| p.1));
        let (x0, x1) = bounds(xs, chart.x_scale);
        let (y0, y1) = bounds(ys, chart.y_scale);
        let mut builder = ChartBuilder::on(&root);
        builder
            .caption(&chart.title, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70);
        macro_rules! draw {
            ($ctx:expr) => {{
                let mut ctx = $ctx;
                ctx.configure_mesh()
                    .x_desc(chart.x_label.as_str())
                    .y_desc(chart.y_label.as_str())
                    .draw()
                    .map_err(|e| err(e.to_string()))?;
                for (k, s) in chart.series.iter().enumerate() {
                    let color = PALETTE[k % PALETTE.len()];
                    let pts: Vec<(f64, f64)> = s
                        .points
                        .iter()
                        .copied()
                        .filter(|(x, y)| x.is_finite() && y.is_finite())
                        .collect();
                    if chart.markers {
                        ctx.draw_series(pts.iter().map(|&p| Circle::new(p, 4, color.filled())))
                            .map_err(|e| err(e.to_string()))?
                            .label(s.label.as_str())
                            .legend(move |(x, y)| Circle::new((x + 10, y), 4, color.filled()));
                    } else {
                        ctx.draw_series(LineSeries::new(pts, color.stroke_width(2)))
                            .map_err(|e| err(e.to_string()))?
                            .label(s.label.as_str())
                            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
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
                    ctx.draw_series(pts.iter().map(|&p| Circle::new(p, 4, color.stroke_width(2))))
                        .map_err(|e| err(e.to_string()))?
                        .label(s.label.as_str())
                        .legend(move |(x, y)| Circle::new((x + 10, y), 4, color.stroke_width(2)));
                }
                ctx.configure_series_labels()
                    .background_style(WHITE.mix(0.8))
                    .border_style(BLACK)
                    .draw()
                    .map_err(|e| err(e.to_string()))?;
            }};
        }
        match (chart.x_scale, chart.y_scale) {
            (Scale::Linear, Scale::Linear) => draw!(
                builder
                    .build_cartesian_2d(x0..x1, y0..y1)
                    .map_err(|e| err(e.to_string()))?
            ),
            (Scale::Log, Scale::Linear) => {
                draw!(
                    builder
                        .build_cartesian_2d((x0..x1).log_scale(), y0..y1)
                        .map_err(|e| err(e.to_string()))?
                )
            }
            (Scale::Linear, Scale::Log) => {
                draw!(
                    builder
                        .build_cartesian_2d(x0..x1, (y0..y1).log_scale())
                        .map_err(|e| err(e.to_string()))?
                )
            }
            (Scale::Log, Scale::Log) => {
                draw!(
                    builder
                        .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
                        .map_err(|e| err(e.to_string()))?
                )
            }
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
            overlay: Vec::new(),
        };
        let svg = render_svg(&chart, 640, 400).unwrap();
        assert!(svg.starts_with("<svg") || svg.contains("<svg"));
        assert!(svg.contains("polyline") || svg.contains("path"));
        assert!(svg.contains("d50"));
    }
}
