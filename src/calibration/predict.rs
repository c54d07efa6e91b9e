//! What a sieve, a laser or a porosimeter would see of a PBM state: the granule (envelope) size distribution by
//! mass, its mean porosity and its moisture, at one compartment and the final output time.
//!
//! Each PBM cell (size i, porosity bin j) holds granules of solid volume in [e_i, e_{i+1}] at porosity ε, so of
//! envelope diameters [a_c, b_c] = (6 [e_i, e_{i+1}] / (π (1 − ε)))^{1/3} (cell 0 from e_1/r). Its solid mass is
//! spread uniformly in ln d over that span (as `pbm::psd_table` does), so the cumulative mass fraction
//!
//! ```text
//! Q3(d) = Σ_c m_c · clamp(ln(d / a_c) / ln(b_c / a_c), 0, 1) / Σ_c m_c
//! ```
//!
//! is continuous in d and in the cell contents (a least-squares fit needs a smooth model). Mass is solid mass
//! (dried granules on a sieve). The mean porosity is envelope-weighted, Σ pore / Σ envelope volume (as
//! `psd::SolidPsd`), and the moisture is liquid mass over wet mass in % w/w.
use crate::io::{Column, TableData};
use std::f64::consts::PI;

/// The observable distribution of one compartment.
#[derive(Debug, Clone, PartialEq)]
pub struct Observed {
    /// (ln lower, ln upper envelope diameter of the cell, solid volume of the cell).
    cells: Vec<(f64, f64, f64)>,
    pub mean_porosity: f64,
    pub moisture_percent_ww: f64,
}

