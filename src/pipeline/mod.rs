//! The runner: pipeline files → plan → cached execution in a content-addressed store.
//!
//! `spec` parses and validates `pipelines/*.toml`; `registry` is the single list of stage kinds; `plan` resolves
//! the DAG, cache keys and fresh/stale status; `exec` runs stale stages; `store` commits outputs atomically
//! (manifest last). May import every layer below it.
pub mod error;
pub mod exec;
pub mod key;
pub mod manifest;
pub mod params;
pub mod paths;
pub mod plan;
pub mod process;
pub mod query;
pub mod registry;
pub mod scene;
pub mod spec;
pub mod stage;
pub mod stages;
pub mod store;

pub use error::{PipelineError, StageError};
pub use plan::{Plan, Status};
pub use spec::PipelineSpec;
pub use store::Store;

use std::path::{Path, PathBuf};

/// What `pipeline build` asks for.
#[derive(Debug, Clone)]
pub struct BuildRequest {
    pub file: PathBuf,
    pub store: PathBuf,
    pub targets: Vec<String>,
    pub force: Vec<String>,
    pub explain_only: bool,
    /// 0 = all cores.
    pub threads: usize,
}

#[derive(Debug, Clone)]
pub struct BuildOutcome {
    pub plan: Plan,
    pub runs: Vec<exec::StageRun>,
    pub outputs: Vec<OutputRow>,
}

/// One output table of the latest build (`pipeline outputs`).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct OutputRow {
    pub stage: String,
    pub table: String,
    pub path: PathBuf,
    pub rows: u64,
    pub schema_version: u32,
}

/// Plans and (unless `explain_only`) builds.
pub fn build(req: &BuildRequest) -> Result<BuildOutcome, PipelineError> {
    let spec = spec::load(&req.file)?;
    if let Some(p) = &spec.process {
        eprint!("{}", p.describe());
    }
    let store = Store::open(&req.store)?;
    let removed = store.remove_incomplete()?;
    if removed > 0 {
        tracing::info!(removed, "removed incomplete store entries left by an interrupted build");
    }
    let plan = plan::plan(&spec, &store, &req.targets, &req.force)?;
    if req.explain_only {
        return Ok(BuildOutcome {
            plan,
            runs: vec![],
            outputs: vec![],
        });
    }
    let runs = exec::execute(&spec, &plan, &store, req.threads)?;
    let outputs = outputs(&req.file, &req.store)?;
    Ok(BuildOutcome { plan, runs, outputs })
}

/// Fresh/stale per stage without building.
pub fn status(file: &Path, store_dir: &Path) -> Result<Plan, PipelineError> {
    let spec = spec::load(file)?;
    let store = Store::open(store_dir)?;
    plan::plan(&spec, &store, &[], &[])
}

/// Every output table of the latest build of `file`, in stage order of the build record.
pub fn outputs(file: &Path, store_dir: &Path) -> Result<Vec<OutputRow>, PipelineError> {
    let store = Store::open(store_dir)?;
    let Some(record) = store.read_record(file) else {
        return Err(PipelineError::NoBuild {
            file: file.to_path_buf(),
            store: store_dir.to_path_buf(),
        });
    };
    let mut rows = Vec::new();
    for (stage, r) in &record.stages {
        let Some(m) = store.lookup(&r.key) else { continue };
        for t in &m.outputs.tables {
            rows.push(OutputRow {
                stage: stage.clone(),
                table: t.name.clone(),
                path: store.entry_dir(&r.key).join(&t.file),
                rows: t.rows,
                schema_version: t.schema_version,
            });
        }
    }
    Ok(rows)
}

/// Copies every output table of the latest build of `file` into `dir` as a hive-style tree,
/// `<dir>/<table>/stage=<stage>/part-0.parquet`, so pandas, polars, DuckDB or Spark read one table across
/// stages with the stage as a column (`pl.read_parquet("<dir>/kernel_table/**/*.parquet", hive_partitioning=True)`).
/// Each file is written atomically (temp sibling, then rename); returns the written paths.
pub fn export(file: &Path, store_dir: &Path, dir: &Path) -> Result<Vec<PathBuf>, PipelineError> {
    let rows = outputs(file, store_dir)?;
    let mut written = Vec::new();
    for r in rows {
        let target_dir = dir.join(&r.table).join(format!("stage={}", r.stage));
        std::fs::create_dir_all(&target_dir).map_err(error::store_err(&target_dir, "create directory"))?;
        let target = target_dir.join("part-0.parquet");
        let bytes = std::fs::read(&r.path).map_err(error::store_err(&r.path, "read"))?;
        crate::core::atomic::write_atomic(&target, &bytes).map_err(error::store_err(&target, "write"))?;
        written.push(target);
    }
    Ok(written)
}

/// Files a build published (under `reports/<pipeline>/`): `(directory, file names)` per publishing stage.
pub fn published_files(file: &Path, store_dir: &Path) -> Result<Vec<(PathBuf, Vec<String>)>, PipelineError> {
    let store = Store::open(store_dir)?;
    let Some(record) = store.read_record(file) else {
        return Ok(vec![]);
    };
    Ok(record
        .stages
        .values()
        .filter_map(|r| store.lookup(&r.key))
        .filter_map(|m| {
            let dir = m
                .outputs
                .stats
                .get("published")
                .and_then(|p| p.as_str())
                .map(PathBuf::from)?;
            Some((dir, m.outputs.files.clone()))
        })
        .collect())
}

/// Removes store entries that no build record references.
pub fn clean(store_dir: &Path) -> Result<(usize, usize), PipelineError> {
    Store::open(store_dir)?.clean_unreferenced()
}
