//! Measured granule properties in: CSV or Parquet files whose column names carry the units, normalised into one
//! `measurements` table (one row per measured value).
//!
//! Every file names its operating point per row (`operating_point`, matched against the calibration's operating
//! points) and optionally where it was sampled (`position`: `outlet`, the default, or a compartment name). The
//! value columns a file holds decide what it measures; several may sit in one file:
//!
//! | columns | quantity | meaning |
//! |---|---|---|
//! | `sieve_lower_<u>`, `sieve_upper_<u>`, `mass_fraction` | `mass_fraction` | sieve analysis: mass fraction retained between two sieves |
//! | `diameter_<u>`, `q3` | `q3` | laser-diffraction style cumulative mass (volume) fraction below a diameter |
//! | `d10_<u>`, `d50_<u>`, `d90_<u>` | `d10` `d50` `d90` | characteristic diameters of the mass distribution |
//! | `porosity` | `porosity` | mean intra-granular porosity (pore / envelope volume) |
//! | `moisture_percent_ww` | `moisture_percent_ww` | liquid mass over wet granule mass, % w/w |
//!
//! `<u>` is `m`, `mm` or `um`. A `std_error` column (the unit of the row's value) gives each value its own
//! standard error; without it the calibration's `sigma` defaults apply. Diameters are granule (envelope)
//! diameters, as a sieve or a laser sees them. Empty CSV fields and Parquet nulls are "not measured".
use super::error::CalibrationError;
use crate::core::schema::{DType::*, TableSchema, col};
use crate::io::{Column, TableData};
use std::path::Path;

pub static MEASUREMENTS: TableSchema = TableSchema {
    name: "measurements",
    version: 1,
    description: "Measured granule properties, one row per value, tagged with operating point and sampling position.",
    columns: &[
        col(
            "operating_point",
            Utf8,
            "",
            "operating point name (the calibration's `operating_points[].name`)",
        ),
        col("position", Utf8, "", "`outlet` or a compartment name"),
        col(
            "quantity",
            Utf8,
            "",
            "mass_fraction | q3 | d10 | d50 | d90 | porosity | moisture_percent_ww",
        ),
        col(
            "diameter_lower_m",
            Float64,
            "m",
            "lower sieve (mass_fraction); NaN otherwise",
        ),
        col(
            "diameter_upper_m",
            Float64,
            "m",
            "upper sieve (mass_fraction) or the diameter of a q3 value; NaN otherwise",
        ),
        col(
            "value",
            Float64,
            "",
            "fraction (1), diameter (m), porosity (1) or moisture (% w/w)",
        ),
        col(
            "std_error",
            Float64,
            "",
            "standard error in the value's unit; NaN: the calibration default",
        ),
        col("source", Utf8, "", "file the value came from"),
        col(
            "line",
            UInt32,
            "",
            "line (CSV, 1 = header) or row + 1 (Parquet) in the source",
        ),
    ],
};

/// What one measured value is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Quantity {
    MassFraction,
    Q3,
    D10,
    D50,
    D90,
    Porosity,
    Moisture,
}

impl Quantity {
    pub const ALL: [Quantity; 7] = [
        Quantity::MassFraction,
        Quantity::Q3,
        Quantity::D10,
        Quantity::D50,
        Quantity::D90,
        Quantity::Porosity,
        Quantity::Moisture,
    ];
    pub fn tag(self) -> &'static str {
        match self {
            Quantity::MassFraction => "mass_fraction",
            Quantity::Q3 => "q3",
            Quantity::D10 => "d10",
            Quantity::D50 => "d50",
            Quantity::D90 => "d90",
            Quantity::Porosity => "porosity",
            Quantity::Moisture => "moisture_percent_ww",
        }
    }
    pub fn from_tag(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|q| q.tag() == s)
    }
    /// The mass fraction below which a d-value lies.
    pub fn quantile(self) -> Option<f64> {
        match self {
            Quantity::D10 => Some(0.1),
            Quantity::D50 => Some(0.5),
            Quantity::D90 => Some(0.9),
            _ => None,
        }
    }
}

