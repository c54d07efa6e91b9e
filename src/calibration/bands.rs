//! Uncertainty of the calibrated predictions, split by source.
//!
//! * **Fit**: the delta method, Var y = g Cov_φ gᵀ with g = ∂y/∂φ by central differences (`fit.rs`), for
//!   y = ln d10, ln d50, ln d90 and the mean porosity at every operating point's outlet.
//! * **DEM statistics**: the kernel tables are resampled `n` times, each collision count n_ab (and each class's
//!   impact count) redrawn from the Jeffreys posterior of a Poisson mean, Gamma(n + ½, 1), and C_ab (f_imp)
//!   scaled by the draw over n (the Garwood interval the tables store is this posterior's frequentist
//!   counterpart); the fitted fallback kernel of uncovered pairs is refitted on each resample, impact-speed
//!   quantiles are kept. On each resampled set the calibration is redone to first order (one Gauss–Newton step
//!   from the optimum on that set's residuals, so the constants compensate what they can) and the PBM re-run at
//!   the refitted constants; the spread over resamples is the DEM-statistics share, of the predictions and of
//!   the constants themselves.
//!
//! The two spreads add in quadrature: σ² = σ_fit² + σ_table²; the 90 % band is y ± 1.645 σ (in ln d for sizes).
use super::error::CalibrationError;
use super::fit::Model;
use super::measurements::{Measurement, Quantity};
use super::predict::Observed;
use crate::dem::rng::Rng;
use crate::tables::KernelTable;
use rayon::prelude::*;

/// z of a two-sided 90 % normal band.
pub const Z90: f64 = 1.644_853_626_951_472_2;

/// The four summary quantities of an outlet distribution.
pub const SUMMARY: [(&str, Option<f64>); 4] = [
    ("d10_envelope_m", Some(0.1)),
    ("d50_envelope_m", Some(0.5)),
    ("d90_envelope_m", Some(0.9)),
    ("porosity", None),
];

/// ln d10, ln d50, ln d90 and the mean porosity of an observed distribution (NaN when empty).
pub fn summary_of(o: Option<&Observed>) -> Vec<f64> {
    SUMMARY
        .iter()
        .map(|(_, q)| match (o, q) {
            (Some(o), Some(q)) => o.quantile(*q).ln(),
            (Some(o), None) => o.mean_porosity,
            (None, _) => f64::NAN,
        })
        .collect()
}

/// One predicted summary quantity with its spreads (σ in ln d for sizes, absolute for porosity).
#[derive(Debug, Clone, PartialEq)]
pub struct Band {
    pub op: usize,
    pub quantity: &'static str,
    pub predicted: f64,
    pub measured: f64,
    pub fit_std: f64,
    pub table_std: f64,
    pub lower_90: f64,
    pub upper_90: f64,
}

/// A Gamma(shape ≥ 1, 1) variate (Marsaglia & Tsang 2000).
fn gamma(rng: &mut Rng, shape: f64) -> f64 {
    let d = shape - 1.0 / 3.0;
    let c = 1.0 / (9.0 * d).sqrt();
    loop {
        let x = rng.normal();
        let v = (1.0 + c * x).powi(3);
        if v <= 0.0 {
            continue;
        }
        let u = 1.0 - rng.uniform();
        if u.ln() < 0.5 * x * x + d - d * v + d * v.ln() {
            return d * v;
        }
    }
}

