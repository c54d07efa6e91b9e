//! A [`KernelTable`] as two Parquet files (`kernel_table.parquet`, `kernel_classes.parquet`; schemas in
//! [`super::schema`]) through `crate::io` (arrow-rs, no polars), with key-value metadata:
//!
//! | key | value |
//! |---|---|
//! | `granflow.kernel.volume_edges_m3`, `granflow.kernel.porosity_edges` | grid edges, JSON arrays |
//! | `granflow.kernel.dem_volume_m3`, `granflow.kernel.dem_duration_s` | DEM volume `V` and window length `T` |
//! | `granflow.kernel.min_count` | coverage threshold |
//! | `granflow.kernel.surrogate` | [`SurrogateState`] as JSON (features, coefficients, CV error) |
//! | `granflow.kernel.surrogate_cv_rmse_ln` | cross-validated RMSE of `ln C`, or `none` |
//! | `granflow.kernel.provenance` | JSON array of `[key, value]` (DEM stage cache key, parameters, …) |
//!
//! plus the schema name and version written by `crate::io`. Floats in the metadata are written in Rust's
//! shortest round-trip exponent form and parsed with `str::parse`, so a table reads back bit-identical. Readers
//! reject non-finite numbers in any Float64 column, naming file, column and row.
use super::schema::{KERNEL_CLASSES, KERNEL_TABLE, SPEED_QUANTILE_COLUMNS, WALL_QUANTILE_COLUMNS};
use super::{ClassGrid, ClassStats, KernelTable, N_QUANTILES, PairStats, SurrogateState, TableError};
use crate::core::schema::TableSchema;
use crate::io::{Column, IoError, TableData, read_table, write_table};
use std::path::{Path, PathBuf};

/// File names inside a kernel-table directory.
pub const PAIRS_FILE: &str = "kernel_table.parquet";
pub const CLASSES_FILE: &str = "kernel_classes.parquet";

const META_VOLUME_EDGES: &str = "granflow.kernel.volume_edges_m3";
const META_POROSITY_EDGES: &str = "granflow.kernel.porosity_edges";
const META_DEM_VOLUME: &str = "granflow.kernel.dem_volume_m3";
const META_DEM_DURATION: &str = "granflow.kernel.dem_duration_s";
const META_MIN_COUNT: &str = "granflow.kernel.min_count";
const META_SURROGATE: &str = "granflow.kernel.surrogate";
const META_SURROGATE_CV: &str = "granflow.kernel.surrogate_cv_rmse_ln";
const META_PROVENANCE: &str = "granflow.kernel.provenance";
const META_SPEED_RESOLUTION: &str = "granflow.kernel.speed_quantile_resolution";

/// Writes `table` into `dir` (created if missing) as the two kernel-table files; returns
/// `(table name, path, rows)` per file.
pub fn write_kernel_table(dir: &Path, table: &KernelTable) -> Result<Vec<(String, PathBuf, u64)>, TableError> {
    check_shape(table)?;
    std::fs::create_dir_all(dir).map_err(|source| IoError::Fs {
        path: dir.to_path_buf(),
        action: "create directory",
        source,
    })?;
    let meta = metadata(table);
    let mut out = Vec::with_capacity(2);
    for (schema, file) in [(&KERNEL_TABLE, PAIRS_FILE), (&KERNEL_CLASSES, CLASSES_FILE)] {
        let columns = schema
            .columns
            .iter()
            .map(|c| build_column(schema, c.name, table))
            .collect();
        let data = TableData {
            schema,
            columns,
            metadata: meta.clone(),
        };
        let path = dir.join(file);
        let rows = write_table(&path, &data)?;
        out.push((schema.name.to_string(), path, rows));
    }
    Ok(out)
}

