//! The shared front of every aggregation query: a lazy scan of the `collision_events` files with projection and
//! predicate pushdown (time window, element, axial slice) and re-binning of both partners onto the target grid
//! (the reductions are in [`super::reduce`]).
//!
//! Binning (model.md §2.1, §4.1): solid volume `v = (4/3) π r³ (1 − ε)` evaluated in the same order as
//! [`crate::tables::solid_volume`]; size class `k = #{interior edges e_m ≤ v}`, the same rule as
//! [`ClassGrid::locate`] (the last edge belongs to the last class); likewise for porosity.
use crate::tables::config::{AggregateConfig, AxialSelect, EngineChoice};
use crate::tables::{ClassGrid, FOUR_THIRDS_PI, TableError};
use polars::prelude::*;
use std::path::PathBuf;

/// Column names of the binned frame.
pub(super) const WALL: &str = "wall";
pub(super) const SPEED: &str = "v_n_first_m_s";
pub(super) const BRIDGE: &str = "bridge_formed";
pub(super) const BRIDGE_VOLUME: &str = "bridge_volume_m3";
pub(super) const FINITE: &str = "finite";
pub(super) const CLASS_I: &str = "class_i";
pub(super) const CLASS_J: &str = "class_j";
pub(super) const STATUS_I: &str = "status_i";
pub(super) const STATUS_J: &str = "status_j";

/// Side status codes: inside the grid, volume below / above it, volume inside but porosity outside.
pub(super) const INSIDE: i32 = 0;
pub(super) const BELOW: i32 = 1;
pub(super) const ABOVE: i32 = 2;
pub(super) const POROSITY_OUTSIDE: i32 = 3;

/// The time window and selection applied at the scan.
pub(super) struct Selection<'a> {
    pub config: &'a AggregateConfig,
    pub t0_s: f64,
    pub t1_s: f64,
}

/// Lazy frame of the selected events with columns `wall, v_n_first_m_s, bridge_formed, bridge_volume_m3, finite,
/// class_i, status_i, class_j, status_j`. `finite` is false when a radius, porosity or speed used is not finite;
/// classes are meaningful only where the status is [`INSIDE`] (and, for `j`, not for wall events).
/// With `rows = Some((offset, len))` only those rows of the (concatenated) files are read (slice pushdown into the
/// Parquet reader), before the selection.
pub(super) fn binned_events(
    paths: &[PathBuf],
    sel: &Selection,
    grid: &ClassGrid,
    rows: Option<(i64, IdxSize)>,
) -> Result<LazyFrame, TableError> {
    let lf = match rows {
        Some((offset, len)) => scan_all(paths)?.slice(offset, len),
        None => scan_all(paths)?,
    };
    let pred = predicate(sel);
    let finite = col("radius_i_m")
        .is_finite()
        .and(col("porosity_i").is_finite())
        .and(col(SPEED).is_finite())
        .and(col(WALL).or(col("radius_j_m").is_finite().and(col("porosity_j").is_finite())));
    let (vi, vj) = (volume("radius_i_m", "porosity_i"), volume("radius_j_m", "porosity_j"));
    let (ei, ej) = (col("porosity_i"), col("porosity_j"));
    Ok(lf.filter(pred).select([
        col(WALL),
        col(SPEED),
        col(BRIDGE),
        col(BRIDGE_VOLUME),
        finite.alias(FINITE),
        class_index(vi.clone(), ei.clone(), grid).alias(CLASS_I),
        status(vi, ei, grid).alias(STATUS_I),
        class_index(vj.clone(), ej.clone(), grid).alias(CLASS_J),
        status(vj, ej, grid).alias(STATUS_J),
    ]))
}

/// The concatenated lazy scan of `paths`.
fn scan_all(paths: &[PathBuf]) -> Result<LazyFrame, TableError> {
    let mut scans = Vec::with_capacity(paths.len());
    for p in paths {
        let s = p.to_str().ok_or_else(|| TableError::NonUtf8Path { path: p.clone() })?;
        let lf = LazyFrame::scan_parquet(PlRefPath::new(s), ScanArgsParquet::default())
            .map_err(|source| TableError::Polars { query: "scan", source })?;
        scans.push(lf);
    }
    if scans.len() == 1 {
        scans.pop().ok_or(TableError::NoEventFiles)
    } else {
        concat(scans, UnionArgs::default()).map_err(|source| TableError::Polars { query: "scan", source })
    }
}

