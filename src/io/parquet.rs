//! Columnar tables ↔ Parquet (zstd, bounded row groups), built from one [`TableSchema`] definition per table.
use crate::core::atomic::{sync_dir, temp_sibling};
use crate::core::schema::{DType, META_SCHEMA_NAME, META_SCHEMA_VERSION, TableSchema};
use arrow::array::{Array, ArrayRef, BooleanArray, Float64Array, Int64Array, StringArray, UInt32Array, UInt64Array};
use arrow::datatypes::{DataType, Field, Schema};
use arrow::record_batch::RecordBatch;
use parquet::arrow::ArrowWriter;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::metadata::{KeyValue, ParquetMetaData};
use parquet::file::properties::WriterProperties;
use std::fs::{self, File};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Default number of rows per Parquet row group (bounds writer memory for streamed tables).
pub const ROW_GROUP_ROWS: usize = 65_536;

#[derive(Debug, thiserror::Error)]
pub enum IoError {
    #[error("{path}: cannot {action}: {source}")]
    Fs {
        path: PathBuf,
        action: &'static str,
        source: std::io::Error,
    },
    #[error("{path}: not a readable Parquet file: {message}")]
    NotParquet { path: PathBuf, message: String },
    #[error("{path}: schema mismatch: expected table `{expected}` version {expected_version}, found {found}")]
    SchemaMismatch {
        path: PathBuf,
        expected: &'static str,
        expected_version: u32,
        found: String,
    },
    #[error("{path}: column `{column}` {problem}")]
    BadColumn {
        path: PathBuf,
        column: String,
        problem: String,
    },
    #[error("table `{table}`: column `{column}` {problem}")]
    InvalidData {
        table: &'static str,
        column: String,
        problem: String,
    },
}

/// One column of values. The variant must match the column's [`DType`].
#[derive(Debug, Clone, PartialEq)]
pub enum Column {
    F64(Vec<f64>),
    I64(Vec<i64>),
    U32(Vec<u32>),
    U64(Vec<u64>),
    Bool(Vec<bool>),
    Str(Vec<String>),
}

