//! The calibration section: fitted constants with standard errors (and the known truth of synthetic data), the
//! correlation matrix, measured against predicted Q3 per operating point, and the outlet d10/d50/d90 with their
//! 90 % bands split into the fit's and the DEM statistics' shares, fitted and held-out points apart.
use super::ReportError;
use super::markdown::{num, table};
use super::plot::{LineChart, Scale, Series, render_svg};
use super::sections::{Section, col};
use crate::io::{Column, TableData};
use std::fmt::Write as _;

/// The tables of one calibrate stage.
pub struct CalibrationTables<'a> {
    pub calibration: &'a TableData,
    pub fit: &'a TableData,
    pub points: &'a TableData,
    pub correlation: &'a TableData,
    pub stats: &'a serde_json::Value,
}

pub fn section(stage: &str, t: &CalibrationTables) -> Result<Section, ReportError> {
    let mut s = Section {
        markdown: String::new(),
        files: Vec::new(),
    };
    let c = t.calibration;
    let name = col(c, "parameter", Column::as_str)?;
    let f = |n: &str| col(c, n, Column::as_f64);
    let (est, se, lo, hi, init, lb, ub, truth, err) = (
        f("estimate")?,
        f("std_error")?,
        f("lower_90")?,
        f("upper_90")?,
        f("initial")?,
        f("lower_bound")?,
        f("upper_bound")?,
        f("truth")?,
        f("error_in_std_errors")?,
    );
    let se_dem = f("std_error_dem")?;
    let at_bound = col(c, "at_bound", Column::as_bool)?;
    let identifiable = col(c, "identifiable", Column::as_bool)?;
    let stat = |k: &str| t.stats.get(k).and_then(serde_json::Value::as_f64).unwrap_or(f64::NAN);
    let _ = writeln!(s.markdown, "## Calibration (stage `{stage}`)\n");
    let _ = writeln!(
        s.markdown,
        "Weighted least squares on the measurements of the fitted operating points: Nelder–Mead, then a \
         Levenberg–Marquardt polish; standard errors from the Jacobian at the optimum scaled by the reduced χ². \
         χ² fell from {} at the initial values to {} over {} residuals (reduced χ² {}); {} Nelder–Mead \
         iterations, {} PBM runs for the fit ({} in all, bands included), {} s fit wall time, {} s in all. No \
         DEM ran: the PBM reads the kernel tables.\n",
        num(stat("chi2_initial")),
        num(stat("chi2")),
        stat("n_residuals"),
        num(stat("reduced_chi2")),
        stat("nelder_mead_iterations"),
        stat("pbm_runs_fit"),
        stat("pbm_runs_total"),
        num(stat("fit_wall_s")),
        num(stat("wall_s")),
    );
    let has_truth = truth.iter().any(|x| x.is_finite());
    let rows: Vec<Vec<String>> = (0..c.rows())
        .map(|k| {
            let mut r = vec![
                format!("`{}`", name[k]),
                num(est[k]),
                num(se[k]),
                num(se_dem[k]),
                format!("{} – {}", num(lo[k]), num(hi[k])),
                num(init[k]),
                format!("{} – {}", num(lb[k]), num(ub[k])),
            ];
            if has_truth {
                r.push(num(truth[k]));
                r.push(format!("{:.2}", err[k]));
            }
            let mut note = Vec::new();
            if at_bound[k] {
                note.push("at bound");
            }
            if !identifiable[k] {
                note.push("not identifiable from these data");
            }
            r.push(note.join("; "));
            r
        })
        .collect();
    let mut header = vec![
        "parameter",
        "estimate",
        "std error (fit)",
        "spread from DEM statistics",
        "90 % interval (fit)",
        "initial",
        "bounds",
    ];
    if has_truth {
        header.extend(["truth", "(est − truth)/SE"]);
    }
    header.push("note");
    s.markdown.push_str(&table(&header, &rows));
    if has_truth {
        let judged: Vec<usize> = (0..c.rows()).filter(|&k| err[k].is_finite()).collect();
        let within = judged.iter().filter(|&&k| err[k].abs() <= 2.0).count();
        let _ = writeln!(
            s.markdown,
            "\nSynthetic truth: {within} of {} identifiable estimates lie within 2 standard errors of the known \
             value (error in the fit coordinate, ln θ on log parameters).",
            judged.len()
        );
    }
    // Correlations.
    let (a, b) = (
        col(t.correlation, "parameter_a", Column::as_str)?,
        col(t.correlation, "parameter_b", Column::as_str)?,
    );
    let rho = col(t.correlation, "correlation", Column::as_f64)?;
    let n = name.len();
    if n > 1 && rho.len() == n * n {
        let _ = writeln!(s.markdown, "\nParameter correlations:\n");
        let rows: Vec<Vec<String>> = (0..n)
            .map(|i| {
                let mut r = vec![format!("`{}`", a[i * n])];
                r.extend((0..n).map(|j| format!("{:.3}", rho[i * n + j])));
                r
            })
            .collect();
        let hdr: Vec<String> = std::iter::once(String::new())
            .chain((0..n).map(|j| format!("`{}`", b[j])))
            .collect();
        let hdr: Vec<&str> = hdr.iter().map(String::as_str).collect();
        s.markdown.push_str(&table(&hdr, &rows));
    }
    overlay_plot(stage, t.fit, &mut s)?;
    points(stage, t.points, &mut s)?;
    Ok(s)
}

