//! Calibration against measurements: measured PSDs, porosities and moistures in (`measurements`), the PBM's free
//! constants fitted by weighted least squares at one or more operating points (`fit`, `optimize`), parameter
//! standard errors and correlations, and 90 % bands of the predicted d10/d50/d90 and porosity split into the fit's
//! share and the DEM statistics' share (`bands`); synthetic-truth data for demonstrations (`synthetic`).
//!
//! The PBM is table-driven, so a calibration re-runs only the PBM: the kernel tables of the DEM are read once.
pub mod bands;
mod error;
pub mod fit;
pub mod measurements;
pub mod optimize;
pub mod params;
pub mod predict;
pub mod run;
pub mod synthetic;
pub mod tables;

pub use fit::{FitSettings, Model, Sigma};
pub use measurements::{MEASUREMENTS, Measurement, Quantity};
pub use params::{FreeParameter, OperatingPoint, ParamScale};

pub use error::CalibrationError;

#[cfg(test)]
mod tests;
