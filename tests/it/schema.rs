//! `data-schema/*.json` must equal what the code writes (one definition per table, in Rust).
use std::path::Path;

#[test]
fn data_schema_json_matches_the_code() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("data-schema");
    let schemas = granflow::pipeline::registry::all_schemas();
    let update = std::env::var_os("UPDATE_SCHEMAS").is_some();
    let mut expected_files: Vec<String> = Vec::new();
    for s in &schemas {
        let p = dir.join(s.json_file_name());
        expected_files.push(s.json_file_name());
        if update {
            std::fs::write(&p, s.to_json()).unwrap();
        }
        let on_disk = std::fs::read_to_string(&p)
            .unwrap_or_else(|_| panic!("{} missing: run `UPDATE_SCHEMAS=1 cargo test data_schema`", p.display()));
        assert_eq!(
            on_disk,
            s.to_json(),
            "{} differs from the code's definition",
            p.display()
        );
    }
    let mut on_disk: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".json"))
        .collect();
    on_disk.sort();
    expected_files.sort();
    assert_eq!(
        on_disk, expected_files,
        "every JSON file in data-schema/ belongs to a table the code writes"
    );
}

#[test]
fn every_written_parquet_file_carries_schema_name_and_version() {
    use granflow::io::{Column, TableData, read_table, write_table};
    let dir = tempfile::tempdir().unwrap();
    let s = &granflow::events::COLLISION_EVENTS;
    let cols = granflow::events::parquet::events_to_columns(&[granflow::events::CollisionEvent::default()]);
    let p = dir.path().join("e.parquet");
    write_table(&p, &TableData::new(s, cols)).unwrap();
    let t = read_table(&p, s).unwrap();
    assert_eq!(
        t.meta(granflow::core::schema::META_SCHEMA_NAME),
        Some("collision_events")
    );
    assert_eq!(t.meta(granflow::core::schema::META_SCHEMA_VERSION), Some("1"));
    assert!(matches!(t.col("i"), Some(Column::U64(v)) if v == &[0]));
}