/// Measured (markers) against predicted (lines) cumulative Q3 per operating point.
fn overlay_plot(stage: &str, fit: &TableData, s: &mut Section) -> Result<(), ReportError> {
    let op = col(fit, "operating_point", Column::as_str)?;
    let role = col(fit, "role", Column::as_str)?;
    let q = col(fit, "quantity", Column::as_str)?;
    let pos = col(fit, "position", Column::as_str)?;
    let d = col(fit, "diameter_upper_m", Column::as_f64)?;
    let (mq, pq) = (
        col(fit, "measured_q3", Column::as_f64)?,
        col(fit, "predicted_q3", Column::as_f64)?,
    );
    let mut ops: Vec<(String, String)> = Vec::new();
    for k in 0..fit.rows() {
        if q[k] == "mass_fraction" && pos[k] == "outlet" && !ops.iter().any(|(o, _)| *o == op[k]) {
            ops.push((op[k].clone(), role[k].clone()));
        }
    }
    if ops.is_empty() {
        return Ok(());
    }
    let series_of = |vals: &[f64], o: &str| -> Vec<(f64, f64)> {
        let mut v: Vec<(f64, f64)> = (0..fit.rows())
            .filter(|&k| op[k] == o && q[k] == "mass_fraction" && pos[k] == "outlet" && vals[k] < 0.9999)
            .map(|k| (d[k] * 1e6, vals[k]))
            .collect();
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
        v
    };
    let label = |o: &str, r: &str| {
        if r == "holdout" {
            format!("{o} (held out)")
        } else {
            o.to_string()
        }
    };
    let chart = LineChart {
        title: "outlet Q3: measured (circles) and calibrated PBM (lines)".into(),
        x_label: "sieve aperture [µm]".into(),
        y_label: "cumulative mass fraction Q3 [-]".into(),
        x_scale: Scale::Log,
        y_scale: Scale::Linear,
        series: ops
            .iter()
            .map(|(o, r)| Series {
                label: format!("{} model", label(o, r)),
                points: series_of(pq, o),
            })
            .collect(),
        markers: false,
        bands: Vec::new(),
        overlay: ops
            .iter()
            .map(|(o, r)| Series {
                label: format!("{} measured", label(o, r)),
                points: series_of(mq, o),
            })
            .collect(),
    };
    let file = format!("{stage}_q3_overlay.svg");
    s.files.push((file.clone(), render_svg(&chart, 760, 460)?.into_bytes()));
    let _ = writeln!(
        s.markdown,
        "\n![measured and predicted Q3]({file})\n\nCumulative mass fraction below each sieve at the outlet; \
         circles are the measurements, lines the PBM at the estimate (held-out points were not fitted).\n"
    );
    Ok(())
}