impl Column {
    pub fn len(&self) -> usize {
        match self {
            Column::F64(v) => v.len(),
            Column::I64(v) => v.len(),
            Column::U32(v) => v.len(),
            Column::U64(v) => v.len(),
            Column::Bool(v) => v.len(),
            Column::Str(v) => v.len(),
        }
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    pub fn dtype(&self) -> DType {
        match self {
            Column::F64(_) => DType::Float64,
            Column::I64(_) => DType::Int64,
            Column::U32(_) => DType::UInt32,
            Column::U64(_) => DType::UInt64,
            Column::Bool(_) => DType::Boolean,
            Column::Str(_) => DType::Utf8,
        }
    }
    fn to_arrow(&self) -> ArrayRef {
        match self {
            Column::F64(v) => Arc::new(Float64Array::from(v.clone())),
            Column::I64(v) => Arc::new(Int64Array::from(v.clone())),
            Column::U32(v) => Arc::new(UInt32Array::from(v.clone())),
            Column::U64(v) => Arc::new(UInt64Array::from(v.clone())),
            Column::Bool(v) => Arc::new(BooleanArray::from(v.clone())),
            Column::Str(v) => Arc::new(StringArray::from(v.clone())),
        }
    }
    pub fn as_f64(&self) -> Option<&[f64]> {
        if let Column::F64(v) = self { Some(v) } else { None }
    }
    pub fn as_u32(&self) -> Option<&[u32]> {
        if let Column::U32(v) = self { Some(v) } else { None }
    }
    pub fn as_u64(&self) -> Option<&[u64]> {
        if let Column::U64(v) = self { Some(v) } else { None }
    }
    pub fn as_i64(&self) -> Option<&[i64]> {
        if let Column::I64(v) = self { Some(v) } else { None }
    }
    pub fn as_bool(&self) -> Option<&[bool]> {
        if let Column::Bool(v) = self { Some(v) } else { None }
    }
    pub fn as_str(&self) -> Option<&[String]> {
        if let Column::Str(v) = self { Some(v) } else { None }
    }
}

/// A whole table in memory: columns in schema order plus extra key-value metadata.
#[derive(Debug, Clone, PartialEq)]
pub struct TableData {
    pub schema: &'static TableSchema,
    pub columns: Vec<Column>,
    pub metadata: Vec<(String, String)>,
}

impl TableData {
    pub fn new(schema: &'static TableSchema, columns: Vec<Column>) -> Self {
        Self {
            schema,
            columns,
            metadata: Vec::new(),
        }
    }
    /// A table of the schema with no rows.
    pub fn empty(schema: &'static TableSchema) -> Self {
        Self::new(schema, schema.columns.iter().map(|c| empty(c.dtype)).collect())
    }
    pub fn rows(&self) -> usize {
        self.columns.first().map_or(0, Column::len)
    }
    /// Column by name.
    pub fn col(&self, name: &str) -> Option<&Column> {
        let idx = self.schema.columns.iter().position(|c| c.name == name)?;
        self.columns.get(idx)
    }
    pub fn meta(&self, key: &str) -> Option<&str> {
        self.metadata.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str())
    }
    /// A table from columns given by name, in any order: each name must be a column of the schema and every
    /// schema column must be given, so two swapped columns of the same type cannot pass unnoticed (as they can
    /// with positional [`TableData::new`]). Checked with [`TableData::validate`].
    pub fn named(schema: &'static TableSchema, columns: Vec<(&str, Column)>) -> Result<Self, IoError> {
        let mut slots: Vec<Option<Column>> = (0..schema.columns.len()).map(|_| None).collect();
        for (name, col) in columns {
            let Some(k) = schema.columns.iter().position(|c| c.name == name) else {
                return Err(IoError::InvalidData {
                    table: schema.name,
                    column: name.to_string(),
                    problem: "is not a column of the schema".into(),
                });
            };
            if slots[k].replace(col).is_some() {
                return Err(IoError::InvalidData {
                    table: schema.name,
                    column: name.to_string(),
                    problem: "given twice".into(),
                });
            }
        }
        let mut out = Vec::with_capacity(slots.len());
        for (def, slot) in schema.columns.iter().zip(slots) {
            out.push(slot.ok_or_else(|| IoError::InvalidData {
                table: schema.name,
                column: def.name.to_string(),
                problem: "missing".into(),
            })?);
        }
        let t = Self::new(schema, out);
        t.validate()?;
        Ok(t)
    }

    /// Checks column count, types and equal lengths against the schema.
    pub fn validate(&self) -> Result<(), IoError> {
        let s = self.schema;
        if self.columns.len() != s.columns.len() {
            return Err(IoError::InvalidData {
                table: s.name,
                column: "*".into(),
                problem: format!("expected {} columns, got {}", s.columns.len(), self.columns.len()),
            });
        }
        let n = self.rows();
        for (def, col) in s.columns.iter().zip(&self.columns) {
            if def.dtype != col.dtype() {
                return Err(IoError::InvalidData {
                    table: s.name,
                    column: def.name.into(),
                    problem: format!("has type {:?}, schema says {:?}", col.dtype(), def.dtype),
                });
            }
            if col.len() != n {
                return Err(IoError::InvalidData {
                    table: s.name,
                    column: def.name.into(),
                    problem: format!("has {} rows, first column has {n}", col.len()),
                });
            }
        }
        Ok(())
    }
}

fn arrow_type(d: DType) -> DataType {
    match d {
        DType::Float64 => DataType::Float64,
        DType::Int64 => DataType::Int64,
        DType::UInt32 => DataType::UInt32,
        DType::UInt64 => DataType::UInt64,
        DType::Boolean => DataType::Boolean,
        DType::Utf8 => DataType::Utf8,
    }
}

/// The Arrow schema of a table definition (all columns non-nullable).
pub fn arrow_schema(s: &TableSchema) -> Arc<Schema> {
    Arc::new(Schema::new(
        s.columns
            .iter()
            .map(|c| Field::new(c.name, arrow_type(c.dtype), false))
            .collect::<Vec<_>>(),
    ))
}

/// Streaming Parquet writer for one table: rows arrive in batches, row groups are bounded, the file appears at
/// its final path only after [`TableWriter::finish`] (temp file + fsync + rename).
pub struct TableWriter {
    schema: &'static TableSchema,
    arrow_schema: Arc<Schema>,
    writer: Option<ArrowWriter<File>>,
    tmp: PathBuf,
    target: PathBuf,
    rows: u64,
}

