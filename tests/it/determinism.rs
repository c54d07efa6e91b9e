//! Same inputs, bit-identical outputs whatever the thread count; an interrupted DEM stage resumes to the same bits.
use crate::util::{TestDir, assert_kill_and_resume, table_bytes, tmp_has_files};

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
    // Killed as soon as the DEM stage's working directory holds a partial events file.
    assert_kill_and_resume(
        SMALL_DEM,
        "dem",
        &["collision_events", "dem_observables"],
        &tmp_has_files,
    );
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
