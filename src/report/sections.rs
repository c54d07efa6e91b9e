//! Report sections rendered from output tables (by column name, so a section works on any table version that
//! has the columns it needs). Each section returns Markdown plus the plot files it refers to.
use super::ReportError;
use super::markdown::{num, table};
use super::plot::{LineChart, Scale, Series, render_svg};
use crate::io::{Column, TableData};
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// Markdown text plus `(file name, contents)` of its plots.
#[derive(Debug, Default, Clone)]
pub struct Section {
    pub markdown: String,
    pub files: Vec<(String, Vec<u8>)>,
}

impl Section {
    /// This section followed by `more`.
    pub fn then(mut self, more: Section) -> Section {
        self.markdown.push_str(&more.markdown);
        self.files.extend(more.files);
        self
    }
}

/// A column of `t` by name and type, or an error naming the table and the missing column.
pub(crate) fn col<'a, T: ?Sized>(
    t: &'a TableData,
    name: &str,
    get: impl Fn(&'a Column) -> Option<&'a T>,
) -> Result<&'a T, ReportError> {
    t.col(name).and_then(get).ok_or_else(|| ReportError::Input {
        table: t.schema.name.to_string(),
        message: format!("missing column `{name}`"),
    })
}

fn f64_col<'a>(t: &'a TableData, name: &str) -> Result<&'a [f64], ReportError> {
    t.col(name).and_then(|c| c.as_f64()).ok_or_else(|| ReportError::Input {
        table: t.schema.name.to_string(),
        message: format!("missing Float64 column `{name}`"),
    })
}

fn u32_col<'a>(t: &'a TableData, name: &str) -> Result<&'a [u32], ReportError> {
    t.col(name).and_then(|c| c.as_u32()).ok_or_else(|| ReportError::Input {
        table: t.schema.name.to_string(),
        message: format!("missing UInt32 column `{name}`"),
    })
}

fn u64_col<'a>(t: &'a TableData, name: &str) -> Result<&'a [u64], ReportError> {
    t.col(name).and_then(|c| c.as_u64()).ok_or_else(|| ReportError::Input {
        table: t.schema.name.to_string(),
        message: format!("missing UInt64 column `{name}`"),
    })
}