/// The tables with every count redrawn from its Poisson posterior (see the module docs).
pub fn resample(tables: &[KernelTable], seed: u64) -> Vec<KernelTable> {
    let mut rng = Rng::seed(seed);
    tables
        .iter()
        .map(|t| {
            let mut t = t.clone();
            for pair in &mut t.pairs {
                if pair.count > 0 {
                    let f = gamma(&mut rng, pair.count as f64 + 0.5) / pair.count as f64;
                    pair.collision_coeff_m3_s *= f;
                }
            }
            // The fitted fallback kernel of uncovered pairs follows the resampled counts.
            if let crate::tables::SurrogateState::Fitted(m) = &t.surrogate {
                let (folds, k) = (m.folds, m.diameter_exponent);
                t.surrogate = crate::tables::surrogate::fit(&t, folds, k);
                crate::tables::surrogate::fill(&mut t);
            }
            for class in &mut t.classes {
                if class.impact_count > 0 {
                    let f = gamma(&mut rng, class.impact_count as f64 + 0.5) / class.impact_count as f64;
                    class.impact_freq_per_s *= f;
                    class.wall_impact_freq_per_s *= f;
                }
            }
            t
        })
        .collect()
}

/// The measured value of a summary quantity at an operating point's outlet: a measured d-value or porosity, or
/// a d-value read off the measured cumulative distribution (sieve fractions or q3, log-linear in d).
pub fn measured_summary(ms: &[&Measurement], quantity: &str, q: Option<f64>) -> f64 {
    let direct = |want: Quantity| ms.iter().find(|m| m.quantity == want).map(|m| m.value);
    match q {
        None => direct(Quantity::Porosity).unwrap_or(f64::NAN),
        Some(q) => {
            let want = match quantity {
                "d10_envelope_m" => Quantity::D10,
                "d50_envelope_m" => Quantity::D50,
                _ => Quantity::D90,
            };
            direct(want).unwrap_or_else(|| cumulative_quantile(&cumulative_points(ms), q))
        }
    }
}

/// Measured cumulative points (d, Q3) from sieve fractions (at upper sieves, starting at the lowest sieve with
/// 0) or from q3 rows.
pub fn cumulative_points(ms: &[&Measurement]) -> Vec<(f64, f64)> {
    let mut sieve: Vec<&&Measurement> = ms.iter().filter(|m| m.quantity == Quantity::MassFraction).collect();
    if !sieve.is_empty() {
        sieve.sort_by(|a, b| a.lower_m.total_cmp(&b.lower_m));
        let total: f64 = sieve.iter().map(|m| m.value).sum();
        let mut pts = vec![(sieve[0].lower_m, 0.0)];
        let mut acc = 0.0;
        for m in sieve {
            acc += m.value / total;
            pts.push((m.upper_m, acc));
        }
        return pts;
    }
    let mut pts: Vec<(f64, f64)> = ms
        .iter()
        .filter(|m| m.quantity == Quantity::Q3)
        .map(|m| (m.upper_m, m.value))
        .collect();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    pts
}

/// The diameter at cumulative fraction q, log-linear between points (NaN outside their range).
pub fn cumulative_quantile(pts: &[(f64, f64)], q: f64) -> f64 {
    for w in pts.windows(2) {
        let ((da, qa), (db, qb)) = (w[0], w[1]);
        if q >= qa && q <= qb && qb > qa && da > 0.0 {
            return da * (db / da).powf((q - qa) / (qb - qa));
        }
    }
    f64::NAN
}

/// The DEM-statistics spread of a calibration: per table resample, the refit parameters (one Gauss–Newton step
/// from the optimum on the resampled tables' residuals) and the outlet summary of every operating point at them.
pub struct TableSpread {
    /// φ of each resample's refit.
    pub phi: Vec<Vec<f64>>,
    /// [resample][op] → summary (ln d10, ln d50, ln d90, porosity).
    pub summaries: Vec<Vec<Vec<f64>>>,
}

