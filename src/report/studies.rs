//! Report sections of the issue-9 studies: error against run time (`error_vs_runtime`: Pareto plots, the table,
//! the speed-up of the table-based runs over the coupled reference) and the stiff and extreme cases
//! (`stiff_cases`: implicit BDF against explicit RK23 per case, steps plot, measured step ratio).
use super::ReportError;
use super::markdown::{num, table};
use super::plot::{LineChart, Scale, Series, render_svg};
use super::sections::{Section, col};
use crate::io::{Column, TableData};
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// Geometric mean of positive finite values (NaN when none).
fn geo_mean(xs: &[f64]) -> f64 {
    let v: Vec<f64> = xs.iter().copied().filter(|x| x.is_finite() && *x > 0.0).collect();
    if v.is_empty() {
        return f64::NAN;
    }
    (v.iter().map(|x| x.ln()).sum::<f64>() / v.len() as f64).exp()
}

/// Standard error of each seed-mean coupled reference on one relative error column `e` (a run's deviation from
/// the seed mean): `√(Σ e² / (n (n − 1)))` over the reference row and the `reference_seed` rows after it. Returns
/// `(reference row, runs, standard error)` for every reference with at least one seed row.
pub(crate) fn seed_mean_standard_errors(factor: &[String], e: &[f64]) -> Vec<(usize, usize, f64)> {
    let mut out = Vec::new();
    for r in (0..factor.len()).filter(|&r| factor[r] == "reference") {
        let n = 1 + factor[r + 1..].iter().take_while(|f| *f == "reference_seed").count();
        if n > 1 {
            let ss: f64 = e[r..r + n].iter().map(|x| x * x).sum();
            out.push((r, n, (ss / (n * (n - 1)) as f64).sqrt()));
        }
    }
    out
}