impl TableWriter {
    pub fn create(target: &Path, schema: &'static TableSchema, metadata: &[(String, String)]) -> Result<Self, IoError> {
        let tmp = temp_sibling(target);
        let file = File::create(&tmp).map_err(|e| IoError::Fs {
            path: tmp.clone(),
            action: "create",
            source: e,
        })?;
        let mut kv = vec![
            KeyValue::new(META_SCHEMA_NAME.to_string(), schema.name.to_string()),
            KeyValue::new(META_SCHEMA_VERSION.to_string(), schema.version.to_string()),
        ];
        kv.extend(metadata.iter().map(|(k, v)| KeyValue::new(k.clone(), v.clone())));
        let props = WriterProperties::builder()
            .set_compression(Compression::ZSTD(ZstdLevel::try_new(3).expect("valid zstd level")))
            .set_max_row_group_row_count(Some(ROW_GROUP_ROWS))
            .set_key_value_metadata(Some(kv))
            .build();
        let arrow_schema = arrow_schema(schema);
        let writer =
            ArrowWriter::try_new(file, arrow_schema.clone(), Some(props)).map_err(|e| IoError::NotParquet {
                path: tmp.clone(),
                message: e.to_string(),
            })?;
        Ok(Self {
            schema,
            arrow_schema,
            writer: Some(writer),
            tmp,
            target: target.to_path_buf(),
            rows: 0,
        })
    }

    /// Appends a batch of rows given as columns in schema order.
    pub fn write(&mut self, columns: Vec<Column>) -> Result<(), IoError> {
        let data = TableData::new(self.schema, columns);
        data.validate()?;
        if data.rows() == 0 {
            return Ok(());
        }
        let arrays: Vec<ArrayRef> = data.columns.iter().map(Column::to_arrow).collect();
        let batch = RecordBatch::try_new(self.arrow_schema.clone(), arrays).map_err(|e| IoError::NotParquet {
            path: self.tmp.clone(),
            message: e.to_string(),
        })?;
        self.rows += batch.num_rows() as u64;
        self.writer
            .as_mut()
            .expect("writer open until finish")
            .write(&batch)
            .map_err(|e| IoError::NotParquet {
                path: self.tmp.clone(),
                message: e.to_string(),
            })
    }

    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Closes the file, fsyncs and renames it into place. Returns the number of rows written.
    /// On failure the temp file is removed, as an unfinished writer's is on drop.
    pub fn finish(mut self) -> Result<u64, IoError> {
        let result = self.close();
        if result.is_err() {
            let _ = fs::remove_file(&self.tmp);
        }
        result
    }

    fn close(&mut self) -> Result<u64, IoError> {
        let writer = self.writer.take().expect("finish once");
        let file = writer.into_inner().map_err(|e| IoError::NotParquet {
            path: self.tmp.clone(),
            message: e.to_string(),
        })?;
        file.sync_all().map_err(|e| IoError::Fs {
            path: self.tmp.clone(),
            action: "fsync",
            source: e,
        })?;
        drop(file);
        fs::rename(&self.tmp, &self.target).map_err(|e| IoError::Fs {
            path: self.target.clone(),
            action: "rename into",
            source: e,
        })?;
        let _ = sync_dir(self.target.parent().unwrap_or_else(|| Path::new(".")));
        Ok(self.rows)
    }
}

impl Drop for TableWriter {
    fn drop(&mut self) {
        if self.writer.is_some() {
            let _ = fs::remove_file(&self.tmp);
        }
    }
}

/// Writes a whole table atomically.
pub fn write_table(target: &Path, data: &TableData) -> Result<u64, IoError> {
    data.validate()?;
    let mut w = TableWriter::create(target, data.schema, &data.metadata)?;
    // Split into row groups of bounded size.
    let n = data.rows();
    if n == 0 {
        return w.finish();
    }
    let mut start = 0;
    while start < n {
        let end = (start + ROW_GROUP_ROWS).min(n);
        let part = data.columns.iter().map(|c| slice(c, start, end)).collect();
        w.write(part)?;
        start = end;
    }
    w.finish()
}

