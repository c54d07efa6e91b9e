//! `import`: brings existing Parquet tables into a pipeline (kernel tables from an earlier study, collision events
//! converted from an external DEM engine), so later stages read them like any stage output. Paths are resolved
//! inside the project (no escapes); the cache key includes the blake3 hash of every file's contents, so editing a
//! file re-runs everything downstream. Each file is checked fully against the schema its metadata names before it
//! is copied into the store.
use crate::core::hash::{CacheKey, KeyHasher};
use crate::core::validate::{ConfigIssue, Validator};
use crate::io::{Column, read_table};
use crate::pipeline::error::{PipelineError, StageError};
use crate::pipeline::manifest::StageOutputs;
use crate::pipeline::stage::{StageCtx, output_table};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct ImportParams {
    /// Parquet files to import, relative to the project directory (the parent of `pipelines/`).
    pub files: Vec<String>,
    /// Resolved absolute paths (filled when the pipeline file is parsed; not part of the file format).
    #[serde(skip)]
    pub resolved: Vec<PathBuf>,
}

impl ImportParams {
    pub fn validate(&self) -> Result<(), Vec<ConfigIssue>> {
        let mut v = Validator::new();
        if self.files.is_empty() {
            v.push("files", "must list at least one Parquet file to import");
        }
        v.finish()
    }

    /// Resolves every path inside `project`, refusing escapes and missing files.
    pub fn resolve(&mut self, file: &Path, project: &Path, prefix: &str) -> Result<(), PipelineError> {
        self.resolved.clear();
        for (k, f) in self.files.iter().enumerate() {
            let key = format!("{prefix}.files[{k}]");
            let p = crate::pipeline::paths::resolve_in_project(file, project, &key, f)?;
            if !p.is_file() {
                return Err(PipelineError::config(
                    file,
                    key,
                    format!("file `{f}` does not exist (or is not a file)"),
                ));
            }
            self.resolved.push(p);
        }
        Ok(())
    }
}

impl CacheKey for ImportParams {
    fn hash_into(&self, h: &mut KeyHasher) {
        let Self { files, resolved } = self;
        h.field("files", files);
        for p in resolved {
            match std::fs::read(p) {
                Ok(bytes) => h.field("content", &blake3::hash(&bytes).to_hex().to_string()),
                Err(e) => h.field("content_error", &e.to_string()),
            };
        }
    }
}

/// Name of the table a Parquet file says it holds (from its key-value metadata).
fn schema_name_of(path: &Path) -> Result<String, StageError> {
    use parquet::file::reader::{FileReader, SerializedFileReader};
    let f = std::fs::File::open(path).map_err(|e| StageError::Fs {
        path: path.into(),
        action: "open",
        source: e,
    })?;
    let reader = SerializedFileReader::new(f).map_err(|e| {
        StageError::Io(crate::io::IoError::NotParquet {
            path: path.into(),
            message: e.to_string(),
        })
    })?;
    let kv = reader
        .metadata()
        .file_metadata()
        .key_value_metadata()
        .cloned()
        .unwrap_or_default();
    kv.iter()
        .find(|k| k.key == crate::core::schema::META_SCHEMA_NAME)
        .and_then(|k| k.value.clone())
        .ok_or_else(|| StageError::Input {
            input: path.display().to_string(),
            problem: format!(
                "has no `{}` metadata: not a granflow table",
                crate::core::schema::META_SCHEMA_NAME
            ),
        })
}

pub fn run(p: &ImportParams, ctx: &StageCtx) -> Result<StageOutputs, StageError> {
    let mut tables = Vec::new();
    for path in &p.resolved {
        let name = schema_name_of(path)?;
        let Some(schema) = (ctx.schema_by_name)(&name) else {
            return Err(StageError::Input {
                input: path.display().to_string(),
                problem: format!("holds unknown table `{name}`"),
            });
        };
        let data = read_table(path, schema)?;
        let nan_free = matches!(name.as_str(), "kernel_table" | "kernel_classes" | "collision_events");
        for (def, col) in schema.columns.iter().zip(&data.columns).filter(|_| nan_free) {
            if let Column::F64(v) = col
                && let Some(row) = v.iter().position(|x| x.is_nan())
            {
                return Err(StageError::Input {
                    input: path.display().to_string(),
                    problem: format!("column `{}` is NaN at row {row}", def.name),
                });
            }
        }
        let file = format!("{name}.parquet");
        if tables
            .iter()
            .any(|t: &crate::pipeline::manifest::OutputTable| t.file == file)
        {
            return Err(StageError::Input {
                input: path.display().to_string(),
                problem: format!("second `{name}` table"),
            });
        }
        let target = ctx.out_dir.join(&file);
        std::fs::copy(path, &target).map_err(|e| StageError::Fs {
            path: target.clone(),
            action: "copy to",
            source: e,
        })?;
        tables.push(output_table(schema, file, data.rows() as u64));
    }
    Ok(StageOutputs {
        tables,
        files: vec![],
        stats: serde_json::json!({ "imported": p.files }),
        nested: vec![],
    })
}

/// `import`: existing Parquet tables brought into the pipeline.
pub struct ImportStage;

impl crate::pipeline::stage::Stage for ImportStage {
    const KIND: &'static str = "import";
    const VERSION: u32 = 1;
    const MODULE: &'static str = module_path!();
    const SUMMARY: &'static str = "existing Parquet tables (checked against their schema) brought into the pipeline";
    type Params = ImportParams;
    fn schemas() -> Vec<&'static crate::core::schema::TableSchema> {
        vec![]
    }
    fn validate(p: &ImportParams) -> Result<(), Vec<crate::core::validate::ConfigIssue>> {
        p.validate()
    }
    fn prepare(
        p: &mut ImportParams,
        file: &std::path::Path,
        prefix: &str,
    ) -> Result<(), crate::pipeline::PipelineError> {
        p.resolve(file, &crate::pipeline::paths::project_dir(file), prefix)
    }
    fn check_inputs(_: &ImportParams, kinds: &[&str]) -> Result<(), String> {
        crate::pipeline::stage::no_inputs(Self::KIND, kinds)
    }
    fn run(p: &ImportParams, ctx: &StageCtx) -> Result<StageOutputs, StageError> {
        run(p, ctx)
    }
}
