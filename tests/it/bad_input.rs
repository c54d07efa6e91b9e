//! The bad-input matrix: every case runs the binary on a fresh project and must exit with the stated code (2 for
//! configuration errors, 1 for a stage that fails on bad data), print a message naming the file or key and the
//! allowed range, never panic, and leave no partial output in the store.
use crate::util::{TestDir, manifestless};

struct Case {
    name: &'static str,
    pipeline: String,
    /// Files to create in the project before building: (relative path, bytes).
    files: Vec<(&'static str, Vec<u8>)>,
    code: i32,
    needles: Vec<&'static str>,
}

fn case(name: &'static str, pipeline: &str, code: i32, needles: &[&'static str]) -> Case {
    Case {
        name,
        pipeline: pipeline.to_string(),
        files: vec![],
        code,
        needles: needles.to_vec(),
    }
}

fn dem(params: &str) -> String {
    format!("[scene]\nkind = \"shear_box\"\n[stages.dem]\nkind = \"dem\"\n[stages.dem.params]\n{params}\n")
}

fn import(files: &str) -> String {
    format!("[stages.imp]\nkind = \"import\"\n[stages.imp.params]\nfiles = [{files}]\n")
}

/// A valid collision_events file, then variants damaged in different ways.
fn events_parquet(dir: &std::path::Path) -> Vec<u8> {
    let p = dir.join("ev.parquet");
    let ev = granflow::events::CollisionEvent {
        i: 1,
        j: 2,
        radius_i: 5e-4,
        radius_j: 5e-4,
        ..Default::default()
    };
    let cols = granflow::events::parquet::events_to_columns(&[ev]);
    granflow::io::write_table(
        &p,
        &granflow::io::TableData::new(&granflow::events::COLLISION_EVENTS, cols),
    )
    .unwrap();
    std::fs::read(&p).unwrap()
}

fn other_schema_parquet(dir: &std::path::Path, name: &'static str, version: u32, cols: usize) -> Vec<u8> {
    use granflow::core::schema::{DType, TableSchema, col};
    let all: &'static [granflow::core::schema::ColumnDef] =
        Box::leak(vec![col("i", DType::UInt64, "", "i"), col("j", DType::UInt64, "", "j")].into_boxed_slice());
    let schema: &'static TableSchema = Box::leak(Box::new(TableSchema {
        name,
        version,
        description: "",
        columns: &all[..cols],
    }));
    let columns = (0..cols).map(|_| granflow::io::Column::U64(vec![1])).collect();
    let p = dir.join("x.parquet");
    granflow::io::write_table(&p, &granflow::io::TableData::new(schema, columns)).unwrap();
    std::fs::read(&p).unwrap()
}

