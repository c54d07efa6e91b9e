//! `s2_study`: the S2 wet shear-box sweeps (S2 §3.1, Figs. 5–7; model.md §6.4 trends T1–T11) run with the
//! embedded wet DEM, with seed statistics. From one base [`crate::dem::DemConfig`] it derives the cases —
//! solid fraction φ at the reference loading, liquid loading Q_lod at the reference φ (each also at a higher
//! shear rate), wetting-zone width WZ at constant total liquid (Q_lod · WZ = const), a shear-rate regime map and
//! the WZ sweep under alternative readings of S2's wetting zone — and runs each at every seed ([`run`]).
//!
//! Start-up: by default each (φ, rate, seed) box is sheared dry until its collision rate and granular
//! temperature are stationary, then wetted; t_0 is that wetting instant (index 0 of every series, time and strain
//! counted from it). Trends are judged on seed means with 90 % bands ([`stats`], [`trends`]).
//!
//! Tables: `s2_runs` (per case, seed and sample), `s2_cases` (per case and seed: cost, pre-shear), `s2_bands`
//! (seed mean and band per case and sample), `s2_trends` (each trend with its checks, band and status) and
//! `s2_regime` (the shear-rate map). The plots, pictures and `s2_study.md` are rendered by
//! [`crate::report::s2`].
use crate::core::schema::{DType::*, TableSchema, col};
use crate::io::TableData;

mod params;
pub mod regime;
pub mod run;
pub mod stats;
mod trends;

pub use params::{
    Case, LIQUID_LOADING, Reading, S2StudyParams, SHEAR_RATE, SOLID_FRACTION, Sweep, SweepKind, WETTING_ZONE,
};
pub use regime::{RegimeRow, regime_map};
pub use run::{CaseResult, NoStore, RunStore, SeedRun, run_cases, run_from_tables, run_tables};
use run::{Rows, case_row, run_rows};
pub use trends::{Trend, evaluate_trends};

pub static S2_RUNS: TableSchema = TableSchema {
    name: "s2_runs",
    version: 2,
    description: "Time series of every S2 shear-box case and seed from t_0, the wetting instant (one row per case, seed and output time).",
    columns: &[
        col("case", Utf8, "", "case name (phi, Q_lod, WZ, shear rate, reading)"),
        col("seed", UInt64, "", "packing and noise seed"),
        col("solid_fraction", Float64, "1", "target solid fraction"),
        col("liquid_loading", Float64, "1", "Q_lod of the wetting zone (S2 eq. 10)"),
        col("wetting_zone_dp", Float64, "1", "wetting-zone width in d_p"),
        col("shear_rate_per_s", Float64, "1/s", "shear rate"),
        col("time_s", Float64, "s", "time since t_0"),
        col("strain", Float64, "1", "shear strain since t_0"),
        col("bridges_per_particle", Float64, "1", "Z_b = 2 N_b / n_p (S2 eq. 13)"),
        col("bridge_liquid_fraction", Float64, "1", "V_bf (S2 eq. 12)"),
        col("coordination_number", Float64, "1", "touching contacts per particle"),
        col("surface_liquid_m3", Float64, "m3", "total surface liquid"),
        col("bridge_liquid_m3", Float64, "m3", "total bridge liquid"),
        col("wet_particles", UInt64, "", "particles with surface liquid > 0"),
        col("bridge_volume_q50_m3", Float64, "m3", "median bridge volume"),
    ],
};

pub static S2_CASES: TableSchema = TableSchema {
    name: "s2_cases",
    version: 1,
    description: "One row per S2 case and seed: size, dry pre-shear and cost.",
    columns: &[
        col("case", Utf8, "", "case name"),
        col("seed", UInt64, "", "packing and noise seed"),
        col("particles", UInt64, "", "particles in the box"),
        col("wetted", UInt64, "", "particles wetted at t_0"),
        col("steps", UInt64, "", "steps after t_0"),
        col("dt_s", Float64, "s", "time step"),
        col(
            "pre_shear_strain",
            Float64,
            "1",
            "dry strain sheared before t_0 (0: wetted at t = 0)",
        ),
        col(
            "pre_shear_stationary",
            Boolean,
            "",
            "collision rate and granular temperature met the tolerance",
        ),
        col(
            "pre_shear_rate_change",
            Float64,
            "1",
            "relative change of the collision rate over the last chunk",
        ),
        col(
            "pre_shear_temperature_change",
            Float64,
            "1",
            "relative change of the granular temperature over the last chunk",
        ),
        col("wall_time_s", Float64, "s", "wall time of the wet run (one thread)"),
        col(
            "pre_shear_wall_time_s",
            Float64,
            "s",
            "wall time of the shared dry pre-shear (one thread)",
        ),
        col(
            "liquid_added_m3",
            Float64,
            "m3",
            "liquid added by a source zone after t_0",
        ),
    ],
};

