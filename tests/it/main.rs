//! Integration tests: one binary, topical modules. CLI tests run the `pipeline` binary in a fresh temp dir each.
mod bad_input;
mod cli;
mod coupling;
mod determinism;
mod error_vs_runtime;
mod schema;
mod util;