impl Observed {
    /// Compartment `compartment` (1-based) at the latest time of a `pbm_state` table on a grid of ratio `ratio`,
    /// with the solid and liquid densities for the moisture. `None` when the compartment is empty.
    pub fn from_state(state: &TableData, compartment: u32, ratio: f64, rho_s: f64, rho_l: f64) -> Option<Self> {
        let f = |n: &str| state.col(n).and_then(Column::as_f64);
        let (time, v, eps, num, liq) = (
            f("time_s")?,
            f("solid_volume_m3")?,
            f("porosity")?,
            f("number")?,
            f("liquid_m3")?,
        );
        let (lo_edge, hi_edge) = (f("volume_lower_m3")?, f("volume_upper_m3")?);
        let comp = state.col("compartment").and_then(Column::as_u32)?;
        let t_end = time.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let (mut cells, mut pore, mut env, mut solid, mut liquid) = (Vec::new(), 0.0, 0.0, 0.0, 0.0);
        for k in 0..time.len() {
            if time[k] != t_end || comp[k] != compartment || num[k] <= 0.0 {
                continue;
            }
            let e = eps[k].clamp(0.0, crate::pbm::POROSITY_CAP);
            let s = num[k] * v[k];
            let lower = if lo_edge[k] > 0.0 {
                lo_edge[k]
            } else {
                hi_edge[k] / ratio
            };
            let d = |x: f64| (6.0 * x / (PI * (1.0 - e))).cbrt().ln();
            cells.push((d(lower), d(hi_edge[k]), s));
            pore += s * e / (1.0 - e);
            env += s / (1.0 - e);
            solid += s;
            liquid += liq[k];
        }
        if solid.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return None;
        }
        let (ms, ml) = (solid * rho_s, liquid * rho_l);
        Some(Self {
            cells,
            mean_porosity: pore / env,
            moisture_percent_ww: 100.0 * ml / (ms + ml),
        })
    }

    /// Cumulative solid-mass fraction of granules smaller than envelope diameter `d` (m).
    pub fn q3(&self, d: f64) -> f64 {
        if d.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return 0.0;
        }
        let x = d.ln();
        let (mut below, mut total) = (0.0, 0.0);
        for &(a, b, m) in &self.cells {
            below += m * ((x - a) / (b - a)).clamp(0.0, 1.0);
            total += m;
        }
        below / total
    }

    /// Mass fraction between two sieves.
    pub fn mass_fraction(&self, lower: f64, upper: f64) -> f64 {
        self.q3(upper) - self.q3(lower)
    }

    /// Envelope diameter (m) below which a mass fraction `q` lies (bisection on the continuous Q3).
    pub fn quantile(&self, q: f64) -> f64 {
        let lo = self.cells.iter().map(|c| c.0).fold(f64::INFINITY, f64::min);
        let hi = self.cells.iter().map(|c| c.1).fold(f64::NEG_INFINITY, f64::max);
        let (mut a, mut b) = (lo, hi);
        for _ in 0..80 {
            let m = 0.5 * (a + b);
            if self.q3(m.exp()) < q {
                a = m;
            } else {
                b = m;
            }
        }
        (0.5 * (a + b)).exp()
    }

    /// The model's value of a measured quantity.
    pub fn value_of(&self, m: &super::measurements::Measurement) -> f64 {
        use super::measurements::Quantity::*;
        match m.quantity {
            MassFraction => self.mass_fraction(m.lower_m, m.upper_m),
            Q3 => self.q3(m.upper_m),
            D10 | D50 | D90 => self.quantile(m.quantity.quantile().unwrap_or(0.5)),
            Porosity => self.mean_porosity,
            Moisture => self.moisture_percent_ww,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn one_cell(d: f64, ratio: f64) -> Observed {
        let h = ratio.ln() / 6.0;
        Observed {
            cells: vec![(d.ln() - h, d.ln() + h, 1.0)],
            mean_porosity: 0.3,
            moisture_percent_ww: 5.0,
        }
    }

    #[test]
    fn a_cell_spreads_its_mass_over_its_diameter_width() {
        // r = 8: the cell spans a factor 2 in diameter, centred (in ln d) on d_c.
        let o = one_cell(1e-3, 8.0);
        let (lo, hi) = (1e-3 / 2f64.sqrt(), 1e-3 * 2f64.sqrt());
        assert_eq!(o.q3(lo * 0.99), 0.0);
        assert!((o.q3(1e-3) - 0.5).abs() < 1e-12);
        assert_eq!(o.q3(hi * 1.01), 1.0);
        assert!((o.quantile(0.5) / 1e-3 - 1.0).abs() < 1e-12);
        assert!((o.quantile(0.25) / (1e-3 * 2f64.powf(-0.25)) - 1.0).abs() < 1e-9);
        assert!((o.mass_fraction(lo, 1e-3) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn state_rows_give_mass_weighted_porosity_and_moisture() {
        use crate::io::Column::*;
        // Two cells of the same solid volume, porosities 0.2 and 0.5: pore/envelope = (0.25 + 1)/(1.25 + 2).
        let v = 1e-12;
        let t = TableData::named(
            &crate::pbm::PBM_STATE,
            vec![
                ("time_s", F64(vec![1.0, 1.0, 0.0])),
                ("compartment", U32(vec![1, 1, 1])),
                ("size_bin", U32(vec![0, 0, 0])),
                ("porosity_bin", U32(vec![0, 1, 0])),
                ("solid_volume_m3", F64(vec![v, v, v])),
                ("porosity", F64(vec![0.2, 0.5, 0.9])),
                ("number", F64(vec![10.0, 10.0, 1e9])),
                ("liquid_m3", F64(vec![1e-12, 1e-12, 0.0])),
                ("gas_m3", F64(vec![0.0, 0.0, 0.0])),
                ("diameter_solid_m", F64(vec![0.0; 3])),
                ("diameter_envelope_m", F64(vec![0.0; 3])),
                ("volume_lower_m3", F64(vec![0.5 * v; 3])),
                ("volume_upper_m3", F64(vec![1.5 * v; 3])),
                ("porosity_lower", F64(vec![0.0; 3])),
                ("porosity_upper", F64(vec![1.0; 3])),
            ],
        )
        .expect("the writer names every schema column once");
        let o = Observed::from_state(&t, 1, 2.0, 1500.0, 1000.0).unwrap();
        assert!((o.mean_porosity - 1.25 / 3.25).abs() < 1e-12);
        // Liquid 2e-12 m³ (2e-9 kg) on solid 2e-11 m³ (3e-8 kg).
        assert!((o.moisture_percent_ww - 100.0 * 2e-9 / 3.2e-8).abs() < 1e-9);
        assert!(Observed::from_state(&t, 2, 2.0, 1500.0, 1000.0).is_none());
        // The cells span their true edges: at porosity 0.2 the envelope of [0.5 v, 1.5 v] solid.
        let d = |x: f64, e: f64| (6.0 * x / (PI * (1.0 - e))).cbrt();
        assert!((o.q3(d(0.5 * v, 0.2) * 0.999) - 0.0).abs() < 1e-12);
        assert!((o.q3(d(1.5 * v, 0.5) * 1.001) - 1.0).abs() < 1e-12);
    }
}