pub static S2_BANDS: TableSchema = TableSchema {
    name: "s2_bands",
    version: 1,
    description: "Seed mean and 90 % band (Student t) of Z_b and V_bf per S2 case and output time.",
    columns: &[
        col("case", Utf8, "", "case name"),
        col("strain", Float64, "1", "shear strain since t_0"),
        col("seeds", UInt64, "", "number of seeds"),
        col("bridges_per_particle_mean", Float64, "1", "seed mean of Z_b"),
        col(
            "bridges_per_particle_band",
            Float64,
            "1",
            "half-width of the 90 % band of the mean",
        ),
        col("bridge_liquid_fraction_mean", Float64, "1", "seed mean of V_bf"),
        col(
            "bridge_liquid_fraction_band",
            Float64,
            "1",
            "half-width of the 90 % band of the mean",
        ),
    ],
};

pub static S2_TRENDS: TableSchema = TableSchema {
    name: "s2_trends",
    version: 2,
    description: "S2 trends T1–T11 judged on seed means beyond their 90 % bands.",
    columns: &[
        col("reading", Utf8, "", "wetting-zone reading the trend was judged on"),
        col("trend", Utf8, "", "trend id T1..T11 (model.md §6.4)"),
        col("s2_reports", Utf8, "", "what S2 reports"),
        col(
            "criterion",
            Utf8,
            "",
            "the explicit test applied to the measured series",
        ),
        col(
            "granflow_measured",
            Utf8,
            "",
            "each check: seed mean ± 90 % half-width, test and verdict",
        ),
        col("band", Utf8, "", "each check's 90 % band [lo, hi] of the seed mean"),
        col(
            "status",
            Utf8,
            "",
            "holds / fails / inconclusive (all checks hold / one fails / otherwise)",
        ),
        col("holds", Boolean, "", "status is holds"),
    ],
};

pub static S2_REGIME: TableSchema = TableSchema {
    name: "s2_regime",
    version: 2,
    description: "Shear-rate regime map of the S2 box at the reference phi, Q_lod and WZ.",
    columns: &[
        col("shear_rate_per_s", Float64, "1/s", "shear rate"),
        col("case", Utf8, "", "case name"),
        col(
            "bridges_per_particle_mean",
            Float64,
            "1",
            "plateau Z_b (last third of the map strain), seed mean",
        ),
        col("bridges_per_particle_band", Float64, "1", "90 % half-width"),
        col("bridge_liquid_fraction_mean", Float64, "1", "plateau V_bf, seed mean"),
        col("bridge_liquid_fraction_band", Float64, "1", "90 % half-width"),
        col(
            "bridge_volume_m3",
            Float64,
            "m3",
            "median bridge volume at the map strain, seed mean",
        ),
        col(
            "work_ratio_mean",
            Float64,
            "1",
            "W_rup / (0.5 m* (gamma d)^2), seed mean",
        ),
        col("work_ratio_band", Float64, "1", "90 % half-width"),
        col(
            "critical_speed_m_s",
            Float64,
            "m/s",
            "separation speed that ruptures the median bridge",
        ),
        col("shear_speed_m_s", Float64, "m/s", "gamma d"),
        col(
            "rise_from_previous",
            Utf8,
            "",
            "Z_b plateau above the previous rate's at equal strain: holds / fails / inconclusive",
        ),
        col(
            "rise_at_equal_time",
            Utf8,
            "",
            "Z_b plateau above the previous rate's over the same span of time: holds / fails / inconclusive",
        ),
    ],
};

pub static ALL_SCHEMAS: &[&TableSchema] = &[&S2_RUNS, &S2_CASES, &S2_BANDS, &S2_TRENDS, &S2_REGIME];

/// Index of the base case (reference φ, Q_lod, WZ, shear rate and reading).
pub fn base_case(p: &S2StudyParams, cases: &[Case]) -> Option<usize> {
    cases.iter().position(|c| {
        c.solid_fraction == p.reference_solid_fraction
            && c.loading == p.reference_loading
            && c.width_dp == p.reference_width_dp
            && c.rate == p.shear_rate_per_s
            && c.reading == p.reading()
    })
}

/// Everything one S2 study run produced.
#[derive(Debug)]
pub struct S2Results {
    pub cases: Vec<Case>,
    pub sweeps: Vec<Sweep>,
    pub results: Vec<CaseResult>,
    pub trends: Vec<Trend>,
    pub regime: Vec<RegimeRow>,
    /// Index of the base case (its first seed's start and end frames go to [`RunStore::save`]).
    pub base: Option<usize>,
    /// Wall time of this build of the study (s; stored runs cost nothing).
    pub wall_s: f64,
}

