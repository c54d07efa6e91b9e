//! The aggregation's reductions, in chunks of [`CHUNK_ROWS`] events (binned by a streaming query, grouped in
//! memory, merged exactly), so that memory is bounded by the chunk, the grid and the speed histogram, not by the
//! number of events (issue #7). Two groupings per chunk:
//!
//! 1. one row per `(kind, side a, side b, speed bin)` with count, bridge count and exact speed extremes, from which
//!    the [`BinningReport`], the per-pair rows ([`PairRow`]) and the per-class rows ([`ClassRow`]) are folded in
//!    Rust; a *side* is the partner's class when it lies inside the grid, otherwise a code for why not
//!    (volume below / above, porosity outside, wall partner), and the pair is unordered (`a = min`, `b = max`);
//! 2. one row per `(pair, binary exponent e)` of the bridge volumes, summing the integer mantissas
//!    `m = round(v 2^{32−e})` so that the mean bridge volume `Σ m 2^{e−32} / n` does not depend on the order rows
//!    arrive in (relative rounding below 2^-32 per volume).
//!
//! All four key fields are packed into one `UInt64` (`kind << 60 | a << 40 | b << 20 | bin`) for a fast hash
//! `group_by`; results are sorted by key, counts are integers and extremes are min/max, so the reduction is
//! bit-identical for any thread count and either engine.
use super::BinningReport;
use super::collision_rate::PairRow;
use super::histogram::{Bin, histogram_quantiles, speed_bin};
use super::impacts::ClassRow;
use super::scan::{
    self, BRIDGE, BRIDGE_VOLUME, CLASS_I, CLASS_J, FINITE, INSIDE, SPEED, STATUS_I, STATUS_J, Selection, WALL, collect,
};
use crate::tables::ClassGrid;
use crate::tables::TableError;
use crate::tables::config::EngineChoice;
use polars::prelude::*;
use std::collections::BTreeMap;

/// Side codes at and above this are not classes: `CODE_BASE + status` for a side outside the grid.
pub(super) const CODE_BASE: u64 = (1 << 20) - 8;
/// Side code of the wall partner of a particle–wall event.
const WALL_SIDE: u64 = (1 << 20) - 1;
const MASK20: u64 = (1 << 20) - 1;
/// Event kinds in the packed key (0 = not finite).
const KIND_PARTICLE: u64 = 1;
const KIND_WALL: u64 = 2;
/// Mantissa bits of the bridge-volume sums and the offset of the stored exponent.
const MANTISSA_BITS: i32 = 32;
const EXP_OFFSET: i64 = 2048;

/// Everything the table needs from the events.
pub(super) struct Reduction {
    pub report: BinningReport,
    /// Observed pairs sorted by `(a, b)`.
    pub pairs: Vec<PairRow>,
    /// Classes with at least one impact, sorted by class.
    pub classes: Vec<ClassRow>,
}

#[derive(Default)]
struct PairAcc {
    count: u64,
    bridges: u64,
    bins: Vec<Bin>,
}

#[derive(Default)]
struct ClassAcc {
    impacts: u64,
    wall: u64,
    all: BTreeMap<u64, Bin>,
    wall_bins: BTreeMap<u64, Bin>,
}

/// Side code of partner `i` or `j` (see module docs).
fn side(class: &str, status: &str) -> Expr {
    when(col(status).eq(lit(INSIDE)))
        .then(col(class).cast(DataType::UInt64))
        .otherwise(col(status).cast(DataType::UInt64) + lit(CODE_BASE))
}

fn lo_hi(x: Expr, y: Expr) -> (Expr, Expr) {
    let le = x.clone().lt_eq(y.clone());
    (
        when(le.clone()).then(x.clone()).otherwise(y.clone()),
        when(le).then(y).otherwise(x),
    )
}

/// Rows read per chunk: each chunk is binned by a streaming query and reduced in memory, and the partial results
/// (integer counts and sums, min/max) are merged exactly, so memory is bounded by the chunk and the group count.
/// (polars' streaming `group_by` keeps rows of keys outside its small hot table in memory until the end, i.e. memory
/// linear in the events for the ~10⁶ groups of a fine histogram; chunking avoids that.)
pub(super) const CHUNK_ROWS: u64 = 1 << 22;

/// Merged histogram group: count, bridge count, speed extremes.
#[derive(Clone, Copy)]
struct HistAcc {
    n: u64,
    bridges: u64,
    min: f64,
    max: f64,
}

