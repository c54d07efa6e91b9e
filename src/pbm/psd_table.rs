//! The `pbm_psd` table: mass-based size distributions a process engineer plots directly, from a `pbm_state`
//! table (v2, with cell edges), per output time and compartment.
//!
//! The diameter axis has the PBM's size-cell edges converted to diameters, D_k = (6 e_k/π)^{1/3}, plus two bins
//! of the same ratio r^{1/3} above the top cell. On it:
//!
//! * the **solid-equivalent** distribution: cell i's solid mass Σ_j F_ij v_i lies in bin i;
//! * the **envelope** (granule) distribution: cell (i, j) at porosity ε spans envelope diameters
//!   [D_i, D_{i+1}]·(1 − ε)^{−1/3} (bin 0 from D_1 r^{−1/3}); its solid mass is spread uniformly in ln d over that
//!   span and shared among the bins it overlaps; mass past the last edge is lumped into the last bin.
//!
//! q3 per ln d = mass fraction / ln(D_{k+1}/D_k) (bin 0: ln r / 3). Mass is solid mass, as a sieve weighs dried
//! granules.
use super::schema::PBM_PSD;
use crate::io::{Column, TableData};
use std::collections::BTreeMap;
use std::f64::consts::PI;

/// Extra diameter bins above the top size cell.
const EXTRA_BINS: usize = 2;