fn slice(c: &Column, a: usize, b: usize) -> Column {
    match c {
        Column::F64(v) => Column::F64(v[a..b].to_vec()),
        Column::I64(v) => Column::I64(v[a..b].to_vec()),
        Column::U32(v) => Column::U32(v[a..b].to_vec()),
        Column::U64(v) => Column::U64(v[a..b].to_vec()),
        Column::Bool(v) => Column::Bool(v[a..b].to_vec()),
        Column::Str(v) => Column::Str(v[a..b].to_vec()),
    }
}

/// Reads the key-value metadata of a Parquet file and checks its schema name and version.
pub fn read_metadata(path: &Path, schema: &'static TableSchema) -> Result<Vec<(String, String)>, IoError> {
    let file = File::open(path).map_err(|e| IoError::Fs {
        path: path.into(),
        action: "open",
        source: e,
    })?;
    let builder = ParquetRecordBatchReaderBuilder::try_new(file).map_err(|e| IoError::NotParquet {
        path: path.into(),
        message: e.to_string(),
    })?;
    let kv = kv_of(builder.metadata().file_metadata().key_value_metadata());
    check_schema(path, schema, &kv)?;
    Ok(kv)
}

fn kv_of(kv: Option<&Vec<KeyValue>>) -> Vec<(String, String)> {
    kv.map(|v| {
        v.iter()
            .map(|k| (k.key.clone(), k.value.clone().unwrap_or_default()))
            .collect()
    })
    .unwrap_or_default()
}

fn check_schema(path: &Path, schema: &'static TableSchema, kv: &[(String, String)]) -> Result<(), IoError> {
    let get = |k: &str| kv.iter().find(|(kk, _)| kk == k).map(|(_, v)| v.clone());
    let name = get(META_SCHEMA_NAME);
    let version = get(META_SCHEMA_VERSION);
    if name.as_deref() != Some(schema.name) || version.as_deref() != Some(&schema.version.to_string()) {
        return Err(IoError::SchemaMismatch {
            path: path.into(),
            expected: schema.name,
            expected_version: schema.version,
            found: format!(
                "table `{}` version {}",
                name.unwrap_or_else(|| "<none>".into()),
                version.unwrap_or_else(|| "<none>".into())
            ),
        });
    }
    Ok(())
}

/// Refuses column chunks whose byte range is negative or lies outside the file: the arrow-rs reader asserts on
/// negative offsets and would panic on such a (corrupt or hostile) footer (found by the `parquet_table` and
/// `kernel_table` fuzz targets).
fn check_chunks(path: &Path, meta: &ParquetMetaData, file_len: u64) -> Result<(), IoError> {
    for (g, rg) in meta.row_groups().iter().enumerate() {
        for c in rg.columns() {
            let start = c.dictionary_page_offset().unwrap_or_else(|| c.data_page_offset());
            let len = c.compressed_size();
            let inside = u64::try_from(start)
                .ok()
                .zip(u64::try_from(len).ok())
                .and_then(|(a, b)| a.checked_add(b))
                .is_some_and(|end| end <= file_len);
            if !inside {
                return Err(IoError::NotParquet {
                    path: path.into(),
                    message: format!(
                        "row group {g}, column `{}`: chunk at byte {start} with length {len} lies outside the \
                         file ({file_len} bytes)",
                        c.column_path().string()
                    ),
                });
            }
        }
    }
    Ok(())
}

