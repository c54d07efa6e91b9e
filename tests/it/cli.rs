//! The runner through the binary: caching, targets, forced stages, interruption, bad pipeline files.
use crate::util::{TestDir, kill_build_during, manifestless};

const CHAIN: &str = r#"
[pipeline]
name = "chain"
[stages.a]
kind = "test_values"
params = { rows = 5, value = 1.0 }
[stages.b]
kind = "test_values"
inputs = ["a"]
params = { rows = 3, value = 10.0 }
[stages.c]
kind = "test_values"
inputs = ["b"]
[stages.c.params]
rows = 2
"#;

#[test]
fn building_twice_runs_nothing_the_second_time() {
    let t = TestDir::new();
    let f = t.pipeline("chain.toml", CHAIN);
    let f = f.to_str().unwrap();
    let first = t.run(&["build", f]);
    first.ok();
    assert_eq!(first.ran(), ["a", "b", "c"]);
    let second = t.run(&["build", f]);
    second.ok();
    assert!(second.ran().is_empty(), "second build ran {:?}", second.ran());
    assert!(second.stdout.contains("0 stage(s) ran"), "{}", second.stdout);
    let outputs = t.run(&["outputs", f, "--json"]);
    outputs.ok();
    let rows: serde_json::Value = serde_json::from_str(&outputs.stdout).unwrap();
    assert_eq!(rows.as_array().unwrap().len(), 3);
    for r in rows.as_array().unwrap() {
        assert_eq!(r["table"], "test_values");
        assert!(std::path::Path::new(r["path"].as_str().unwrap()).is_file());
    }
}

#[test]
fn changing_a_downstream_parameter_reruns_only_it_and_its_dependents() {
    let t = TestDir::new();
    let f = t.pipeline("chain.toml", CHAIN);
    let fs = f.to_str().unwrap();
    t.run(&["build", fs]).ok();
    std::fs::write(&f, CHAIN.replace("value = 10.0", "value = 11.0")).unwrap();
    let explain = t.run(&["build", fs, "--explain"]);
    explain.ok();
    assert!(
        explain.stdout.contains("parameters changed: value"),
        "{}",
        explain.stdout
    );
    assert!(explain.stdout.contains("input(s) changed: b"), "{}", explain.stdout);
    let again = t.run(&["build", fs]);
    again.ok();
    assert_eq!(again.ran(), ["b", "c"]);
}

#[test]
fn target_builds_only_its_ancestors_and_force_reruns() {
    let t = TestDir::new();
    let f = t.pipeline("chain.toml", CHAIN);
    let fs = f.to_str().unwrap();
    let r = t.run(&["build", fs, "--target", "b"]);
    r.ok();
    assert_eq!(r.ran(), ["a", "b"]);
    let status = t.run(&["status", fs]);
    status.ok();
    assert!(status.stdout.contains("STALE  c"), "{}", status.stdout);
    let forced = t.run(&["build", fs, "--target", "b", "--force", "a"]);
    forced.ok();
    assert_eq!(
        forced.ran(),
        ["a"],
        "forcing a does not change b's key, so b stays fresh"
    );
    let unknown = t.run(&["build", fs, "--target", "nope"]);
    assert_eq!(unknown.code, 2);
    assert!(unknown.stderr.contains("no stage named `nope`"), "{}", unknown.stderr);
}

#[test]
fn a_killed_build_leaves_nothing_half_written_and_resumes() {
    let t = TestDir::new();
    let text = CHAIN.replace(
        "params = { rows = 3, value = 10.0 }",
        "params = { rows = 3, value = 10.0, sleep_s = 3.0 }",
    );
    let f = t.pipeline("chain.toml", &text);
    let fs = f.to_str().unwrap();
    // Killed once stage b is running (a has finished and been recorded).
    let killed = kill_build_during(&t, &f, "b", &|_| true);
    assert!(killed.interrupted && killed.finished() == ["a"], "{}", killed.stderr);
    assert!(manifestless(&t.store()).is_empty());
    let partial = t.run(&["outputs", fs]);
    partial.ok();
    assert_eq!(
        partial.stdout.lines().filter(|l| l.contains("test_values")).count(),
        1,
        "only a completed"
    );
    let resumed = t.run(&["build", fs]);
    resumed.ok();
    assert_eq!(resumed.ran(), ["b", "c"], "a is reused after the interruption");
    let leftovers = std::fs::read_dir(t.store().join("tmp")).unwrap().count();
    assert_eq!(leftovers, 0, "the killed build's working directory is cleaned up");
}

#[test]
fn a_failing_stage_exits_1_and_keeps_completed_work() {
    let t = TestDir::new();
    let text = CHAIN.replace("rows = 2\n", "rows = 2\nfail = true\n");
    let f = t.pipeline("chain.toml", &text);
    let r = t.run(&["build", f.to_str().unwrap()]);
    assert_eq!(r.code, 1, "{}", r.stderr);
    assert!(r.stderr.contains("stage `c` (test_values) failed"), "{}", r.stderr);
    assert!(manifestless(&t.store()).is_empty());
    std::fs::write(&f, CHAIN).unwrap();
    let again = t.run(&["build", f.to_str().unwrap()]);
    again.ok();
    assert_eq!(again.ran(), ["c"]);
}