/// Reads a kernel table written by [`write_kernel_table`].
pub fn read_kernel_table(dir: &Path) -> Result<KernelTable, TableError> {
    let pairs_path = dir.join(PAIRS_FILE);
    let classes_path = dir.join(CLASSES_FILE);
    let pt = read_table(&pairs_path, &KERNEL_TABLE)?;
    let ct = read_table(&classes_path, &KERNEL_CLASSES)?;
    reject_non_finite(&pairs_path, &pt)?;
    reject_non_finite(&classes_path, &ct)?;

    let m = Meta {
        path: &pairs_path,
        data: &pt,
    };
    let grid = ClassGrid {
        volume_edges_m3: m.list(META_VOLUME_EDGES)?,
        porosity_edges: m.list(META_POROSITY_EDGES)?,
    };
    let classes_grid = ClassGrid {
        volume_edges_m3: Meta {
            path: &classes_path,
            data: &ct,
        }
        .list(META_VOLUME_EDGES)?,
        porosity_edges: Meta {
            path: &classes_path,
            data: &ct,
        }
        .list(META_POROSITY_EDGES)?,
    };
    if classes_grid != grid {
        return Err(TableError::BadMetadata {
            path: classes_path,
            key: META_VOLUME_EDGES,
            problem: format!("grid differs from the one in {}", pairs_path.display()),
        });
    }
    let surrogate: SurrogateState = m.json(META_SURROGATE)?;
    let provenance: Vec<(String, String)> = m.json(META_PROVENANCE)?;
    let table = KernelTable {
        dem_volume_m3: m.number(META_DEM_VOLUME)?,
        dem_duration_s: m.number(META_DEM_DURATION)?,
        min_count: m.parse(META_MIN_COUNT)?,
        pairs: read_pairs(&pairs_path, &pt, &grid)?,
        classes: read_classes(&classes_path, &ct, &grid)?,
        grid,
        provenance,
        surrogate,
    };
    Ok(table)
}

fn check_shape(t: &KernelTable) -> Result<(), TableError> {
    let n = t.grid.n_classes();
    let check = |what, expected, found| {
        if expected == found {
            Ok(())
        } else {
            Err(TableError::Inconsistent { what, expected, found })
        }
    };
    check("pairs", t.grid.n_pairs(), t.pairs.len())?;
    check("classes", n, t.classes.len())?;
    for p in &t.pairs {
        check("pair speed quantiles", N_QUANTILES, p.speed_quantiles_m_s.len())?;
    }
    for c in &t.classes {
        check("class speed quantiles", N_QUANTILES, c.speed_quantiles_m_s.len())?;
        check(
            "class wall speed quantiles",
            N_QUANTILES,
            c.wall_speed_quantiles_m_s.len(),
        )?;
    }
    Ok(())
}

fn metadata(t: &KernelTable) -> Vec<(String, String)> {
    let cv = t
        .surrogate
        .model()
        .map_or_else(|| "none".to_string(), |m| format!("{:e}", m.cv_rmse_ln));
    vec![
        (META_VOLUME_EDGES.into(), exact_list(&t.grid.volume_edges_m3)),
        (META_POROSITY_EDGES.into(), exact_list(&t.grid.porosity_edges)),
        (META_DEM_VOLUME.into(), format!("{:e}", t.dem_volume_m3)),
        (META_DEM_DURATION.into(), format!("{:e}", t.dem_duration_s)),
        (META_MIN_COUNT.into(), t.min_count.to_string()),
        (META_SURROGATE.into(), json(&t.surrogate)),
        (META_SURROGATE_CV.into(), cv),
        (META_PROVENANCE.into(), json(&t.provenance)),
        (META_SPEED_RESOLUTION.into(), speed_resolution()),
    ]
}

/// How the speed quantiles were computed (the aggregation's histogram), as JSON.
fn speed_resolution() -> String {
    use super::aggregate::{SPEED_BIN_HI_M_S, SPEED_BIN_LO_M_S, SPEED_BIN_RELATIVE_WIDTH, SPEED_BINS_PER_EFOLD};
    serde_json::json!({
        "method": "log-spaced histogram with exact per-bin extremes",
        "bins_per_efold": SPEED_BINS_PER_EFOLD,
        "relative_bin_width": SPEED_BIN_RELATIVE_WIDTH,
        "range_m_s": [SPEED_BIN_LO_M_S, SPEED_BIN_HI_M_S],
    })
    .to_string()
}

/// JSON encoding of a metadata value (plain structs, enums and string pairs: serialisation cannot fail).
fn json<T: serde::Serialize>(v: &T) -> String {
    serde_json::to_string(v).unwrap_or_default()
}

/// `[a, b, …]` with every number in shortest round-trip exponent form (valid JSON).
fn exact_list(xs: &[f64]) -> String {
    let items: Vec<String> = xs.iter().map(|x| format!("{x:e}")).collect();
    format!("[{}]", items.join(", "))
}

fn parse_list(s: &str) -> Option<Vec<f64>> {
    let inner = s.trim().strip_prefix('[')?.strip_suffix(']')?.trim();
    if inner.is_empty() {
        return Some(Vec::new());
    }
    inner.split(',').map(|x| x.trim().parse::<f64>().ok()).collect()
}

