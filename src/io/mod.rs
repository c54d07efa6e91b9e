//! Parquet input/output through arrow-rs. Every file carries its schema name and version in key-value metadata
//! (`core::schema::META_SCHEMA_*`); readers refuse a mismatch with [`IoError::SchemaMismatch`].
//! Imports only `core`.
pub mod parquet;

pub use self::parquet::{Column, IoError, TableData, TableWriter, read_table, write_table};
