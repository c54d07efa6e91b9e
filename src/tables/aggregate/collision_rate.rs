//! Per unordered class pair: collision count, normal impact-speed distribution and liquid-bridge statistics
//! (model.md §3.1, §4.1), and the collision-frequency coefficient with its Poisson interval.
//!
//! `C_ab = n_ab V / (T N_a N_b)` (`a ≠ b`), `C_aa = 2 n_aa V / (T N_a²)`, i.e. `C = n / E` with the exposure
//! `E_ab = T N_a N_b / V` or `E_aa = T N_a² / (2V)` (s/m³); the `1 − α` interval is the Garwood interval of the
//! Poisson mean of `n` divided by `E` ([`crate::tables::poisson`]).
use super::scan::{
    BRIDGE, BRIDGE_VOLUME, CLASS_I, CLASS_J, FINITE, INSIDE, SPEED, STATUS_I, STATUS_J, WALL, collect, f64_lists, u32s,
    u64s,
};
use crate::tables::config::EngineChoice;
use crate::tables::poisson::garwood_interval;
use crate::tables::{PairStats, TableError};
use polars::prelude::*;

/// Raw per-pair reduction from the events.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct PairRow {
    pub a: u32,
    pub b: u32,
    pub count: u64,
    pub speed_quantiles: Vec<f64>,
    pub bridge_count: u64,
    pub bridge_volume_mean_m3: f64,
}

/// One row per observed pair `(a ≤ b)`, sorted by `(a, b)`. Speeds and bridge volumes are collected per group
/// sorted ascending, so quantiles and sums do not depend on the order polars delivers rows in.
pub(super) fn pair_rows(lf: LazyFrame, engine: EngineChoice) -> Result<Vec<PairRow>, TableError> {
    const Q: &str = "pair_stats";
    let (ci, cj) = (col(CLASS_I), col(CLASS_J));
    let lo = when(ci.clone().lt_eq(cj.clone()))
        .then(ci.clone())
        .otherwise(cj.clone());
    let hi = when(ci.clone().lt_eq(cj.clone())).then(cj).otherwise(ci);
    let q = lf
        .filter(
            col(FINITE)
                .and(col(WALL).not())
                .and(col(STATUS_I).eq(lit(INSIDE)))
                .and(col(STATUS_J).eq(lit(INSIDE))),
        )
        .select([
            lo.alias("a"),
            hi.alias("b"),
            col(SPEED),
            col(BRIDGE),
            col(BRIDGE_VOLUME),
        ])
        .group_by([col("a"), col("b")])
        .agg([
            len().cast(DataType::UInt64).alias("n"),
            col(BRIDGE).cast(DataType::UInt64).sum().alias("bridges"),
            col(SPEED).sort(SortOptions::default()).alias("speeds"),
            col(BRIDGE_VOLUME)
                .filter(col(BRIDGE))
                .sort(SortOptions::default())
                .alias("bridge_volumes"),
        ])
        .sort(["a", "b"], SortMultipleOptions::default());
    let df = collect(q, engine, Q)?;
    let a = u32s(&df, "a", Q)?;
    let b = u32s(&df, "b", Q)?;
    let n = u64s(&df, "n", Q)?;
    let bridges = u64s(&df, "bridges", Q)?;
    let speeds = f64_lists(&df, "speeds", Q)?;
    let volumes = f64_lists(&df, "bridge_volumes", Q)?;
    Ok((0..df.height())
        .map(|k| PairRow {
            a: a[k],
            b: b[k],
            count: n[k],
            speed_quantiles: sorted_quantiles(&speeds[k]),
            bridge_count: bridges[k],
            bridge_volume_mean_m3: sorted_mean(&volumes[k]),
        })
        .collect())
}

/// Quantiles at `p = k/(N_QUANTILES − 1)` of ascending data, linear between order statistics (position
/// `p (n − 1)`, the "linear" / type-7 definition, matching [`crate::tables::quantile_cdf`]); zeros for no data.
pub(crate) fn sorted_quantiles(x: &[f64]) -> Vec<f64> {
    let m = crate::tables::N_QUANTILES;
    if x.is_empty() {
        return vec![0.0; m];
    }
    (0..m)
        .map(|k| {
            // Position k (n − 1) / (m − 1) split exactly in integer arithmetic.
            let num = k * (x.len() - 1);
            let lo = num / (m - 1);
            let frac = (num % (m - 1)) as f64 / (m - 1) as f64;
            match x.get(lo + 1) {
                Some(&next) if frac > 0.0 => x[lo] + frac * (next - x[lo]),
                _ => x[lo],
            }
        })
        .collect()
}

/// Mean of ascending data summed in order (deterministic); 0 for no data.
pub(crate) fn sorted_mean(x: &[f64]) -> f64 {
    if x.is_empty() {
        0.0
    } else {
        x.iter().sum::<f64>() / x.len() as f64
    }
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
    let (lo, hi) = garwood_interval(count, confidence);
    let per = |x: f64| if exposure > 0.0 { x / exposure } else { 0.0 };
    PairStats {
        count,
        collision_coeff_m3_s: per(count as f64),
        coeff_lo_m3_s: per(lo),
        coeff_hi_m3_s: per(hi),
        speed_quantiles_m_s: row.map_or_else(|| vec![0.0; crate::tables::N_QUANTILES], |r| r.speed_quantiles.clone()),
        covered: count >= min_count && exposure > 0.0,
        exposure_s_per_m3: exposure,
        bridge_count: row.map_or(0, |r| r.bridge_count),
        bridge_volume_mean_m3: row.map_or(0.0, |r| r.bridge_volume_mean_m3),
        surrogate_coeff_m3_s: 0.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_of_ordered_data() {
        let x: Vec<f64> = (0..=100).map(f64::from).collect();
        let q = sorted_quantiles(&x);
        for (k, v) in q.iter().enumerate() {
            assert_eq!(*v, 5.0 * k as f64);
        }
        assert_eq!(sorted_quantiles(&[2.5]), vec![2.5; crate::tables::N_QUANTILES]);
        let two = sorted_quantiles(&[1.0, 3.0]);
        assert_eq!((two[0], two[10], two[20]), (1.0, 2.0, 3.0));
    }
}
