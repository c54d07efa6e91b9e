//! Same inputs, bit-identical outputs whatever the thread count; an interrupted DEM stage resumes to the same bits.
use crate::util::{TestDir, manifestless};

/// A small dry shear box (about 300 particles, 0.3 strain units) that runs in seconds.
pub const SMALL_DEM: &str = r#"
[scene]
kind = "shear_box"
liquid = false
[stages.dem]
kind = "dem"
[stages.dem.params]
output_interval_s = 5e-4
run = { by = "strain", strain = 0.3 }
[stages.dem.params.scene]
kind = "shear_box"
length_x_dp = 10.0
length_y_dp = 5.0
length_z_dp = 10.0
solid_fraction = 0.4
shear = { by = "rate", per_s = 100.0 }
"#;

fn table_bytes(t: &TestDir, file: &str, table: &str) -> Vec<u8> {
    let out = t.run(&["outputs", file, "--json"]);
    out.ok();
    let rows: serde_json::Value = serde_json::from_str(&out.stdout).unwrap();
    let row = rows
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["table"] == table)
        .unwrap_or_else(|| panic!("no {table}"));
    std::fs::read(row["path"].as_str().unwrap()).unwrap()
}

#[test]
fn dem_outputs_are_bit_identical_for_one_and_two_threads() {
    let a = TestDir::new();
    let b = TestDir::new();
    let fa = a.pipeline("small.toml", SMALL_DEM);
    let fb = b.pipeline("small.toml", SMALL_DEM);
    a.run(&["build", fa.to_str().unwrap(), "--threads", "1"]).ok();
    b.run(&["build", fb.to_str().unwrap(), "--threads", "2"]).ok();
    for table in ["collision_events", "dem_observables"] {
        let x = table_bytes(&a, fa.to_str().unwrap(), table);
        let y = table_bytes(&b, fb.to_str().unwrap(), table);
        assert!(x.len() > 100, "{table} is empty");
        assert!(x == y, "{table} differs between --threads 1 and --threads 2");
    }
}

#[test]
fn a_dem_stage_killed_mid_run_resumes_to_identical_outputs() {
    let reference = TestDir::new();
    let fr = reference.pipeline("small.toml", SMALL_DEM);
    reference.run(&["build", fr.to_str().unwrap()]).ok();

    let t = TestDir::new();
    let f = t.pipeline("small.toml", SMALL_DEM);
    let mut child = t
        .cmd()
        .args(["build", f.to_str().unwrap()])
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(120);
    // Kill as soon as the DEM stage has a working directory with a partial events file.
    loop {
        let busy = std::fs::read_dir(t.store().join("tmp"))
            .map(|d| {
                d.flatten()
                    .any(|e| e.path().is_dir() && std::fs::read_dir(e.path()).map(|x| x.count() > 0).unwrap_or(false))
            })
            .unwrap_or(false);
        if busy {
            break;
        }
        if let Ok(Some(_)) = child.try_wait() {
            break; // finished before we could interrupt it: still a valid (if weaker) run of the test
        }
        assert!(std::time::Instant::now() < deadline, "DEM stage never started");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let _ = child.kill();
    child.wait().unwrap();
    assert!(
        manifestless(&t.store()).is_empty(),
        "no manifest-less entry may be left readable"
    );
    t.run(&["build", f.to_str().unwrap()]).ok();
    for table in ["collision_events", "dem_observables"] {
        let x = table_bytes(&reference, fr.to_str().unwrap(), table);
        let y = table_bytes(&t, f.to_str().unwrap(), table);
        assert!(
            x == y,
            "{table} after an interrupted build differs from an uninterrupted build"
        );
    }
}

#[test]
fn the_whole_chain_is_bit_identical_for_one_and_two_threads() {
    // DEM → aggregation (polars) → coupled PBM with refreshes, built with 1 and with 2 worker threads.
    let text = crate::coupling::pipeline(2e-3, "drift", "", crate::coupling::OUTS);
    let a = TestDir::new();
    let b = TestDir::new();
    let fa = a.pipeline("chain.toml", &text);
    let fb = b.pipeline("chain.toml", &text);
    a.run(&["build", fa.to_str().unwrap(), "--threads", "1"]).ok();
    b.run(&["build", fb.to_str().unwrap(), "--threads", "2"]).ok();
    for table in [
        "collision_events",
        "kernel_table",
        "kernel_classes",
        "pbm_state",
        "pbm_summary",
        "refresh_log",
    ] {
        let x = table_bytes(&a, fa.to_str().unwrap(), table);
        let y = table_bytes(&b, fb.to_str().unwrap(), table);
        assert!(x == y, "{table} differs between --threads 1 and --threads 2");
    }
}
