//! `pipeline query`: read-only SQL (polars SQL) over every output table of the latest build of a pipeline, each
//! registered under its table name (the first stage that writes it) and as `<stage>__<table>`. Only `SELECT`/`WITH` queries are accepted; anything else is refused before
//! it reaches the SQL engine. Together with `tables::aggregate` this is the only place polars is used.
use super::error::PipelineError;
use polars::prelude::*;
use polars::sql::SQLContext;
use std::path::Path;

/// Output formats of `pipeline query`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Table,
    Csv,
    Json,
    Parquet,
}

/// Strips leading whitespace and SQL comments.
fn strip_leading(sql: &str) -> &str {
    let mut s = sql.trim_start();
    loop {
        if let Some(rest) = s.strip_prefix("--") {
            s = rest.split_once('\n').map_or("", |(_, r)| r).trim_start();
        } else if let Some(rest) = s.strip_prefix("/*") {
            s = rest.split_once("*/").map_or("", |(_, r)| r).trim_start();
        } else {
            return s;
        }
    }
}

/// Accepts a single read-only statement (SELECT or WITH … SELECT), refusing everything else.
pub fn check_read_only(sql: &str) -> Result<(), PipelineError> {
    let body = strip_leading(sql);
    let first = body
        .split(|c: char| !c.is_ascii_alphanumeric() && c != '_')
        .next()
        .unwrap_or("")
        .to_ascii_uppercase();
    if !matches!(first.as_str(), "SELECT" | "WITH") {
        return Err(PipelineError::Query(format!(
            "only read-only queries (SELECT … or WITH … SELECT …) are allowed; refused a statement starting with `{}`",
            if first.is_empty() { "<nothing>" } else { &first }
        )));
    }
    let trimmed = body.trim().trim_end_matches(';');
    if trimmed.contains(';') {
        return Err(PipelineError::Query("only one statement is allowed".into()));
    }
    let upper = trimmed.to_ascii_uppercase();
    for word in [
        "INSERT", "UPDATE", "DELETE", "DROP", "CREATE", "ALTER", "TRUNCATE", "COPY", "ATTACH",
    ] {
        if upper
            .split(|c: char| !c.is_ascii_alphanumeric() && c != '_')
            .any(|w| w == word)
        {
            return Err(PipelineError::Query(format!(
                "`{word}` is not allowed in a read-only query"
            )));
        }
    }
    Ok(())
}

/// The stage-qualified name of a table in `pipeline query`: `<stage>__<table>` (e.g. `library__kernel_table`).
pub fn qualified_name(stage: &str, table: &str) -> String {
    format!("{stage}__{table}")
}

/// Runs `sql` over the latest build's output tables and returns the result frame.
pub fn query(file: &Path, store: &Path, sql: &str) -> Result<DataFrame, PipelineError> {
    check_read_only(sql)?;
    let rows = super::outputs(file, store)?;
    let mut ctx = SQLContext::new();
    let mut registered = std::collections::BTreeSet::new();
    for r in &rows {
        let path = r.path.to_string_lossy().into_owned();
        let lf = LazyFrame::scan_parquet(PlRefPath::new(&path), ScanArgsParquet::default())
            .map_err(|e| PipelineError::Query(format!("cannot scan {path}: {e}")))?;
        // Every table is registered stage-qualified (`<stage>__<table>`), and under its bare name when it is the
        // first stage (in stage order) that writes a table of that name.
        let qualified = qualified_name(&r.stage, &r.table);
        if registered.insert(qualified.clone()) {
            ctx.register(&qualified, lf.clone());
        }
        if registered.insert(r.table.clone()) {
            ctx.register(&r.table, lf);
        }
    }
    let lf = ctx.execute(sql).map_err(|e| {
        PipelineError::Query(format!(
            "{e} (tables: {})",
            registered.iter().cloned().collect::<Vec<_>>().join(", ")
        ))
    })?;
    lf.collect().map_err(|e| PipelineError::Query(e.to_string()))
}

