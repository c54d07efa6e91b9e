//! Fuzz harness shared by the cargo-fuzz targets (`fuzz/fuzz_targets/*.rs`, nightly) and the stable replay test
//! (`tests/it/fuzz_regressions.rs` includes this file with `#[path]`), so a committed crashing input is replayed
//! through exactly the code the fuzzer ran.
//!
//! Every function takes raw bytes, feeds them to a granflow reader and returns `Ok(())` or the reader's error as
//! text. The contract under test: bad input gives `Err`, never a panic, an abort or a hang.
//!
//! | target | bytes are | reader |
//! |---|---|---|
//! | `pipeline_spec` | pipeline-file text (lossy UTF-8) | `granflow::pipeline::spec::parse` |
//! | `parquet_table` | `[schema selector byte] ++ parquet file` | `granflow::io::read_table` + `read_metadata` |
//! | `kernel_table` | `[u32 LE length n] ++ n bytes pairs file ++ classes file` | `granflow::tables::io::read_kernel_table` |
use granflow::core::schema::{DType, TableSchema};
use granflow::io::{Column, TableData};
use granflow::tables::io::{CLASSES_FILE, PAIRS_FILE};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Pipeline-file text → parsed, validated spec; on success every stage's parameters are serialised and hashed
/// as the planner does.
pub fn pipeline_spec(data: &[u8]) -> Result<(), String> {
    let text = String::from_utf8_lossy(data);
    let spec = granflow::pipeline::spec::parse(Path::new("pipelines/fuzz.toml"), &text).map_err(|e| e.to_string())?;
    for s in &spec.stages {
        let _ = s.params.params_json();
        let _ = s.params.output_schemas();
    }
    Ok(())
}

/// The schema a `parquet_table` input is read against: `all_schemas()[selector % n]`.
pub fn schema_for(selector: u8) -> &'static TableSchema {
    let all = granflow::pipeline::registry::all_schemas();
    all[selector as usize % all.len()]
}

/// `[selector] ++ parquet bytes` → `read_metadata` and `read_table` against [`schema_for`]`(selector)`; a table
/// that reads is validated.
pub fn parquet_table(data: &[u8]) -> Result<(), String> {
    let Some((&sel, file)) = data.split_first() else {
        return Err("empty input".into());
    };
    let schema = schema_for(sel);
    let dir = Scratch::new()?;
    let path = dir.0.join("t.parquet");
    std::fs::write(&path, file).map_err(|e| e.to_string())?;
    let meta = granflow::io::parquet::read_metadata(&path, schema).map_err(|e| e.to_string());
    let table = granflow::io::read_table(&path, schema).map_err(|e| e.to_string())?;
    meta?;
    table.validate().map_err(|e| e.to_string())
}

/// Splits a `kernel_table` input into (pairs file, classes file).
pub fn split_two(data: &[u8]) -> (&[u8], &[u8]) {
    if data.len() < 4 {
        return (data, &[]);
    }
    let n = u32::from_le_bytes([data[0], data[1], data[2], data[3]]) as usize;
    let rest = &data[4..];
    rest.split_at(n.min(rest.len()))
}

/// The inverse of [`split_two`] (seed corpus).
pub fn join_two(a: &[u8], b: &[u8]) -> Vec<u8> {
    let mut v = (a.len() as u32).to_le_bytes().to_vec();
    v.extend_from_slice(a);
    v.extend_from_slice(b);
    v
}

/// Two Parquet files → `read_kernel_table`; a table that reads is queried the way the PBM queries it
/// (every pair coefficient, speed CDF and class impact exceedance, and the size-class lookup).
pub fn kernel_table(data: &[u8]) -> Result<(), String> {
    let (pairs, classes) = split_two(data);
    let dir = Scratch::new()?;
    std::fs::write(dir.0.join(PAIRS_FILE), pairs).map_err(|e| e.to_string())?;
    std::fs::write(dir.0.join(CLASSES_FILE), classes).map_err(|e| e.to_string())?;
    let t = granflow::tables::io::read_kernel_table(&dir.0).map_err(|e| e.to_string())?;
    let n = t.grid.n_classes();
    for a in 0..n {
        for b in a..n {
            let _ = t.collision_coeff(a, b);
            let _ = t.speed_cdf(a, b, 0.5);
        }
        let _ = t.impact_exceed(a, 0.5);
    }
    let lookup = granflow::tables::lookup::KernelLookup::new(&t, Default::default());
    for s in 0..t.grid.n_size() {
        for p in 0..t.grid.n_porosity() {
            let (v, e) = (t.grid.volume_center(s), t.grid.porosity_center(p));
            let _ = lookup.class_of(v, e);
            let _ = lookup.coeff(v, e, v, e);
        }
    }
    Ok(())
}

