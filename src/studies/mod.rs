//! Studies: parameter sweeps and reproductions built from the engines and models below (typed results and the
//! schemas of their tables); stages in `pipeline/stages/` run them and write their tables, `report/` renders
//! them.
pub mod engine_comparison;
pub mod error_vs_runtime;
pub mod s2;
pub mod sensitivities;
