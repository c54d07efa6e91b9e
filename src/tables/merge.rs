//! A table library: kernel tables of several DEM runs on one class grid pooled into one table (issue: a designed
//! set of DEM runs whose populations span the size × porosity range the PBM visits, several seeds each).
//!
//! Independent runs of the same flow add their Poisson counts and their exposures, so per pair
//! `C_ab = Σ_r n_ab,r / Σ_r E_ab,r` with the Garwood interval of the pooled count (the same estimator as one long
//! run, [`super::aggregate`]); per class `f_imp = Σ impacts / Σ (N̄_a T)`. Speed distributions are the
//! count-weighted mixture of the runs' distributions, `F(u) = Σ_r n_r F_r(u) / Σ_r n_r`, re-expressed as
//! quantiles by inverting `F` (piecewise linear between the runs' quantile points, [`super::quantile_cdf`]).
//! Bridge statistics pool by count. The surrogate is refitted on the pooled table.
use super::surrogate::{fill, fit};
use super::{ClassStats, KernelTable, N_QUANTILES, PairStats, SurrogateState, TableError, quantile_cdf};
use crate::tables::config::SurrogateSpec;
use crate::tables::poisson::rate_interval;

/// Pools `tables` (same grid) into one; `min_count` and `confidence` as in the aggregation.
pub fn merge(
    tables: &[KernelTable],
    min_count: u64,
    confidence: f64,
    surrogate: SurrogateSpec,
) -> Result<KernelTable, TableError> {
    let Some(first) = tables.first() else {
        return Err(TableError::NothingToMerge);
    };
    for (k, t) in tables.iter().enumerate() {
        if t.grid != first.grid {
            return Err(TableError::GridMismatch { table: k });
        }
    }
    let duration: f64 = tables.iter().map(|t| t.dem_duration_s).sum();
    let pairs = (0..first.pairs.len())
        .map(|k| merge_pair(tables.iter().map(|t| &t.pairs[k]), min_count, confidence))
        .collect();
    let classes = (0..first.classes.len())
        .map(|k| {
            merge_class(
                tables.iter().map(|t| (&t.classes[k], t.dem_duration_s)),
                duration,
                min_count,
            )
        })
        .collect();
    let mut provenance: Vec<(String, String)> = vec![("merged_tables".into(), tables.len().to_string())];
    for (k, t) in tables.iter().enumerate() {
        for (key, value) in &t.provenance {
            provenance.push((format!("input{k}.{key}"), value.clone()));
        }
    }
    let mut out = KernelTable {
        grid: first.grid.clone(),
        // Duration-weighted mean volume: the pooled table's C no longer depends on it.
        dem_volume_m3: tables.iter().map(|t| t.dem_volume_m3 * t.dem_duration_s).sum::<f64>() / duration,
        dem_duration_s: duration,
        min_count,
        pairs,
        classes,
        provenance,
        surrogate: SurrogateState::Off,
    };
    if let SurrogateSpec::LinearLog {
        folds,
        diameter_exponent,
    } = surrogate
    {
        out.surrogate = fit(&out, folds, diameter_exponent);
        fill(&mut out);
    }
    Ok(out)
}

fn merge_pair<'a>(pairs: impl Iterator<Item = &'a PairStats> + Clone, min_count: u64, confidence: f64) -> PairStats {
    let count: u64 = pairs.clone().map(|p| p.count).sum();
    let exposure: f64 = pairs.clone().map(|p| p.exposure_s_per_m3).sum();
    let bridges: u64 = pairs.clone().map(|p| p.bridge_count).sum();
    let bridge_volume = if bridges > 0 {
        pairs
            .clone()
            .map(|p| p.bridge_count as f64 * p.bridge_volume_mean_m3)
            .sum::<f64>()
            / bridges as f64
    } else {
        0.0
    };
    let (coeff, lo, hi) = rate_interval(count, exposure, confidence);
    PairStats {
        count,
        collision_coeff_m3_s: coeff,
        coeff_lo_m3_s: lo,
        coeff_hi_m3_s: hi,
        speed_quantiles_m_s: mixture_quantiles(pairs.map(|p| (p.count, p.speed_quantiles_m_s.as_slice()))),
        covered: count >= min_count && exposure > 0.0,
        exposure_s_per_m3: exposure,
        bridge_count: bridges,
        bridge_volume_mean_m3: bridge_volume,
        surrogate_coeff_m3_s: 0.0,
    }
}

fn merge_class<'a>(
    classes: impl Iterator<Item = (&'a ClassStats, f64)> + Clone,
    duration: f64,
    min_count: u64,
) -> ClassStats {
    let particle_time: f64 = classes.clone().map(|(c, t)| c.particles_mean * t).sum();
    let impacts: u64 = classes.clone().map(|(c, _)| c.impact_count).sum();
    let wall: u64 = classes.clone().map(|(c, _)| c.wall_impact_count).sum();
    let per = |n: u64| {
        if particle_time > 0.0 {
            n as f64 / particle_time
        } else {
            0.0
        }
    };
    ClassStats {
        particles_mean: if duration > 0.0 { particle_time / duration } else { 0.0 },
        impact_count: impacts,
        impact_freq_per_s: per(impacts),
        speed_quantiles_m_s: mixture_quantiles(
            classes
                .clone()
                .map(|(c, _)| (c.impact_count, c.speed_quantiles_m_s.as_slice())),
        ),
        covered: impacts >= min_count && particle_time > 0.0,
        wall_impact_count: wall,
        wall_impact_freq_per_s: per(wall),
        wall_speed_quantiles_m_s: mixture_quantiles(
            classes.map(|(c, _)| (c.wall_impact_count, c.wall_speed_quantiles_m_s.as_slice())),
        ),
    }
}

