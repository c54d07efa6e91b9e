//! Kill -9 during each stage kind that writes physics outputs, then rebuild (the DEM case is in
//! `determinism.rs`, the runner case in `cli.rs`): finished stages are reused, the killed one re-runs, nothing
//! half-written is ever read and the final Parquet bytes equal those of an uninterrupted build.
use crate::util::assert_kill_and_resume;
use std::path::Path;

/// `text` with `from` replaced by `to`; `from` must occur (so a change of the base pipeline cannot silently
/// turn an edit into a no-op).
fn edit(text: &str, from: &str, to: &str) -> String {
    assert!(text.contains(from), "`{from}` not in the base pipeline");
    text.replace(from, to)
}

/// The coupling chain of `coupling.rs` made shorter: DEM over 0.5 strain units (~1 s), tables, and a coupled PBM
/// over 3 s checked every 1.5 s that refreshes its table exactly once (at 1.5 s, on coverage).
fn short_chain() -> String {
    let thresholds = "max_outside_number_fraction = 0.1\nmax_outside_mass_fraction = 0.3\n\
                      max_porosity_shift = 0.1\nmax_refreshes = 1";
    let text = crate::coupling::pipeline(2e-3, "drift", thresholds, "1.5, 3.0");
    let text = edit(&text, "strain = 1.0", "strain = 0.5");
    let text = edit(&text, "end_s = 6.0", "end_s = 3.0");
    edit(&text, "check_interval_s = 2.0", "check_interval_s = 1.5")
}

/// DEM → aggregate only.
fn dem_and_tables() -> String {
    let text = short_chain();
    text[..text.find("[stages.pbm]").unwrap()].to_string()
}

#[test]
fn an_aggregate_stage_killed_mid_run_resumes_to_identical_tables() {
    // A finer grid (40 sizes × 6 porosities, ~29 000 pairs) so aggregation takes ~0.5 s.
    let text = edit(
        &dem_and_tables(),
        "n_size = 8, porosity_edges = [0.3, 0.6]",
        "n_size = 40, porosity_edges = [0.3, 0.35, 0.4, 0.45, 0.5, 0.55, 0.6]",
    );
    let resumed = assert_kill_and_resume(&text, "tables", &["kernel_table", "kernel_classes"], &|_| true);
    assert_eq!(resumed.ran(), ["tables"]);
}

#[test]
fn a_pbm_stage_killed_mid_run_resumes_to_identical_state() {
    // The coupled stage's PBM as a plain `pbm` stage (3 s of the 2-D PBM over the DEM table, ~2 s of work).
    let chain = short_chain();
    let text = chain[..chain.find("[stages.pbm.params.refresh]").unwrap()].to_string();
    let text = edit(&text, "kind = \"coupled_pbm\"", "kind = \"pbm\"");
    let text = edit(&text, "[stages.pbm.params.pbm]", "[stages.pbm.params]");
    let resumed = assert_kill_and_resume(&text, "pbm", &["pbm_state", "pbm_summary"], &|_| true);
    assert_eq!(resumed.ran(), ["pbm"]);
}

#[test]
fn a_coupled_pbm_stage_killed_during_its_dem_refresh_resumes_to_identical_outputs() {
    // Killed while the refresh DEM runs nested inside the coupled stage: a second working directory in tmp/.
    let refresh_running = |store: &Path| {
        std::fs::read_dir(store.join("tmp"))
            .map(|d| d.flatten().filter(|e| e.path().is_dir()).count() >= 2)
            .unwrap_or(false)
    };
    let tables = ["pbm_state", "pbm_summary", "refresh_log"];
    let resumed = assert_kill_and_resume(&short_chain(), "pbm", &tables, &refresh_running);
    assert_eq!(resumed.ran(), ["pbm"]);
}
