//! Schemas of the kernel-table files (SI units, unit suffix in the column name):
//! `kernel_table` (one row per unordered class pair `a ≤ b`, covered or not, in [`super::KernelTable::pair_index`]
//! order) and `kernel_classes` (one row per class). Quantile columns `qKK_m_s` hold the normal impact-speed
//! quantile at `p = KK/20` (linear interpolation between order statistics, [`super::N_QUANTILES`] = 21), derived
//! from a fixed log-spaced speed histogram with a relative resolution of 0.50 % (200 bins per e-fold, see
//! [`super::aggregate::SPEED_BIN_RELATIVE_WIDTH`]; exact at p = 0 and 1).
//!
//! Key-value metadata (both files, [`super::io`]): the grid edges as JSON, DEM volume and duration, `min_count`,
//! the surrogate (JSON, including its cross-validated RMSE of `ln C`) and the provenance pairs (DEM stage cache
//! key and parameters, the aggregation parameters) as JSON, the speed-quantile resolution
//! (`speed_quantile_resolution`), besides the schema name and version.
//!
//! Version 2: quantiles from the bounded-memory speed histogram (version 1: from all speeds in memory).
use crate::core::schema::{DType::*, TableSchema, col};

/// Version of both kernel-table schemas (bump on any column or metadata change).
pub const SCHEMA_VERSION: u32 = 2;

pub static KERNEL_TABLE: TableSchema = TableSchema {
    name: "kernel_table",
    version: SCHEMA_VERSION,
    description: "Collision statistics per unordered class pair (a <= b) of the PBM size x porosity grid, from DEM \
                  collision events: count, exposure, collision-frequency coefficient C_ab with its Poisson interval, \
                  normal impact-speed quantiles (log-spaced histogram, relative resolution 0.5 %), liquid-bridge \
                  statistics, coverage and surrogate fill.",
    columns: &[
        col(
            "class_a",
            UInt32,
            "",
            "flattened class a = size_class_a * n_porosity + porosity_class_a (a <= b)",
        ),
        col("class_b", UInt32, "", "flattened class b"),
        col("size_class_a", UInt32, "", "size class of a"),
        col("porosity_class_a", UInt32, "", "porosity class of a"),
        col("size_class_b", UInt32, "", "size class of b"),
        col("porosity_class_b", UInt32, "", "porosity class of b"),
        col("volume_lo_a_m3", Float64, "m3", "lower solid-volume edge of class a"),
        col("volume_hi_a_m3", Float64, "m3", "upper solid-volume edge of class a"),
        col("porosity_lo_a", Float64, "1", "lower porosity edge of class a"),
        col("porosity_hi_a", Float64, "1", "upper porosity edge of class a"),
        col("volume_lo_b_m3", Float64, "m3", "lower solid-volume edge of class b"),
        col("volume_hi_b_m3", Float64, "m3", "upper solid-volume edge of class b"),
        col("porosity_lo_b", Float64, "1", "lower porosity edge of class b"),
        col("porosity_hi_b", Float64, "1", "upper porosity edge of class b"),
        col(
            "count",
            UInt64,
            "",
            "collisions (new contacts) between classes a and b in the window",
        ),
        col(
            "exposure_s_per_m3",
            Float64,
            "s/m3",
            "pair exposure T N_a N_b / V (a != b), T N_a^2 / (2V) (a = b)",
        ),
        col(
            "collision_coeff_m3_s",
            Float64,
            "m3/s",
            "collision-frequency coefficient C_ab = count / exposure",
        ),
        col(
            "coeff_lo_m3_s",
            Float64,
            "m3/s",
            "lower bound of the Poisson (Garwood) confidence interval of C_ab",
        ),
        col(
            "coeff_hi_m3_s",
            Float64,
            "m3/s",
            "upper bound of the Poisson (Garwood) confidence interval of C_ab",
        ),
        col("bridge_count", UInt64, "", "collisions that formed a liquid bridge"),
        col(
            "bridge_fraction",
            Float64,
            "1",
            "bridge_count / count (0 without collisions)",
        ),
        col(
            "bridge_volume_mean_m3",
            Float64,
            "m3",
            "mean liquid-bridge volume of the bridge-forming collisions",
        ),
        col("q00_m_s", Float64, "m/s", "normal impact speed quantile p = 0.00"),
        col("q01_m_s", Float64, "m/s", "normal impact speed quantile p = 0.05"),
        col("q02_m_s", Float64, "m/s", "normal impact speed quantile p = 0.10"),
        col("q03_m_s", Float64, "m/s", "normal impact speed quantile p = 0.15"),
        col("q04_m_s", Float64, "m/s", "normal impact speed quantile p = 0.20"),
        col("q05_m_s", Float64, "m/s", "normal impact speed quantile p = 0.25"),
        col("q06_m_s", Float64, "m/s", "normal impact speed quantile p = 0.30"),
        col("q07_m_s", Float64, "m/s", "normal impact speed quantile p = 0.35"),
        col("q08_m_s", Float64, "m/s", "normal impact speed quantile p = 0.40"),
        col("q09_m_s", Float64, "m/s", "normal impact speed quantile p = 0.45"),
        col("q10_m_s", Float64, "m/s", "normal impact speed quantile p = 0.50"),
        col("q11_m_s", Float64, "m/s", "normal impact speed quantile p = 0.55"),
        col("q12_m_s", Float64, "m/s", "normal impact speed quantile p = 0.60"),
        col("q13_m_s", Float64, "m/s", "normal impact speed quantile p = 0.65"),
        col("q14_m_s", Float64, "m/s", "normal impact speed quantile p = 0.70"),
        col("q15_m_s", Float64, "m/s", "normal impact speed quantile p = 0.75"),
        col("q16_m_s", Float64, "m/s", "normal impact speed quantile p = 0.80"),
        col("q17_m_s", Float64, "m/s", "normal impact speed quantile p = 0.85"),
        col("q18_m_s", Float64, "m/s", "normal impact speed quantile p = 0.90"),
        col("q19_m_s", Float64, "m/s", "normal impact speed quantile p = 0.95"),
        col("q20_m_s", Float64, "m/s", "normal impact speed quantile p = 1.00"),
        col("covered", Boolean, "", "count >= min_count and both classes populated"),
        col(
            "surrogate_coeff_m3_s",
            Float64,
            "m3/s",
            "surrogate prediction of C_ab (0 without a fitted surrogate)",
        ),
    ],
};