/// Reads a whole table, checking schema name/version metadata, column presence and types.
pub fn read_table(path: &Path, schema: &'static TableSchema) -> Result<TableData, IoError> {
    let file = File::open(path).map_err(|e| IoError::Fs {
        path: path.into(),
        action: "open",
        source: e,
    })?;
    let file_len = file
        .metadata()
        .map_err(|e| IoError::Fs {
            path: path.into(),
            action: "stat",
            source: e,
        })?
        .len();
    let builder = ParquetRecordBatchReaderBuilder::try_new(file).map_err(|e| IoError::NotParquet {
        path: path.into(),
        message: e.to_string(),
    })?;
    let kv = kv_of(builder.metadata().file_metadata().key_value_metadata());
    check_schema(path, schema, &kv)?;
    check_chunks(path, builder.metadata(), file_len)?;
    let file_schema = builder.schema().clone();
    let mut idx = Vec::with_capacity(schema.columns.len());
    for def in schema.columns {
        let Ok(i) = file_schema.index_of(def.name) else {
            return Err(IoError::BadColumn {
                path: path.into(),
                column: def.name.into(),
                problem: "is missing".into(),
            });
        };
        let found = file_schema.field(i).data_type();
        if *found != arrow_type(def.dtype) {
            return Err(IoError::BadColumn {
                path: path.into(),
                column: def.name.into(),
                problem: format!("has type {found}, expected {}", def.dtype.name()),
            });
        }
        idx.push(i);
    }
    let reader = builder.build().map_err(|e| IoError::NotParquet {
        path: path.into(),
        message: e.to_string(),
    })?;
    let mut columns: Vec<Column> = schema.columns.iter().map(|d| empty(d.dtype)).collect();
    for batch in reader {
        let batch = batch.map_err(|e| IoError::NotParquet {
            path: path.into(),
            message: e.to_string(),
        })?;
        for (c, &i) in columns.iter_mut().zip(&idx) {
            append(c, batch.column(i).as_ref(), path, schema)?;
        }
    }
    Ok(TableData {
        schema,
        columns,
        metadata: kv,
    })
}

fn empty(d: DType) -> Column {
    match d {
        DType::Float64 => Column::F64(Vec::new()),
        DType::Int64 => Column::I64(Vec::new()),
        DType::UInt32 => Column::U32(Vec::new()),
        DType::UInt64 => Column::U64(Vec::new()),
        DType::Boolean => Column::Bool(Vec::new()),
        DType::Utf8 => Column::Str(Vec::new()),
    }
}

fn append(c: &mut Column, a: &dyn Array, path: &Path, schema: &TableSchema) -> Result<(), IoError> {
    if a.null_count() > 0 {
        return Err(IoError::BadColumn {
            path: path.into(),
            column: format!("(a column of {})", schema.name),
            problem: "contains nulls".into(),
        });
    }
    let any = a.as_any();
    let ok = match c {
        Column::F64(v) => any.downcast_ref::<Float64Array>().map(|x| v.extend(x.values().iter())),
        Column::I64(v) => any.downcast_ref::<Int64Array>().map(|x| v.extend(x.values().iter())),
        Column::U32(v) => any.downcast_ref::<UInt32Array>().map(|x| v.extend(x.values().iter())),
        Column::U64(v) => any.downcast_ref::<UInt64Array>().map(|x| v.extend(x.values().iter())),
        Column::Bool(v) => any
            .downcast_ref::<BooleanArray>()
            .map(|x| v.extend(x.iter().map(|b| b.unwrap_or(false)))),
        Column::Str(v) => any
            .downcast_ref::<StringArray>()
            .map(|x| v.extend(x.iter().map(|s| s.unwrap_or("").to_string()))),
    };
    ok.ok_or_else(|| IoError::NotParquet {
        path: path.into(),
        message: "unexpected array type".into(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::schema::col;

    static T: TableSchema = TableSchema {
        name: "test_table",
        version: 1,
        description: "test",
        columns: &[
            col("a_s", DType::Float64, "s", "a"),
            col("b", DType::UInt32, "", "b"),
            col("c", DType::Utf8, "", "c"),
        ],
    };
    static T2: TableSchema = TableSchema {
        name: "other",
        version: 1,
        description: "",
        columns: &[],
    };

    #[test]
    fn roundtrip_and_mismatch() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("t.parquet");
        let mut d = TableData::new(
            &T,
            vec![
                Column::F64(vec![1.0, 2.5]),
                Column::U32(vec![3, 4]),
                Column::Str(vec!["x".into(), "y".into()]),
            ],
        );
        d.metadata.push(("k".into(), "v".into()));
        assert_eq!(write_table(&p, &d).unwrap(), 2);
        let r = read_table(&p, &T).unwrap();
        assert_eq!(r.columns, d.columns);
        assert_eq!(r.meta("k"), Some("v"));
        let err = read_table(&p, &T2).unwrap_err();
        assert!(matches!(err, IoError::SchemaMismatch { .. }), "{err}");
        std::fs::write(dir.path().join("bad.parquet"), b"not parquet").unwrap();
        assert!(matches!(
            read_table(&dir.path().join("bad.parquet"), &T),
            Err(IoError::NotParquet { .. })
        ));
    }
}