fn cell(v: &AnyValue) -> String {
    match v {
        AnyValue::Null => String::new(),
        AnyValue::String(s) => s.to_string(),
        AnyValue::StringOwned(s) => s.to_string(),
        AnyValue::Float64(x) => format!("{x:?}"),
        AnyValue::Float32(x) => format!("{x:?}"),
        other => other.to_string(),
    }
}

fn json_cell(v: &AnyValue) -> serde_json::Value {
    use serde_json::Value as J;
    match v {
        AnyValue::Null => J::Null,
        AnyValue::Boolean(b) => J::Bool(*b),
        AnyValue::String(s) => J::String(s.to_string()),
        AnyValue::StringOwned(s) => J::String(s.to_string()),
        AnyValue::Float64(x) => serde_json::Number::from_f64(*x).map_or(J::Null, J::Number),
        AnyValue::Float32(x) => serde_json::Number::from_f64(f64::from(*x)).map_or(J::Null, J::Number),
        AnyValue::Int64(x) => J::from(*x),
        AnyValue::Int32(x) => J::from(*x),
        AnyValue::UInt64(x) => J::from(*x),
        AnyValue::UInt32(x) => J::from(*x),
        AnyValue::UInt8(x) => J::from(*x),
        AnyValue::Int8(x) => J::from(*x),
        AnyValue::UInt16(x) => J::from(*x),
        AnyValue::Int16(x) => J::from(*x),
        other => J::String(other.to_string()),
    }
}

fn csv_escape(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// Renders a result frame as text (table, CSV or JSON records).
pub fn render(df: &DataFrame, format: Format) -> Result<String, PipelineError> {
    let names: Vec<String> = df.get_column_names().iter().map(|s| s.to_string()).collect();
    let cols = df.columns();
    let rows = df.height();
    let get = |c: usize, r: usize| cols[c].get(r).map_err(|e| PipelineError::Query(e.to_string()));
    match format {
        Format::Table => Ok(format!("{df}\n")),
        Format::Csv => {
            let mut out = names.iter().map(|n| csv_escape(n)).collect::<Vec<_>>().join(",");
            out.push('\n');
            for r in 0..rows {
                let line: Result<Vec<String>, _> = (0..names.len())
                    .map(|c| get(c, r).map(|v| csv_escape(&cell(&v))))
                    .collect();
                out.push_str(&line?.join(","));
                out.push('\n');
            }
            Ok(out)
        }
        Format::Json => {
            let mut recs = Vec::with_capacity(rows);
            for r in 0..rows {
                let mut m = serde_json::Map::new();
                for (c, n) in names.iter().enumerate() {
                    m.insert(n.clone(), json_cell(&get(c, r)?));
                }
                recs.push(serde_json::Value::Object(m));
            }
            Ok(serde_json::to_string_pretty(&recs).expect("json") + "\n")
        }
        Format::Parquet => Err(PipelineError::Query("parquet output needs --output PATH".into())),
    }
}

/// Writes a result frame as Parquet, atomically.
pub fn write_parquet(df: &mut DataFrame, path: &Path) -> Result<(), PipelineError> {
    let tmp = crate::core::atomic::temp_sibling(path);
    let f = std::fs::File::create(&tmp).map_err(super::error::store_err(&tmp, "create"))?;
    ParquetWriter::new(f)
        .with_compression(ParquetCompression::Zstd(None))
        .finish(df)
        .map_err(|e| PipelineError::Query(format!("cannot write {}: {e}", path.display())))?;
    std::fs::rename(&tmp, path).map_err(super::error::store_err(path, "rename into place"))
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn only_queries_are_accepted() {
        assert!(check_read_only("SELECT * FROM pbm_summary").is_ok());
        assert!(check_read_only("  -- c\n with x as (select 1) select * from x;").is_ok());
        assert!(check_read_only("DROP TABLE pbm_summary").is_err());
        assert!(check_read_only("CREATE TABLE t AS SELECT 1").is_err());
        assert!(check_read_only("SELECT 1; DROP TABLE x").is_err());
        assert!(check_read_only("").is_err());
    }
}