fn assert_config_error(text: &str, needles: &[&str]) {
    let t = TestDir::new();
    let f = t.pipeline("bad.toml", text);
    let r = t.run(&["build", f.to_str().unwrap()]);
    assert_eq!(r.code, 2, "expected exit 2 for\n{text}\nstderr: {}", r.stderr);
    assert!(r.stderr.contains("bad.toml"), "message names the file: {}", r.stderr);
    for n in needles {
        assert!(r.stderr.contains(n), "message should contain {n:?}: {}", r.stderr);
    }
    assert!(!r.stderr.contains("panicked"), "{}", r.stderr);
    assert!(!t.store().join("objects").exists() || std::fs::read_dir(t.store().join("objects")).unwrap().count() == 0);
}

#[test]
fn bad_pipeline_files_exit_2_naming_the_key() {
    assert_config_error(
        "[stages.a]\nkind = \"test_values\"\nbogus = 1\n",
        &["stages.a.bogus", "unknown key"],
    );
    assert_config_error(
        "[stages.a]\nkind = \"test_values\"\n[stages.a.params]\nrowz = 1\n",
        &["stages.a.params", "rowz"],
    );
    assert_config_error(
        "[stages.a]\nkind = \"test_values\"\n[stages.a.params]\nrows = \"many\"\n",
        &["stages.a.params.rows", "invalid type"],
    );
    assert_config_error(
        "[stages.a]\nkind = \"test_values\"\n[stages.a.params]\nrows = 0\n",
        &["stages.a.params.rows", "[1, 10000000]"],
    );
    assert_config_error(
        "[stages.a]\nkind = \"test_values\"\ninputs = [\"ghost\"]\n",
        &["stages.a.inputs[0]", "ghost"],
    );
    assert_config_error(
        "[stages.a]\nkind = \"test_values\"\ninputs = [\"b\"]\n[stages.b]\nkind = \"test_values\"\ninputs = [\"a\"]\n",
        &["cycle", "a", "b"],
    );
    assert_config_error(
        "[stages.a]\nkind = \"warp_drive\"\n",
        &["stages.a.kind", "unknown stage kind", "test_values"],
    );
    assert_config_error("[stages.a\nkind = 1\n", &["malformed TOML"]);
    assert_config_error(
        "[scene]\nkind = \"moon\"\n[stages.a]\nkind = \"test_values\"\n",
        &["scene.kind", "moon"],
    );
    assert_config_error("[stages]\n", &["stages", "at least one"]);
}

#[test]
fn clean_removes_unreferenced_entries() {
    let t = TestDir::new();
    let f = t.pipeline("chain.toml", CHAIN);
    let fs = f.to_str().unwrap();
    t.run(&["build", fs]).ok();
    std::fs::write(&f, CHAIN.replace("rows = 2", "rows = 4")).unwrap();
    t.run(&["build", fs]).ok();
    let objects = || std::fs::read_dir(t.store().join("objects")).unwrap().count();
    assert_eq!(objects(), 4);
    let r = t.run(&["clean"]);
    r.ok();
    assert_eq!(objects(), 3, "{}", r.stdout);
    assert!(t.run(&["build", fs]).ran().is_empty());
}

#[test]
fn query_answers_match_reading_the_parquet_directly_and_refuse_writes() {
    let t = TestDir::new();
    let f = t.pipeline("chain.toml", CHAIN);
    let fs = f.to_str().unwrap();
    t.run(&["build", fs, "--target", "a"]).ok();
    let r = t.run(&[
        "query",
        fs,
        "SELECT count(*) AS n, sum(value) AS s FROM test_values",
        "--format",
        "json",
    ]);
    r.ok();
    let v: serde_json::Value = serde_json::from_str(&r.stdout).unwrap();
    // Read the same table with arrow-rs.
    let out = t.run(&["outputs", fs, "--json"]);
    let rows: serde_json::Value = serde_json::from_str(&out.stdout).unwrap();
    let path = rows[0]["path"].as_str().unwrap();
    let table = granflow::io::read_table(
        std::path::Path::new(path),
        &granflow::pipeline::stages::test_values::TEST_VALUES,
    )
    .unwrap();
    let vals = table.col("value").unwrap().as_f64().unwrap();
    assert_eq!(v[0]["n"].as_u64().unwrap() as usize, vals.len());
    assert_eq!(v[0]["s"].as_f64().unwrap(), vals.iter().sum::<f64>());
    let csv = t.run(&[
        "query",
        fs,
        "SELECT index, value FROM test_values ORDER BY index",
        "--format",
        "csv",
    ]);
    csv.ok();
    assert_eq!(csv.stdout.lines().next(), Some("index,value"));
    assert_eq!(csv.stdout.lines().count(), vals.len() + 1);
    let pq = t.path().join("q.parquet");
    t.run(&[
        "query",
        fs,
        "SELECT * FROM test_values",
        "--format",
        "parquet",
        "--output",
        pq.to_str().unwrap(),
    ])
    .ok();
    assert!(pq.is_file());
    for bad in [
        "DROP TABLE test_values",
        "CREATE TABLE x AS SELECT 1",
        "SELECT 1; DELETE FROM test_values",
    ] {
        let r = t.run(&["query", fs, bad]);
        assert_eq!(r.code, 2, "{bad}: {}", r.stderr);
        assert!(
            r.stderr.contains("read-only") || r.stderr.contains("one statement"),
            "{}",
            r.stderr
        );
    }
    let missing = t.run(&["query", fs, "SELECT * FROM nope"]);
    assert_eq!(missing.code, 2);
    assert!(
        missing.stderr.contains("test_values"),
        "error lists the tables: {}",
        missing.stderr
    );
}