/// The `error_vs_runtime` section: Pareto plot of the largest size error against total wall time per factor, the
/// exact-solution errors against run time, the table of runs and the speed-up sentence.
pub fn error_vs_runtime(stage: &str, t: &TableData) -> Result<Section, ReportError> {
    let run = col(t, "run", Column::as_str)?;
    let reference = col(t, "reference", Column::as_str)?;
    let factor = col(t, "factor", Column::as_str)?;
    let status = col(t, "status", Column::as_str)?;
    let f = |n: &str| col(t, n, Column::as_f64);
    let (pbm, refresh, total, speedup) = (
        f("pbm_wall_s")?,
        f("refresh_wall_s")?,
        f("total_wall_s")?,
        f("speedup")?,
    );
    let (table_wall, rtol) = (f("table_wall_s")?, f("rtol")?);
    let errs = [
        f("d10_rel_error")?,
        f("d50_rel_error")?,
        f("d90_rel_error")?,
        f("psd_l1")?,
        f("porosity_abs_error")?,
    ];
    let (m2, dens, ratio) = (
        f("exact_m2_rel_error")?,
        f("exact_density_error")?,
        f("pbm_grid_ratio")?,
    );
    let refreshes = col(t, "refreshes", Column::as_u32)?;
    let steps = col(t, "pbm_steps", Column::as_u64)?;
    let coupled: Vec<usize> = (0..t.rows()).filter(|&k| reference[k] == "coupled").collect();
    let exact: Vec<usize> = (0..t.rows()).filter(|&k| reference[k] == "exact").collect();
    let max_err = |k: usize| errs[..4].iter().map(|e| e[k]).fold(f64::NAN, f64::max);
    let mut s = Section::default();
    let _ = writeln!(s.markdown, "## Error against run time (stage `{stage}`)\n");
    let r0 = coupled.iter().copied().find(|&k| factor[k] == "reference");
    let ref_total = r0.map_or(f64::NAN, |r| total[r]);
    if let Some(r) = r0 {
        let _ = writeln!(
            s.markdown,
            "The coupled reference (a DEM refresh at every check) took {} s in total: {} s for the first DEM \
             and kernel table, {} s of PBM integration and {} s in {} DEM refreshes (their DEM and aggregation \
             wall times as recorded in the store).\n",
            num(total[r]),
            num(table_wall[r]),
            num(pbm[r]),
            num(refresh[r]),
            refreshes[r]
        );
    }
    let mut lines = Vec::new();
    for &k in coupled.iter().filter(|&&k| factor[k] == "mode") {
        let phase = r0.map_or(f64::NAN, |r| (pbm[r] + refresh[r]) / (pbm[k] + refresh[k]));
        lines.push(format!(
            "- **{}**: speed-up {} over the coupled reference in total ({} s against {} s; {} for the PBM \
             and refreshes alone, without the shared first DEM and table), at a d50 error of {}, d90 error {}, \
             PSD L1 {} and porosity error {}{}.",
            run[k],
            num(speedup[k]),
            num(total[k]),
            num(ref_total),
            num(phase),
            num(errs[1][k]),
            num(errs[2][k]),
            num(errs[3][k]),
            num(errs[4][k]),
            if status[k] == "ok" {
                String::new()
            } else {
                format!(" (status: {})", status[k])
            }
        ));
    }
    if !lines.is_empty() {
        let _ = writeln!(
            s.markdown,
            "Speed-up of the table-based runs:\n\n{}\n",
            lines.join("\n")
        );
    }
    // With reference seeds each reference is the seed mean of its coupled runs, and the single runs are shown
    // against it too (their spread is the yardstick's own noise).
    let seeded = factor.iter().any(|f| f == "reference_seed");
    let varied: Vec<usize> = coupled
        .iter()
        .copied()
        .filter(|&k| match factor[k].as_str() {
            "variation" | "library" | "library_refresh" | "replica" | "reference_seed" => true,
            "reference" => factor.get(k + 1).is_some_and(|f| f == "reference_seed"),
            _ => false,
        })
        .collect();
    if !varied.is_empty() {
        let mut lines = Vec::new();
        // (within, runs) of the pooled-library runs, of the library-refresh runs and of the single coupled runs.
        let mut met = (0, 0);
        let mut met_env = (0, 0);
        let mut met_single = (0, 0);
        for &k in &varied {
            // Each variation's rows follow its own reference row.
            let Some(r) = (0..=k).rev().find(|&j| factor[j] == "reference") else {
                continue;
            };
            let within = errs[1][k].abs() <= 0.03 && errs[2][k].abs() <= 0.05 && errs[3][k] <= 0.1;
            let tally = match factor[k].as_str() {
                "library" => Some(&mut met),
                "library_refresh" => Some(&mut met_env),
                "reference" | "reference_seed" => Some(&mut met_single),
                _ => None,
            };
            if let Some(m) = tally {
                m.1 += 1;
                m.0 += usize::from(within);
            }
            lines.push(format!(
                "- **{}**: d50 error {}, d90 error {}, PSD L1 {}, porosity error {}; {} s against the reference's {} \
                 s ({} refreshes), speed-up {}{}{}.",
                run[k],
                num(errs[1][k]),
                num(errs[2][k]),
                num(errs[3][k]),
                num(errs[4][k]),
                num(total[k]),
                num(speedup[k] * total[k]),
                refreshes[r],
                num(speedup[k]),
                if within {
                    "; within 3 % d50, 5 % d90, L1 0.1"
                } else {
                    ""
                },
                if status[k] == "ok" {
                    String::new()
                } else {
                    format!(" (status: {})", status[k])
                }
            ));
        }
        let yardstick = if seeded {
            format!(
                "each against the seed mean of its own coupled reference runs (the mean normalised outlet \
                 distribution of its runs at the primary and the further refresh-DEM seeds; its wall time is one \
                 run's, the mean over the seeds). The single coupled runs are within 3 % on d50, 5 % on d90 and PSD \
                 L1 ≤ 0.1 of their seed mean in {} of {} cases",
                met_single.0, met_single.1
            )
        } else {
            "each against its own coupled reference".to_string()
        };
        let _ = writeln!(
            s.markdown,
            "Process variations, {yardstick} (table-only runs carry no DEM; a library \
             run's table is built once beforehand and not charged to it). Within 3 % on d50, 5 % on d90 and PSD L1 \
             ≤ 0.1: {} of {} table-only runs on the pooled library, {} of {} runs with library refreshes (a table \
             built from the library for the sampled population at every check, no DEM).\n\n{}\n",
            met.0,
            met.1,
            met_env.0,
            met_env.1,
            lines.join("\n")
        );
        if seeded {
            let _ = writeln!(s.markdown, "{}", seed_mean_uncertainty(run, factor, &errs));
        }
    }
    let mut by_factor: BTreeMap<&str, Vec<(f64, f64)>> = BTreeMap::new();
    for &k in &coupled {
        if factor[k] != "reference" && status[k] == "ok" {
            by_factor
                .entry(factor[k].as_str())
                .or_default()
                .push((total[k], max_err(k)));
        }
    }
    let chart = LineChart {
        title: "error against wall time (outlet, final time)".into(),
        x_label: "total wall time [s]".into(),
        y_label: "max(d10, d50, d90 rel. error, PSD L1) [-]".into(),
        x_scale: Scale::Log,
        y_scale: Scale::Log,
        series: by_factor
            .into_iter()
            .map(|(label, points)| Series {
                label: label.to_string(),
                points: points.into_iter().map(|(x, y)| (x, y.max(1e-6))).collect(),
            })
            .collect(),
        markers: true,
        bands: Vec::new(),
        overlay: Vec::new(),
    };
    let file = format!("{stage}_pareto.svg");
    s.files.push((file.clone(), render_svg(&chart, 760, 460)?.into_bytes()));
    let _ = writeln!(
        s.markdown,
        "![error against wall time]({file})\n\nEach point is one run; the y value is the largest of its relative \
         d10/d50/d90 errors and its PSD L1 distance against the coupled reference (floored at 1e-6 for the log \
         axis). The coupled reference itself is at {} s.\n",
        num(ref_total)
    );
    let rows: Vec<Vec<String>> = coupled
        .iter()
        .map(|&k| {
            let mut r = vec![
                run[k].clone(),
                num(rtol[k]),
                refreshes[k].to_string(),
                steps[k].to_string(),
            ];
            r.extend([table_wall[k], pbm[k], refresh[k], total[k], speedup[k]].map(num));
            r.extend(errs.iter().map(|e| num(e[k])));
            r.push(status[k].clone());
            r
        })
        .collect();
    s.markdown.push_str(&table(
        &[
            "run",
            "rtol",
            "refreshes",
            "PBM steps",
            "table [s]",
            "PBM [s]",
            "refreshes [s]",
            "total [s]",
            "speed-up",
            "d10 err",
            "d50 err",
            "d90 err",
            "PSD L1",
            "porosity err",
            "status",
        ],
        &rows,
    ));
    s.markdown.push('\n');
    if !exact.is_empty() {
        let mut by_case: BTreeMap<&str, Vec<(f64, f64)>> = BTreeMap::new();
        for &k in &exact {
            if dens[k].is_finite() {
                by_case.entry(factor[k].as_str()).or_default().push((pbm[k], dens[k]));
            }
        }
        let chart = LineChart {
            title: "error against an exact solution vs run time".into(),
            x_label: "PBM wall time [s]".into(),
            y_label: "number-density error (§7.6) [-]".into(),
            x_scale: Scale::Log,
            y_scale: Scale::Log,
            series: by_case
                .into_iter()
                .map(|(label, points)| Series {
                    label: label.to_string(),
                    points,
                })
                .collect(),
            markers: true,
            bands: Vec::new(),
            overlay: Vec::new(),
        };
        let file = format!("{stage}_exact.svg");
        s.files.push((file.clone(), render_svg(&chart, 760, 460)?.into_bytes()));
        let _ = writeln!(
            s.markdown,
            "### Against exact solutions\n\n![exact-solution error against run time]({file})\n"
        );
        let rows: Vec<Vec<String>> = exact
            .iter()
            .map(|&k| {
                vec![
                    run[k].clone(),
                    num(ratio[k]),
                    steps[k].to_string(),
                    num(pbm[k]),
                    num(m2[k]),
                    num(dens[k]),
                    status[k].clone(),
                ]
            })
            .collect();
        s.markdown.push_str(&table(
            &[
                "case",
                "grid ratio",
                "steps",
                "wall [s]",
                "M2 rel. error",
                "density error",
                "status",
            ],
            &rows,
        ));
        s.markdown.push('\n');
    }
    Ok(s)
}