/// One measured value.
#[derive(Debug, Clone, PartialEq)]
pub struct Measurement {
    pub operating_point: String,
    pub position: String,
    pub quantity: Quantity,
    pub lower_m: f64,
    pub upper_m: f64,
    pub value: f64,
    /// NaN: use the calibration default for the quantity.
    pub std_error: f64,
    pub source: String,
    pub line: u32,
}

/// A file's columns as text or numbers (missing values: `None`).
struct RawTable {
    names: Vec<String>,
    /// Per column: per row, the text of the cell (`None` when empty / null).
    cells: Vec<Vec<Option<String>>>,
    /// Line number of each row as the user sees it.
    lines: Vec<u32>,
}

fn file_err(path: &Path, message: impl Into<String>) -> CalibrationError {
    CalibrationError::File {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// Splits CSV text (comma separated, `#` comment lines and blank lines skipped, no quoting).
fn parse_csv(path: &Path, text: &str) -> Result<RawTable, CalibrationError> {
    let mut rows = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
    let Some((_, header)) = rows.next() else {
        return Err(file_err(path, "has no header line"));
    };
    let names: Vec<String> = header.split(',').map(|s| s.trim().to_string()).collect();
    let mut cells = vec![Vec::new(); names.len()];
    let mut lines = Vec::new();
    for (k, line) in rows {
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.len() != names.len() {
            return Err(file_err(
                path,
                format!(
                    "line {}: {} fields, the header has {}",
                    k + 1,
                    fields.len(),
                    names.len()
                ),
            ));
        }
        for (c, f) in fields.iter().enumerate() {
            cells[c].push((!f.is_empty()).then(|| f.to_string()));
        }
        lines.push(k as u32 + 1);
    }
    Ok(RawTable { names, cells, lines })
}

/// Reads any Parquet file: text and numeric columns as text cells.
fn read_parquet(path: &Path) -> Result<RawTable, CalibrationError> {
    use arrow::array::{Array, AsArray};
    use arrow::datatypes::{DataType, Float64Type};
    let file = std::fs::File::open(path).map_err(|e| file_err(path, format!("cannot be opened: {e}")))?;
    let reader = parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder::try_new(file)
        .and_then(|b| b.build())
        .map_err(|e| file_err(path, format!("is not a readable Parquet file: {e}")))?;
    let mut t = RawTable {
        names: Vec::new(),
        cells: Vec::new(),
        lines: Vec::new(),
    };
    for batch in reader {
        let batch = batch.map_err(|e| file_err(path, format!("cannot be read: {e}")))?;
        if t.names.is_empty() {
            t.names = batch.schema().fields().iter().map(|f| f.name().clone()).collect();
            t.cells = vec![Vec::new(); t.names.len()];
        }
        for (c, a) in batch.columns().iter().enumerate() {
            let text: Vec<Option<String>> = match a.data_type() {
                DataType::Utf8 | DataType::LargeUtf8 | DataType::Utf8View => {
                    let s = arrow::compute::cast(a, &DataType::Utf8)
                        .map_err(|e| file_err(path, format!("column `{}`: {e}", t.names[c])))?;
                    s.as_string::<i32>().iter().map(|v| v.map(str::to_string)).collect()
                }
                d if d.is_numeric() => {
                    let f = arrow::compute::cast(a, &DataType::Float64)
                        .map_err(|e| file_err(path, format!("column `{}`: {e}", t.names[c])))?;
                    f.as_primitive::<Float64Type>()
                        .iter()
                        .map(|v| v.map(|x| format!("{x:e}")))
                        .collect()
                }
                d => {
                    return Err(file_err(
                        path,
                        format!("column `{}` has type {d}; text and numeric columns only", t.names[c]),
                    ));
                }
            };
            if a.len() != text.len() {
                return Err(file_err(path, "column lengths differ"));
            }
            t.cells[c].extend(text);
        }
        let done = t.lines.len() as u32;
        t.lines.extend((0..batch.num_rows() as u32).map(|r| done + r + 2));
    }
    Ok(t)
}

/// The diameter unit factor of a column name `<stem>_<unit>` (m, mm, um).
fn unit_column(names: &[String], stem: &str) -> Option<(usize, f64)> {
    [("m", 1.0), ("mm", 1e-3), ("um", 1e-6)]
        .into_iter()
        .find_map(|(u, f)| names.iter().position(|n| *n == format!("{stem}_{u}")).map(|c| (c, f)))
}

/// Reads one measurement file (`.csv` or `.parquet`), checking every value's range.
pub fn read_file(path: &Path, display: &str) -> Result<Vec<Measurement>, CalibrationError> {
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
    let raw = match ext {
        "csv" => {
            let text = std::fs::read_to_string(path).map_err(|e| file_err(path, format!("cannot be read: {e}")))?;
            parse_csv(path, &text)?
        }
        "parquet" => read_parquet(path)?,
        _ => return Err(file_err(path, "must end in .csv or .parquet")),
    };
    parse_rows(path, display, &raw)
}

fn parse_rows(path: &Path, display: &str, raw: &RawTable) -> Result<Vec<Measurement>, CalibrationError> {
    let find = |n: &str| raw.names.iter().position(|x| x == n);
    let Some(op_col) = find("operating_point") else {
        return Err(file_err(
            path,
            "needs an `operating_point` column naming each row's operating point",
        ));
    };
    let pos_col = find("position");
    let se_col = find("std_error");
    let sieve = (
        unit_column(&raw.names, "sieve_lower"),
        unit_column(&raw.names, "sieve_upper"),
        find("mass_fraction"),
    );
    let cumulative = (unit_column(&raw.names, "diameter"), find("q3"));
    let dvals: Vec<(Quantity, (usize, f64))> = [Quantity::D10, Quantity::D50, Quantity::D90]
        .into_iter()
        .filter_map(|q| unit_column(&raw.names, q.tag()).map(|c| (q, c)))
        .collect();
    let porosity = find("porosity");
    let moisture = find("moisture_percent_ww");
    let has_sieve = matches!(sieve, (Some(_), Some(_), Some(_)));
    let has_cum = matches!(cumulative, (Some(_), Some(_)));
    if matches!(sieve, (Some(_), _, _) | (_, Some(_), _) | (_, _, Some(_))) && !has_sieve {
        return Err(file_err(
            path,
            "a sieve analysis needs `sieve_lower_<u>`, `sieve_upper_<u>` and `mass_fraction` (u = m, mm, um)",
        ));
    }
    if cumulative.0.is_some() != cumulative.1.is_some() {
        return Err(file_err(
            path,
            "a cumulative distribution needs both `diameter_<u>` and `q3` (u = m, mm, um)",
        ));
    }
    if !has_sieve && !has_cum && dvals.is_empty() && porosity.is_none() && moisture.is_none() {
        return Err(file_err(
            path,
            format!(
                "has no measurement columns (found: {}); expected sieve_lower_<u>/sieve_upper_<u>/mass_fraction, diameter_<u>/q3, d10_<u>/d50_<u>/d90_<u>, porosity or moisture_percent_ww",
                raw.names.join(", ")
            ),
        ));
    }
    let n_single = [has_sieve, has_cum, porosity.is_some(), moisture.is_some()]
        .iter()
        .filter(|x| **x)
        .count()
        + dvals.len();
    if se_col.is_some() && n_single > 1 {
        return Err(file_err(
            path,
            "a `std_error` column needs a file with one measured value per row",
        ));
    }
    let mut out = Vec::new();
    for (r, &line) in raw.lines.iter().enumerate() {
        let cell = |c: usize| raw.cells[c][r].as_deref();
        let field_err = |c: usize, message: String| CalibrationError::Field {
            path: path.to_path_buf(),
            line,
            column: raw.names[c].clone(),
            message,
        };
        let num = |c: usize| -> Result<Option<f64>, CalibrationError> {
            match cell(c) {
                None => Ok(None),
                Some(s) => s
                    .parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite())
                    .map(Some)
                    .ok_or_else(|| field_err(c, format!("must be a finite number, got `{s}`"))),
            }
        };
        let in_range = |c: usize, x: f64, lo: f64, hi: f64, open_lo: bool| -> Result<f64, CalibrationError> {
            if (open_lo && x <= lo) || x < lo || x > hi {
                let b = if open_lo { "(" } else { "[" };
                return Err(field_err(c, format!("must be in {b}{lo}, {hi}], got {x}")));
            }
            Ok(x)
        };
        let Some(op) = cell(op_col) else {
            return Err(field_err(
                op_col,
                "is empty; every row names its operating point".into(),
            ));
        };
        let position = pos_col.and_then(cell).unwrap_or("outlet").to_string();
        let se = match se_col {
            Some(c) => match num(c)? {
                Some(x) => in_range(c, x, 0.0, f64::MAX, true)?,
                None => f64::NAN,
            },
            None => f64::NAN,
        };
        // `unit`: the factor of the value's column to SI (a d-value's `std_error` is in its column's unit).
        let mut push = |quantity, lower_m, upper_m, value, unit: f64| {
            out.push(Measurement {
                operating_point: op.to_string(),
                position: position.clone(),
                quantity,
                lower_m,
                upper_m,
                value,
                std_error: se * unit,
                source: display.to_string(),
                line,
            })
        };
        if let (Some((lc, lf)), Some((uc, uf)), Some(mc)) = sieve
            && let (Some(lo), Some(hi), Some(m)) = (num(lc)?, num(uc)?, num(mc)?)
        {
            let lo = in_range(lc, lo, 0.0, 1.0 / lf, false)? * lf;
            let hi = in_range(uc, hi, 0.0, 1.0 / uf, true)? * uf;
            if hi <= lo {
                return Err(field_err(
                    uc,
                    format!("must exceed the lower sieve ({lo} m), got {hi} m"),
                ));
            }
            push(Quantity::MassFraction, lo, hi, in_range(mc, m, 0.0, 1.0, false)?, 1.0);
        }
        if let (Some((dc, f)), Some(qc)) = cumulative
            && let (Some(d), Some(q)) = (num(dc)?, num(qc)?)
        {
            let d = in_range(dc, d, 0.0, 1.0 / f, true)? * f;
            push(Quantity::Q3, f64::NAN, d, in_range(qc, q, 0.0, 1.0, false)?, 1.0);
        }
        for &(q, (c, f)) in &dvals {
            if let Some(d) = num(c)? {
                push(q, f64::NAN, f64::NAN, in_range(c, d, 0.0, 1.0 / f, true)? * f, f);
            }
        }
        if let Some(c) = porosity
            && let Some(x) = num(c)?
        {
            push(
                Quantity::Porosity,
                f64::NAN,
                f64::NAN,
                in_range(c, x, 0.0, 1.0, true)?,
                1.0,
            );
        }
        if let Some(c) = moisture
            && let Some(x) = num(c)?
        {
            push(
                Quantity::Moisture,
                f64::NAN,
                f64::NAN,
                in_range(c, x, 0.0, 100.0, false)?,
                1.0,
            );
        }
    }
    if out.is_empty() {
        return Err(file_err(path, "holds no measured values"));
    }
    check_consistency(path, &out)?;
    Ok(out)
}

/// Per operating point and position: sieve fractions sum to 1 ± 0.05 without overlapping sieves, cumulative
/// fractions do not fall with diameter, d10 ≤ d50 ≤ d90.
fn check_consistency(path: &Path, ms: &[Measurement]) -> Result<(), CalibrationError> {
    use std::collections::BTreeMap;
    let mut groups: BTreeMap<(&str, &str, Quantity), Vec<&Measurement>> = BTreeMap::new();
    for m in ms {
        let q = if m.quantity.quantile().is_some() {
            Quantity::D10
        } else {
            m.quantity
        };
        groups.entry((&m.operating_point, &m.position, q)).or_default().push(m);
    }
    for ((op, pos, q), mut g) in groups {
        let at = format!("operating point `{op}`, position `{pos}`");
        match q {
            Quantity::MassFraction => {
                g.sort_by(|a, b| a.lower_m.total_cmp(&b.lower_m));
                let sum: f64 = g.iter().map(|m| m.value).sum();
                if (sum - 1.0).abs() > 0.05 {
                    return Err(file_err(
                        path,
                        format!("{at}: sieve mass fractions sum to {sum:.4}; allowed 1 ± 0.05"),
                    ));
                }
                for w in g.windows(2) {
                    if w[1].lower_m < w[0].upper_m * (1.0 - 1e-9) {
                        return Err(file_err(
                            path,
                            format!("{at}: sieve classes overlap (lines {} and {})", w[0].line, w[1].line),
                        ));
                    }
                }
            }
            Quantity::Q3 => {
                g.sort_by(|a, b| a.upper_m.total_cmp(&b.upper_m));
                for w in g.windows(2) {
                    if w[1].value < w[0].value {
                        return Err(file_err(
                            path,
                            format!("{at}: q3 falls with diameter (lines {} and {})", w[0].line, w[1].line),
                        ));
                    }
                }
            }
            Quantity::D10 => {
                g.sort_by_key(|m| m.quantity);
                for w in g.windows(2) {
                    if w[1].value < w[0].value {
                        return Err(file_err(
                            path,
                            format!(
                                "{at}: {} = {} m exceeds {} = {} m",
                                w[0].quantity.tag(),
                                w[0].value,
                                w[1].quantity.tag(),
                                w[1].value
                            ),
                        ));
                    }
                }
            }
            _ => {}
        }
    }
    Ok(())
}

/// The `measurements` table of a list of values.
pub fn to_table(ms: &[Measurement]) -> TableData {
    let s = |f: &dyn Fn(&Measurement) -> String| Column::Str(ms.iter().map(f).collect());
    let x = |f: &dyn Fn(&Measurement) -> f64| Column::F64(ms.iter().map(f).collect());
    TableData::named(
        &MEASUREMENTS,
        vec![
            ("operating_point", s(&|m| m.operating_point.clone())),
            ("position", s(&|m| m.position.clone())),
            ("quantity", s(&|m| m.quantity.tag().to_string())),
            ("diameter_lower_m", x(&|m| m.lower_m)),
            ("diameter_upper_m", x(&|m| m.upper_m)),
            ("value", x(&|m| m.value)),
            ("std_error", x(&|m| m.std_error)),
            ("source", s(&|m| m.source.clone())),
            ("line", Column::U32(ms.iter().map(|m| m.line).collect())),
        ],
    )
    .expect("the writer names every schema column once")
}

/// Values back from a `measurements` table.
pub fn from_table(t: &TableData) -> Option<Vec<Measurement>> {
    let s = |n: &str| t.col(n).and_then(Column::as_str);
    let f = |n: &str| t.col(n).and_then(Column::as_f64);
    let (op, pos, q, src) = (s("operating_point")?, s("position")?, s("quantity")?, s("source")?);
    let (lo, hi, v, se) = (
        f("diameter_lower_m")?,
        f("diameter_upper_m")?,
        f("value")?,
        f("std_error")?,
    );
    let line = t.col("line").and_then(Column::as_u32)?;
    (0..t.rows())
        .map(|k| {
            Some(Measurement {
                operating_point: op[k].clone(),
                position: pos[k].clone(),
                quantity: Quantity::from_tag(&q[k])?,
                lower_m: lo[k],
                upper_m: hi[k],
                value: v[k],
                std_error: se[k],
                source: src[k].clone(),
                line: line[k],
            })
        })
        .collect()
}

/// CSV text of sieve fractions (the format [`read_file`] reads), for synthetic demo data.
pub fn sieve_csv(header_comment: &str, ms: &[Measurement]) -> String {
    let mut s = String::new();
    for l in header_comment.lines() {
        s.push_str(&format!("# {l}\n"));
    }
    s.push_str("operating_point,position,sieve_lower_um,sieve_upper_um,mass_fraction\n");
    for m in ms.iter().filter(|m| m.quantity == Quantity::MassFraction) {
        s.push_str(&format!(
            "{},{},{},{},{:.5}\n",
            m.operating_point,
            m.position,
            round_um(m.lower_m),
            round_um(m.upper_m),
            m.value
        ));
    }
    s
}

/// CSV text of porosity and moisture values.
pub fn bulk_csv(header_comment: &str, ms: &[Measurement]) -> String {
    let mut s = String::new();
    for l in header_comment.lines() {
        s.push_str(&format!("# {l}\n"));
    }
    s.push_str("operating_point,position,porosity\n");
    for m in ms.iter().filter(|m| m.quantity == Quantity::Porosity) {
        s.push_str(&format!("{},{},{:.5}\n", m.operating_point, m.position, m.value));
    }
    s
}

fn round_um(x: f64) -> String {
    let um = x * 1e6;
    if (um - um.round()).abs() < 1e-6 {
        format!("{}", um.round())
    } else {
        format!("{um:.3}")
    }
}

#[cfg(test)]
#[path = "measurements_tests.rs"]
mod tests;