/// Outlet/compartment results of a PBM run (`pbm_summary`): final d10/d50/d90, porosity and liquid per
/// compartment, conservation errors, solver statistics, and d50 / porosity against time.
pub fn pbm_summary(stage: &str, t: &TableData) -> Result<Section, ReportError> {
    let time = f64_col(t, "time_s")?;
    let comp = u32_col(t, "compartment")?;
    let d10 = f64_col(t, "d10_envelope_m")?;
    let d50 = f64_col(t, "d50_envelope_m")?;
    let d90 = f64_col(t, "d90_envelope_m")?;
    let por = f64_col(t, "mean_porosity")?;
    let liq = f64_col(t, "mean_liquid_m3")?;
    let moist = f64_col(t, "moisture_percent_ww")?;
    let errs = ["number_error", "solid_error", "liquid_error", "gas_error"]
        .iter()
        .map(|c| f64_col(t, c))
        .collect::<Result<Vec<_>, _>>()?;
    let steps = u64_col(t, "steps")?;
    let rej = u64_col(t, "rejections")?;
    let newton = u64_col(t, "newton_iterations")?;
    let lu = u64_col(t, "lu_factorisations")?;
    let lost = f64_col(t, "lost_solid_m3")?;
    let m0 = f64_col(t, "m0")?;
    let n = t.rows();
    if n == 0 {
        return Err(ReportError::Input {
            table: "pbm_summary".into(),
            message: "has no rows".into(),
        });
    }
    let t_end = time.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let mut s = Section::default();
    let _ = writeln!(s.markdown, "## PBM results (stage `{stage}`)\n");
    let _ = writeln!(s.markdown, "At the final output time t = {} s:\n", num(t_end));
    let mut rows = Vec::new();
    let mut max_err = [0.0f64; 4];
    for k in 0..n {
        for (m, e) in max_err.iter_mut().zip(&errs) {
            if e[k].is_finite() {
                *m = m.max(e[k].abs());
            }
        }
        if time[k] == t_end {
            rows.push(vec![
                comp[k].to_string(),
                num(d10[k] * 1e6),
                num(d50[k] * 1e6),
                num(d90[k] * 1e6),
                num(por[k]),
                num(moist[k]),
                num(liq[k]),
            ]);
        }
    }
    s.markdown.push_str(&table(
        &[
            "compartment",
            "d10 envelope [µm]",
            "d50 envelope [µm]",
            "d90 envelope [µm]",
            "mean porosity",
            "moisture [% w/w]",
            "liquid per granule [m³]",
        ],
        &rows,
    ));
    let last = (0..n).max_by(|&a, &b| time[a].total_cmp(&time[b])).unwrap_or(0);
    let _ = writeln!(
        s.markdown,
        "\nLargest relative conservation errors over all outputs: number {}, solid {}, liquid {}, gas {}. \
         Solid booked outside the grid (births beyond its top, and fragments below its smallest pivot): {} m³. Solver: {} steps, {} rejections, {} Newton iterations, \
         {} LU factorisations.\n",
        num(max_err[0]),
        num(max_err[1]),
        num(max_err[2]),
        num(max_err[3]),
        num(lost[last]),
        steps[last],
        rej[last],
        newton[last],
        lu[last]
    );
    let mut by_comp: BTreeMap<u32, Vec<usize>> = BTreeMap::new();
    for (k, c) in comp.iter().enumerate() {
        by_comp.entry(*c).or_default().push(k);
    }
    // Empty compartments (m0 = 0, e.g. at t = 0 before the feed arrives) have no size or porosity: no point.
    let series = |ys: &[f64], scale: f64| -> Vec<Series> {
        by_comp
            .iter()
            .map(|(c, ks)| Series {
                label: format!("compartment {c}"),
                points: ks
                    .iter()
                    .filter(|&&k| m0[k] > 0.0)
                    .map(|&k| (time[k], ys[k] * scale))
                    .collect(),
            })
            .collect()
    };
    let chart = LineChart {
        title: "d50 against time".into(),
        x_label: "time [s]".into(),
        y_label: "d50 [µm]".into(),
        x_scale: Scale::Linear,
        y_scale: Scale::Log,
        series: series(d50, 1e6),
        markers: false,
        bands: Vec::new(),
        overlay: Vec::new(),
    };
    let file = format!("{stage}_d50.svg");
    s.files.push((file.clone(), render_svg(&chart, 720, 420)?.into_bytes()));
    let _ = writeln!(s.markdown, "![d50 against time]({file})\n");
    if let Some((outlet, ks)) = by_comp.iter().next_back() {
        let pts = |ys: &[f64]| {
            ks.iter()
                .filter(|&&k| m0[k] > 0.0)
                .map(|&k| (time[k], ys[k] * 1e6))
                .collect()
        };
        let chart = LineChart {
            title: format!("outlet (compartment {outlet}) d10 / d50 / d90 against time"),
            x_label: "time [s]".into(),
            y_label: "envelope diameter [µm]".into(),
            x_scale: Scale::Linear,
            y_scale: Scale::Log,
            series: [("d10", d10), ("d50", d50), ("d90", d90)]
                .into_iter()
                .map(|(l, ys)| Series {
                    label: l.into(),
                    points: pts(ys),
                })
                .collect(),
            markers: false,
            bands: Vec::new(),
            overlay: Vec::new(),
        };
        let file = format!("{stage}_outlet_d_values.svg");
        s.files.push((file.clone(), render_svg(&chart, 720, 420)?.into_bytes()));
        let _ = writeln!(s.markdown, "![outlet d10, d50, d90 against time]({file})\n");
    }
    let chart = LineChart {
        title: "mean porosity against time".into(),
        x_label: "time [s]".into(),
        y_label: "mean porosity [-]".into(),
        x_scale: Scale::Linear,
        y_scale: Scale::Linear,
        series: series(por, 1.0),
        markers: false,
        bands: Vec::new(),
        overlay: Vec::new(),
    };
    let file = format!("{stage}_porosity.svg");
    s.files.push((file.clone(), render_svg(&chart, 720, 420)?.into_bytes()));
    let _ = writeln!(s.markdown, "![mean porosity against time]({file})\n");
    Ok(s)
}

/// A generic table section: every row of `t` (up to `max_rows`) as Markdown.
pub fn generic_table(title: &str, t: &TableData, max_rows: usize) -> Section {
    let header: Vec<&str> = t.schema.columns.iter().map(|c| c.name).collect();
    let rows: Vec<Vec<String>> = (0..t.rows().min(max_rows))
        .map(|r| {
            t.columns
                .iter()
                .map(|c| match c {
                    crate::io::Column::F64(v) => num(v[r]),
                    crate::io::Column::I64(v) => v[r].to_string(),
                    crate::io::Column::U32(v) => v[r].to_string(),
                    crate::io::Column::U64(v) => v[r].to_string(),
                    crate::io::Column::Bool(v) => if v[r] { "yes" } else { "no" }.to_string(),
                    crate::io::Column::Str(v) => v[r].clone(),
                })
                .collect()
        })
        .collect();
    let mut s = Section::default();
    let _ = writeln!(s.markdown, "## {title}\n");
    s.markdown.push_str(&table(&header, &rows));
    if t.rows() > max_rows {
        let _ = writeln!(
            s.markdown,
            "\n({} more rows in the `{}` table)",
            t.rows() - max_rows,
            t.schema.name
        );
    }
    s.markdown.push('\n');
    s
}