/// Two stages writing a table of the same name: the bare name is the first stage's, and every stage's table is
/// reachable as `<stage>__<table>` (a, b, c write 5, 3 and 2 rows of `test_values`).
#[test]
fn query_reaches_every_stage_s_table_by_its_qualified_name() {
    let t = TestDir::new();
    let f = t.pipeline("chain.toml", CHAIN);
    let fs = f.to_str().unwrap();
    t.run(&["build", fs]).ok();
    let count = |table: &str| {
        let r = t.run(&[
            "query",
            fs,
            &format!("SELECT count(*) AS n FROM {table}"),
            "--format",
            "csv",
        ]);
        r.ok();
        r.stdout.lines().nth(1).unwrap().trim().to_string()
    };
    assert_eq!(count("test_values"), "5");
    assert_eq!(count("a__test_values"), "5");
    assert_eq!(count("b__test_values"), "3");
    assert_eq!(count("c__test_values"), "2");
}

/// A stage removed from the pipeline file leaves the latest build: its table is no longer queryable by its
/// qualified name, while the remaining stages' tables are.
#[test]
fn a_stage_removed_from_the_file_leaves_the_latest_build() {
    let t = TestDir::new();
    let f = t.pipeline("chain.toml", CHAIN);
    let fs = f.to_str().unwrap();
    t.run(&["build", fs]).ok();
    let query = |table: &str| {
        t.run(&[
            "query",
            fs,
            &format!("SELECT count(*) AS n FROM {table}"),
            "--format",
            "csv",
        ])
    };
    query("c__test_values").ok();
    let without_c = CHAIN.split("[stages.c]").next().unwrap();
    t.pipeline("chain.toml", without_c);
    t.run(&["build", fs]).ok();
    let r = query("c__test_values");
    assert_eq!(r.code, 2, "the removed stage's table is gone: {}", r.stdout);
    let listed = r.stderr.split("(tables: ").nth(1).unwrap_or_default();
    assert!(
        listed.contains("b__test_values"),
        "the error lists the tables left: {}",
        r.stderr
    );
    assert!(!listed.contains("c__test_values"), "{}", r.stderr);
    query("b__test_values").ok();
}

/// `pipeline export` copies every table of the latest build into a hive-style folder that plain Parquet readers
/// open, byte-identical to the store's files; `build` points at it.
#[test]
fn export_writes_a_hive_style_folder_of_the_build_tables() {
    let t = TestDir::new();
    let f = t.pipeline("chain.toml", CHAIN);
    let fs = f.to_str().unwrap();
    let built = t.run(&["build", fs]);
    built.ok();
    assert!(built.stdout.contains("pipeline export"), "{}", built.stdout);
    let out = t.path().join("out");
    let r = t.run(&["export", fs, out.to_str().unwrap()]);
    r.ok();
    assert!(r.stdout.contains("exported 3 table file(s)"), "{}", r.stdout);
    let rows: serde_json::Value = serde_json::from_str(&t.run(&["outputs", fs, "--json"]).stdout).unwrap();
    for row in rows.as_array().unwrap() {
        let stage = row["stage"].as_str().unwrap();
        let p = out
            .join("test_values")
            .join(format!("stage={stage}"))
            .join("part-0.parquet");
        let a = std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        assert_eq!(a, std::fs::read(row["path"].as_str().unwrap()).unwrap());
        // A plain arrow-rs reader opens it.
        let file = std::fs::File::open(&p).unwrap();
        let reader = parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder::try_new(file).unwrap();
        assert!(reader.schema().field_with_name("value").is_ok());
    }
    // No build recorded: exit 2.
    let g = t.pipeline("other.toml", CHAIN);
    assert_eq!(t.run(&["export", g.to_str().unwrap(), out.to_str().unwrap()]).code, 2);
}