/// Runs the reduction over every file in chunks of [`CHUNK_ROWS`] rows and folds the merged results.
pub(super) fn reduce(
    paths: &[std::path::PathBuf],
    sel: &Selection,
    grid: &ClassGrid,
    engine: EngineChoice,
) -> Result<Reduction, TableError> {
    let n_classes = grid.n_classes();
    if n_classes as u64 >= CODE_BASE {
        return Err(TableError::TooManyClasses {
            classes: n_classes,
            max: CODE_BASE as usize - 1,
        });
    }
    let mut hist: BTreeMap<u64, HistAcc> = BTreeMap::new();
    let mut bridges: BTreeMap<u64, (u64, u64)> = BTreeMap::new();
    for path in paths {
        let rows = scan::row_count(path)?;
        let mut offset = 0u64;
        loop {
            let len = CHUNK_ROWS.min(rows - offset);
            let lf = scan::binned_events(
                std::slice::from_ref(path),
                sel,
                grid,
                Some((offset as i64, len as IdxSize)),
            )?;
            reduce_chunk(lf, engine, &mut hist, &mut bridges)?;
            offset += len;
            if offset >= rows {
                break;
            }
        }
    }
    let rows: Vec<HistRow> = hist
        .into_iter()
        .map(|(key, h)| HistRow {
            key,
            n: h.n,
            bridges: h.bridges,
            min: h.min,
            max: h.max,
        })
        .collect();
    Ok(fold(&rows, &bridge_means(&bridges)))
}

/// One histogram group: packed key, count, bridge count, speed extremes.
struct HistRow {
    key: u64,
    n: u64,
    bridges: u64,
    min: f64,
    max: f64,
}

/// Bins one chunk (streaming or in-memory engine, as configured), then groups it in memory and merges the groups.
fn reduce_chunk(
    lf: LazyFrame,
    engine: EngineChoice,
    hist: &mut BTreeMap<u64, HistAcc>,
    bridges: &mut BTreeMap<u64, (u64, u64)>,
) -> Result<(), TableError> {
    const Q: &str = "speed_histogram";
    const QB: &str = "bridge_volumes";
    let si = side(CLASS_I, STATUS_I);
    let sj = when(col(WALL)).then(lit(WALL_SIDE)).otherwise(side(CLASS_J, STATUS_J));
    let (a, b) = lo_hi(si, sj);
    let kind = when(col(WALL))
        .then(lit(KIND_WALL << 60))
        .otherwise(lit(KIND_PARTICLE << 60));
    let packed = kind + a.clone() * lit(1u64 << 40) + b.clone() * lit(1u64 << 20) + speed_bin(col(SPEED));
    let key = when(col(FINITE)).then(packed).otherwise(lit(0u64)).alias("key");

    // Bridge volumes: binary exponent e and integer mantissa m = round(v 2^{32−e}) (module docs).
    let v = col(BRIDGE_VOLUME);
    let positive = v.clone().gt(lit(0.0));
    let e = when(positive.clone())
        .then(v.clone().log(lit(2.0)).floor().clip(lit(-1074.0), lit(1023.0)))
        .otherwise(lit(0.0));
    let m = when(positive)
        .then((v.clone() * lit(2.0).pow(lit(f64::from(MANTISSA_BITS)) - e.clone()) + lit(0.5)).floor())
        .otherwise(lit(0.0))
        .cast(DataType::UInt64);
    let bkey =
        a * lit(1u64 << 40) + b * lit(1u64 << 20) + (e.cast(DataType::Int64) + lit(EXP_OFFSET)).cast(DataType::UInt64);
    let bridge_ok = col(FINITE)
        .and(col(WALL).not())
        .and(col(BRIDGE))
        .and(v.is_finite())
        .and(col(STATUS_I).eq(lit(INSIDE)))
        .and(col(STATUS_J).eq(lit(INSIDE)));
    let chunk = collect(
        lf.select([
            key,
            col(SPEED),
            col(BRIDGE),
            bridge_ok.alias("bridge_ok"),
            bkey.alias("bkey"),
            m.alias("m"),
        ]),
        engine,
        Q,
    )?;

    let df = collect(
        chunk.clone().lazy().group_by([col("key")]).agg([
            len().cast(DataType::UInt64).alias("n"),
            col(BRIDGE).cast(DataType::UInt64).sum().alias("bridges"),
            col(SPEED).min().alias("min"),
            col(SPEED).max().alias("max"),
        ]),
        EngineChoice::InMemory,
        Q,
    )?;
    let key = u64s(&df, "key", Q)?;
    let n = u64s(&df, "n", Q)?;
    let nb = u64s(&df, "bridges", Q)?;
    // Extremes are null only for the non-finite group (key 0), whose speeds are never used.
    let min = f64s_or_nan(&df, "min", Q)?;
    let max = f64s_or_nan(&df, "max", Q)?;
    for k in 0..df.height() {
        let h = HistAcc {
            n: n[k],
            bridges: nb[k],
            min: min[k],
            max: max[k],
        };
        hist.entry(key[k])
            .and_modify(|x| {
                x.n += h.n;
                x.bridges += h.bridges;
                x.min = x.min.min(h.min);
                x.max = x.max.max(h.max);
            })
            .or_insert(h);
    }

    let df = collect(
        chunk
            .lazy()
            .filter(col("bridge_ok"))
            .group_by([col("bkey")])
            .agg([len().cast(DataType::UInt64).alias("n"), col("m").sum().alias("m_sum")]),
        EngineChoice::InMemory,
        QB,
    )?;
    let key = u64s(&df, "bkey", QB)?;
    let n = u64s(&df, "n", QB)?;
    let m_sum = u64s(&df, "m_sum", QB)?;
    for k in 0..df.height() {
        let x = bridges.entry(key[k]).or_default();
        x.0 += n[k];
        x.1 += m_sum[k];
    }
    Ok(())
}

