//! What a running stage sees: its working directory, its inputs' completed store entries, the scene, the thread
//! count and a progress callback. Stages never see the store layout or the pipeline file.
use super::error::StageError;
use super::manifest::{Manifest, OutputTable};
use super::spec::SceneSpec;
use crate::core::schema::TableSchema;
use crate::io::{TableData, write_table};
use std::path::{Path, PathBuf};

/// A completed input stage.
#[derive(Debug, Clone)]
pub struct InputArtifact {
    pub stage: String,
    pub kind: String,
    pub dir: PathBuf,
    pub manifest: Manifest,
}

impl InputArtifact {
    /// Path of an output table of this input, or an error naming what is missing.
    pub fn table_path(&self, table: &str) -> Result<PathBuf, StageError> {
        self.manifest
            .table(table)
            .map(|t| self.dir.join(&t.file))
            .ok_or_else(|| StageError::Input {
                input: self.stage.clone(),
                problem: format!("has no output table `{table}`"),
            })
    }
}

pub struct StageCtx<'a> {
    pub stage: &'a str,
    /// The stage's cache key (recorded as provenance in its outputs).
    pub key: &'a str,
    pub out_dir: &'a Path,
    pub inputs: &'a [InputArtifact],
    pub scene: &'a SceneSpec,
    pub threads: usize,
    /// Directory of the pipeline file's project (the parent of `pipelines/`), for report publication.
    pub project_dir: &'a Path,
    pub progress: &'a (dyn Fn(f64) + Sync),
}

impl StageCtx<'_> {
    /// Inputs of a given stage kind.
    pub fn inputs_of_kind<'b>(&'b self, kind: &'b str) -> impl Iterator<Item = &'b InputArtifact> + 'b {
        self.inputs.iter().filter(move |i| i.kind == kind)
    }

    /// Writes a table into the working directory as `<name>.parquet` and describes it for the manifest.
    pub fn write(&self, data: &TableData) -> Result<OutputTable, StageError> {
        let file = format!("{}.parquet", data.schema.name);
        let rows = write_table(&self.out_dir.join(&file), data)?;
        Ok(output_table(data.schema, file, rows))
    }
}

pub fn output_table(schema: &TableSchema, file: String, rows: u64) -> OutputTable {
    OutputTable {
        name: schema.name.to_string(),
        file,
        rows,
        schema_version: schema.version,
    }
}
