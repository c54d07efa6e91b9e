//! Reports: pure render-to-bytes (Markdown text, SVG plots via plotters, particle pictures as RGB pixels); the
//! pipeline's report stage writes the files ([`render::write_png`] is the one writer: PNG encoding needs a
//! path). Imports `core`, `io`, `tables`, `pbm`.
pub mod calibration;
pub mod heatmap;
pub mod library;
pub mod maps;
pub mod markdown;
pub mod pictures;
pub mod plot;
pub mod process;
pub mod psd;
pub mod publish;
pub mod render;
pub mod s2;
pub mod sections;
pub mod studies;

#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error("plot `{plot}`: {message}")]
    Plot { plot: String, message: String },
    #[error("report input `{table}`: {message}")]
    Input { table: String, message: String },
    /// The DEM run a picture writer observed failed.
    #[error("DEM: {0}")]
    Dem(#[from] crate::dem::DemError),
    #[error("{path}: cannot {action}: {source}")]
    Fs {
        path: std::path::PathBuf,
        action: &'static str,
        source: std::io::Error,
    },
}
