//! The `error_vs_runtime` study through the binary: a tiny chain (the coupling tests' ~200-particle DEM, 6 s
//! PBM) with the coupled reference, the table-only mode and one tolerance variant; the reference row has zero
//! error against itself and every run has a finite positive wall time.
use crate::coupling::{OUTS, pipeline, with_library};
use crate::util::TestDir;

fn study() -> String {
    pipeline(2e-3, "drift", "", OUTS)
        .replace("kind = \"coupled_pbm\"", "kind = \"error_vs_runtime\"")
        .replace(
            "[stages.pbm.params.pbm]",
            "[stages.pbm.params]\nmodes = [\"off\"]\nrtols = [1e-3]\nexplicit = false\n[stages.pbm.params.base.pbm]",
        )
        .replace(
            "[stages.pbm.params.refresh]",
            "[stages.pbm.params.base.refresh]\nallow_extrapolation = true",
        )
}

#[test]
fn error_vs_runtime_has_a_zero_error_reference_and_positive_wall_times() {
    let t = TestDir::new();
    let f = t.pipeline("evr.toml", &study());
    t.run(&["build", f.to_str().unwrap()]).ok();
    let rows = t.query_rows(
        f.to_str().unwrap(),
        "SELECT factor, status, refreshes, total_wall_s, pbm_wall_s, d50_rel_error, psd_l1, porosity_abs_error, \
         speedup FROM error_vs_runtime",
    );
    assert_eq!(rows.len(), 3, "reference, mode off, rtol 1e-3: {rows:?}");
    let num = |s: &str| s.parse::<f64>().unwrap_or(f64::NAN);
    let reference = &rows[0];
    assert_eq!(reference[0], "reference");
    assert_eq!(reference[1], "ok");
    assert!(
        num(&reference[2]) >= 1.0,
        "the reference refreshes the DEM: {reference:?}"
    );
    for k in [5, 7] {
        assert_eq!(num(&reference[k]), 0.0, "reference against itself: {reference:?}");
    }
    assert!(num(&reference[6]).abs() < 1e-12, "reference L1 {reference:?}");
    assert!((num(&reference[8]) - 1.0).abs() < 1e-12);
    for row in &rows {
        let (total, pbm) = (num(&row[3]), num(&row[4]));
        assert!(total.is_finite() && total > 0.0 && pbm > 0.0 && pbm <= total, "{row:?}");
    }
    // The table-only run needs no DEM refresh, so it is cheaper than the reference.
    let off = &rows[1];
    assert_eq!(off[0], "mode");
    assert_eq!(num(&off[2]), 0.0);
    assert!(num(&off[8]) > 1.0, "table-only speed-up {off:?}");
    assert!(num(&off[6]).is_finite() && num(&off[6]) <= 2.0, "L1 in [0, 2]: {off:?}");
}