/// Quantiles at `p_k = k/(N_QUANTILES − 1)` of the count-weighted mixture of the distributions given by their
/// quantiles (runs without observations carry no weight; zeros when none has any).
pub fn mixture_quantiles<'a>(sets: impl Iterator<Item = (u64, &'a [f64])>) -> Vec<f64> {
    let sets: Vec<(f64, &[f64])> = sets
        .filter(|(n, q)| *n > 0 && q.len() == N_QUANTILES)
        .map(|(n, q)| (n as f64, q))
        .collect();
    let total: f64 = sets.iter().map(|s| s.0).sum();
    match sets.as_slice() {
        [] => return vec![0.0; N_QUANTILES],
        [(_, q)] => return q.to_vec(),
        _ => {}
    }
    let cdf = |u: f64| sets.iter().map(|(n, q)| n * quantile_cdf(q, u)).sum::<f64>() / total;
    // The mixture CDF is piecewise linear between the union of the runs' (spread) quantile points; invert it by
    // bisection on each target probability.
    let lo = sets.iter().map(|s| s.1[0]).fold(f64::INFINITY, f64::min);
    let hi = sets.iter().map(|s| s.1[N_QUANTILES - 1]).fold(0.0, f64::max);
    let (lo, hi) = (
        lo * (1.0 - 2.0 * super::TIE_SPREAD),
        hi * (1.0 + 2.0 * super::TIE_SPREAD),
    );
    (0..N_QUANTILES)
        .map(|k| {
            let p = k as f64 / (N_QUANTILES - 1) as f64;
            if k == 0 {
                return sets.iter().map(|s| s.1[0]).fold(f64::INFINITY, f64::min);
            }
            if k == N_QUANTILES - 1 {
                return sets.iter().map(|s| s.1[N_QUANTILES - 1]).fold(0.0, f64::max);
            }
            let (mut a, mut b) = (lo, hi);
            for _ in 0..100 {
                let m = 0.5 * (a + b);
                if cdf(m) < p {
                    a = m;
                } else {
                    b = m;
                }
            }
            0.5 * (a + b)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tables::ClassGrid;

    fn grid() -> ClassGrid {
        ClassGrid {
            volume_edges_m3: vec![1e-12, 2e-12, 4e-12],
            porosity_edges: vec![0.2, 0.6],
        }
    }

    #[test]
    fn pooled_counts_over_pooled_exposure() {
        let mut a = KernelTable::uniform(grid(), 2e-6, 10.0, 1.0);
        let mut b = KernelTable::uniform(grid(), 2e-6, 10.0, 3.0);
        // Run a saw only the small pair, run b only the large one: the merge covers both.
        a.pairs[2] = PairStats {
            count: 0,
            covered: false,
            collision_coeff_m3_s: 0.0,
            ..a.pairs[2].clone()
        };
        b.pairs[0] = PairStats {
            count: 0,
            covered: false,
            collision_coeff_m3_s: 0.0,
            ..b.pairs[0].clone()
        };
        b.pairs[1].count = 3000;
        b.pairs[1].exposure_s_per_m3 = 1000.0 / 2e-6;
        let m = merge(&[a.clone(), b.clone()], 20, 0.95, SurrogateSpec::None).unwrap();
        assert!(m.pairs[0].covered && m.pairs[2].covered);
        assert_eq!(m.pairs[0].collision_coeff_m3_s, 1000.0 / (2.0 * 500.0e6));
        // Pair 1: (1000 + 3000) / (2 · 5e8) = 4e-6.
        assert!((m.pairs[1].collision_coeff_m3_s - 4e-6).abs() < 1e-18);
        assert!(m.pairs[1].coeff_lo_m3_s < 4e-6 && 4e-6 < m.pairs[1].coeff_hi_m3_s);
        // Mixture of uniform speeds on [0, 1] (1000 counts) and [0, 3] (3000): P(u < 1) = (1000 + 1000)/4000.
        let q = &m.pairs[1].speed_quantiles_m_s;
        assert!((quantile_cdf(q, 1.0) - 0.5).abs() < 2e-3, "{}", quantile_cdf(q, 1.0));
        // The pair seen by one run keeps that run's distribution.
        assert_eq!(m.pairs[2].speed_quantiles_m_s, b.pairs[2].speed_quantiles_m_s);
        // Classes: impacts over particle-time.
        assert_eq!(m.classes[0].impact_count, 2000);
        assert!((m.classes[0].impact_freq_per_s - 2000.0 / 2.0).abs() < 1e-9);
        assert_eq!(m.dem_duration_s, 2.0);
        // Different grids are refused.
        let mut c = a.clone();
        c.grid.volume_edges_m3[2] = 5e-12;
        assert!(matches!(
            merge(&[a, c], 20, 0.95, SurrogateSpec::None),
            Err(TableError::GridMismatch { table: 1 })
        ));
    }

    #[test]
    fn mixture_of_identical_distributions_is_that_distribution() {
        let q: Vec<f64> = (0..N_QUANTILES).map(|k| 0.1 + 0.05 * (k as f64).powf(1.3)).collect();
        let m = mixture_quantiles([(10, q.as_slice()), (30, q.as_slice())].into_iter());
        for (a, b) in m.iter().zip(&q) {
            assert!((a / b - 1.0).abs() < 1e-9, "{a} vs {b}");
        }
    }
}