fn cases() -> Vec<Case> {
    let scratch = tempfile::tempdir().unwrap();
    let good_events = events_parquet(scratch.path());
    let mut truncated = good_events.clone();
    truncated.truncate(good_events.len() / 2);
    let tv = |p: &str| format!("[stages.a]\nkind = \"test_values\"\n[stages.a.params]\n{p}\n");
    let mut v = vec![
        case("malformed toml", "[stages.a\nkind = 1", 2, &["malformed TOML"]),
        case(
            "unknown top-level key",
            "[stagez.a]\nkind = \"test_values\"\n",
            2,
            &["stagez", "allowed: pipeline, scene, process, stages"],
        ),
        case(
            "process without a screw",
            "[process]\nfeed_rate_kg_h = 10.0\nscrew_speed_rpm = 400.0\n[stages.a]\nkind = \"test_values\"\n",
            2,
            &["process.screw", "conveying"],
        ),
        case(
            "process feed rate out of range",
            "[process]\nfeed_rate_kg_h = 5000.0\nscrew_speed_rpm = 400.0\n[[process.screw]]\ntype = \"conveying\"\n\
             length_m = 0.05\npitch_m = 0.025\n[stages.a]\nkind = \"test_values\"\n",
            2,
            &["process.feed_rate_kg_h", "[0.001, 1000]", "5000"],
        ),
        case(
            "unknown pipeline key",
            "[pipeline]\nnom = \"x\"\n[stages.a]\nkind = \"test_values\"\n",
            2,
            &["pipeline", "nom"],
        ),
        case(
            "unknown scene key",
            "[scene]\nwet = true\n[stages.a]\nkind = \"test_values\"\n",
            2,
            &["scene", "wet"],
        ),
        case(
            "bad scene kind",
            "[scene]\nkind = \"moon\"\n[stages.a]\nkind = \"test_values\"\n",
            2,
            &["scene.kind", "shear_box"],
        ),
        case("no stages", "[pipeline]\nname = \"x\"\n", 2, &["stages", "missing"]),
        case("empty stages", "[stages]\n", 2, &["at least one"]),
        case("stages not a table", "stages = 3\n", 2, &["stages", "table"]),
        case(
            "stage not a table",
            "[stages]\na = 1\n",
            2,
            &["stages.a", "must be a table"],
        ),
        case(
            "bad stage name",
            "[stages.\"a b\"]\nkind = \"test_values\"\n",
            2,
            &["stage names"],
        ),
        case(
            "missing kind",
            "[stages.a]\ninputs = []\n",
            2,
            &["stages.a.kind", "missing"],
        ),
        case(
            "kind not a string",
            "[stages.a]\nkind = 3\n",
            2,
            &["stages.a.kind", "string"],
        ),
        case(
            "unknown kind",
            "[stages.a]\nkind = \"warp\"\n",
            2,
            &["stages.a.kind", "allowed", "dem"],
        ),
        case(
            "unknown stage key",
            "[stages.a]\nkind = \"test_values\"\nbogus = 1\n",
            2,
            &["stages.a.bogus"],
        ),
        case(
            "params not a table",
            "[stages.a]\nkind = \"test_values\"\nparams = 3\n",
            2,
            &["stages.a.params", "table"],
        ),
        case(
            "inputs wrong type",
            "[stages.a]\nkind = \"test_values\"\ninputs = \"b\"\n",
            2,
            &["stages.a.inputs"],
        ),
        case(
            "missing input",
            "[stages.a]\nkind = \"test_values\"\ninputs = [\"ghost\"]\n",
            2,
            &["stages.a.inputs[0]", "ghost"],
        ),
        case(
            "self input",
            "[stages.a]\nkind = \"test_values\"\ninputs = [\"a\"]\n",
            2,
            &["cycle"],
        ),
        case(
            "two-stage cycle",
            "[stages.a]\nkind = \"test_values\"\ninputs = [\"b\"]\n[stages.b]\nkind = \"test_values\"\ninputs = [\"a\"]\n",
            2,
            &["cycle", "a -> b -> a"],
        ),
        case(
            "three-stage cycle",
            "[stages.a]\nkind = \"test_values\"\ninputs = [\"c\"]\n[stages.b]\nkind = \"test_values\"\ninputs = [\"a\"]\n[stages.c]\nkind = \"test_values\"\ninputs = [\"b\"]\n",
            2,
            &["cycle"],
        ),
        case("unknown param", &tv("rowz = 1"), 2, &["stages.a.params", "rowz"]),
        case(
            "wrong type",
            &tv("rows = \"many\""),
            2,
            &["stages.a.params.rows", "invalid type"],
        ),
        case(
            "zero rows",
            &tv("rows = 0"),
            2,
            &["stages.a.params.rows", "[1, 10000000]"],
        ),
        case("nan value", &tv("value = nan"), 2, &["stages.a.params.value", "finite"]),
        case(
            "infinite value",
            &tv("value = inf"),
            2,
            &["stages.a.params.value", "finite"],
        ),
        case(
            "negative sleep",
            &tv("sleep_s = -1.0"),
            2,
            &["stages.a.params.sleep_s", "[0, 600]"],
        ),
        case(
            "report without input",
            "[stages.r]\nkind = \"report\"\n",
            2,
            &["stages.r.inputs", "at least one input"],
        ),
        case(
            "dem with an input",
            &(dem("") + "[stages.x]\nkind = \"test_values\"\n[stages.dem2]\nkind = \"dem\"\ninputs = [\"x\"]\n"),
            2,
            &["stages.dem2.inputs", "takes no inputs"],
        ),
        case(
            "solid fraction above 0.74",
            &dem("scene = { kind = \"shear_box\", solid_fraction = 0.8 }"),
            2,
            &["stages.dem.params.scene.solid_fraction", "0.74"],
        ),
        case(
            "restitution above 1",
            &dem("material = { restitution = 1.2 }"),
            2,
            &["stages.dem.params.material.restitution", "[0, 1]"],
        ),
        case(
            "porosity outside (0,1)",
            &dem("particles = { classes = [{ diameter_m = 1e-3, number_fraction = 1.0, porosity = 1.5 }] }"),
            2,
            &["porosity", "0.95"],
        ),
        case(
            "zero time-step fraction",
            &dem("dt_fraction = 0.0"),
            2,
            &["stages.dem.params.dt_fraction"],
        ),
        case(
            "negative time-step fraction",
            &dem("dt_fraction = -0.2"),
            2,
            &["stages.dem.params.dt_fraction"],
        ),
        case(
            "nan diameter",
            &dem("particles = { diameter_m = nan }"),
            2,
            &["stages.dem.params.particles.diameter_m", "finite"],
        ),
        case(
            "infinite modulus",
            &dem("material = { youngs_modulus_pa = inf }"),
            2,
            &["youngs_modulus_pa"],
        ),
        case(
            "unknown dem key",
            &dem("timestep = 1e-7"),
            2,
            &["stages.dem.params", "timestep"],
        ),
        case(
            "bad run length",
            &dem("run = { by = \"forever\" }"),
            2,
            &["stages.dem.params.run", "forever"],
        ),
        case(
            "import nothing",
            &import(""),
            2,
            &["stages.imp.params.files", "at least one"],
        ),
        case(
            "import missing file",
            &import("\"data/none.parquet\""),
            2,
            &["stages.imp.params.files[0]", "does not exist"],
        ),
        case(
            "import escaping path",
            &import("\"../outside.parquet\""),
            2,
            &["stages.imp.params.files[0]", "`..`"],
        ),
        case(
            "import absolute path",
            &import("\"/etc/hostname\""),
            2,
            &["stages.imp.params.files[0]", "outside the project"],
        ),
    ];
    let mut with_file =
        |name: &'static str, file: &'static str, bytes: Vec<u8>, code: i32, needles: &[&'static str]| {
            v.push(Case {
                name,
                pipeline: import(&format!("\"{file}\"")),
                files: vec![(file, bytes)],
                code,
                needles: needles.to_vec(),
            });
        };
    with_file(
        "import non-parquet",
        "data/a.parquet",
        b"hello, not parquet".to_vec(),
        1,
        &["not a readable Parquet file"],
    );
    with_file("import truncated parquet", "data/t.parquet", truncated, 1, &["Parquet"]);
    with_file("import empty file", "data/e.parquet", vec![], 1, &["Parquet"]);
    with_file(
        "import unknown schema name",
        "data/u.parquet",
        other_schema_parquet(scratch.path(), "mystery_table", 1, 2),
        1,
        &["unknown table `mystery_table`"],
    );
    with_file(
        "import wrong schema version",
        "data/w.parquet",
        other_schema_parquet(scratch.path(), "collision_events", 99, 2),
        1,
        &["schema mismatch", "version 99"],
    );
    with_file(
        "import missing columns",
        "data/m.parquet",
        other_schema_parquet(scratch.path(), "collision_events", 1, 2),
        1,
        &["column `wall` is missing"],
    );
    v
}