/// Serde adapters writing f64 as exact strings (serde_json's default float parser is not round-trip exact).
pub(crate) mod exact_f64 {
    use serde::{Deserialize, Deserializer, Serializer, de::Error};
    pub fn serialize<S: Serializer>(x: &f64, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&format!("{x:e}"))
    }
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        String::deserialize(d)?.parse().map_err(D::Error::custom)
    }
}

/// Like [`exact_f64`] for vectors.
pub(crate) mod exact_f64_vec {
    use serde::{Deserialize, Deserializer, Serializer, de::Error};
    pub fn serialize<S: Serializer>(x: &[f64], s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(x.iter().map(|v| format!("{v:e}")))
    }
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        Vec::<String>::deserialize(d)?
            .iter()
            .map(|s| s.parse().map_err(D::Error::custom))
            .collect()
    }
}

/// Typed access to the key-value metadata of one file.
struct Meta<'a> {
    path: &'a Path,
    data: &'a TableData,
}

impl Meta<'_> {
    fn raw(&self, key: &'static str) -> Result<&str, TableError> {
        self.data.meta(key).ok_or_else(|| self.bad(key, "is missing".into()))
    }
    fn bad(&self, key: &'static str, problem: String) -> TableError {
        TableError::BadMetadata {
            path: self.path.to_path_buf(),
            key,
            problem,
        }
    }
    fn parse<T: std::str::FromStr>(&self, key: &'static str) -> Result<T, TableError> {
        let s = self.raw(key)?;
        s.trim()
            .parse()
            .map_err(|_| self.bad(key, format!("cannot be parsed: `{s}`")))
    }
    fn number(&self, key: &'static str) -> Result<f64, TableError> {
        let x: f64 = self.parse(key)?;
        if x.is_finite() {
            Ok(x)
        } else {
            Err(self.bad(key, format!("must be finite, got {x}")))
        }
    }
    fn list(&self, key: &'static str) -> Result<Vec<f64>, TableError> {
        let s = self.raw(key)?;
        let v = parse_list(s).ok_or_else(|| self.bad(key, format!("is not a list of numbers: `{s}`")))?;
        if v.len() < 2 || v.iter().any(|x| !x.is_finite()) || v.windows(2).any(|w| w[1] <= w[0]) {
            return Err(self.bad(key, "must hold at least 2 finite, strictly increasing edges".into()));
        }
        Ok(v)
    }
    fn json<T: serde::de::DeserializeOwned>(&self, key: &'static str) -> Result<T, TableError> {
        serde_json::from_str(self.raw(key)?).map_err(|e| self.bad(key, e.to_string()))
    }
}

fn reject_non_finite(path: &Path, data: &TableData) -> Result<(), TableError> {
    for (def, col) in data.schema.columns.iter().zip(&data.columns) {
        if let Column::F64(v) = col
            && let Some((row, &value)) = v.iter().enumerate().find(|(_, x)| !x.is_finite())
        {
            return Err(TableError::NonFinite {
                path: path.to_path_buf(),
                column: def.name,
                row,
                value,
            });
        }
    }
    Ok(())
}

/// `(class_a, class_b)` of every row, in pair-index order.
fn pair_keys(grid: &ClassGrid) -> Vec<(usize, usize)> {
    let n = grid.n_classes();
    (0..n).flat_map(|a| (a..n).map(move |b| (a, b))).collect()
}

/// Index `k` of a quantile column name `<prefix>KK_m_s`.
fn quantile_index(names: &[&str; N_QUANTILES], name: &str) -> Option<usize> {
    names.iter().position(|n| *n == name)
}