/// The `stiff_cases` section: BDF and RK23 side by side per case, steps plot and the measured step ratio.
pub fn stiff_cases(stage: &str, t: &TableData) -> Result<Section, ReportError> {
    let case = col(t, "case", Column::as_str)?;
    let method = col(t, "method", Column::as_str)?;
    let finite = col(t, "finite", Column::as_bool)?;
    let nonneg = col(t, "non_negative", Column::as_bool)?;
    let completed = col(t, "completed", Column::as_bool)?;
    let errs = ["number_error", "solid_error", "liquid_error", "gas_error"]
        .iter()
        .map(|n| col(t, n, Column::as_f64))
        .collect::<Result<Vec<_>, _>>()?;
    let steps = col(t, "steps", Column::as_u64)?;
    let rej = col(t, "rejections", Column::as_u64)?;
    let time = col(t, "run_time_s", Column::as_f64)?;
    let mut names: Vec<&str> = Vec::new();
    for c in case {
        if !names.contains(&c.as_str()) {
            names.push(c);
        }
    }
    let find = |c: &str, m: &str| (0..t.rows()).find(|&k| case[k] == c && method[k] == m);
    let yn = |b: bool| if b { "yes" } else { "no" }.to_string();
    let max_err = |k: usize| errs.iter().map(|e| e[k].abs()).fold(f64::NAN, f64::max);
    let cell = |k: Option<usize>| -> Vec<String> {
        match k {
            Some(k) => vec![
                format!("{}/{}/{}", yn(completed[k]), yn(finite[k]), yn(nonneg[k])),
                num(max_err(k)),
                steps[k].to_string(),
                rej[k].to_string(),
                num(time[k]),
            ],
            None => vec!["–".into(); 5],
        }
    };
    let mut rows = Vec::new();
    let (mut ratios, mut failed) = (Vec::new(), Vec::new());
    let (mut implicit_pts, mut explicit_pts) = (Vec::new(), Vec::new());
    for (i, c) in names.iter().enumerate() {
        let (b, e) = (find(c, "bdf"), find(c, "explicit_rk23"));
        let mut r = vec![format!("{} {c}", i + 1)];
        r.extend(cell(b));
        r.extend(cell(e));
        rows.push(r);
        let x = (i + 1) as f64;
        if let Some(b) = b {
            implicit_pts.push((x, steps[b] as f64));
        }
        if let Some(e) = e {
            explicit_pts.push((x, steps[e] as f64));
        }
        if let (Some(b), Some(e)) = (b, e) {
            if completed[e] && completed[b] {
                ratios.push((c.to_string(), steps[e] as f64 / steps[b] as f64));
            } else if !completed[e] && completed[b] {
                failed.push(format!(
                    "`{c}` (RK23 stopped after {} steps and {} s, BDF completed in {} steps and {} s: step ratio \
                     above {})",
                    steps[e],
                    num(time[e]),
                    steps[b],
                    num(time[b]),
                    num(steps[e] as f64 / steps[b].max(1) as f64)
                ));
            }
        }
    }
    let mut s = Section::default();
    let _ = writeln!(s.markdown, "## Stiff and extreme cases (stage `{stage}`)\n");
    let _ = writeln!(
        s.markdown,
        "Per case: completed/finite/non-negative, the largest relative conservation error (number, solid, liquid, \
         gas) over the outputs, accepted steps, rejected steps and wall time, for the implicit variable-order BDF 1–5 and the \
         explicit RK23 at the same tolerance.\n"
    );
    let h = ["case", "BDF ok", "BDF cons. err", "BDF steps", "BDF rej.", "BDF [s]"];
    let he = ["RK23 ok", "RK23 cons. err", "RK23 steps", "RK23 rej.", "RK23 [s]"];
    let header: Vec<&str> = h.iter().chain(he.iter()).copied().collect();
    s.markdown.push_str(&table(&header, &rows));
    s.markdown.push('\n');
    let chart = LineChart {
        title: "accepted steps per case".into(),
        x_label: "case (numbered as in the table)".into(),
        y_label: "steps".into(),
        x_scale: Scale::Linear,
        y_scale: Scale::Log,
        series: vec![
            Series {
                label: "implicit BDF".into(),
                points: implicit_pts,
            },
            Series {
                label: "explicit RK23".into(),
                points: explicit_pts,
            },
        ],
        markers: true,
        bands: Vec::new(),
        overlay: Vec::new(),
    };
    let file = format!("{stage}_steps.svg");
    s.files.push((file.clone(), render_svg(&chart, 760, 420)?.into_bytes()));
    let _ = writeln!(s.markdown, "![steps per case]({file})\n");
    let rs: Vec<f64> = ratios.iter().map(|r| r.1).collect();
    if !rs.is_empty() {
        let (lo, hi) = rs
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(*x), b.max(*x)));
        let _ = writeln!(
            s.markdown,
            "Measured step ratio (explicit RK23 / implicit BDF) on the {} cases both complete: {} to {} \
             (geometric mean {}).",
            rs.len(),
            num(lo),
            num(hi),
            num(geo_mean(&rs))
        );
    }
    if !failed.is_empty() {
        let _ = writeln!(
            s.markdown,
            "The explicit method does not survive {} case(s): {}.",
            failed.len(),
            failed.join("; ")
        );
    }
    s.markdown.push('\n');
    Ok(s)
}

