//! Heat maps over two binned axes (size × porosity maps of the PBM state, class-pair maps of the kernel tables)
//! rendered to SVG with plotters: one rectangle per cell in the viridis colour of its value, cells without a
//! value in grey, and a colour bar with numbered ticks.
use super::ReportError;
use super::plot::{Scale, log_ticks, tick_label};
use super::render::viridis;
use plotters::prelude::*;

/// A heat map: `values[iy * nx + ix]` is the cell between `x_edges[ix..ix + 2]` and `y_edges[iy..iy + 2]`
/// (NaN: no value, drawn grey).
#[derive(Debug, Clone)]
pub struct HeatMap {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub x_edges: Vec<f64>,
    pub x_scale: Scale,
    pub y_edges: Vec<f64>,
    pub values: Vec<f64>,
    /// Colour bar title (quantity and unit).
    pub colour_label: String,
    /// Colour by log10 of the value (values ≤ 0 are then grey).
    pub log_colour: bool,
    /// Label only integer ticks on both (linear) axes: the classes of a class-pair map.
    pub integer_ticks: bool,
}

/// Width of the colour bar panel (px).
const BAR_WIDTH: u32 = 150;
const GREY: RGBColor = RGBColor(215, 215, 215);

impl HeatMap {
    /// The colour coordinate of every cell (log10 when `log_colour`; None: grey) and its finite range.
    fn levels(&self) -> (Vec<Option<f64>>, f64, f64) {
        let lv: Vec<Option<f64>> = self
            .values
            .iter()
            .map(|&v| match (v.is_finite(), self.log_colour) {
                (true, false) => Some(v),
                (true, true) if v > 0.0 => Some(v.log10()),
                _ => None,
            })
            .collect();
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for v in lv.iter().flatten() {
            lo = lo.min(*v);
            hi = hi.max(*v);
        }
        if !lo.is_finite() {
            (lo, hi) = (0.0, 1.0);
        } else if hi <= lo {
            (lo, hi) = (lo - 0.5, hi + 0.5);
        }
        (lv, lo, hi)
    }
}