pub static KERNEL_CLASSES: TableSchema = TableSchema {
    name: "kernel_classes",
    version: SCHEMA_VERSION,
    description: "Impact statistics per class of the PBM size x porosity grid (particle-particle impacts counted \
                  for both partners, plus particle-wall impacts): counts, frequency per particle, speed quantiles.",
    columns: &[
        col(
            "class",
            UInt32,
            "",
            "flattened class = size_class * n_porosity + porosity_class",
        ),
        col("size_class", UInt32, "", "size class"),
        col("porosity_class", UInt32, "", "porosity class"),
        col("volume_lo_m3", Float64, "m3", "lower solid-volume edge"),
        col("volume_hi_m3", Float64, "m3", "upper solid-volume edge"),
        col("porosity_lo", Float64, "1", "lower porosity edge"),
        col("porosity_hi", Float64, "1", "upper porosity edge"),
        col(
            "particles_mean",
            Float64,
            "1",
            "mean number of DEM particles of the class over the window",
        ),
        col(
            "impact_count",
            UInt64,
            "",
            "impacts of particles of the class (particle and wall partners)",
        ),
        col("impact_freq_per_s", Float64, "1/s", "impacts per particle per second"),
        col(
            "wall_impact_count",
            UInt64,
            "",
            "particle-wall impacts of particles of the class",
        ),
        col(
            "wall_impact_freq_per_s",
            Float64,
            "1/s",
            "wall impacts per particle per second",
        ),
        col(
            "q00_m_s",
            Float64,
            "m/s",
            "normal impact speed (all impacts) quantile p = 0.00",
        ),
        col(
            "q01_m_s",
            Float64,
            "m/s",
            "normal impact speed (all impacts) quantile p = 0.05",
        ),
        col(
            "q02_m_s",
            Float64,
            "m/s",
            "normal impact speed (all impacts) quantile p = 0.10",
        ),
        col(
            "q03_m_s",
            Float64,
            "m/s",
            "normal impact speed (all impacts) quantile p = 0.15",
        ),
        col(
            "q04_m_s",
            Float64,
            "m/s",
            "normal impact speed (all impacts) quantile p = 0.20",
        ),
        col(
            "q05_m_s",
            Float64,
            "m/s",
            "normal impact speed (all impacts) quantile p = 0.25",
        ),
        col(
            "q06_m_s",
            Float64,
            "m/s",
            "normal impact speed (all impacts) quantile p = 0.30",
        ),
        col(
            "q07_m_s",
            Float64,
            "m/s",
            "normal impact speed (all impacts) quantile p = 0.35",
        ),
        col(
            "q08_m_s",
            Float64,
            "m/s",
            "normal impact speed (all impacts) quantile p = 0.40",
        ),
        col(
            "q09_m_s",
            Float64,
            "m/s",
            "normal impact speed (all impacts) quantile p = 0.45",
        ),
        col(
            "q10_m_s",
            Float64,
            "m/s",
            "normal impact speed (all impacts) quantile p = 0.50",
        ),
        col(
            "q11_m_s",
            Float64,
            "m/s",
            "normal impact speed (all impacts) quantile p = 0.55",
        ),
        col(
            "q12_m_s",
            Float64,
            "m/s",
            "normal impact speed (all impacts) quantile p = 0.60",
        ),
        col(
            "q13_m_s",
            Float64,
            "m/s",
            "normal impact speed (all impacts) quantile p = 0.65",
        ),
        col(
            "q14_m_s",
            Float64,
            "m/s",
            "normal impact speed (all impacts) quantile p = 0.70",
        ),
        col(
            "q15_m_s",
            Float64,
            "m/s",
            "normal impact speed (all impacts) quantile p = 0.75",
        ),
        col(
            "q16_m_s",
            Float64,
            "m/s",
            "normal impact speed (all impacts) quantile p = 0.80",
        ),
        col(
            "q17_m_s",
            Float64,
            "m/s",
            "normal impact speed (all impacts) quantile p = 0.85",
        ),
        col(
            "q18_m_s",
            Float64,
            "m/s",
            "normal impact speed (all impacts) quantile p = 0.90",
        ),
        col(
            "q19_m_s",
            Float64,
            "m/s",
            "normal impact speed (all impacts) quantile p = 0.95",
        ),
        col(
            "q20_m_s",
            Float64,
            "m/s",
            "normal impact speed (all impacts) quantile p = 1.00",
        ),
        col("wq00_m_s", Float64, "m/s", "normal wall-impact speed quantile p = 0.00"),
        col("wq01_m_s", Float64, "m/s", "normal wall-impact speed quantile p = 0.05"),
        col("wq02_m_s", Float64, "m/s", "normal wall-impact speed quantile p = 0.10"),
        col("wq03_m_s", Float64, "m/s", "normal wall-impact speed quantile p = 0.15"),
        col("wq04_m_s", Float64, "m/s", "normal wall-impact speed quantile p = 0.20"),
        col("wq05_m_s", Float64, "m/s", "normal wall-impact speed quantile p = 0.25"),
        col("wq06_m_s", Float64, "m/s", "normal wall-impact speed quantile p = 0.30"),
        col("wq07_m_s", Float64, "m/s", "normal wall-impact speed quantile p = 0.35"),
        col("wq08_m_s", Float64, "m/s", "normal wall-impact speed quantile p = 0.40"),
        col("wq09_m_s", Float64, "m/s", "normal wall-impact speed quantile p = 0.45"),
        col("wq10_m_s", Float64, "m/s", "normal wall-impact speed quantile p = 0.50"),
        col("wq11_m_s", Float64, "m/s", "normal wall-impact speed quantile p = 0.55"),
        col("wq12_m_s", Float64, "m/s", "normal wall-impact speed quantile p = 0.60"),
        col("wq13_m_s", Float64, "m/s", "normal wall-impact speed quantile p = 0.65"),
        col("wq14_m_s", Float64, "m/s", "normal wall-impact speed quantile p = 0.70"),
        col("wq15_m_s", Float64, "m/s", "normal wall-impact speed quantile p = 0.75"),
        col("wq16_m_s", Float64, "m/s", "normal wall-impact speed quantile p = 0.80"),
        col("wq17_m_s", Float64, "m/s", "normal wall-impact speed quantile p = 0.85"),
        col("wq18_m_s", Float64, "m/s", "normal wall-impact speed quantile p = 0.90"),
        col("wq19_m_s", Float64, "m/s", "normal wall-impact speed quantile p = 0.95"),
        col("wq20_m_s", Float64, "m/s", "normal wall-impact speed quantile p = 1.00"),
        col(
            "covered",
            Boolean,
            "",
            "impact_count >= min_count and the class is populated",
        ),
    ],
};

