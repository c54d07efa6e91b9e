//! One definition per output table: name, version, and columns with their Arrow type, unit and meaning.
//!
//! Every table granflow writes is declared once as a `static TableSchema`; the Arrow schema written into Parquet
//! (`io::parquet`) and the human-readable JSON in `data-schema/` are both generated from it, and a test asserts the
//! committed JSON equals what the code would write.
use serde::Serialize;

/// Column data types (the subset of Arrow types granflow writes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum DType {
    Float64,
    Int64,
    UInt32,
    UInt64,
    Boolean,
    Utf8,
}

impl DType {
    pub fn name(self) -> &'static str {
        match self {
            DType::Float64 => "Float64",
            DType::Int64 => "Int64",
            DType::UInt32 => "UInt32",
            DType::UInt64 => "UInt64",
            DType::Boolean => "Boolean",
            DType::Utf8 => "Utf8",
        }
    }
}

/// One column: name (with a unit suffix where it has a unit), Arrow type, SI unit ("1" for dimensionless,
/// "" for identifiers and labels) and a one-line meaning.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ColumnDef {
    pub name: &'static str,
    #[serde(rename = "type")]
    pub dtype: DType,
    pub unit: &'static str,
    pub meaning: &'static str,
}

/// A versioned table schema.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TableSchema {
    pub name: &'static str,
    pub version: u32,
    pub description: &'static str,
    pub columns: &'static [ColumnDef],
}

/// Key-value metadata key carrying the schema name in every Parquet file.
pub const META_SCHEMA_NAME: &str = "granflow.schema.name";
/// Key-value metadata key carrying the schema version in every Parquet file.
pub const META_SCHEMA_VERSION: &str = "granflow.schema.version";

/// Shorthand for building column lists in `static` schema definitions.
pub const fn col(name: &'static str, dtype: DType, unit: &'static str, meaning: &'static str) -> ColumnDef {
    ColumnDef {
        name,
        dtype,
        unit,
        meaning,
    }
}

impl TableSchema {
    /// The JSON document stored in `data-schema/<name>.v<version>.json`.
    pub fn to_json(&self) -> String {
        let mut s = serde_json::to_string_pretty(self).expect("schema serialises");
        s.push('\n');
        s
    }

    /// File name of the JSON copy in `data-schema/`.
    pub fn json_file_name(&self) -> String {
        format!("{}.v{}.json", self.name, self.version)
    }

    pub fn column(&self, name: &str) -> Option<&ColumnDef> {
        self.columns.iter().find(|c| c.name == name)
    }
}
