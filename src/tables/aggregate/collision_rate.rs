//! Per unordered class pair: the collision-frequency coefficient with its Poisson interval from the count, the
//! normal impact-speed quantiles and liquid-bridge statistics of [`super::reduce`] (model.md §3.1, §4.1).
//!
//! `C_ab = n_ab V / (T N_a N_b)` (`a ≠ b`), `C_aa = 2 n_aa V / (T N_a²)`, i.e. `C = n / E` with the exposure
//! `E_ab = T N_a N_b / V` or `E_aa = T N_a² / (2V)` (s/m³); the `1 − α` interval is the Garwood interval of the
//! Poisson mean of `n` divided by `E` ([`crate::tables::poisson`]).
use crate::tables::PairStats;
use crate::tables::poisson::rate_interval;

/// Raw per-pair reduction from the events ([`super::reduce`]).
#[derive(Debug, Clone, PartialEq)]
pub(super) struct PairRow {
    pub a: u32,
    pub b: u32,
    pub count: u64,
    pub speed_quantiles: Vec<f64>,
    pub bridge_count: u64,
    pub bridge_volume_mean_m3: f64,
}

/// Exposure `E_ab` (s/m³) of the pair, see module docs.
pub(super) fn exposure(duration_s: f64, volume_m3: f64, n_a: f64, n_b: f64, same_class: bool) -> f64 {
    if same_class {
        duration_s * n_a * n_a / (2.0 * volume_m3)
    } else {
        duration_s * n_a * n_b / volume_m3
    }
}

/// Statistics of one pair from its raw reduction (or none) and its exposure.
pub(super) fn pair_stats(row: Option<&PairRow>, exposure: f64, min_count: u64, confidence: f64) -> PairStats {
    let count = row.map_or(0, |r| r.count);
    let (coeff, lo, hi) = rate_interval(count, exposure, confidence);
    PairStats {
        count,
        collision_coeff_m3_s: coeff,
        coeff_lo_m3_s: lo,
        coeff_hi_m3_s: hi,
        speed_quantiles_m_s: row.map_or_else(|| vec![0.0; crate::tables::N_QUANTILES], |r| r.speed_quantiles.clone()),
        covered: count >= min_count && exposure > 0.0,
        exposure_s_per_m3: exposure,
        bridge_count: row.map_or(0, |r| r.bridge_count),
        bridge_volume_mean_m3: row.map_or(0.0, |r| r.bridge_volume_mean_m3),
        surrogate_coeff_m3_s: 0.0,
    }
}