/// Every table the `tables` stage writes.
pub static ALL_SCHEMAS: &[&TableSchema] = &[&KERNEL_TABLE, &KERNEL_CLASSES];

/// Names of the speed-quantile columns `q00_m_s` … `q20_m_s` (pairs and classes).
pub const SPEED_QUANTILE_COLUMNS: [&str; super::N_QUANTILES] = [
    "q00_m_s", "q01_m_s", "q02_m_s", "q03_m_s", "q04_m_s", "q05_m_s", "q06_m_s", "q07_m_s", "q08_m_s", "q09_m_s",
    "q10_m_s", "q11_m_s", "q12_m_s", "q13_m_s", "q14_m_s", "q15_m_s", "q16_m_s", "q17_m_s", "q18_m_s", "q19_m_s",
    "q20_m_s",
];

/// Names of the wall-impact speed-quantile columns `wq00_m_s` … `wq20_m_s` (classes).
pub const WALL_QUANTILE_COLUMNS: [&str; super::N_QUANTILES] = [
    "wq00_m_s", "wq01_m_s", "wq02_m_s", "wq03_m_s", "wq04_m_s", "wq05_m_s", "wq06_m_s", "wq07_m_s", "wq08_m_s",
    "wq09_m_s", "wq10_m_s", "wq11_m_s", "wq12_m_s", "wq13_m_s", "wq14_m_s", "wq15_m_s", "wq16_m_s", "wq17_m_s",
    "wq18_m_s", "wq19_m_s", "wq20_m_s",
];

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tables::N_QUANTILES;

    #[test]
    fn schemas_are_consistent() {
        for s in ALL_SCHEMAS {
            let mut names: Vec<&str> = s.columns.iter().map(|c| c.name).collect();
            let n = names.len();
            names.sort_unstable();
            names.dedup();
            assert_eq!(names.len(), n, "duplicate column in {}", s.name);
        }
        for (k, name) in SPEED_QUANTILE_COLUMNS.iter().enumerate() {
            let c = KERNEL_TABLE.column(name).unwrap();
            assert!(
                c.meaning
                    .ends_with(&format!("{:.2}", k as f64 / (N_QUANTILES - 1) as f64))
            );
            assert!(KERNEL_CLASSES.column(name).is_some());
            assert!(KERNEL_CLASSES.column(WALL_QUANTILE_COLUMNS[k]).is_some());
        }
        assert_eq!(KERNEL_TABLE.columns.len(), 22 + N_QUANTILES + 2);
        assert_eq!(KERNEL_CLASSES.columns.len(), 12 + 2 * N_QUANTILES + 1);
    }
}