/// The `sensitivities` section: a tornado chart of the outlet d50 change at each factor's low and high level
/// against the base run, then the table.
pub fn sensitivities(stage: &str, t: &TableData, max_rows: usize) -> Result<Section, ReportError> {
    use super::plot::{TornadoBar, render_tornado_svg};
    let factor = col(t, "factor", Column::as_str)?;
    let hyp = col(t, "hypothesis", Column::as_str)?;
    let (lo_l, hi_l) = (col(t, "low", Column::as_f64)?, col(t, "high", Column::as_f64)?);
    let (lo, base, hi) = (
        col(t, "d50_low_m", Column::as_f64)?,
        col(t, "d50_base_m", Column::as_f64)?,
        col(t, "d50_high_m", Column::as_f64)?,
    );
    let bars: Vec<TornadoBar> = (0..t.rows())
        .map(|k| TornadoBar {
            label: format!(
                "{} {} → {}{}",
                factor[k],
                num(lo_l[k]),
                num(hi_l[k]),
                if hyp[k] == "none" {
                    String::new()
                } else {
                    format!(" ({})", hyp[k])
                }
            ),
            low: 100.0 * (lo[k] / base[k] - 1.0),
            high: 100.0 * (hi[k] / base[k] - 1.0),
        })
        .collect();
    let mut s = super::sections::generic_table(&format!("`sensitivities` from stage `{stage}`"), t, max_rows);
    let file = format!("{stage}_tornado.svg");
    s.files.push((
        file.clone(),
        render_tornado_svg(
            "outlet d50 change against the base run",
            "Δd50 / d50 base [%]",
            &bars,
            640,
        )?
        .into_bytes(),
    ));
    let _ = writeln!(
        s.markdown,
        "![tornado chart of the outlet d50]({file})\n\nEach factor's bars run from 0 to the outlet envelope d50 \
         change at its low and at its high level, relative to the base run; largest range on top; a failed level \
         has no bar.\n"
    );
    Ok(s)
}

