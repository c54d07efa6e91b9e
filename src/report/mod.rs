//! Reports: pure render-to-bytes (Markdown text, SVG plots via plotters); the pipeline's report stage writes the
//! files. Imports `core`, `io`, `tables`, `pbm`.
pub mod markdown;
pub mod plot;
pub mod sections;
pub mod studies;

#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error("plot `{plot}`: {message}")]
    Plot { plot: String, message: String },
    #[error("report input `{table}`: {message}")]
    Input { table: String, message: String },
}
