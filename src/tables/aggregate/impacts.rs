//! Per class: impacts of its particles (particle–particle impacts counted for each partner inside the grid, plus
//! particle–wall impacts), impact frequency per particle `f_imp,a = n_a / (T N_a)` (model.md §3.2) and the
//! impact-speed distributions of all impacts and of wall impacts.
//!
//! A particle–particle impact whose partner lies outside the grid still counts for the partner inside it: the
//! impact happened to that particle (the pair itself is dropped from the pair statistics and reported).
use super::collision_rate::sorted_quantiles;
use super::scan::{CLASS_I, CLASS_J, FINITE, INSIDE, SPEED, STATUS_I, STATUS_J, WALL, collect, f64_lists, u32s, u64s};
use crate::tables::config::EngineChoice;
use crate::tables::{ClassStats, TableError};
use polars::prelude::*;

/// Raw per-class reduction from the events.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct ClassRow {
    pub class: u32,
    pub impacts: u64,
    pub wall_impacts: u64,
    pub speed_quantiles: Vec<f64>,
    pub wall_speed_quantiles: Vec<f64>,
}

/// One row per class with at least one impact, sorted by class.
pub(super) fn class_rows(lf: LazyFrame, engine: EngineChoice) -> Result<Vec<ClassRow>, TableError> {
    const Q: &str = "class_stats";
    let side_i = lf
        .clone()
        .filter(col(FINITE).and(col(STATUS_I).eq(lit(INSIDE))))
        .select([col(CLASS_I).alias("class"), col(SPEED), col(WALL)]);
    let side_j = lf
        .filter(col(FINITE).and(col(WALL).not()).and(col(STATUS_J).eq(lit(INSIDE))))
        .select([col(CLASS_J).alias("class"), col(SPEED), lit(false).alias(WALL)]);
    let q = concat([side_i, side_j], UnionArgs::default())
        .map_err(|source| TableError::Polars { query: Q, source })?
        .group_by([col("class")])
        .agg([
            len().cast(DataType::UInt64).alias("n"),
            col(WALL).cast(DataType::UInt64).sum().alias("n_wall"),
            col(SPEED).sort(SortOptions::default()).alias("speeds"),
            col(SPEED)
                .filter(col(WALL))
                .sort(SortOptions::default())
                .alias("wall_speeds"),
        ])
        .sort(["class"], SortMultipleOptions::default());
    let df = collect(q, engine, Q)?;
    let class = u32s(&df, "class", Q)?;
    let n = u64s(&df, "n", Q)?;
    let n_wall = u64s(&df, "n_wall", Q)?;
    let speeds = f64_lists(&df, "speeds", Q)?;
    let wall_speeds = f64_lists(&df, "wall_speeds", Q)?;
    Ok((0..df.height())
        .map(|k| ClassRow {
            class: class[k],
            impacts: n[k],
            wall_impacts: n_wall[k],
            speed_quantiles: sorted_quantiles(&speeds[k]),
            wall_speed_quantiles: sorted_quantiles(&wall_speeds[k]),
        })
        .collect())
}

/// Statistics of one class from its raw reduction (or none), its mean particle count and the window length.
pub(super) fn class_stats(row: Option<&ClassRow>, particles_mean: f64, duration_s: f64, min_count: u64) -> ClassStats {
    let impacts = row.map_or(0, |r| r.impacts);
    let wall = row.map_or(0, |r| r.wall_impacts);
    let per_particle = |n: u64| {
        if particles_mean > 0.0 {
            n as f64 / (duration_s * particles_mean)
        } else {
            0.0
        }
    };
    let zeros = || vec![0.0; crate::tables::N_QUANTILES];
    ClassStats {
        particles_mean,
        impact_count: impacts,
        impact_freq_per_s: per_particle(impacts),
        speed_quantiles_m_s: row.map_or_else(zeros, |r| r.speed_quantiles.clone()),
        covered: impacts >= min_count && particles_mean > 0.0,
        wall_impact_count: wall,
        wall_impact_freq_per_s: per_particle(wall),
        wall_speed_quantiles_m_s: row.map_or_else(zeros, |r| r.wall_speed_quantiles.clone()),
    }
}