/// Resamples the tables `n` times and recalibrates to first order on each (see [`TableSpread`]): a table that
/// collided more often would have been fitted with a smaller β0, so the spread of a calibrated prediction is
/// smaller than that of a prediction at fixed constants.
pub fn table_spread(
    model: &Model,
    res: &super::optimize::FitResult,
    tables: &[KernelTable],
    n: usize,
    seed: u64,
) -> TableSpread {
    let outlet = model.base.compartments.len();
    let per: Vec<(Vec<f64>, Vec<Vec<f64>>)> = (0..n)
        .into_par_iter()
        .map(|k| {
            let set = resample(tables, resample_seed(seed, k));
            let phi = match model.residuals_on(&res.theta, &set) {
                Ok(r) => super::optimize::refit_step(model, res, &r),
                Err(_) => vec![f64::NAN; res.phi.len()],
            };
            // No PBM run at a NaN refit (singular JᵀJ or a failed run on the resampled tables).
            let sums = if phi.iter().all(|x| x.is_finite()) {
                let theta = model.theta_of(&phi);
                (0..model.ops.len())
                    .map(|o| match model.run(o, &theta, Some(&set)).as_ref() {
                        Ok(obs) => summary_of(obs[outlet - 1].as_ref()),
                        Err(_) => vec![f64::NAN; SUMMARY.len()],
                    })
                    .collect()
            } else {
                vec![vec![f64::NAN; SUMMARY.len()]; model.ops.len()]
            };
            (phi, sums)
        })
        .collect();
    let (phi, summaries) = per.into_iter().unzip();
    TableSpread { phi, summaries }
}