/// A fresh directory under the system temp dir, removed on drop.
struct Scratch(PathBuf);

impl Scratch {
    fn new() -> Result<Self, String> {
        static N: AtomicU64 = AtomicU64::new(0);
        let n = N.fetch_add(1, Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("granflow-fuzz-{}-{n}", std::process::id()));
        std::fs::create_dir_all(&dir).map_err(|e| e.to_string())?;
        Ok(Self(dir))
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Writes the seed corpora into `root/<target>/`: the shipped pipelines, one small Parquet file per schema
/// (three rows, written by `granflow::io::write_table`) and a 2×2-class kernel table from `write_kernel_table`.
pub fn write_seeds(repo: &Path, root: &Path) -> Result<usize, String> {
    let mut n = 0;
    let sub = |t: &str| -> Result<PathBuf, String> {
        let d = root.join(t);
        std::fs::create_dir_all(&d).map_err(|e| e.to_string())?;
        Ok(d)
    };
    let spec_dir = sub("pipeline_spec")?;
    let mut shipped: Vec<PathBuf> = std::fs::read_dir(repo.join("pipelines"))
        .map_err(|e| e.to_string())?
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    shipped.sort();
    for p in shipped {
        let name = p.file_name().map(|s| s.to_owned()).unwrap_or_default();
        std::fs::copy(&p, spec_dir.join(name)).map_err(|e| e.to_string())?;
        n += 1;
    }

    let pq_dir = sub("parquet_table")?;
    let scratch = Scratch::new()?;
    for (sel, schema) in granflow::pipeline::registry::all_schemas().into_iter().enumerate() {
        let columns = schema
            .columns
            .iter()
            .map(|c| match c.dtype {
                DType::Float64 => Column::F64(vec![0.0, 1.5, 2.5e-9]),
                DType::Int64 => Column::I64(vec![0, 1, -2]),
                DType::UInt32 => Column::U32(vec![0, 1, 2]),
                DType::UInt64 => Column::U64(vec![0, 1, 2]),
                DType::Boolean => Column::Bool(vec![true, false, true]),
                DType::Utf8 => Column::Str(vec!["a".into(), "".into(), "c".into()]),
            })
            .collect();
        let path = scratch.0.join(format!("{}.parquet", schema.name));
        granflow::io::write_table(&path, &TableData::new(schema, columns)).map_err(|e| e.to_string())?;
        let mut bytes = vec![sel as u8];
        bytes.extend(std::fs::read(&path).map_err(|e| e.to_string())?);
        std::fs::write(pq_dir.join(format!("{}.bin", schema.name)), bytes).map_err(|e| e.to_string())?;
        n += 1;
    }

    let kt_dir = sub("kernel_table")?;
    let grid = granflow::tables::ClassGrid {
        volume_edges_m3: vec![1e-12, 2e-12, 4e-12],
        porosity_edges: vec![0.3, 0.45, 0.6],
    };
    let table = granflow::tables::KernelTable::uniform(grid, 1e-9, 10.0, 0.5);
    let kdir = scratch.0.join("kernel");
    granflow::tables::io::write_kernel_table(&kdir, &table).map_err(|e| e.to_string())?;
    let read = |f: &str| std::fs::read(kdir.join(f)).map_err(|e| e.to_string());
    let joined = join_two(&read(PAIRS_FILE)?, &read(CLASSES_FILE)?);
    std::fs::write(kt_dir.join("uniform_2x2.bin"), joined).map_err(|e| e.to_string())?;
    n += 1;
    Ok(n)
}
