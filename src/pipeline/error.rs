//! `PipelineError`: everything the runner can report, split into configuration errors (exit code 2) and
//! execution errors (exit code 1).
use std::path::PathBuf;

/// A stage failed while running; wraps each stage layer's own error.
#[derive(Debug, thiserror::Error)]
pub enum StageError {
    #[error(transparent)]
    Io(#[from] crate::io::IoError),
    #[error(transparent)]
    Events(#[from] crate::events::EventsError),
    #[error("{path}: cannot {action}: {source}")]
    Fs {
        path: PathBuf,
        action: &'static str,
        source: std::io::Error,
    },
    /// An input (a stage's table or manifest) lacks what this stage needs, or has the wrong shape.
    #[error("input `{input}`: {problem}")]
    Input { input: String, problem: String },
    /// A cached nested entry (e.g. one S2 study run) could not be read back as the type it stores.
    #[error("stored entry {entry}: {source}")]
    StoredEntry { entry: String, source: crate::io::IoError },
    #[error("engine `{engine}`: {source}")]
    Engine {
        engine: String,
        source: crate::engines::ExternalError,
    },
    #[error("{input}: store: {source}")]
    Store { input: String, source: Box<PipelineError> },
    /// A stored entry's parameters (its manifest) do not parse as the configuration type that wrote them.
    #[error("input `{input}`: stored parameters do not parse: {source}")]
    StoredParams { input: String, source: serde_json::Error },
    #[error("input `{input}`: manifest lacks a DEM run summary: {source}")]
    Summary { input: String, source: serde_json::Error },
    #[error("stage `{stage}`: coupling: {source}")]
    Coupling {
        stage: String,
        source: crate::coupling::CouplingError,
    },
    #[error("inputs `{inputs}`: {source}")]
    Comparison {
        inputs: String,
        source: crate::studies::engine_comparison::ComparisonError,
    },
    #[error(transparent)]
    Report(#[from] crate::report::ReportError),
    #[error("DEM: {0}")]
    Dem(#[from] crate::dem::DemError),
    #[error("PBM: {0}")]
    Pbm(#[from] crate::pbm::PbmError),
    #[error("kernel tables: {0}")]
    Table(#[from] crate::tables::TableError),
    #[error("calibration: {0}")]
    Calibration(crate::calibration::CalibrationError),
    #[error("test stage asked to fail: {0}")]
    Requested(String),
}

#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// The pipeline file is malformed or a parameter is out of range.
    #[error("{file}: {}{message}", if path.is_empty() { String::new() } else { format!("`{path}`: ") })]
    Config {
        file: PathBuf,
        path: String,
        message: String,
    },
    /// The stage graph is not a DAG.
    #[error("{file}: stages form a cycle: {}", cycle.join(" -> "))]
    Cycle { file: PathBuf, cycle: Vec<String> },
    /// A requested target or forced stage does not exist.
    #[error("{file}: no stage named `{name}` (stages: {})", known.join(", "))]
    UnknownStage {
        file: PathBuf,
        name: String,
        known: Vec<String>,
    },
    /// No build of this pipeline has been recorded yet.
    #[error("{file}: no build recorded in store {store} — run `pipeline build {file}` first", file = file.display(), store = store.display())]
    NoBuild { file: PathBuf, store: PathBuf },
    /// A stage failed.
    #[error("stage `{stage}` ({kind}) failed: {source}")]
    Stage {
        stage: String,
        kind: &'static str,
        source: Box<StageError>,
    },
    /// The store could not be read or written.
    #[error("store {path}: cannot {action}: {source}")]
    Store {
        path: PathBuf,
        action: &'static str,
        source: std::io::Error,
    },
    /// A query was refused or failed.
    #[error("query: {0}")]
    Query(String),
    /// A command-line argument is not allowed.
    #[error("{0}")]
    Usage(String),
}

impl PipelineError {
    pub fn config(file: &std::path::Path, path: impl Into<String>, message: impl Into<String>) -> Self {
        PipelineError::Config {
            file: file.to_path_buf(),
            path: path.into(),
            message: message.into(),
        }
    }
    /// The first of a validation's issues (paths under `prefix`, e.g. `stages.pbm.params.`), counting the rest.
    pub fn from_issues(file: &std::path::Path, prefix: &str, issues: &[crate::core::ConfigIssue]) -> Self {
        let Some(first) = issues.first() else {
            return Self::config(file, prefix.trim_end_matches('.'), "invalid");
        };
        let more = if issues.len() > 1 {
            format!(" (and {} more problems)", issues.len() - 1)
        } else {
            String::new()
        };
        Self::config(
            file,
            format!("{prefix}{}", first.path),
            format!("{}{more}", first.message),
        )
    }
    /// Process exit code: 2 for configuration/usage errors, 1 for failures while building.
    pub fn exit_code(&self) -> u8 {
        match self {
            PipelineError::Config { .. }
            | PipelineError::Cycle { .. }
            | PipelineError::UnknownStage { .. }
            | PipelineError::NoBuild { .. }
            | PipelineError::Query(_)
            | PipelineError::Usage(_) => 2,
            PipelineError::Stage { .. } | PipelineError::Store { .. } => 1,
        }
    }
}

pub fn store_err(path: &std::path::Path, action: &'static str) -> impl FnOnce(std::io::Error) -> PipelineError {
    let path = path.to_path_buf();
    move |source| PipelineError::Store { path, action, source }
}