/// A table library through the binary: the chain's DEM at a second seed, both aggregated on one grid and pooled by
/// `merge_tables`; a process variation then runs as its own coupled reference, table-only on the input table,
/// table-only on the pooled library (no refresh) and with library refreshes (no DEM), each compared with the
/// variation's reference, the seed mean of its coupled runs at two refresh-DEM seeds; a seed replica of the
/// reference compares a coupled run with that mean.
#[test]
fn a_table_library_serves_process_variations_without_dem() {
    let t = TestDir::new();
    let with_library = with_library(&study())
        .replace("inputs = [\"tables\"]\n[stages.pbm.params]", "inputs = [\"tables\", \"library\"]\n[stages.pbm.params]")
        .replace(
            "modes = [\"off\"]\nrtols = [1e-3]",
            "modes = []\nreference_seeds = [3]\nvariations = [{ name = \"viscous\", binder_viscosity_pa_s = 0.1 }, { name = \"seed\", binder_viscosity_pa_s = 0.1, dem_seed = 3, replica = true }, { name = \"fast\", screw_speed_factor = 2.0 }]",
        );
    let f = t.pipeline("lib.toml", &with_library);
    t.run(&["build", f.to_str().unwrap()]).ok();
    let rows = t.query_rows(
        f.to_str().unwrap(),
        "SELECT 0 AS unused, factor, status, refreshes, d50_rel_error, psd_l1, speedup FROM error_vs_runtime",
    );
    let factors: Vec<&str> = rows.iter().map(|r| r[1].as_str()).collect();
    assert_eq!(
        factors,
        [
            "reference",
            "reference",
            "reference_seed",
            "variation",
            "library",
            "library_refresh",
            "replica",
            "reference",
            "reference_seed",
            "variation",
            "library",
            "library_refresh"
        ],
        "{rows:?}"
    );
    let num = |s: &str| s.parse::<f64>().unwrap_or(f64::NAN);
    let lib = &rows[4];
    assert_eq!(lib[2], "ok", "{lib:?}");
    assert_eq!(num(&lib[3]), 0.0, "the library run refreshes nothing: {lib:?}");
    assert!(num(&lib[4]).is_finite() && num(&lib[5]) <= 2.0, "{lib:?}");
    assert!(
        num(&lib[6]) > 1.0,
        "table-only on the library is cheaper than its reference: {lib:?}"
    );
    // Library refreshes: a table from the library at every check like the reference's DEM refreshes, no DEM.
    let env = &rows[5];
    assert_eq!(env[2], "ok", "{env:?}");
    assert!(
        num(&env[3]) >= 1.0,
        "library refreshes are counted as refreshes: {env:?}"
    );
    assert!(num(&env[4]).is_finite() && num(&env[5]) <= 2.0, "{env:?}");
    assert!(num(&env[6]) > 1.0, "no DEM: cheaper than its reference: {env:?}");
    // The viscous variation's reference is the seed mean of its coupled runs at refresh-DEM seeds 1 and 3: the two
    // runs differ, and each is half their distance from the mean (identical grids: L1 to the mean = L1 / 2).
    let (l1_primary, l1_seed) = (num(&rows[1][5]), num(&rows[2][5]));
    assert!(l1_primary > 0.0, "two refresh-DEM seeds give two outcomes: {rows:?}");
    assert!((l1_primary - l1_seed).abs() <= 1e-9 * l1_primary, "{rows:?}");
    assert!(num(&rows[1][3]) >= 1.0 && num(&rows[2][3]) >= 1.0, "{rows:?}");
    // The library against every refresh DEM of the study, for the same population: one row per refresh run.
    let cmp = t.query_rows(
        f.to_str().unwrap(),
        "SELECT pairs, coeff_ratio, impact_freq_ratio, speed_ratio FROM library_vs_dem",
    );
    assert!(!cmp.is_empty(), "the references' refreshes are compared");
    for r in &cmp {
        assert!(num(&r[0]) >= 1.0, "{r:?}");
        for x in &r[1..] {
            assert!(num(x).is_finite() && num(x) > 0.0, "{r:?}");
        }
    }
    // The screw-speed variation shears every DEM run of its reference twice as fast, its first table's too (the
    // input DEM re-run): the library is compared with DEM runs at 100 and 200 1/s; its library-refresh run builds
    // its tables for 200 1/s from a library measured at 100 1/s (Bagnold's exponents).
    let shear = t.query_rows(
        f.to_str().unwrap(),
        "SELECT DISTINCT shear_per_s FROM library_vs_dem WHERE source = 'refresh_dem' ORDER BY shear_per_s",
    );
    assert_eq!(shear, [["100.0"], ["200.0"]], "{shear:?}");
    for r in &rows[7..] {
        assert_eq!(r[2], "ok", "{r:?}");
    }
    assert!(num(&rows[7][3]) >= 1.0 && num(&rows[11][3]) >= 1.0, "{rows:?}");
    // The replica (the viscous variation at seed 3) is the same coupled run as the seed row, judged against the
    // same seed mean.
    let replica = &rows[6];
    assert!(num(&replica[3]) >= 1.0, "{replica:?}");
    assert_eq!(replica[4..6], rows[2][4..6], "{rows:?}");
}