/// The paragraph on the seed means' own uncertainty: per reference its standard error on d50 and d90
/// ([`seed_mean_standard_errors`]) and the library-refresh run's errors in units of it.
fn seed_mean_uncertainty(run: &[String], factor: &[String], errs: &[&[f64]; 5]) -> String {
    let se50 = seed_mean_standard_errors(factor, errs[1]);
    let se90 = seed_mean_standard_errors(factor, errs[2]);
    let mut lines = Vec::new();
    for (&(r, n, a), &(_, _, b)) in se50.iter().zip(&se90) {
        let next = (r + 1..factor.len())
            .find(|&j| factor[j] == "reference")
            .unwrap_or(factor.len());
        let lib = (r + 1..next)
            .find(|&j| factor[j] == "library_refresh")
            .map_or(String::new(), |j| {
                format!(
                    "; library refresh {} % on d50 ({} standard errors), {} % on d90 ({})",
                    num(100.0 * errs[1][j]),
                    num(errs[1][j] / a),
                    num(100.0 * errs[2][j]),
                    num(errs[2][j] / b)
                )
            });
        lines.push(format!(
            "- **{}**: standard error of the seed mean {} % on d50, {} % on d90 over {n} runs{lib}.",
            run[r],
            num(100.0 * a),
            num(100.0 * b)
        ));
    }
    format!(
        "Uncertainty of each seed-mean reference, from its runs' deviations from the mean (√(Σ e² / (n (n − 1)))): \
         a run's error well inside it cannot be told from the reference's own noise.\n\n{}\n",
        lines.join("\n")
    )
}

#[cfg(test)]
#[path = "tests_studies.rs"]
mod tests;
