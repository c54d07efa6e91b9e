//! `PbmError`: every way the population balance stage can fail, as structured variants (no panics on bad
//! numbers; a failed factorisation is an error value the integrator turns into a step rejection).
use crate::core::ConfigIssue;

/// Errors of the PBM solver.
#[derive(Debug, thiserror::Error)]
pub enum PbmError {
    /// The configuration failed validation (each issue names its key path and the allowed range).
    #[error("invalid PBM configuration: {}", .0.iter().map(|i| i.to_string()).collect::<Vec<_>>().join("; "))]
    InvalidConfig(Vec<ConfigIssue>),
    /// A mechanistic kernel was configured but no kernel table was supplied.
    #[error("the configuration uses a mechanistic kernel but no kernel table was given")]
    MissingKernelTable,
    /// The kernel table does not fit the configuration (e.g. wrong number of per-class entries).
    #[error("kernel table unusable: {reason}")]
    BadKernelTable { reason: &'static str },
    /// The sparse LU factorisation failed or produced a non-finite solution (singular iteration matrix).
    #[error("singular iteration matrix at t = {t:.6e} s (h = {h:.3e} s)")]
    SingularMatrix { t: f64, h: f64 },
    /// The step size fell below the representable minimum (repeated Newton or error-test failures).
    #[error("{method}: step size {h:.3e} s too small at t = {t:.6e} s after {steps} steps")]
    StepTooSmall {
        method: &'static str,
        t: f64,
        h: f64,
        steps: u64,
    },
    /// The step limit was reached before the final output time.
    #[error("{method}: maximum of {max_steps} steps reached at t = {t:.6e} s")]
    MaxSteps {
        method: &'static str,
        t: f64,
        max_steps: u64,
    },
    /// A rate or state became non-finite (NaN or infinity).
    #[error("non-finite value in the {what} at t = {t:.6e} s")]
    NonFinite { what: &'static str, t: f64 },
    /// The Jacobian assembly touched an entry outside the precomputed sparsity pattern (a programming error,
    /// reported instead of silently dropped).
    #[error("Jacobian entry ({row}, {col}) is outside the sparsity pattern")]
    PatternMiss { row: usize, col: usize },
    /// Writing an output table failed its schema check.
    #[error(transparent)]
    Io(#[from] crate::io::IoError),
    /// A kernel table cannot serve the PBM grid (cells without a covered entry or a fitted fallback).
    #[error(transparent)]
    Table(#[from] crate::tables::TableError),
    /// A compartment's screw element has no kernel table among those given.
    #[error(
        "compartments[{compartment}] (\"{name}\", element = {element}) has no kernel table: the inputs hold tables \
         for elements [{}]; set the compartment's `element` to one of them or add an aggregate stage over all events",
        have.join(", ")
    )]
    NoTableForCompartment {
        compartment: usize,
        name: String,
        element: String,
        have: Vec<String>,
    },
}

#[cfg(test)]
mod tests {
    #[test]
    fn error_is_send_sync() {
        fn check<T: Send + Sync + 'static>() {}
        check::<super::PbmError>();
    }
}
