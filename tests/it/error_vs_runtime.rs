//! The `error_vs_runtime` study through the binary: a tiny chain (the coupling tests' ~200-particle DEM, 6 s
//! PBM) with the coupled reference, the table-only mode and one tolerance variant; the reference row has zero
//! error against itself and every run has a finite positive wall time.
use crate::coupling::{OUTS, pipeline};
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
