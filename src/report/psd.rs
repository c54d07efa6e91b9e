//! The `pbm_psd` section: mass-based size distributions a process engineer reads — q3 along the screw at the
//! final time and the outlet Q3 over time, on the envelope (granule) diameter a sieve sees.
use super::ReportError;
use super::plot::{LineChart, Scale, Series, render_svg};
use super::sections::{Section, col};
use crate::io::{Column, TableData};
use std::fmt::Write as _;

pub fn section(stage: &str, t: &TableData) -> Result<Section, ReportError> {
    let mut s = Section {
        markdown: String::new(),
        files: Vec::new(),
    };
    let time = col(t, "time_s", Column::as_f64)?;
    let comp = col(t, "compartment", Column::as_u32)?;
    let (lo, hi) = (
        col(t, "diameter_lower_m", Column::as_f64)?,
        col(t, "diameter_upper_m", Column::as_f64)?,
    );
    let (q3, cum) = (
        col(t, "q3_per_ln_d_envelope", Column::as_f64)?,
        col(t, "cumulative_envelope", Column::as_f64)?,
    );
    let frac = col(t, "mass_fraction_envelope", Column::as_f64)?;
    if t.rows() == 0 {
        return Ok(s);
    }
    let t_end = time.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let n_comp = comp.iter().copied().max().unwrap_or(1);
    // Bin centres (geometric; bin 0 at its upper edge / √ratio).
    let centre = |k: usize| {
        if lo[k] > 0.0 {
            (lo[k] * hi[k]).sqrt() * 1e6
        } else {
            hi[k] * 1e6 / (hi[k + 1] / hi[k]).sqrt()
        }
    };
    let mut series = Vec::new();
    for c in 1..=n_comp {
        let ks: Vec<usize> = (0..t.rows()).filter(|&k| time[k] == t_end && comp[k] == c).collect();
        if ks.iter().all(|&k| frac[k] == 0.0) {
            continue;
        }
        series.push(Series {
            label: format!("compartment {c}"),
            points: ks.iter().map(|&k| (centre(k), q3[k])).collect(),
        });
    }
    let _ = writeln!(s.markdown, "## Size distributions (`pbm_psd` from stage `{stage}`)\n");
    let chart = LineChart {
        title: format!("q3 along the screw at t = {t_end} s"),
        x_label: "envelope diameter [µm]".into(),
        y_label: "q3 per ln d [-]".into(),
        x_scale: Scale::Log,
        y_scale: Scale::Linear,
        series,
        markers: false,
        bands: Vec::new(),
        overlay: Vec::new(),
    };
    let file = format!("{stage}_q3_compartments.svg");
    s.files.push((file.clone(), render_svg(&chart, 720, 420)?.into_bytes()));
    let _ = writeln!(
        s.markdown,
        "![q3 along the screw]({file})\n\nMass density of the granule (envelope) diameter per unit ln d in each \
         compartment at the final time; the table also holds the solid-equivalent distribution.\n"
    );
    // Outlet Q3 at up to six output times.
    let mut times: Vec<f64> = time.to_vec();
    times.sort_by(f64::total_cmp);
    times.dedup();
    let picked: Vec<f64> = if times.len() <= 6 {
        times.clone()
    } else {
        (0..6).map(|i| times[i * (times.len() - 1) / 5]).collect()
    };
    let series = picked
        .iter()
        .filter_map(|&tt| {
            let ks: Vec<usize> = (0..t.rows()).filter(|&k| time[k] == tt && comp[k] == n_comp).collect();
            if ks.iter().all(|&k| frac[k] == 0.0) {
                return None;
            }
            Some(Series {
                label: format!("t = {tt} s"),
                points: ks.iter().map(|&k| (hi[k] * 1e6, cum[k])).collect(),
            })
        })
        .collect();
    let chart = LineChart {
        title: format!("outlet (compartment {n_comp}) Q3 over time"),
        x_label: "envelope diameter [µm]".into(),
        y_label: "cumulative mass fraction Q3 [-]".into(),
        x_scale: Scale::Log,
        y_scale: Scale::Linear,
        series,
        markers: false,
        bands: Vec::new(),
        overlay: Vec::new(),
    };
    let file = format!("{stage}_outlet_q3.svg");
    s.files.push((file.clone(), render_svg(&chart, 720, 420)?.into_bytes()));
    let _ = writeln!(s.markdown, "![outlet Q3 over time]({file})\n");
    Ok(s)
}
