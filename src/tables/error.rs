//! [`TableError`]: everything that can go wrong building, storing or querying kernel tables.
use super::OutOfSupport;
use crate::core::ConfigIssue;
use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum TableError {
    #[error(transparent)]
    Io(#[from] crate::io::IoError),
    /// Writing synthetic collision events failed.
    #[error(transparent)]
    Events(crate::events::EventsError),
    /// The polars aggregation failed (unreadable events, missing column, …).
    #[error("aggregation query `{query}` failed: {source}")]
    Polars {
        query: &'static str,
        #[source]
        source: polars::error::PolarsError,
    },
    /// A result column of the aggregation did not have the expected type or contained nulls.
    #[error("aggregation query `{query}`: result column `{column}` is missing, mistyped or contains nulls")]
    ResultColumn { query: &'static str, column: &'static str },
    #[error("invalid aggregate configuration: {}", issues.iter().map(|i| i.to_string()).collect::<Vec<_>>().join("; "))]
    InvalidConfig { issues: Vec<ConfigIssue> },
    #[error("no collision-event files given")]
    NoEventFiles,
    #[error("{path}: event file paths must be valid UTF-8 for the polars scan")]
    NonUtf8Path { path: PathBuf },
    #[error("`{what}` must be a finite number > 0, got {value}")]
    NonPositive { what: &'static str, value: f64 },
    /// An element-selected table of a kneading-zone run whose DEM has no element of that kind.
    #[error("element = \"{element}\": the DEM run has no screw element of that kind to normalise the table by")]
    NoElementRegion { element: &'static str },
    #[error("empty time window: [{t0_s}, {t1_s}) s after skipping the transient")]
    EmptyWindow { t0_s: f64, t1_s: f64 },
    #[error("particle counts given for {found} classes, the grid has {expected}")]
    ParticleCountLength { expected: usize, found: usize },
    #[error("particle list: {radii} radii but {porosities} porosities")]
    ParticleListLength { radii: usize, porosities: usize },
    #[error("mean particle count of class {class} must be finite and >= 0, got {value}")]
    BadParticleCount { class: usize, value: f64 },
    /// Collisions were recorded for a class that holds no particles: the inputs are inconsistent.
    #[error("{impacts} impacts recorded for class {class}, which holds no particles on average")]
    ImpactsWithoutParticles { class: usize, impacts: u64 },
    /// The grid has more classes than the aggregation's packed group keys can hold.
    #[error("the grid has {classes} classes, the aggregation supports at most {max}")]
    TooManyClasses { classes: usize, max: usize },
    #[error(transparent)]
    OutOfSupport(#[from] OutOfSupport),
    /// A pair inside the grid without enough collisions, and no surrogate allowed or available to fill it.
    #[error(
        "class pair ({class_a}, {class_b}) is not covered ({count} collisions < min_count {min_count}) and no \
         surrogate fill is allowed/available"
    )]
    NotCovered {
        class_a: usize,
        class_b: usize,
        count: u64,
        min_count: u64,
    },
    /// PBM cells that no covered table entry serves and no fitted fallback model can (see [`super::field`]).
    #[error(
        "{cells} PBM cells (e.g. {examples}) lie outside the kernel table's covered classes and there is no \
         {what} fallback: {state}; widen the DEM population over these sizes, refresh the table (coupling \
         mode = \"drift\") or enable the surrogate"
    )]
    NoFallback {
        what: &'static str,
        state: String,
        cells: usize,
        examples: String,
    },
    #[error("no kernel tables to merge")]
    NothingToMerge,
    /// Tables pooled into a library must share one class grid.
    #[error("table {table} of the merge has a different class grid from the first; aggregate every input on one grid")]
    GridMismatch { table: usize },
    /// A table handed to the writer whose vectors do not match its grid.
    #[error("kernel table is inconsistent: {what} has length {found}, expected {expected}")]
    Inconsistent {
        what: &'static str,
        expected: usize,
        found: usize,
    },
    #[error("{path}: column `{column}` row {row}: non-finite value {value}")]
    NonFinite {
        path: PathBuf,
        column: &'static str,
        row: usize,
        value: f64,
    },
    #[error("{path}: metadata `{key}` {problem}")]
    BadMetadata {
        path: PathBuf,
        key: &'static str,
        problem: String,
    },
    #[error("{path}: {found} rows, the grid in the metadata implies {expected}")]
    RowCount {
        path: PathBuf,
        expected: usize,
        found: usize,
    },
    #[error("{path}: row {row} is class (pair) {found}, expected {expected}")]
    RowOrder {
        path: PathBuf,
        row: usize,
        expected: String,
        found: String,
    },
}

#[cfg(test)]
mod tests {
    #[test]
    fn table_error_is_send_sync() {
        fn check<T: Send + Sync + 'static>() {}
        check::<super::TableError>();
    }
}
