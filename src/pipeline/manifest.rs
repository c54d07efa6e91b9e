//! The manifest written last into every store entry, and what stages hand back to the runner.
use serde::{Deserialize, Serialize};

/// One output table of a stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OutputTable {
    /// Table (schema) name, e.g. `pbm_summary`.
    pub name: String,
    /// Path of the Parquet file relative to the store entry.
    pub file: String,
    pub rows: u64,
    pub schema_version: u32,
}

/// What a stage run returns.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct StageOutputs {
    pub tables: Vec<OutputTable>,
    /// Other files (reports, plots) relative to the store entry.
    pub files: Vec<String>,
    /// Stage-specific statistics (solver statistics, DEM cost, …).
    pub stats: serde_json::Value,
    /// Keys of nested store entries this output depends on (kept by `pipeline clean` with it).
    #[serde(default)]
    pub nested: Vec<String>,
}

/// An input edge as recorded in a manifest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InputRef {
    pub stage: String,
    pub key: String,
}

/// `manifest.json` of a store entry. Its presence marks the entry complete.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub key: String,
    pub stage: String,
    pub kind: String,
    pub stage_version: u32,
    pub crate_version: String,
    pub params: serde_json::Value,
    pub inputs: Vec<InputRef>,
    pub wall_time_s: f64,
    pub created_unix_s: u64,
    pub outputs: StageOutputs,
}

impl Manifest {
    pub fn table(&self, name: &str) -> Option<&OutputTable> {
        self.outputs.tables.iter().find(|t| t.name == name)
    }
}

/// Seconds since the Unix epoch (0 if the clock is before it), for `created_unix_s` and build records.
pub fn now_unix() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs())
}
