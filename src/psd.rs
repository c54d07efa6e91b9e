//! The one size-distribution module (issue 16 §1, issue 17 §5): a distribution of solid volume over size cells
//! (edges in solid volume) with its mean granule porosity, its cumulative distribution, log-linearly interpolated
//! solid-equivalent quantiles d10/d50/d90, the L1 distance between distributions on any two grids, and the errors
//! of one distribution against a reference. Used by the coupling's drift metrics (`coupling::refresh`) and by the
//! error-against-run-time study. (The PBM's `pbm_summary` quantiles are of the *envelope* diameter over the 2-D
//! cells, `pbm::output`; the solid-equivalent ones here are named so: `d50_solid_m`.)
//!
//! The distribution is solid volume per PBM size cell, `s_i = Σ_p F_ip v_i` (model.md §2.3, pivots v_i).
//! Its cumulative fraction Q(v) is piecewise linear in ln v between cell edges (cell 0 starts at v_1/r instead of
//! 0), so distributions on different grids compare on one axis: the reference's edges e_k. Then
//!
//! ```text
//! L1 = Σ_k |ΔQ_ref,k − ΔQ_var,k| + Q_var(e_0) + (1 − Q_var(e_K))      (0 … 2)
//! d_q = (6 Q⁻¹(q) / π)^{1/3}      (solid-equivalent diameter, q = 0.1, 0.5, 0.9)
//! ε̄ = Σ P_ip / Σ (s_ip + P_ip)    (envelope-weighted mean porosity, P = s ε/(1 − ε))
//! ```
//!
//! On identical grids the L1 is the cell-wise distance ‖q_a − q_b‖₁ of model.md §4.3.
use crate::io::{Column, TableData};
use std::f64::consts::PI;

/// Solid volume per size cell, with the grid's edges and the mean porosity.
#[derive(Debug, Clone, PartialEq)]
pub struct SolidPsd {
    /// Size-cell edges (m³): 0, v_min, v_min r, … (length n_size + 1).
    pub edges: Vec<f64>,
    /// Solid volume per size cell (m³, summed over porosity bins).
    pub solid: Vec<f64>,
    pub mean_porosity: f64,
}

/// The metrics of one run against the reference (all dimensionless).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Errors {
    pub d10: f64,
    pub d50: f64,
    pub d90: f64,
    pub psd_l1: f64,
    pub porosity: f64,
}

impl Errors {
    pub const NAN: Self = Self {
        d10: f64::NAN,
        d50: f64::NAN,
        d90: f64::NAN,
        psd_l1: f64::NAN,
        porosity: f64::NAN,
    };

    /// The largest of the relative quantile errors and the L1 distance (the Pareto plot's y axis).
    pub fn max(&self) -> f64 {
        [self.d10, self.d50, self.d90, self.psd_l1]
            .into_iter()
            .fold(f64::NAN, f64::max)
    }
}

impl SolidPsd {
    /// A distribution on the size cells `edges` (0, v_min, v_min r, …) from `(size cell, solid volume, porosity)`
    /// items (cells beyond the last are lumped into it); the mean porosity is envelope-weighted, NaN when empty.
    pub fn from_cells(edges: &[f64], cells: impl IntoIterator<Item = (usize, f64, f64)>) -> Self {
        let n_size = edges.len().saturating_sub(1).max(1);
        let mut solid = vec![0.0; n_size];
        let (mut pore, mut env) = (0.0, 0.0);
        for (bin, s, eps) in cells {
            solid[bin.min(n_size - 1)] += s;
            let e = s / (1.0 - eps).max(1e-9);
            pore += e - s;
            env += e;
        }
        Self {
            edges: edges.to_vec(),
            solid,
            mean_porosity: if env > 0.0 { pore / env } else { f64::NAN },
        }
    }

    /// A population of spheres (`(envelope diameter, porosity, count)`) on the size cells `edges`.
    pub fn from_spheres(edges: &[f64], spheres: impl IntoIterator<Item = (f64, f64, f64)>) -> Self {
        let n_size = edges.len().saturating_sub(1).max(1);
        Self::from_cells(
            edges,
            spheres.into_iter().map(|(d, eps, n)| {
                let s = PI / 6.0 * d.powi(3) * (1.0 - eps);
                let k = edges.partition_point(|&e| e <= s).saturating_sub(1).min(n_size - 1);
                (k, n * s, eps)
            }),
        )
    }

