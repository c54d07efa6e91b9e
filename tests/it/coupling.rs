//! Bi-directional coupling through the binary: refreshes fire when the PBM population leaves the table's
//! coverage and not otherwise, tighter thresholds approach the coupled reference, refresh DEM runs are cached.
use crate::util::TestDir;

/// A small chain: ~200-particle DEM → tables → coupled PBM (3 compartments, 6 s, checks every 2 s).
pub fn pipeline(beta0: f64, mode: &str, thresholds: &str, outputs: &str) -> String {
    let thresholds = if thresholds.is_empty() {
        DEFAULT_THRESHOLDS
    } else {
        thresholds
    };
    format!(
        r#"
[scene]
kind = "shear_box"
[stages.dem]
kind = "dem"
[stages.dem.params]
output_interval_s = 1e-3
run = {{ by = "strain", strain = 1.0 }}
scene = {{ kind = "shear_box", length_x_dp = 9.0, length_y_dp = 5.0, length_z_dp = 9.0, solid_fraction = 0.25, shear = {{ by = "rate", per_s = 100.0 }} }}
[stages.dem.params.particles]
diameter_m = 4.0e-4
classes = [
  {{ diameter_m = 3.5e-4, number_fraction = 0.45, porosity = 0.45 }},
  {{ diameter_m = 4.5e-4, number_fraction = 0.35, porosity = 0.45 }},
  {{ diameter_m = 5.5e-4, number_fraction = 0.20, porosity = 0.45 }},
]
[stages.tables]
kind = "aggregate"
inputs = ["dem"]
[stages.tables.params]
min_count = 5
grid = {{ kind = "geometric", v_min_m3 = 2.0e-12, ratio = 2.0, n_size = 8, porosity_edges = [0.3, 0.6] }}
[stages.pbm]
kind = "coupled_pbm"
inputs = ["tables"]
[stages.pbm.params.pbm]
transport = "series"
output_times_s = [{outputs}]
feed = {{ model = "lognormal", solid_volume_m3 = 2.78e-6, median_diameter_m = 3.5e-4, geometric_std = 1.25, porosity = 0.45, liquid_to_solid = 0.0 }}
aggregation = {{ model = "mechanistic", beta0 = {beta0}, restitution = 0.2, asperity_height_m = 5.0e-6 }}
breakage = {{ model = "none" }}
consolidation = {{ model = "exponential", rate_per_s = 0.1, min_porosity = 0.25 }}
liquid_addition = {{ model = "constant", compartment = 1, start_s = 0.0, end_s = 6.0, rate_m3_s = 1.0e-6 }}
material = {{ pore_saturation = 0.3 }}
grid = {{ min_volume_m3 = 2.0e-12, ratio = 2.0, n_size = 14, porosity_edges = [0.2, 0.3, 0.4, 0.5, 0.6] }}
compartments = [
  {{ name = "a", residence_time_s = 2.0, holdup_volume_m3 = 2.5e-5 }},
  {{ name = "b", residence_time_s = 2.0, holdup_volume_m3 = 2.5e-5 }},
  {{ name = "c", residence_time_s = 2.0, holdup_volume_m3 = 2.5e-5 }},
]
[stages.pbm.params.refresh]
mode = "{mode}"
check_interval_s = 2.0
dem_particles = 200
{thresholds}
"#
    )
}

/// The feed is broader than the three DEM classes, so ~10 % of granules (17 % of mass) start outside coverage.
const DEFAULT_THRESHOLDS: &str =
    "max_outside_number_fraction = 0.3\nmax_outside_mass_fraction = 0.3\nmax_porosity_shift = 0.1";

pub const OUTS: &str = "1.0, 2.0, 3.0, 4.0, 5.0, 6.0";

/// `chain` with its DEM and table stages repeated at seed 7 (`dem2`, `tables2`) and both tables pooled into a
/// `merge_tables` library stage `library`, inserted before the `pbm` stage (whose inputs are left as they are).
pub fn with_library(chain: &str) -> String {
    let dem = &chain[chain.find("[stages.dem]").unwrap()..chain.find("[stages.pbm]").unwrap()];
    let second = dem
        .replace("[stages.dem", "[stages.dem2")
        .replace("[stages.tables", "[stages.tables2")
        .replace("inputs = [\"dem\"]", "inputs = [\"dem2\"]")
        .replace("[stages.dem2.params]\n", "[stages.dem2.params]\nseed = 7\n");
    let library = "[stages.library]\nkind = \"merge_tables\"\ninputs = [\"tables\", \"tables2\"]\n[stages.library.params]\nmin_count = 5\n\n";
    chain.replace("[stages.pbm]", &format!("{second}{library}[stages.pbm]"))
}

