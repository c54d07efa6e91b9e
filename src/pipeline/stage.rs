//! What a running stage sees: its working directory, its inputs' completed store entries, the scene, the thread
//! count and a progress callback. Stages never see the store layout or the pipeline file.
use super::error::StageError;
use super::key::Work;
use super::manifest::{InputRef, Manifest, OutputTable, StageOutputs};
use super::scene::SceneSpec;
use super::store::Store;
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
    /// Name of the pipeline (the `[pipeline] name`, default the file stem).
    pub pipeline: &'a str,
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
    /// The store, for nested cached artefacts (e.g. DEM refreshes inside a coupled PBM run).
    pub store: &'a Store,
    /// The schema of any table granflow writes, by name (readers of generic inputs: reports, imports). The runner
    /// passes the registry's catalogue, so stages need not reach the registry.
    pub schema_by_name: fn(&str) -> Option<&'static TableSchema>,
}

/// A nested artefact: its store entry and whether it was reused.
#[derive(Debug, Clone)]
pub struct Nested {
    pub dir: PathBuf,
    /// The entry's cache key.
    pub key: String,
    pub manifest: Manifest,
    pub reused: bool,
}

impl StageCtx<'_> {
    /// Inputs of a given stage kind.
    pub fn inputs_of_kind<'b>(&'b self, kind: &'b str) -> impl Iterator<Item = &'b InputArtifact> + 'b {
        self.inputs.iter().filter(move |i| i.kind == kind)
    }

    /// Returns the store entry of the work `params` describes on inputs with `input_keys`, keyed exactly as a
    /// planned stage would be ([`super::key::stage_key`]), running `build` into a fresh working directory
    /// (committed atomically, manifest last) when it is not in the store yet. Used for artefacts created while a
    /// stage runs, such as the DEM re-runs of a coupled PBM, so that they are cached like stages.
    pub fn nested(
        &self,
        label: &str,
        params: &dyn Work,
        input_keys: &[&str],
        build: impl FnOnce(&Path, &str) -> Result<StageOutputs, StageError>,
    ) -> Result<Nested, StageError> {
        self.nested_with_code(label, params, input_keys, &params.code_fingerprint(), build)
    }

    /// [`Self::nested`] keyed with the fingerprint `code` of the code that computes the entry (e.g.
    /// [`crate::core::code::fingerprint_of_parts`]) instead of the stage's whole closure.
    pub fn nested_with_code(
        &self,
        label: &str,
        params: &dyn Work,
        input_keys: &[&str],
        code: &str,
        build: impl FnOnce(&Path, &str) -> Result<StageOutputs, StageError>,
    ) -> Result<Nested, StageError> {
        let key = super::key::stage_key_with_code(params, input_keys, code);
        let store_err = |e: super::error::PipelineError| StageError::Store {
            input: label.to_string(),
            source: Box::new(e),
        };
        if let Some(manifest) = self.store.lookup(&key) {
            return Ok(Nested {
                dir: self.store.entry_dir(&key),
                manifest,
                key,
                reused: true,
            });
        }
        let entry = self.store.begin(&key).map_err(store_err)?;
        let t0 = std::time::Instant::now();
        let outputs = match build(&entry.dir, &key) {
            Ok(o) => o,
            Err(e) => {
                let _ = std::fs::remove_dir_all(&entry.dir);
                return Err(e);
            }
        };
        let manifest = Manifest {
            key: key.clone(),
            stage: label.to_string(),
            kind: params.kind().to_string(),
            stage_version: params.version(),
            crate_version: env!("CARGO_PKG_VERSION").to_string(),
            params: params.params_json(),
            inputs: vec![InputRef {
                stage: self.stage.to_string(),
                key: self.key.to_string(),
            }],
            wall_time_s: t0.elapsed().as_secs_f64(),
            created_unix_s: super::manifest::now_unix(),
            outputs,
        };
        let dir = self.store.commit(entry, &manifest).map_err(store_err)?;
        Ok(Nested {
            dir,
            manifest,
            key,
            reused: false,
        })
    }

    /// Publishes report files of the working directory (`names` relative to it) to
    /// `<project>/reports/<pipeline>/` atomically ([`crate::report::publish`]). Stages record the returned path as
    /// `"published"` in their stats, which is where `pipeline build` finds the reports it lists.
    pub fn publish(&self, names: &[String]) -> Result<PathBuf, StageError> {
        Ok(crate::report::publish::publish(
            self.out_dir,
            names,
            &self.project_dir.join("reports"),
            self.pipeline,
        )?)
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

/// One stage kind: everything the runner needs to parse, validate, plan, key and run it. Each kind implements this
/// in its own module under `stages/`; `registry.rs` lists the implementations once, and parsing, planning, cache
/// keys, schemas and dispatch derive from that list.
pub trait Stage {
    /// The `kind = "…"` of pipeline files.
    const KIND: &'static str;
    /// Bumped when outputs change for the same parameters and code fingerprint (e.g. a dependency upgrade).
    const VERSION: u32;
    /// `module_path!()` of the implementing module: the code fingerprinted into the cache key
    /// (`core::code`).
    const MODULE: &'static str;
    /// One line for `KINDS` listings and the parameter reference.
    const SUMMARY: &'static str;
    type Params: serde::de::DeserializeOwned
        + serde::Serialize
        + crate::core::hash::CacheKey
        + Clone
        + std::fmt::Debug
        + PartialEq;

    /// Every table the stage can write (part of the key, and the source of `data-schema/`).
    fn schemas() -> Vec<&'static TableSchema>;
    fn validate(p: &Self::Params) -> Result<(), Vec<crate::core::validate::ConfigIssue>>;
    /// Resolves parameters against the pipeline file after parsing (e.g. relative paths); `prefix` is the
    /// parameters' dotted path for error messages.
    fn prepare(_p: &mut Self::Params, _file: &Path, _prefix: &str) -> Result<(), super::error::PipelineError> {
        Ok(())
    }
    /// Checks the kinds of the declared inputs, in declared order; `Err` is the message for `stages.<name>.inputs`.
    fn check_inputs(p: &Self::Params, kinds: &[&str]) -> Result<(), String>;
    /// Whether an input of `input_kind` is needed in this scene; `Err(reason)` drops that branch from the plan.
    fn needs_input(_p: &Self::Params, _input_kind: &str, _scene: &SceneSpec) -> Result<(), String> {
        Ok(())
    }
    fn run(p: &Self::Params, ctx: &StageCtx) -> Result<StageOutputs, StageError>;
}

/// `check_inputs` of stages that read nothing.
pub fn no_inputs(kind: &str, kinds: &[&str]) -> Result<(), String> {
    if kinds.is_empty() {
        Ok(())
    } else {
        Err(format!("a {kind} stage takes no inputs"))
    }
}

/// The [`Work`] of a stage kind `S` with parameters `params`, keyed exactly as a planned `S` stage: for nested
/// entries a stage creates with another kind's parameters (a coupled PBM's refresh DEM runs are `dem` work).
pub struct StageWork<'a, S: Stage> {
    params: &'a S::Params,
    _kind: std::marker::PhantomData<S>,
}

impl<'a, S: Stage> StageWork<'a, S> {
    pub fn new(params: &'a S::Params) -> Self {
        Self {
            params,
            _kind: std::marker::PhantomData,
        }
    }
}

impl<S: Stage> Work for StageWork<'_, S> {
    fn kind(&self) -> &'static str {
        S::KIND
    }
    fn version(&self) -> u32 {
        S::VERSION
    }
    fn code_fingerprint(&self) -> String {
        crate::core::code::fingerprint_of_module(S::MODULE)
    }
    fn output_schemas(&self) -> Vec<&'static TableSchema> {
        S::schemas()
    }
    fn params_json(&self) -> serde_json::Value {
        serde_json::to_value(self.params).expect("parameters serialise")
    }
    fn hash_params(&self, h: &mut crate::core::hash::KeyHasher) {
        crate::core::hash::CacheKey::hash_into(self.params, h)
    }
}