/// The writer's value for column `name` of `schema` (every schema column has exactly one arm).
fn build_column(schema: &TableSchema, name: &str, t: &KernelTable) -> Column {
    let g = &t.grid;
    if schema.name == KERNEL_TABLE.name {
        let keys = pair_keys(g);
        let pairs = &t.pairs;
        let u32s = |f: &dyn Fn(usize, usize) -> usize| Column::U32(keys.iter().map(|&(a, b)| f(a, b) as u32).collect());
        let f64k = |f: &dyn Fn(usize, usize) -> f64| Column::F64(keys.iter().map(|&(a, b)| f(a, b)).collect());
        let f64p = |f: &dyn Fn(&PairStats) -> f64| Column::F64(pairs.iter().map(f).collect());
        let (sz, po) = (|c: usize| g.class_parts(c).0, |c: usize| g.class_parts(c).1);
        let (ve, pe) = (&g.volume_edges_m3, &g.porosity_edges);
        if let Some(k) = quantile_index(&SPEED_QUANTILE_COLUMNS, name) {
            return f64p(&|p| p.speed_quantiles_m_s[k]);
        }
        return match name {
            "class_a" => u32s(&|a, _| a),
            "class_b" => u32s(&|_, b| b),
            "size_class_a" => u32s(&|a, _| sz(a)),
            "porosity_class_a" => u32s(&|a, _| po(a)),
            "size_class_b" => u32s(&|_, b| sz(b)),
            "porosity_class_b" => u32s(&|_, b| po(b)),
            "volume_lo_a_m3" => f64k(&|a, _| ve[sz(a)]),
            "volume_hi_a_m3" => f64k(&|a, _| ve[sz(a) + 1]),
            "porosity_lo_a" => f64k(&|a, _| pe[po(a)]),
            "porosity_hi_a" => f64k(&|a, _| pe[po(a) + 1]),
            "volume_lo_b_m3" => f64k(&|_, b| ve[sz(b)]),
            "volume_hi_b_m3" => f64k(&|_, b| ve[sz(b) + 1]),
            "porosity_lo_b" => f64k(&|_, b| pe[po(b)]),
            "porosity_hi_b" => f64k(&|_, b| pe[po(b) + 1]),
            "count" => Column::U64(pairs.iter().map(|p| p.count).collect()),
            "exposure_s_per_m3" => f64p(&|p| p.exposure_s_per_m3),
            "collision_coeff_m3_s" => f64p(&|p| p.collision_coeff_m3_s),
            "coeff_lo_m3_s" => f64p(&|p| p.coeff_lo_m3_s),
            "coeff_hi_m3_s" => f64p(&|p| p.coeff_hi_m3_s),
            "bridge_count" => Column::U64(pairs.iter().map(|p| p.bridge_count).collect()),
            "bridge_fraction" => f64p(&PairStats::bridge_fraction),
            "bridge_volume_mean_m3" => f64p(&|p| p.bridge_volume_mean_m3),
            "covered" => Column::Bool(pairs.iter().map(|p| p.covered).collect()),
            "surrogate_coeff_m3_s" => f64p(&|p| p.surrogate_coeff_m3_s),
            other => unreachable!("kernel_table column `{other}` has no writer"),
        };
    }
    let n = g.n_classes();
    let classes = &t.classes;
    let f64c = |f: &dyn Fn(&ClassStats) -> f64| Column::F64(classes.iter().map(f).collect());
    let by_class = |f: &dyn Fn(usize) -> usize| Column::U32((0..n).map(|c| f(c) as u32).collect());
    let edge = |edges: &[f64], part: &dyn Fn(usize) -> usize| Column::F64((0..n).map(|c| edges[part(c)]).collect());
    let (sz, po) = (|c: usize| g.class_parts(c).0, |c: usize| g.class_parts(c).1);
    if let Some(k) = quantile_index(&SPEED_QUANTILE_COLUMNS, name) {
        return f64c(&|c| c.speed_quantiles_m_s[k]);
    }
    if let Some(k) = quantile_index(&WALL_QUANTILE_COLUMNS, name) {
        return f64c(&|c| c.wall_speed_quantiles_m_s[k]);
    }
    match name {
        "class" => by_class(&|c| c),
        "size_class" => by_class(&sz),
        "porosity_class" => by_class(&po),
        "volume_lo_m3" => edge(&g.volume_edges_m3, &sz),
        "volume_hi_m3" => edge(&g.volume_edges_m3, &|c| sz(c) + 1),
        "porosity_lo" => edge(&g.porosity_edges, &po),
        "porosity_hi" => edge(&g.porosity_edges, &|c| po(c) + 1),
        "particles_mean" => f64c(&|c| c.particles_mean),
        "impact_count" => Column::U64(classes.iter().map(|c| c.impact_count).collect()),
        "impact_freq_per_s" => f64c(&|c| c.impact_freq_per_s),
        "wall_impact_count" => Column::U64(classes.iter().map(|c| c.wall_impact_count).collect()),
        "wall_impact_freq_per_s" => f64c(&|c| c.wall_impact_freq_per_s),
        "covered" => Column::Bool(classes.iter().map(|c| c.covered).collect()),
        other => unreachable!("kernel_classes column `{other}` has no writer"),
    }
}

/// Typed columns of a table read back (the reader has checked names and types against the schema).
struct Cols<'a> {
    path: &'a Path,
    data: &'a TableData,
}