    /// The seed mean of distributions on one grid: the mean of their normalised solid distributions (each scaled
    /// to the first's total solid volume, so the mean keeps its scale) and the mean of their mean porosities.
    /// `None` when `runs` is empty, a grid differs or a distribution is empty.
    pub fn seed_mean(runs: &[Self]) -> Option<Self> {
        let first = runs.first()?;
        let total = |p: &Self| p.solid.iter().sum::<f64>();
        if let [one] = runs {
            return (total(one) > 0.0).then(|| one.clone());
        }
        let scale = total(first);
        let mut solid = vec![0.0; first.solid.len()];
        let mut porosity = 0.0;
        for p in runs {
            let t = total(p);
            if p.edges != first.edges || t.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
                return None;
            }
            for (m, s) in solid.iter_mut().zip(&p.solid) {
                *m += s / t * scale / runs.len() as f64;
            }
            porosity += p.mean_porosity / runs.len() as f64;
        }
        Some(Self {
            edges: first.edges.clone(),
            solid,
            mean_porosity: porosity,
        })
    }

    /// Volume-median solid-equivalent diameter (m).
    pub fn d50_solid_m(&self) -> f64 {
        self.quantile_diameter(0.5)
    }

    /// The distribution of compartment `compartment` (1-based) at the latest time of a `pbm_state` table.
    pub fn from_pbm_state(state: &TableData, edges: &[f64], compartment: u32) -> Option<Self> {
        let f = |n: &str| state.col(n).and_then(Column::as_f64);
        let (time, sv, eps, num) = (f("time_s")?, f("solid_volume_m3")?, f("porosity")?, f("number")?);
        let comp = state.col("compartment").and_then(Column::as_u32)?;
        let bin = state.col("size_bin").and_then(Column::as_u32)?;
        let t_end = time.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        edges.len().checked_sub(1)?;
        let cells = (0..time.len())
            .filter(|&k| time[k] == t_end && comp[k] == compartment && num[k] > 0.0)
            .map(|k| (bin[k] as usize, num[k] * sv[k], eps[k]));
        Some(Self::from_cells(edges, cells))
    }

    /// Lower bound of cell 0 for the log-linear interpolation (v_1/r, the geometric continuation of the grid).
    fn lower(&self) -> f64 {
        match self.edges.as_slice() {
            [_, e1, e2, ..] if *e1 > 0.0 => e1 * e1 / e2,
            [_, e1] => e1 / 2.0,
            _ => 0.0,
        }
    }

    /// Axis points (v, Q(v)) of the cumulative solid-volume fraction; `None` for an empty distribution.
    fn cdf_points(&self) -> Option<Vec<(f64, f64)>> {
        let tot: f64 = self.solid.iter().sum();
        if tot.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return None;
        }
        let mut pts = vec![(self.lower(), 0.0)];
        let mut acc = 0.0;
        for (k, s) in self.solid.iter().enumerate() {
            acc += s / tot;
            pts.push((self.edges[k + 1], acc.min(1.0)));
        }
        Some(pts)
    }

    /// Cumulative solid-volume fraction below `v` (log-linear inside cells).
    pub fn cdf(&self, v: f64) -> f64 {
        let Some(pts) = self.cdf_points() else {
            return f64::NAN;
        };
        if v <= pts[0].0 {
            return 0.0;
        }
        for w in pts.windows(2) {
            let ((a, qa), (b, qb)) = (w[0], w[1]);
            if v <= b {
                return qa + (qb - qa) * (v / a).ln() / (b / a).ln();
            }
        }
        1.0
    }

    /// Solid-equivalent diameter (m) below which a fraction `q` of the solid volume lies (log-linear in v inside the
    /// cell; NaN when empty).
    pub fn quantile_diameter(&self, q: f64) -> f64 {
        let Some(pts) = self.cdf_points() else {
            return f64::NAN;
        };
        for w in pts.windows(2) {
            let ((a, qa), (b, qb)) = (w[0], w[1]);
            if qb >= q && qb > qa {
                let v = a * (b / a).powf(((q - qa) / (qb - qa)).clamp(0.0, 1.0));
                return (6.0 * v / PI).cbrt();
            }
        }
        (6.0 * pts[pts.len() - 1].0 / PI).cbrt()
    }

    /// L1 distance of the normalised distributions on `self`'s (the reference's) cell edges, counting `other`'s
    /// volume outside that range in full.
    pub fn l1(&self, other: &Self) -> f64 {
        let Some(pts) = self.cdf_points() else {
            return f64::NAN;
        };
        let q_other: Vec<f64> = pts.iter().map(|(v, _)| other.cdf(*v)).collect();
        let mut d = q_other[0] + (1.0 - q_other[q_other.len() - 1]);
        for k in 1..pts.len() {
            d += ((pts[k].1 - pts[k - 1].1) - (q_other[k] - q_other[k - 1])).abs();
        }
        d
    }

    /// The metrics of `run` against `self` as the reference.
    pub fn errors_of(&self, run: &Self) -> Errors {
        let rel = |q: f64| {
            let r = self.quantile_diameter(q);
            (run.quantile_diameter(q) / r - 1.0).abs()
        };
        Errors {
            d10: rel(0.1),
            d50: rel(0.5),
            d90: rel(0.9),
            psd_l1: self.l1(run),
            porosity: (run.mean_porosity - self.mean_porosity).abs(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn geometric(v_min: f64, r: f64, n: usize) -> Vec<f64> {
        let mut e = vec![0.0];
        e.extend((0..n).map(|k| v_min * r.powi(k as i32)));
        e
    }

    /// Solid volume per cell of a lognormal in solid-equivalent diameter (median `d50`, geometric std `sg`), by
    /// the exact cell integrals of the volume-weighted lognormal in ln v (σ_v = 3 ln sg).
    fn lognormal(edges: &[f64], d50: f64, sg: f64, porosity: f64) -> SolidPsd {
        let mu = (PI / 6.0 * d50.powi(3)).ln();
        let sigma = 3.0 * sg.ln();
        let phi = |v: f64| {
            if v <= 0.0 {
                0.0
            } else {
                0.5 * (1.0 + erf((v.ln() - mu) / (sigma * std::f64::consts::SQRT_2)))
            }
        };
        let solid = edges.windows(2).map(|w| phi(w[1]) - phi(w[0])).collect();
        SolidPsd {
            edges: edges.to_vec(),
            solid,
            mean_porosity: porosity,
        }
    }

    /// Abramowitz & Stegun 7.1.26 (|error| < 1.5e-7).
    fn erf(x: f64) -> f64 {
        let t = 1.0 / (1.0 + 0.3275911 * x.abs());
        let y = 1.0
            - t * (0.254829592 + t * (-0.284496736 + t * (1.421413741 + t * (-1.453152027 + t * 1.061405429))))
                * (-x * x).exp();
        y.copysign(x)
    }

    #[test]
    fn identical_distributions_have_zero_error() {
        let e = geometric(1e-12, 2.0, 20);
        let a = lognormal(&e, 4e-4, 1.3, 0.4);
        let err = a.errors_of(&a.clone());
        assert_eq!(err.d10, 0.0);
        assert_eq!(err.d50, 0.0);
        assert_eq!(err.d90, 0.0);
        assert!(err.psd_l1.abs() < 1e-15, "L1 {}", err.psd_l1);
        assert_eq!(err.porosity, 0.0);
    }

    #[test]
    fn shifted_lognormal_gives_the_known_d50_error() {
        // A fine grid (ratio 2^(1/8)) so the log-linear interpolation error is small: d50 shifted by 10 %
        // (volume by 1.1³) gives a 10 % relative d50 error within 0.2 % and the same for d10 and d90.
        let e = geometric(1e-13, 2f64.powf(0.125), 200);
        let a = lognormal(&e, 4e-4, 1.3, 0.40);
        let b = lognormal(&e, 4.4e-4, 1.3, 0.43);
        let d50 = a.quantile_diameter(0.5);
        assert!((d50 / 4e-4 - 1.0).abs() < 2e-3, "d50 {d50}");
        let err = a.errors_of(&b);
        for (name, x) in [("d10", err.d10), ("d50", err.d50), ("d90", err.d90)] {
            assert!((x - 0.1).abs() < 2e-3, "{name} error {x}");
        }
        assert!((err.porosity - 0.03).abs() < 1e-12);
        // L1 of two lognormals with the same σ and means μ, μ + δ: 2(2Φ(δ/2σ) − 1), δ = 3 ln 1.1, σ = 3 ln 1.3.
        let delta = 3.0 * 1.1f64.ln();
        let sigma = 3.0 * 1.3f64.ln();
        let exact = 2.0 * erf(delta / (2.0 * sigma) / std::f64::consts::SQRT_2);
        assert!((err.psd_l1 - exact).abs() < 0.01, "L1 {} vs {exact}", err.psd_l1);
    }

    #[test]
    fn l1_compares_distributions_on_different_grids() {
        // The same lognormal on ratio 2 and on ratio √2 (every coarse edge is a fine edge): the fine one seen on
        // the coarse edges is nearly the coarse one (only the log-linear sub-cell shape differs).
        let coarse = lognormal(&geometric(1e-12, 2.0, 24), 4e-4, 1.3, 0.4);
        let fine = lognormal(&geometric(1e-12, 2f64.sqrt(), 48), 4e-4, 1.3, 0.4);
        let d = coarse.l1(&fine);
        assert!(d < 1e-9, "same distribution on nested grids: L1 {d}");
        let err = coarse.errors_of(&fine);
        assert!(
            err.d50 < 0.03,
            "d50 error from the coarse grid's interpolation {}",
            err.d50
        );
        // Disjoint supports are at distance 2 whatever the grids.
        let mut lo = coarse.clone();
        lo.solid = vec![0.0; 24];
        lo.solid[2] = 1.0;
        let mut hi = fine.clone();
        hi.solid = vec![0.0; 48];
        hi.solid[40] = 1.0;
        assert!((lo.l1(&hi) - 2.0).abs() < 1e-12);
    }

    #[test]
    fn reads_the_outlet_compartment_at_the_last_time() {
        let edges = geometric(1e-12, 2.0, 2);
        let rows = [(0.0, 2, 0, 5.0), (1.0, 1, 0, 7.0), (1.0, 2, 0, 1.0), (1.0, 2, 1, 2.0)];
        let c = |f: fn(&(f64, u32, u32, f64)) -> f64| Column::F64(rows.iter().map(f).collect());
        let state = TableData::new(
            &crate::pbm::PBM_STATE,
            vec![
                c(|r| r.0),
                Column::U32(rows.iter().map(|r| r.1).collect()),
                Column::U32(rows.iter().map(|r| r.2).collect()),
                Column::U32(vec![0; 4]),
                Column::F64(rows.iter().map(|r| edges[r.2 as usize + 1]).collect()),
                Column::F64(vec![0.5; 4]),
                c(|r| r.3),
                Column::F64(vec![0.0; 4]),
                Column::F64(vec![0.0; 4]),
            ],
        );
        let p = SolidPsd::from_pbm_state(&state, &edges, 2).unwrap();
        assert_eq!(p.solid, vec![1e-12, 2.0 * 2e-12]);
        assert!((p.mean_porosity - 0.5).abs() < 1e-12);
    }

    #[test]
    fn seed_mean_averages_normalised_distributions() {
        // Two runs of different total mass: the mean weighs their fractions equally, keeps the first's total,
        // and its CDF is the mean of the two CDFs at every edge.
        let e = geometric(1e-12, 2.0, 20);
        let a = lognormal(&e, 4e-4, 1.3, 0.40);
        let mut b = lognormal(&e, 5e-4, 1.3, 0.44);
        b.solid.iter_mut().for_each(|s| *s *= 3.0);
        let m = SolidPsd::seed_mean(&[a.clone(), b.clone()]).unwrap();
        let (ta, tm): (f64, f64) = (a.solid.iter().sum(), m.solid.iter().sum());
        assert!((tm / ta - 1.0).abs() < 1e-12);
        for &v in &e[1..] {
            let want = 0.5 * (a.cdf(v) + b.cdf(v));
            assert!((m.cdf(v) - want).abs() < 1e-12, "Q({v}) {} vs {want}", m.cdf(v));
        }
        assert!((m.mean_porosity - 0.42).abs() < 1e-12);
        let d50 = m.quantile_diameter(0.5);
        assert!(d50 > a.quantile_diameter(0.5) && d50 < b.quantile_diameter(0.5));
        // One run is its own mean; a grid mismatch or an empty run has none.
        assert_eq!(SolidPsd::seed_mean(std::slice::from_ref(&a)).unwrap().solid, a.solid);
        let other = lognormal(&geometric(1e-12, 2.0, 21), 4e-4, 1.3, 0.4);
        assert!(SolidPsd::seed_mean(&[a.clone(), other]).is_none());
        let mut empty = a.clone();
        empty.solid.iter_mut().for_each(|s| *s = 0.0);
        assert!(SolidPsd::seed_mean(&[a, empty]).is_none());
        assert!(SolidPsd::seed_mean(&[]).is_none());
    }
}