/// Renders the map to an SVG document: the plot `width` × `height` px plus the colour bar panel on the right.
pub fn render_heatmap_svg(map: &HeatMap, width: u32, height: u32) -> Result<String, ReportError> {
    let err = |e: String| ReportError::Plot {
        plot: map.title.clone(),
        message: e,
    };
    let (nx, ny) = (map.x_edges.len().saturating_sub(1), map.y_edges.len().saturating_sub(1));
    if nx == 0 || ny == 0 || map.values.len() != nx * ny {
        return Err(err(format!("{} values for {nx} × {ny} cells", map.values.len())));
    }
    let (lv, lo, hi) = map.levels();
    let colours: Vec<RGBColor> = lv
        .iter()
        .map(|v| v.map_or(GREY, |v| viridis((v - lo) / (hi - lo))))
        .collect();
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (width + BAR_WIDTH, height)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
        let (plot_area, bar_area) = root.split_horizontally(width);
        let (x0, x1) = (map.x_edges[0], map.x_edges[nx]);
        let (y0, y1) = (map.y_edges[0], map.y_edges[ny]);
        let fmt = |v: &f64| tick_label(*v);
        // Class axes: label the integer ticks only.
        let integer = |v: &f64| {
            if (v - v.round()).abs() < 1e-9 {
                format!("{}", v.round())
            } else {
                String::new()
            }
        };
        let colours = &colours;
        let cells = || {
            (0..ny).flat_map(move |iy| {
                (0..nx).map(move |ix| {
                    let c = colours[iy * nx + ix];
                    Rectangle::new(
                        [
                            (map.x_edges[ix], map.y_edges[iy]),
                            (map.x_edges[ix + 1], map.y_edges[iy + 1]),
                        ],
                        c.filled(),
                    )
                })
            })
        };
        let mut builder = ChartBuilder::on(&plot_area);
        builder
            .caption(&map.title, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70);
        macro_rules! draw {
            ($ctx:expr) => {{
                let mut ctx = $ctx;
                let mut mesh = ctx.configure_mesh();
                mesh.disable_mesh()
                    .x_desc(map.x_label.as_str())
                    .y_desc(map.y_label.as_str())
                    .x_label_formatter(&fmt)
                    .y_label_formatter(&fmt);
                if map.integer_ticks {
                    mesh.x_labels((nx + 1).min(13))
                        .y_labels((ny + 1).min(13))
                        .x_label_formatter(&integer)
                        .y_label_formatter(&integer);
                }
                mesh.draw().map_err(|e| err(e.to_string()))?;
                ctx.draw_series(cells()).map_err(|e| err(e.to_string()))?;
            }};
        }
        match map.x_scale {
            Scale::Log if x0 > 0.0 => draw!(
                builder
                    .build_cartesian_2d((x0..x1).log_scale().with_key_points(log_ticks(x0, x1)), y0..y1)
                    .map_err(|e| err(e.to_string()))?
            ),
            _ => draw!(
                builder
                    .build_cartesian_2d(x0..x1, y0..y1)
                    .map_err(|e| err(e.to_string()))?
            ),
        }
        // Colour bar: 64 stripes over the level range, ticks labelled in the value's units.
        let mut bar = ChartBuilder::on(&bar_area);
        bar.margin_top(40)
            .margin_bottom(52)
            .margin_right(8)
            .y_label_area_size(70)
            .caption(&map.colour_label, ("sans-serif", 12));
        // The bar's axis is in the value's units: on a log axis with 1-2-5 ticks for a log colour scale.
        let n = 64;
        let stripe = |k: usize| {
            let (a, b) = (
                lo + (hi - lo) * k as f64 / n as f64,
                lo + (hi - lo) * (k + 1) as f64 / n as f64,
            );
            let c = viridis((k as f64 + 0.5) / n as f64);
            if map.log_colour {
                Rectangle::new([(0.0, 10f64.powf(a)), (1.0, 10f64.powf(b))], c.filled())
            } else {
                Rectangle::new([(0.0, a), (1.0, b)], c.filled())
            }
        };
        if map.log_colour {
            let (vlo, vhi) = (10f64.powf(lo), 10f64.powf(hi));
            let mut ctx = bar
                .build_cartesian_2d(0.0..1.0, (vlo..vhi).log_scale().with_key_points(log_ticks(vlo, vhi)))
                .map_err(|e| err(e.to_string()))?;
            ctx.configure_mesh()
                .disable_mesh()
                .disable_x_axis()
                .y_label_formatter(&fmt)
                .draw()
                .map_err(|e| err(e.to_string()))?;
            ctx.draw_series((0..n).map(stripe)).map_err(|e| err(e.to_string()))?;
        } else {
            let mut ctx = bar
                .build_cartesian_2d(0.0..1.0, lo..hi)
                .map_err(|e| err(e.to_string()))?;
            ctx.configure_mesh()
                .disable_mesh()
                .disable_x_axis()
                .y_labels(6)
                .y_label_formatter(&fmt)
                .draw()
                .map_err(|e| err(e.to_string()))?;
            ctx.draw_series((0..n).map(stripe)).map_err(|e| err(e.to_string()))?;
        }
        root.present().map_err(|e| err(e.to_string()))?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn map(log_colour: bool, values: Vec<f64>) -> HeatMap {
        HeatMap {
            title: "t".into(),
            x_label: "x [µm]".into(),
            y_label: "porosity [-]".into(),
            x_edges: vec![100.0, 200.0, 400.0, 800.0],
            x_scale: Scale::Log,
            y_edges: vec![0.1, 0.3, 0.5],
            values,
            colour_label: "mass fraction [-]".into(),
            log_colour,
            integer_ticks: false,
        }
    }

    /// Every cell is one filled rectangle: 6 cells in the data colours or grey, and the colour bar carries
    /// numbered ticks spanning the data (1e-3 … 0.5 on a log bar).
    #[test]
    fn cells_and_colour_bar_ticks() {
        let v = vec![1e-3, 0.01, 0.1, 0.5, f64::NAN, 0.0];
        let svg = render_heatmap_svg(&map(true, v), 500, 300).expect("svg");
        let grey = svg.matches("#D7D7D7").count();
        assert_eq!(grey, 2, "the NaN and the zero cell (log colour) are grey");
        let top = format!("#{:02X}{:02X}{:02X}", viridis(1.0).0, viridis(1.0).1, viridis(1.0).2);
        assert!(svg.contains(&top), "the largest value gets the top colour");
        let labels: Vec<&str> = svg
            .split("<text")
            .skip(1)
            .filter_map(|t| t.split('>').nth(1))
            .map(|t| t.trim_end_matches("</text"))
            .collect();
        let numbers: Vec<f64> = labels.iter().filter_map(|l| l.trim().parse().ok()).collect();
        assert!(
            numbers.iter().any(|v| (1e-3..=2e-3).contains(v)),
            "bar starts near 1e-3: {labels:?}"
        );
        assert!(
            numbers.iter().any(|v| (0.2..=0.5).contains(v)),
            "bar reaches near 0.5: {labels:?}"
        );
        assert!(
            labels.iter().all(|l| l.len() <= 24),
            "no float noise in labels: {labels:?}"
        );
        assert!(render_heatmap_svg(&map(false, vec![1.0; 5]), 500, 300).is_err());
    }
}
