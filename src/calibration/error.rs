//! The calibration layer's error enum.
use std::path::PathBuf;

/// Errors of the calibration layer.
#[derive(Debug, Clone, thiserror::Error)]
pub enum CalibrationError {
    #[error("{}: {message}", path.display())]
    File { path: PathBuf, message: String },
    #[error("{}, line {line}, column `{column}`: {message}", path.display())]
    Field {
        path: PathBuf,
        line: u32,
        column: String,
        message: String,
    },
    #[error("{0}")]
    Data(String),
    #[error("the PBM failed at operating point `{0}`: {1}")]
    Pbm(String, String),
    #[error("optimiser: {0}")]
    Optimiser(String),
}