impl<'a> Cols<'a> {
    fn missing(&self, name: &'static str) -> TableError {
        IoError::BadColumn {
            path: self.path.to_path_buf(),
            column: name.into(),
            problem: "is missing".into(),
        }
        .into()
    }
    fn f64(&self, name: &'static str) -> Result<&'a [f64], TableError> {
        self.data
            .col(name)
            .and_then(Column::as_f64)
            .ok_or_else(|| self.missing(name))
    }
    fn u64(&self, name: &'static str) -> Result<&'a [u64], TableError> {
        self.data
            .col(name)
            .and_then(Column::as_u64)
            .ok_or_else(|| self.missing(name))
    }
    fn u32(&self, name: &'static str) -> Result<&'a [u32], TableError> {
        self.data
            .col(name)
            .and_then(Column::as_u32)
            .ok_or_else(|| self.missing(name))
    }
    fn bool(&self, name: &'static str) -> Result<&'a [bool], TableError> {
        self.data
            .col(name)
            .and_then(Column::as_bool)
            .ok_or_else(|| self.missing(name))
    }
    fn quantiles(&self, names: &[&'static str; N_QUANTILES]) -> Result<Vec<&'a [f64]>, TableError> {
        names.iter().map(|n| self.f64(n)).collect()
    }
}

fn check_rows(path: &Path, expected: usize, found: usize) -> Result<(), TableError> {
    if expected == found {
        Ok(())
    } else {
        Err(TableError::RowCount {
            path: path.to_path_buf(),
            expected,
            found,
        })
    }
}

fn read_pairs(path: &Path, data: &TableData, grid: &ClassGrid) -> Result<Vec<PairStats>, TableError> {
    let keys = pair_keys(grid);
    check_rows(path, keys.len(), data.rows())?;
    let c = Cols { path, data };
    let (ca, cb) = (c.u32("class_a")?, c.u32("class_b")?);
    for (row, &(a, b)) in keys.iter().enumerate() {
        if (ca[row] as usize, cb[row] as usize) != (a, b) {
            return Err(TableError::RowOrder {
                path: path.to_path_buf(),
                row,
                expected: format!("({a}, {b})"),
                found: format!("({}, {})", ca[row], cb[row]),
            });
        }
    }
    let count = c.u64("count")?;
    let exposure = c.f64("exposure_s_per_m3")?;
    let coeff = c.f64("collision_coeff_m3_s")?;
    let lo = c.f64("coeff_lo_m3_s")?;
    let hi = c.f64("coeff_hi_m3_s")?;
    let bridges = c.u64("bridge_count")?;
    let bridge_volume = c.f64("bridge_volume_mean_m3")?;
    let covered = c.bool("covered")?;
    let surrogate = c.f64("surrogate_coeff_m3_s")?;
    let q = c.quantiles(&SPEED_QUANTILE_COLUMNS)?;
    Ok((0..keys.len())
        .map(|r| PairStats {
            count: count[r],
            collision_coeff_m3_s: coeff[r],
            coeff_lo_m3_s: lo[r],
            coeff_hi_m3_s: hi[r],
            speed_quantiles_m_s: q.iter().map(|col| col[r]).collect(),
            covered: covered[r],
            exposure_s_per_m3: exposure[r],
            bridge_count: bridges[r],
            bridge_volume_mean_m3: bridge_volume[r],
            surrogate_coeff_m3_s: surrogate[r],
        })
        .collect())
}

fn read_classes(path: &Path, data: &TableData, grid: &ClassGrid) -> Result<Vec<ClassStats>, TableError> {
    let n = grid.n_classes();
    check_rows(path, n, data.rows())?;
    let c = Cols { path, data };
    let class = c.u32("class")?;
    if let Some(row) = (0..n).find(|&r| class[r] as usize != r) {
        return Err(TableError::RowOrder {
            path: path.to_path_buf(),
            row,
            expected: row.to_string(),
            found: class[row].to_string(),
        });
    }
    let particles = c.f64("particles_mean")?;
    let impacts = c.u64("impact_count")?;
    let freq = c.f64("impact_freq_per_s")?;
    let wall = c.u64("wall_impact_count")?;
    let wall_freq = c.f64("wall_impact_freq_per_s")?;
    let covered = c.bool("covered")?;
    let q = c.quantiles(&SPEED_QUANTILE_COLUMNS)?;
    let wq = c.quantiles(&WALL_QUANTILE_COLUMNS)?;
    Ok((0..n)
        .map(|r| ClassStats {
            particles_mean: particles[r],
            impact_count: impacts[r],
            impact_freq_per_s: freq[r],
            speed_quantiles_m_s: q.iter().map(|col| col[r]).collect(),
            covered: covered[r],
            wall_impact_count: wall[r],
            wall_impact_freq_per_s: wall_freq[r],
            wall_speed_quantiles_m_s: wq.iter().map(|col| col[r]).collect(),
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tables::surrogate::{Feature, SurrogateModel};

    fn sample_table() -> KernelTable {
        let grid = ClassGrid {
            volume_edges_m3: (0..=4).map(|k| 5e-16 * 3f64.powi(k)).collect(),
            porosity_edges: vec![0.15, 0.3, 0.45],
        };
        let mut t = KernelTable::uniform(grid, 1.234_567_890_123e-9, 17.3, 2.1);
        for (k, p) in t.pairs.iter_mut().enumerate() {
            p.count = k as u64 * 7;
            p.covered = k % 3 != 0;
            p.bridge_count = k as u64;
            p.bridge_volume_mean_m3 = 1e-13 / (1.0 + k as f64);
            p.surrogate_coeff_m3_s = 0.1 / 3.0 * k as f64;
            p.speed_quantiles_m_s[7] = 0.1 + 0.2;
        }
        for (k, c) in t.classes.iter_mut().enumerate() {
            c.particles_mean = 10.0 / 3.0 + k as f64;
            c.wall_impact_count = 3 * k as u64;
            c.wall_speed_quantiles_m_s[20] = std::f64::consts::PI;
        }
        t.provenance = vec![
            ("dem.cache_key".into(), "abc123".into()),
            ("dem.params".into(), "{\"x\":1}".into()),
        ];
        t.surrogate = SurrogateState::Fitted(SurrogateModel {
            features: vec![Feature::LnVolumeSum, Feature::PorositySum],
            coefficients: vec![0.7, -1.0 / 3.0],
            intercept: -12.345_678_901_234_567,
            n_train: 9,
            folds: 5,
            cv_rmse_ln: 0.012_345_678_9,
            diameter_exponent: 2.0,
        });
        t
    }

    #[test]
    fn kernel_table_round_trips_exactly() {
        let dir = tempfile::tempdir().unwrap();
        let t = sample_table();
        let written = write_kernel_table(dir.path(), &t).unwrap();
        assert_eq!(written.len(), 2);
        assert_eq!(written[0].0, "kernel_table");
        assert_eq!(written[0].2, t.pairs.len() as u64);
        assert_eq!(written[1].2, t.classes.len() as u64);
        let back = read_kernel_table(dir.path()).unwrap();
        assert_eq!(back, t);
        let raw = read_table(&dir.path().join(PAIRS_FILE), &KERNEL_TABLE).unwrap();
        assert_eq!(raw.meta(META_SURROGATE_CV), Some("1.23456789e-2"));
        assert_eq!(raw.col("bridge_fraction").unwrap().as_f64().unwrap()[2], 2.0 / 14.0);
    }

    #[test]
    fn nan_in_a_table_file_is_a_clear_error() {
        let dir = tempfile::tempdir().unwrap();
        let t = sample_table();
        write_kernel_table(dir.path(), &t).unwrap();
        let path = dir.path().join(PAIRS_FILE);
        let mut raw = read_table(&path, &KERNEL_TABLE).unwrap();
        let idx = KERNEL_TABLE
            .columns
            .iter()
            .position(|c| c.name == "collision_coeff_m3_s")
            .unwrap();
        if let Column::F64(v) = &mut raw.columns[idx] {
            v[5] = f64::NAN;
        }
        write_table(&path, &raw).unwrap();
        let err = read_kernel_table(dir.path()).unwrap_err();
        assert!(
            matches!(
                &err,
                TableError::NonFinite {
                    column: "collision_coeff_m3_s",
                    row: 5,
                    ..
                }
            ),
            "{err}"
        );
        let msg = err.to_string();
        assert!(msg.contains("kernel_table.parquet") && msg.contains("collision_coeff_m3_s") && msg.contains("row 5"));
    }

    #[test]
    fn inconsistent_tables_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let mut t = sample_table();
        t.pairs.pop();
        assert!(matches!(
            write_kernel_table(dir.path(), &t),
            Err(TableError::Inconsistent { what: "pairs", .. })
        ));
        assert_eq!(parse_list("[1e-1, 2.5e0]"), Some(vec![0.1, 2.5]));
    }
}