/// `pbm_psd` rows of a `pbm_state` table; `None` when its columns are missing or it is empty.
pub fn psd_table(state: &TableData) -> Option<TableData> {
    let f = |n: &str| state.col(n).and_then(Column::as_f64);
    let u = |n: &str| state.col(n).and_then(Column::as_u32);
    let (time, num, v, eps) = (f("time_s")?, f("number")?, f("solid_volume_m3")?, f("porosity")?);
    let (vlo, vhi) = (f("volume_lower_m3")?, f("volume_upper_m3")?);
    let (comp, bin) = (u("compartment")?, u("size_bin")?);
    let n_size = bin.iter().copied().max()? as usize + 1;
    // Volume edges from the rows (every size cell appears at every time and compartment).
    let mut edges = vec![f64::NAN; n_size + 1];
    for k in 0..bin.len() {
        let i = bin[k] as usize;
        edges[i] = vlo[k];
        edges[i + 1] = vhi[k];
    }
    if edges.iter().any(|e| !e.is_finite()) || n_size < 2 {
        return None;
    }
    let cube = |x: f64| (6.0 * x / PI).cbrt();
    let mut d: Vec<f64> = edges.iter().map(|&e| cube(e)).collect();
    let step = d[n_size] / d[n_size - 1];
    for _ in 0..EXTRA_BINS {
        let last = d[d.len() - 1];
        d.push(last * step);
    }
    let n_bins = n_size + EXTRA_BINS;
    // ln-width of each bin, bin 0 continued geometrically below D_1.
    let d0 = d[1] / step;
    let lower = |k: usize| if k == 0 { d0 } else { d[k] };
    let width: Vec<f64> = (0..n_bins).map(|k| (d[k + 1] / lower(k)).ln()).collect();
    // Group rows by (time bits, compartment).
    let mut groups: BTreeMap<(u64, u32), Vec<usize>> = BTreeMap::new();
    for k in 0..time.len() {
        groups.entry((time[k].to_bits(), comp[k])).or_default().push(k);
    }
    let mut order: Vec<(u64, u32)> = groups.keys().copied().collect();
    order.sort_by(|a, b| f64::from_bits(a.0).total_cmp(&f64::from_bits(b.0)).then(a.1.cmp(&b.1)));
    let mut cols: Vec<Vec<f64>> = vec![Vec::new(); 10];
    let (mut c_out, mut b_out) = (Vec::new(), Vec::new());
    for key in order {
        let rows = &groups[&key];
        let mut solid = vec![0.0; n_bins];
        let mut env = vec![0.0; n_bins];
        for &k in rows {
            let s = num[k].max(0.0) * v[k];
            if s <= 0.0 {
                continue;
            }
            let i = bin[k] as usize;
            solid[i] += s;
            let stretch = (1.0 - eps[k].clamp(0.0, super::sources::POROSITY_CAP)).powf(-1.0 / 3.0);
            let (a, b) = ((lower(i) * stretch).ln(), (d[i + 1] * stretch).ln());
            for (j, e) in env.iter_mut().enumerate() {
                let (lo, hi) = (
                    lower(j).ln(),
                    if j + 1 == n_bins { f64::INFINITY } else { d[j + 1].ln() },
                );
                let overlap = (b.min(hi) - a.max(lo)).max(0.0);
                *e += s * overlap / (b - a);
            }
        }
        let (ts, te): (f64, f64) = (solid.iter().sum(), env.iter().sum());
        let (mut cs, mut ce) = (0.0, 0.0);
        for j in 0..n_bins {
            let fs = if ts > 0.0 { solid[j] / ts } else { 0.0 };
            let fe = if te > 0.0 { env[j] / te } else { 0.0 };
            cs += fs;
            ce += fe;
            for (c, x) in cols.iter_mut().zip([
                f64::from_bits(key.0),
                d[j],
                d[j + 1],
                solid[j],
                fs,
                cs.min(1.0),
                fs / width[j],
                fe,
                ce.min(1.0),
                fe / width[j],
            ]) {
                c.push(x);
            }
            c_out.push(key.1);
            b_out.push(j as u32);
        }
    }
    let mut it = cols.into_iter().map(Column::F64);
    let mut next = || it.next().expect("column");
    let t = next();
    Some(
        TableData::named(
            &PBM_PSD,
            vec![
                ("time_s", t),
                ("compartment", Column::U32(c_out)),
                ("size_bin", Column::U32(b_out)),
                ("diameter_lower_m", next()),
                ("diameter_upper_m", next()),
                ("solid_volume_m3", next()),
                ("mass_fraction_solid", next()),
                ("cumulative_solid", next()),
                ("q3_per_ln_d_solid", next()),
                ("mass_fraction_envelope", next()),
                ("cumulative_envelope", next()),
                ("q3_per_ln_d_envelope", next()),
            ],
        )
        .expect("the writer names every schema column once"),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pbm::*;

    /// A run's PSD table conserves mass (fractions sum to 1, Q3 ends at 1), puts the solid distribution in the
    /// PBM's own cells, and shifts the envelope distribution to larger diameters by the porosity.
    #[test]
    fn psd_rows_sum_to_one_and_the_envelope_sits_above_the_solid_diameter() {
        let cfg = PbmConfig {
            output_times_s: vec![2.0],
            compartments: vec![CompartmentConfig::default(); 2],
            ..PbmConfig::default()
        };
        let out = run(&cfg, &[]).unwrap();
        let psd = psd_table(&out.state).unwrap();
        psd.validate().unwrap();
        let f = |n: &str| psd.col(n).unwrap().as_f64().unwrap();
        let (ms, me, cs, ce) = (
            f("mass_fraction_solid"),
            f("mass_fraction_envelope"),
            f("cumulative_solid"),
            f("cumulative_envelope"),
        );
        let n_bins = cfg.grid.n_size + EXTRA_BINS;
        assert_eq!(psd.rows(), 2 * 2 * n_bins, "t = 0 and 2 s, two compartments");
        for g in 0..4 {
            let r = g * n_bins..(g + 1) * n_bins;
            let (s, e): (f64, f64) = (ms[r.clone()].iter().sum(), me[r.clone()].iter().sum());
            if s == 0.0 {
                continue; // an empty compartment at t = 0
            }
            assert!((s - 1.0).abs() < 1e-12 && (e - 1.0).abs() < 1e-12, "{s} {e}");
            assert!((cs[r.end - 1] - 1.0).abs() < 1e-12 && (ce[r.end - 1] - 1.0).abs() < 1e-12);
            // Envelope Q3 lies below the solid Q3 at every edge (granules are larger than their solid).
            assert!(r.clone().all(|k| ce[k] <= cs[k] + 1e-12));
            assert_eq!(ms[r.end - 1], 0.0, "no solid in the extra bins");
        }
        // The solid distribution is the cells' solid volume.
        let sv = f("solid_volume_m3");
        let state_solid: f64 = {
            let num = out.state.col("number").unwrap().as_f64().unwrap();
            let v = out.state.col("solid_volume_m3").unwrap().as_f64().unwrap();
            let t = out.state.col("time_s").unwrap().as_f64().unwrap();
            let c = out.state.col("compartment").unwrap().as_u32().unwrap();
            (0..t.len())
                .filter(|&k| t[k] == 2.0 && c[k] == 2)
                .map(|k| num[k] * v[k])
                .sum()
        };
        let psd_solid: f64 = sv[3 * n_bins..4 * n_bins].iter().sum();
        assert!((psd_solid / state_solid - 1.0).abs() < 1e-12);
    }
}

#[cfg(test)]
mod moisture_tests {
    use crate::pbm::*;

    /// `pbm_summary.moisture_percent_ww` is the liquid mass over the wet mass of the compartment's cells.
    #[test]
    fn summary_moisture_is_liquid_over_wet_mass_of_the_state() {
        let cfg = PbmConfig {
            output_times_s: vec![3.0],
            ..PbmConfig::default()
        };
        let out = run(&cfg, &[]).unwrap();
        let f = |t: &crate::io::TableData, n: &str| t.col(n).unwrap().as_f64().unwrap().to_vec();
        let u = |t: &crate::io::TableData, n: &str| t.col(n).unwrap().as_u32().unwrap().to_vec();
        let (ts, cs, num, v, liq) = (
            f(&out.state, "time_s"),
            u(&out.state, "compartment"),
            f(&out.state, "number"),
            f(&out.state, "solid_volume_m3"),
            f(&out.state, "liquid_m3"),
        );
        let (tm, cm, moist) = (
            f(&out.summary, "time_s"),
            u(&out.summary, "compartment"),
            f(&out.summary, "moisture_percent_ww"),
        );
        let (rs, rl) = (cfg.material.solid_density_kg_m3, cfg.material.liquid_density_kg_m3);
        let mut checked = 0;
        for k in (0..tm.len()).filter(|&k| tm[k] == 3.0) {
            let rows: Vec<usize> = (0..ts.len()).filter(|&r| ts[r] == 3.0 && cs[r] == cm[k]).collect();
            let s: f64 = rows.iter().map(|&r| num[r] * v[r]).sum::<f64>() * rs;
            let l: f64 = rows.iter().map(|&r| liq[r]).sum::<f64>() * rl;
            let want = if s + l > 0.0 { 100.0 * l / (s + l) } else { 0.0 };
            assert!(
                (moist[k] - want).abs() <= 1e-9 * want.max(1e-6),
                "compartment {}: {} vs {want}",
                cm[k],
                moist[k]
            );
            checked += usize::from(want > 0.0);
        }
        assert!(checked >= 1, "liquid reaches at least one compartment");
    }
}