/// Outlet d10/d50/d90 and porosity per operating point with bands, and the band plot.
fn points(stage: &str, t: &TableData, s: &mut Section) -> Result<(), ReportError> {
    let op = col(t, "operating_point", Column::as_str)?;
    let role = col(t, "role", Column::as_str)?;
    let q = col(t, "quantity", Column::as_str)?;
    let f = |n: &str| col(t, n, Column::as_f64);
    let (meas, pred, err, fs, ts, lo, hi, share) = (
        f("measured")?,
        f("predicted")?,
        f("error")?,
        f("fit_std")?,
        f("table_std")?,
        f("lower_90")?,
        f("upper_90")?,
        f("fit_variance_share")?,
    );
    let _ = writeln!(
        s.markdown,
        "Outlet summaries per operating point. Diameters are envelope diameters of the mass distribution; \
         measured d-values are read off the measured sieve curve (log-linear) where not measured directly. The \
         error is predicted/measured − 1 (porosity: predicted − measured). σ_fit is the delta-method spread from \
         the parameter covariance, σ_DEM the spread over kernel-table resamples (collision counts redrawn from \
         their Poisson posterior, the constants refitted to first order on each), both in ln d for diameters; \
         the 90 % band combines them.\n"
    );
    let rows: Vec<Vec<String>> = (0..t.rows())
        .map(|k| {
            vec![
                op[k].clone(),
                role[k].clone(),
                q[k].clone(),
                num(meas[k]),
                num(pred[k]),
                format!("{:+.3}", err[k]),
                num(fs[k]),
                num(ts[k]),
                format!("{} – {}", num(lo[k]), num(hi[k])),
                format!("{:.2}", share[k]),
            ]
        })
        .collect();
    s.markdown.push_str(&table(
        &[
            "operating point",
            "role",
            "quantity",
            "measured",
            "predicted",
            "error",
            "σ_fit",
            "σ_DEM",
            "90 % band",
            "fit share of variance",
        ],
        &rows,
    ));
    for role_want in ["fit", "holdout"] {
        let ks: Vec<usize> = (0..t.rows())
            .filter(|&k| role[k] == role_want && q[k] != "porosity")
            .collect();
        if ks.is_empty() {
            continue;
        }
        let worst = ks.iter().map(|&k| err[k].abs()).fold(0.0, f64::max);
        let _ = writeln!(
            s.markdown,
            "\n{} points: largest |d-value error| {:.1} %.",
            if role_want == "fit" { "Fitted" } else { "Held-out" },
            100.0 * worst,
        );
    }
    let _ = writeln!(
        s.markdown,
        "\nThe bands are confidence bands of the model's prediction (parameter and DEM-statistics uncertainty); \
         the measurements' own noise is not part of them, so measured values scatter around the band by that \
         noise, and a held-out point's error is that noise plus the prediction error."
    );
    // Band plot: d10/d50/d90 against operating point index.
    let mut names: Vec<String> = Vec::new();
    for o in op {
        if !names.contains(o) {
            names.push(o.clone());
        }
    }
    let x_of = |o: &str| names.iter().position(|n| n == o).unwrap_or(0) as f64 + 1.0;
    // Model lines take colours 0–2; each band outline (low across the points, back along high) is series 8 + q,
    // which `render_svg` draws dashed in the colour of series q; measurements are overlay q (same colour).
    let mut series: Vec<Series> = (0..11)
        .map(|_| Series {
            label: String::new(),
            points: Vec::new(),
        })
        .collect();
    let mut overlay = Vec::new();
    for (qi, qn) in ["d10_envelope_m", "d50_envelope_m", "d90_envelope_m"]
        .into_iter()
        .enumerate()
    {
        let ks: Vec<usize> = (0..t.rows()).filter(|&k| q[k] == qn).collect();
        let pts = |v: &[f64]| ks.iter().map(|&k| (x_of(&op[k]), v[k] * 1e6)).collect::<Vec<_>>();
        let short = qn.split('_').next().unwrap_or(qn);
        series[qi] = Series {
            label: format!("{short} model"),
            points: pts(pred),
        };
        let mut band = pts(lo);
        band.extend(pts(hi).into_iter().rev());
        if let Some(&first) = band.first() {
            band.push(first);
        }
        series[8 + qi] = Series {
            label: format!("{short} 90 % band"),
            points: band,
        };
        overlay.push(Series {
            label: format!("{short} measured"),
            points: pts(meas),
        });
    }
    let chart = LineChart {
        title: "outlet d10 / d50 / d90 with 90 % bands".into(),
        x_label: format!(
            "operating point ({})",
            names
                .iter()
                .enumerate()
                .map(|(i, n)| format!("{} = {n}", i + 1))
                .collect::<Vec<_>>()
                .join(", ")
        ),
        y_label: "envelope diameter [µm]".into(),
        x_scale: Scale::Linear,
        y_scale: Scale::Log,
        bands: Vec::new(),
        series,
        markers: false,
        overlay,
    };
    let file = format!("{stage}_bands.svg");
    s.files.push((file.clone(), render_svg(&chart, 760, 460)?.into_bytes()));
    let _ = writeln!(s.markdown, "\n![d-values with bands]({file})\n");
    Ok(())
}