#[test]
fn bad_input_matrix() {
    let cases = cases();
    assert!(cases.len() >= 40, "the matrix has {} cases", cases.len());
    let mut failures = Vec::new();
    for c in &cases {
        let t = TestDir::new();
        for (rel, bytes) in &c.files {
            let p = t.path().join(rel);
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(p, bytes).unwrap();
        }
        let f = t.pipeline("bad.toml", &c.pipeline);
        let r = t.run(&["build", f.to_str().unwrap()]);
        let mut problems = Vec::new();
        if r.code != c.code {
            problems.push(format!("exit code {} (expected {})", r.code, c.code));
        }
        if c.code == 2 && !r.stderr.contains("bad.toml") {
            problems.push("message does not name the file".into());
        }
        for n in &c.needles {
            if !r.stderr.contains(n) {
                problems.push(format!("message lacks {n:?}"));
            }
        }
        if r.stderr.contains("panicked") {
            problems.push("panicked".into());
        }
        if !manifestless(&t.store()).is_empty() {
            problems.push("partial output in the store".into());
        }
        let tmp_left = std::fs::read_dir(t.store().join("tmp")).map(|d| d.count()).unwrap_or(0);
        if tmp_left != 0 {
            problems.push(format!("{tmp_left} working directories left in the store"));
        }
        if !problems.is_empty() {
            failures.push(format!(
                "{}: {}\n    stderr: {}",
                c.name,
                problems.join("; "),
                r.stderr.trim()
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} cases failed:\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n")
    );
}

#[test]
fn unwritable_store_gives_a_clean_error() {
    let t = TestDir::new();
    let f = t.pipeline("ok.toml", "[stages.a]\nkind = \"test_values\"\n");
    let blocker = t.path().join("file");
    std::fs::write(&blocker, b"x").unwrap();
    let r = std::process::Command::new(env!("CARGO_BIN_EXE_pipeline"))
        .current_dir(t.path())
        .env_remove("GRANFLOW_STORE")
        .args([
            "--store",
            blocker.join("store").to_str().unwrap(),
            "build",
            f.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("store") && stderr.contains("cannot create directory"),
        "{stderr}"
    );
    assert!(!stderr.contains("panicked"));
}

#[test]
fn missing_pipeline_file_and_unknown_force_target() {
    let t = TestDir::new();
    let r = t.run(&["build", "pipelines/nope.toml"]);
    assert_eq!(r.code, 2);
    assert!(
        r.stderr.contains("nope.toml") && r.stderr.contains("cannot read pipeline file"),
        "{}",
        r.stderr
    );
    let f = t.pipeline("ok.toml", "[stages.a]\nkind = \"test_values\"\n");
    let r = t.run(&["build", f.to_str().unwrap(), "--force", "zz"]);
    assert_eq!(r.code, 2);
    assert!(r.stderr.contains("no stage named `zz`"), "{}", r.stderr);
}

#[test]
fn bench_dem_names_a_skin_out_of_range() {
    let t = TestDir::new();
    for skin in ["5", "0"] {
        let r = t.run(&["bench", "dem", "--particles", "1500", "--no-lammps", "--skin", skin]);
        assert_ne!(r.code, 0, "{}", r.stdout);
        assert!(
            r.stderr.contains("--skin") && r.stderr.contains("0.01..=2.0"),
            "{}",
            r.stderr
        );
        assert!(!r.stderr.contains("panicked"));
    }
}