/// `(a, b) → mean bridge volume` from the merged `(pair, exponent) → (n, Σ m)` groups, summed in key order.
fn bridge_means(groups: &BTreeMap<u64, (u64, u64)>) -> BTreeMap<(u64, u64), f64> {
    let mut sums: BTreeMap<(u64, u64), (f64, u64)> = BTreeMap::new();
    for (&key, &(n, m_sum)) in groups {
        let (a, b) = ((key >> 40) & MASK20, (key >> 20) & MASK20);
        let e = (key & MASK20) as i64 - EXP_OFFSET;
        let s = sums.entry((a, b)).or_default();
        s.0 += m_sum as f64 * 2f64.powi(e as i32 - MANTISSA_BITS);
        s.1 += n;
    }
    sums.into_iter().map(|(p, (s, n))| (p, s / n as f64)).collect()
}

/// Folds the histogram groups (sorted by key) into the report, pair rows and class rows.
fn fold(rows: &[HistRow], bridge_means: &BTreeMap<(u64, u64), f64>) -> Reduction {
    let mut report = BinningReport::default();
    let mut pairs: BTreeMap<(u64, u64), PairAcc> = BTreeMap::new();
    let mut classes: BTreeMap<u64, ClassAcc> = BTreeMap::new();
    for r in rows {
        report.total += r.n;
        let kind = r.key >> 60;
        if kind == 0 {
            report.non_finite += r.n;
            continue;
        }
        let (a, b, bin) = ((r.key >> 40) & MASK20, (r.key >> 20) & MASK20, r.key & MASK20);
        let h = Bin {
            n: r.n,
            min: r.min,
            max: r.max,
        };
        let wall = kind == KIND_WALL;
        let sides: &[u64] = if wall { &[a] } else { &[a, b] };
        for &s in sides {
            match s.checked_sub(CODE_BASE).map(|c| c as i32) {
                Some(super::scan::BELOW) => report.outside_low += r.n,
                Some(super::scan::ABOVE) => report.outside_high += r.n,
                Some(super::scan::POROSITY_OUTSIDE) => report.porosity_outside += r.n,
                _ => {}
            }
            if s < CODE_BASE {
                let c = classes.entry(s).or_default();
                c.impacts += r.n;
                c.all.entry(bin).and_modify(|x| x.merge(h)).or_insert(h);
                if wall {
                    c.wall += r.n;
                    c.wall_bins.entry(bin).and_modify(|x| x.merge(h)).or_insert(h);
                }
            }
        }
        if wall {
            report.wall_events += r.n;
            continue;
        }
        report.particle_events += r.n;
        if a >= CODE_BASE || b >= CODE_BASE {
            report.pairs_dropped += r.n;
            continue;
        }
        let p = pairs.entry((a, b)).or_default();
        p.count += r.n;
        p.bridges += r.bridges;
        // Rows arrive sorted by key, hence by bin within a pair.
        p.bins.push(h);
    }
    let pairs = pairs
        .into_iter()
        .map(|((a, b), p)| PairRow {
            a: a as u32,
            b: b as u32,
            count: p.count,
            speed_quantiles: histogram_quantiles(&p.bins),
            bridge_count: p.bridges,
            bridge_volume_mean_m3: bridge_means.get(&(a, b)).copied().unwrap_or(0.0),
        })
        .collect();
    let classes = classes
        .into_iter()
        .map(|(c, acc)| ClassRow {
            class: c as u32,
            impacts: acc.impacts,
            wall_impacts: acc.wall,
            speed_quantiles: histogram_quantiles(&acc.all.into_values().collect::<Vec<_>>()),
            wall_speed_quantiles: histogram_quantiles(&acc.wall_bins.into_values().collect::<Vec<_>>()),
        })
        .collect();
    Reduction { report, pairs, classes }
}

/// A whole result column as plain values (errors on a missing column, wrong type or nulls).
fn u64s(df: &DataFrame, name: &'static str, query: &'static str) -> Result<Vec<u64>, TableError> {
    let err = || TableError::ResultColumn { query, column: name };
    let c = df.column(name).map_err(|_| err())?.u64().map_err(|_| err())?;
    c.iter().map(|x| x.ok_or_else(err)).collect()
}

/// A float result column with nulls read as NaN.
fn f64s_or_nan(df: &DataFrame, name: &'static str, query: &'static str) -> Result<Vec<f64>, TableError> {
    let err = || TableError::ResultColumn { query, column: name };
    let c = df.column(name).map_err(|_| err())?.f64().map_err(|_| err())?;
    Ok(c.iter().map(|x| x.unwrap_or(f64::NAN)).collect())
}