fn query_f64(t: &TestDir, f: &str, sql: &str) -> Vec<f64> {
    let r = t.run(&["query", f, sql, "--format", "csv"]);
    r.ok();
    r.stdout
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse::<f64>().unwrap())
        .collect()
}

fn refreshes(t: &TestDir, f: &str) -> f64 {
    query_f64(t, f, "SELECT max(refresh) AS n FROM refresh_log")[0]
}

#[test]
fn refresh_fires_when_growth_leaves_coverage_and_not_when_it_stays_inside() {
    let t = TestDir::new();
    let grow = t.pipeline("grow.toml", &pipeline(2e-3, "drift", "", OUTS));
    t.run(&["build", grow.to_str().unwrap()]).ok();
    let n_grow = refreshes(&t, grow.to_str().unwrap());
    let still = t.pipeline("still.toml", &pipeline(1e-9, "drift", "", OUTS));
    t.run(&["build", still.to_str().unwrap()]).ok();
    let n_still = refreshes(&t, still.to_str().unwrap());
    assert!(
        n_grow >= 1.0,
        "growth past coverage must trigger a refresh (got {n_grow})"
    );
    assert_eq!(
        n_still, 0.0,
        "a population that stays inside coverage must not trigger one"
    );
    // Table-only mode stops with a clear error once the population leaves coverage.
    let off = t.pipeline("off.toml", &pipeline(2e-3, "off", "", OUTS));
    let r = t.run(&["build", off.to_str().unwrap()]);
    assert_eq!(r.code, 1, "{}", r.stderr);
    assert!(
        r.stderr.contains("left the kernel table's coverage") && r.stderr.contains("allow_extrapolation"),
        "{}",
        r.stderr
    );
}

#[test]
fn tighter_thresholds_approach_the_coupled_reference_and_refreshes_are_cached() {
    let t = TestDir::new();
    let d50 = |f: &str| {
        query_f64(
            &t,
            f,
            "SELECT d50_envelope_m FROM pbm_summary WHERE compartment = 3 ORDER BY time_s DESC LIMIT 1",
        )[0]
    };
    let reference = t.pipeline("ref.toml", &pipeline(2e-3, "fixed_interval", "", OUTS));
    t.run(&["build", reference.to_str().unwrap()]).ok();
    let d_ref = d50(reference.to_str().unwrap());
    let loose_th = "max_outside_number_fraction = 1.0\nmax_outside_mass_fraction = 1.0\nmax_l1_distance = 2.0\nmax_d50_shift = 100.0\nmax_porosity_shift = 1.0";
    let loose = t.pipeline("loose.toml", &pipeline(2e-3, "drift", loose_th, OUTS));
    t.run(&["build", loose.to_str().unwrap()]).ok();
    let tight = t.pipeline(
        "tight.toml",
        &pipeline(
            2e-3,
            "drift",
            "max_outside_mass_fraction = 0.0\nmax_outside_number_fraction = 0.0\nmax_porosity_shift = 0.1",
            OUTS,
        ),
    );
    t.run(&["build", tight.to_str().unwrap()]).ok();
    let (e_loose, e_tight) = (
        (d50(loose.to_str().unwrap()) / d_ref - 1.0).abs(),
        (d50(tight.to_str().unwrap()) / d_ref - 1.0).abs(),
    );
    assert_eq!(refreshes(&t, loose.to_str().unwrap()), 0.0);
    assert!(
        e_tight <= e_loose,
        "tight thresholds: d50 error {e_tight:.3e}, loose: {e_loose:.3e}"
    );
    assert!(
        e_tight < 1e-9,
        "with every check refreshing, drift mode reproduces the reference ({e_tight:.3e})"
    );

    // A PBM-only change (a step limit the run never reaches) re-runs the PBM but finds every refresh DEM in the
    // store. (A change of the trajectory itself, e.g. one more output time the integrator stops at, moves the
    // state at the checks by about rtol; the sampled populations are rounded to 3 significant digits, so such a
    // change usually, not always, reuses them.)
    let limited = pipeline(2e-3, "fixed_interval", "", OUTS).replace(
        "[stages.pbm.params.refresh]",
        "solver = { max_steps = 123456 }\n[stages.pbm.params.refresh]",
    );
    std::fs::write(&reference, limited).unwrap();
    let r = t.run(&["build", reference.to_str().unwrap()]);
    r.ok();
    assert_eq!(r.ran(), ["pbm"], "only the PBM stage re-runs");
    let reused = query_f64(
        &t,
        reference.to_str().unwrap(),
        "SELECT CAST(dem_reused AS DOUBLE) FROM refresh_log WHERE refreshed",
    );
    assert!(
        !reused.is_empty() && reused.iter().all(|x| *x == 1.0),
        "refresh DEM runs are reused: {reused:?}"
    );
}