/// The selection's filter: first touch in `[t0, t1)`, the screw element and the axial slice.
fn predicate(sel: &Selection) -> Expr {
    let t = col("t_first_s");
    let mut pred = t.clone().gt_eq(lit(sel.t0_s)).and(t.lt(lit(sel.t1_s)));
    if let Some(kind) = sel.config.element.kind() {
        pred = pred.and(col("element").eq(lit(kind.as_str())));
    }
    if let AxialSelect::Range { lo_m, hi_m } = sel.config.axial {
        let x = col("axial_position_m");
        pred = pred.and(x.clone().gt_eq(lit(lo_m)).and(x.lt(lit(hi_m))));
    }
    pred
}

/// Lazy frame of the selected events with a finite speed: `time_bin` (UInt64, the index of the first touch among
/// `n_bins` equal bins of `[t0, t1)`) and `speed_bin` (the impact-speed histogram's bin, [`super::histogram`]).
pub(super) fn timed_events(paths: &[PathBuf], sel: &Selection, n_bins: usize) -> Result<LazyFrame, TableError> {
    let width = (sel.t1_s - sel.t0_s) / n_bins as f64;
    let bin = ((col("t_first_s") - lit(sel.t0_s)) / lit(width))
        .floor()
        .cast(DataType::Int64)
        .clip(lit(0i64), lit(n_bins as i64 - 1))
        .cast(DataType::UInt64);
    Ok(scan_all(paths)?
        .filter(predicate(sel).and(col(SPEED).is_finite()))
        .select([
            bin.alias("time_bin"),
            super::histogram::speed_bin(col(SPEED)).alias("speed_bin"),
        ]))
}

/// `(4/3) π r³ (1 − ε)`, in the evaluation order of [`crate::tables::solid_volume`].
fn volume(radius: &str, porosity: &str) -> Expr {
    let r = col(radius);
    lit(FOUR_THIRDS_PI) * r.clone() * r.clone() * r * (lit(1.0) - col(porosity))
}

/// Cell index of `x` on `edges`: the number of interior edges `≤ x`.
fn cell_index(x: Expr, edges: &[f64]) -> Expr {
    let interior = edges.get(1..edges.len().saturating_sub(1)).unwrap_or_default();
    interior.iter().fold(lit(0u32), |acc, &e| {
        acc + x.clone().gt_eq(lit(e)).cast(DataType::UInt32)
    })
}

fn class_index(v: Expr, eps: Expr, grid: &ClassGrid) -> Expr {
    // The explicit cast matters for one-class grids, where the expression is a literal of dynamic integer type.
    (cell_index(v, &grid.volume_edges_m3) * lit(grid.n_porosity() as u32) + cell_index(eps, &grid.porosity_edges))
        .cast(DataType::UInt32)
}

fn status(v: Expr, eps: Expr, grid: &ClassGrid) -> Expr {
    let (ve, pe) = (&grid.volume_edges_m3, &grid.porosity_edges);
    let (v_lo, v_hi) = (ve[0], ve[ve.len() - 1]);
    let (p_lo, p_hi) = (pe[0], pe[pe.len() - 1]);
    when(v.clone().lt(lit(v_lo)))
        .then(lit(BELOW))
        .when(v.gt(lit(v_hi)))
        .then(lit(ABOVE))
        .when(eps.clone().lt(lit(p_lo)).or(eps.gt(lit(p_hi))))
        .then(lit(POROSITY_OUTSIDE))
        .otherwise(lit(INSIDE))
}

/// Number of rows of a Parquet file (from its metadata).
pub(super) fn row_count(path: &std::path::Path) -> Result<u64, TableError> {
    const Q: &str = "row_count";
    let s = path.to_str().ok_or_else(|| TableError::NonUtf8Path {
        path: path.to_path_buf(),
    })?;
    let df = LazyFrame::scan_parquet(PlRefPath::new(s), ScanArgsParquet::default())
        .map_err(|source| TableError::Polars { query: Q, source })?
        .select([len().cast(DataType::UInt64).alias("n")])
        .collect()
        .map_err(|source| TableError::Polars { query: Q, source })?;
    let err = || TableError::ResultColumn { query: Q, column: "n" };
    df.column("n")
        .map_err(|_| err())?
        .u64()
        .map_err(|_| err())?
        .get(0)
        .ok_or_else(err)
}

/// Runs a query on the chosen engine.
pub(super) fn collect(lf: LazyFrame, engine: EngineChoice, query: &'static str) -> Result<DataFrame, TableError> {
    let engine = match engine {
        EngineChoice::Streaming => Engine::Streaming,
        EngineChoice::InMemory => Engine::InMemory,
    };
    lf.collect_with_engine(engine)
        .map(|r| r.unwrap_single())
        .map_err(|source| TableError::Polars { query, source })
}