/// The seed of resample `k`: SplitMix64-spread, so the sets of nearby seeds do not overlap.
fn resample_seed(seed: u64, k: usize) -> u64 {
    let mut z = seed ^ (k as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Sample standard deviation of the finite values (NaN with fewer than two).
pub fn std_dev(xs: impl Iterator<Item = f64>) -> f64 {
    let v: Vec<f64> = xs.filter(|x| x.is_finite()).collect();
    if v.len() < 2 {
        return f64::NAN;
    }
    let m = v.iter().sum::<f64>() / v.len() as f64;
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
}

/// Bands of every operating point's outlet summary at the optimum: the fit's share by the delta method with the
/// covariance of `res`, the DEM statistics' share from `spread`.
pub fn bands(
    model: &Model,
    res: &super::optimize::FitResult,
    h: &[f64],
    spread: &TableSpread,
) -> Result<Vec<Band>, CalibrationError> {
    let (phi, cov) = (&res.phi, &res.cov_phi);
    let ops: Vec<usize> = (0..model.ops.len()).collect();
    let outlet = model.base.compartments.len();
    let theta = model.theta_of(phi);
    let g = model.jacobian_of(&ops, phi, h, |_, obs| summary_of(obs[outlet - 1].as_ref()))?;
    let mut out = Vec::new();
    for &o in &ops {
        let centre = match model.run(o, &theta, None).as_ref() {
            Ok(obs) => summary_of(obs[outlet - 1].as_ref()),
            Err(e) => return Err(CalibrationError::Pbm(model.ops[o].name.clone(), e.clone())),
        };
        let ms: Vec<&Measurement> = model
            .data
            .iter()
            .filter(|b| b.op == o && b.compartment as usize == outlet)
            .map(|b| &b.m)
            .collect();
        // Where the measured d-values are read off a measured cumulative curve, the model's are read off its
        // cumulative curve at the same sieves, so interpolation between coarse sieves biases both alike.
        let measured_pts = cumulative_points(&ms);
        // Normalised over the measured range like the measured curve (0 at the lowest, 1 at the top sieve).
        let model_pts: Option<Vec<(f64, f64)>> = match model.run(o, &theta, None).as_ref() {
            Ok(obs) => obs[outlet - 1].as_ref().and_then(|x| {
                let (d0, d1) = (measured_pts.first()?.0, measured_pts.last()?.0);
                let (q0, q1) = (x.q3(d0), x.q3(d1));
                (q1 > q0).then(|| {
                    measured_pts
                        .iter()
                        .map(|&(d, _)| (d, (x.q3(d) - q0) / (q1 - q0)))
                        .collect()
                })
            }),
            Err(_) => None,
        };
        for (s, (name, q)) in SUMMARY.iter().enumerate() {
            let gs = &g[o][s];
            let var_fit: f64 = (0..gs.len())
                .map(|a| (0..gs.len()).map(|b| gs[a] * cov[a][b] * gs[b]).sum::<f64>())
                .sum();
            let table_std = std_dev(spread.summaries.iter().map(|per_op| per_op[o][s]));
            // NaN (no covariance) stays NaN: a band without the fit's share must not look certain.
            let fit_std = if var_fit.is_nan() {
                f64::NAN
            } else {
                var_fit.max(0.0).sqrt()
            };
            let total = (fit_std.powi(2) + if table_std.is_finite() { table_std.powi(2) } else { 0.0 }).sqrt();
            let mut y = centre[s];
            let measured = measured_summary(&ms, name, *q);
            let direct = ms.iter().any(|m| Some(m.quantity.tag()) == name.split('_').next());
            if let (Some(qq), Some(pts), false) = (q, &model_pts, direct)
                && measured.is_finite()
            {
                y = cumulative_quantile(pts, *qq).ln();
            }
            let (lo, hi, pred) = if q.is_some() {
                ((y - Z90 * total).exp(), (y + Z90 * total).exp(), y.exp())
            } else {
                (y - Z90 * total, y + Z90 * total, y)
            };
            out.push(Band {
                op: o,
                quantity: name,
                predicted: pred,
                measured,
                fit_std,
                table_std,
                lower_90: lo,
                upper_90: hi,
            });
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gamma_draws_have_the_shape_as_mean_and_variance() {
        let mut rng = Rng::seed(7);
        let n = 20_000;
        let xs: Vec<f64> = (0..n).map(|_| gamma(&mut rng, 25.5)).collect();
        let m = xs.iter().sum::<f64>() / n as f64;
        let v = xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1) as f64;
        // Mean and variance of Gamma(k, 1) are k; standard errors ≈ √(k/n) = 0.036 and ≈ 0.36.
        assert!((m - 25.5).abs() < 0.15, "{m}");
        assert!((v / 25.5 - 1.0).abs() < 0.06, "{v}");
    }

    #[test]
    fn resampled_counts_scatter_by_the_poisson_posterior() {
        let grid = crate::tables::ClassGrid {
            volume_edges_m3: (0..13).map(|k| 1e-12 * 2f64.powi(k)).collect(),
            porosity_edges: vec![0.2, 0.6],
        };
        // 78 pairs of count 1000: each C is scaled by Gamma(1000.5)/1000, mean 1.0005, sd 0.0316.
        let t = KernelTable::uniform(grid, 1e-9, 10.0, 1.0);
        let r = resample(std::slice::from_ref(&t), 11);
        let f: Vec<f64> = r[0].pairs.iter().map(|p| p.collision_coeff_m3_s / 1e-9).collect();
        let m = f.iter().sum::<f64>() / f.len() as f64;
        let sd = std_dev(f.iter().copied());
        assert!((m - 1.0005).abs() < 3.0 * 0.0316 / (f.len() as f64).sqrt(), "{m}");
        assert!((sd / 0.0316 - 1.0).abs() < 0.25, "{sd}");
        // Another seed, another draw; the same seed, the same draw.
        assert_ne!(resample(std::slice::from_ref(&t), 12)[0].pairs[0], r[0].pairs[0]);
        assert_eq!(resample(std::slice::from_ref(&t), 11)[0].pairs[0], r[0].pairs[0]);
    }

    #[test]
    fn quantiles_of_measured_sieve_fractions_interpolate_in_log_diameter() {
        let pts = [(1e-4, 0.0), (2e-4, 0.5), (4e-4, 1.0)];
        assert!((cumulative_quantile(&pts, 0.5) - 2e-4).abs() < 1e-15);
        assert!((cumulative_quantile(&pts, 0.25) / (1e-4 * 2f64.sqrt()) - 1.0).abs() < 1e-12);
        assert!(cumulative_quantile(&pts, 1.5).is_nan());
    }
}
