use super::*;
use std::io::Write;

fn write(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::File::create(&p).unwrap().write_all(text.as_bytes()).unwrap();
    p
}

#[test]
fn a_sieve_file_with_units_in_its_columns_is_read_in_metres() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(
        dir.path(),
        "sieve.csv",
        "# a comment\noperating_point,position,sieve_lower_um,sieve_upper_um,mass_fraction\n\
         a,outlet,0,250,0.3\na,outlet,250,500,0.5\na,,500,1000,0.2\n",
    );
    let ms = read_file(&p, "sieve.csv").unwrap();
    assert_eq!(ms.len(), 3);
    assert_eq!(ms[1].quantity, Quantity::MassFraction);
    assert!((ms[1].lower_m - 250e-6).abs() < 1e-15 && (ms[1].upper_m - 500e-6).abs() < 1e-15);
    assert_eq!(ms[2].position, "outlet");
    assert_eq!(ms[0].line, 3);
    // Round trip through the table.
    assert_eq!(format!("{:?}", from_table(&to_table(&ms)).unwrap()), format!("{ms:?}"));
}

#[test]
fn d_values_porosity_and_moisture_share_a_file() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(
        dir.path(),
        "bulk.csv",
        "operating_point,d10_mm,d50_mm,d90_mm,porosity,moisture_percent_ww\nb,0.2,0.5,1.2,0.35,\n",
    );
    let ms = read_file(&p, "bulk.csv").unwrap();
    let tags: Vec<&str> = ms.iter().map(|m| m.quantity.tag()).collect();
    assert_eq!(tags, ["d10", "d50", "d90", "porosity"]);
    assert!((ms[1].value - 5e-4).abs() < 1e-15);
}

#[test]
fn a_d_value_standard_error_is_in_its_column_unit() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), "d.csv", "operating_point,d50_mm,std_error\na,0.5,0.025\n");
    let ms = read_file(&p, "d.csv").unwrap();
    assert!(
        (ms[0].value - 5e-4).abs() < 1e-15 && (ms[0].std_error - 2.5e-5).abs() < 1e-15,
        "{ms:?}"
    );
}

#[test]
fn bad_files_name_the_file_line_column_and_range() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        (
            "operating_point,sieve_lower_um,sieve_upper_um,mass_fraction\na,0,250,1.4\n",
            "line 2, column `mass_fraction`: must be in [0, 1], got 1.4",
        ),
        (
            "operating_point,porosity\na,abc\n",
            "column `porosity`: must be a finite number, got `abc`",
        ),
        (
            "operating_point,sieve_lower_um,mass_fraction\na,0,0.4\n",
            "needs `sieve_lower_<u>`, `sieve_upper_<u>` and `mass_fraction`",
        ),
        ("operating_point,size\na,3\n", "has no measurement columns"),
        ("position,porosity\noutlet,0.3\n", "needs an `operating_point` column"),
        (
            "operating_point,sieve_lower_um,sieve_upper_um,mass_fraction\na,0,250,0.5\na,250,500,0.2\n",
            "sum to 0.7000",
        ),
        (
            "operating_point,d10_um,d50_um\na,300,200\n",
            "d10 = 0.0003 m exceeds d50",
        ),
        (
            "operating_point,porosity\na,0.3,1\n",
            "line 2: 3 fields, the header has 2",
        ),
    ];
    for (k, (text, want)) in cases.iter().enumerate() {
        let p = write(dir.path(), &format!("bad{k}.csv"), text);
        let err = read_file(&p, "x").unwrap_err().to_string();
        assert!(
            err.contains(want) && err.contains(&format!("bad{k}.csv")),
            "case {k}: {err}"
        );
    }
    let p = write(dir.path(), "x.txt", "operating_point,porosity\n");
    assert!(
        read_file(&p, "x")
            .unwrap_err()
            .to_string()
            .contains("must end in .csv or .parquet")
    );
}

#[test]
fn parquet_files_with_any_numeric_types_are_read() {
    use arrow::array::{Float32Array, Int64Array, StringArray};
    use arrow::record_batch::RecordBatch;
    use std::sync::Arc;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.parquet");
    let batch = RecordBatch::try_from_iter(vec![
        ("operating_point", Arc::new(StringArray::from(vec!["a", "a"])) as _),
        ("diameter_um", Arc::new(Int64Array::from(vec![200, 400])) as _),
        ("q3", Arc::new(Float32Array::from(vec![0.25f32, 0.75])) as _),
    ])
    .unwrap();
    let f = std::fs::File::create(&path).unwrap();
    let mut w = parquet::arrow::ArrowWriter::try_new(f, batch.schema(), None).unwrap();
    w.write(&batch).unwrap();
    w.close().unwrap();
    let ms = read_file(&path, "m.parquet").unwrap();
    assert_eq!(ms.len(), 2);
    assert_eq!(ms[1].quantity, Quantity::Q3);
    assert!((ms[1].upper_m - 4e-4).abs() < 1e-15 && (ms[1].value - 0.75).abs() < 1e-7);
    assert_eq!(ms[1].line, 3);
}
