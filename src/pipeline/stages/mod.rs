//! Stage implementations: each turns its inputs' store entries plus its parameters into output tables.
pub mod aggregate;
pub mod calibrate;
pub mod coupled;
pub mod dem;
pub mod engine_comparison;
pub mod error_vs_runtime;
pub mod import;
pub mod merge_tables;
pub mod pbm;
pub mod pbm_studies;
pub mod report;
pub mod s2_study;
pub mod sensitivities;
pub mod test_values;