/// Runs every case of `p` at every seed (reusing the runs `store` has) and evaluates the trends and the regime
/// map.
pub fn run_study<S: RunStore>(
    p: &S2StudyParams,
    progress: &(dyn Fn(f64) + Sync),
    store: &S,
) -> Result<S2Results, S::Error> {
    let t = std::time::Instant::now();
    let (cases, sweeps) = p.cases();
    let base = base_case(p, &cases);
    let results = run_cases(p, &cases, base, progress, store)?;
    let trends = evaluate_trends(p, &cases, &sweeps, &results);
    let regime = regime_map(p, &cases, &sweeps, &results);
    Ok(S2Results {
        cases,
        sweeps,
        results,
        trends,
        regime,
        base,
        wall_s: t.elapsed().as_secs_f64(),
    })
}

/// A table with the rows `row` writes for every case and seed.
fn per_run_table(r: &S2Results, schema: &'static TableSchema, row: fn(&mut Rows, &Case, &SeedRun)) -> TableData {
    let mut t = Rows::default();
    for (c, res) in r.cases.iter().zip(&r.results) {
        for s in &res.seeds {
            row(&mut t, c, s);
        }
    }
    t.table(schema)
}

/// The `s2_runs` table.
pub fn runs_table(r: &S2Results) -> TableData {
    per_run_table(r, &S2_RUNS, run_rows)
}

/// The `s2_cases` table.
pub fn cases_table(r: &S2Results) -> TableData {
    per_run_table(r, &S2_CASES, case_row)
}

/// Every table of the study: `s2_runs`, `s2_cases`, `s2_bands`, `s2_trends`, `s2_regime`.
pub fn all_tables(r: &S2Results) -> [TableData; 5] {
    [
        runs_table(r),
        cases_table(r),
        bands_table(r),
        trend_table(&r.trends),
        regime_table(r),
    ]
}

/// The `s2_bands` table.
pub fn bands_table(r: &S2Results) -> TableData {
    let mut t = Rows::default();
    for (c, res) in r.cases.iter().zip(&r.results) {
        let strain = res.strain().to_vec();
        for (k, &g) in strain.iter().enumerate() {
            let z = stats::Band::of(&res.seeds.iter().map(|s| s.z[k]).collect::<Vec<_>>());
            let v = stats::Band::of(&res.seeds.iter().map(|s| s.v[k]).collect::<Vec<_>>());
            t.s("case", &c.name);
            t.f("strain", g);
            t.u("seeds", res.seeds.len() as u64);
            t.f("bridges_per_particle_mean", z.mean);
            t.f("bridges_per_particle_band", z.half);
            t.f("bridge_liquid_fraction_mean", v.mean);
            t.f("bridge_liquid_fraction_band", v.half);
        }
    }
    t.table(&S2_BANDS)
}

/// The `s2_trends` table.
pub fn trend_table(trends: &[Trend]) -> TableData {
    let mut t = Rows::default();
    for tr in trends {
        t.s("reading", &tr.reading);
        t.s("trend", tr.id);
        t.s("s2_reports", tr.s2);
        t.s("criterion", tr.criterion);
        t.s("granflow_measured", &tr.band());
        let bands: Vec<String> = tr
            .checks
            .iter()
            .map(|c| {
                format!(
                    "{}: [{}, {}]",
                    c.label,
                    stats::fmt(c.band.lo()),
                    stats::fmt(c.band.hi())
                )
            })
            .collect();
        t.s("band", &bands.join("; "));
        t.s("status", tr.status.name());
        t.b("holds", tr.holds());
    }
    t.table(&S2_TRENDS)
}

/// The `s2_regime` table.
pub fn regime_table(r: &S2Results) -> TableData {
    let mut t = Rows::default();
    for row in &r.regime {
        t.f("shear_rate_per_s", row.rate);
        t.s("case", &r.cases[row.case].name);
        t.f("bridges_per_particle_mean", row.z.mean);
        t.f("bridges_per_particle_band", row.z.half);
        t.f("bridge_liquid_fraction_mean", row.v.mean);
        t.f("bridge_liquid_fraction_band", row.v.half);
        t.f("bridge_volume_m3", row.bridge_volume.mean);
        t.f("work_ratio_mean", row.work_ratio.mean);
        t.f("work_ratio_band", row.work_ratio.half);
        t.f("critical_speed_m_s", row.critical_speed);
        t.f("shear_speed_m_s", row.shear_speed);
        t.s(
            "rise_from_previous",
            row.rise_from_previous.as_ref().map_or("", |c| c.status.name()),
        );
        t.s(
            "rise_at_equal_time",
            row.rise_at_equal_time.as_ref().map_or("", |c| c.status.name()),
        );
    }
    t.table(&S2_REGIME)
}

#[cfg(test)]
mod tests;