/// The `sensitivities` stage on the small chain (table-only levels, so it runs in seconds): two factors, five
/// coupled runs; more liquid (H2) and a more viscous binder (H3) must raise the outlet d50 of this kernel set, and
/// the verdict column reports the comparison with the hypotheses.
#[test]
fn sensitivities_report_directions_against_the_hypotheses() {
    let t = TestDir::new();
    let text = pipeline(2e-3, "off", "allow_extrapolation = true", OUTS)
        .replace(
            "[stages.pbm]\nkind = \"coupled_pbm\"",
            "[stages.pbm]\nkind = \"sensitivities\"",
        )
        .replace("[stages.pbm.params.pbm]", "[stages.pbm.params]\nliquid_to_solid_scale = [0.5, 2.0]\nbinder_viscosity_pa_s = [0.005, 0.2]\n[stages.pbm.params.base.pbm]")
        .replace("[stages.pbm.params.refresh]", "[stages.pbm.params.base.refresh]");
    let f = t.pipeline("sens.toml", &text);
    let f = f.to_str().unwrap();
    t.run(&["build", f]).ok();
    let rows = t.query_rows(
        f,
        "SELECT factor, hypothesis, d50_change, verdict FROM sensitivities ORDER BY factor",
    );
    assert_eq!(rows.len(), 2, "{rows:?}");
    assert_eq!((rows[0][0].as_str(), rows[0][1].as_str()), ("binder_viscosity", "H3"));
    assert_eq!((rows[1][0].as_str(), rows[1][1].as_str()), ("liquid_to_solid", "H2"));
    for row in &rows {
        let change: f64 = row[2].parse().unwrap();
        assert!(change > 0.01, "{} should raise d50: change {change}", row[0]);
        assert_eq!(row[3], "agree", "{row:?}");
    }
}

/// `refresh.source = "library"`: a coupled_pbm stage with a `merge_tables` library refreshes from the library (a
/// table built for the sampled population, logged with its `d32`) and runs no DEM; without the library input, or
/// with the input but the DEM source, the pipeline is refused before anything runs.
#[test]
fn library_refreshes_run_no_dem_and_need_a_library_input() {
    let t = TestDir::new();
    let with_library = with_library(&pipeline(2e-3, "fixed_interval", "", OUTS))
        .replace(
            "kind = \"coupled_pbm\"\ninputs = [\"tables\"]",
            "kind = \"coupled_pbm\"\ninputs = [\"tables\", \"library\"]",
        )
        .replace("dem_particles = 200\n", "dem_particles = 200\nsource = \"library\"\n");
    let f = t.pipeline("lib.toml", &with_library);
    let fs = f.to_str().unwrap();
    t.run(&["build", fs]).ok();
    let rows = t.query_rows(
        fs,
        "SELECT refreshed, dem_key, dem_particle_steps FROM refresh_log WHERE refreshed",
    );
    assert!(!rows.is_empty(), "fixed_interval refreshes at every check");
    for r in &rows {
        assert!(r[1].starts_with("library table"), "{r:?}");
        assert_eq!(r[2], "0", "no DEM particle-steps: {r:?}");
    }
    let objects = std::fs::read_dir(t.store().join("objects")).unwrap().count();
    // dem, dem2, tables, tables2, library, pbm: no nested refresh entries.
    assert_eq!(objects, 6);
    for (text, needle) in [
        (
            with_library.replace("inputs = [\"tables\", \"library\"]", "inputs = [\"tables\"]"),
            "needs exactly one merge_tables input",
        ),
        (
            with_library.replace("source = \"library\"\n", ""),
            "read only with refresh.source",
        ),
    ] {
        let g = t.pipeline("bad.toml", &text);
        let r = t.run(&["build", g.to_str().unwrap()]);
        assert_eq!(r.code, 2, "{}", r.stderr);
        assert!(r.stderr.contains(needle), "{}", r.stderr);
    }
}
