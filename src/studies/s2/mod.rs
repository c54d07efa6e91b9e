//! `s2_study`: the S2 wet shear-box sweeps (S2 §3.1, Figs. 5–7; model.md §6.4 trends T1–T11) run with the
//! embedded wet DEM. From one base [`DemConfig`] it derives the cases — solid fraction φ at the reference
//! loading, liquid loading Q_lod at the reference φ (each also at a higher shear rate), and wetting-zone width
//! WZ at constant total liquid (Q_lod · WZ = const) — runs them one after another (each parallel inside), and
//! builds `s2_runs` (time series) and `s2_trends` (each trend with an explicit criterion evaluated on the measured
//! series). The plots, pictures and `s2_study.md` are rendered by [`crate::report::s2`]; the `s2_study` stage
//! writes and publishes them.
//!
//! Time axis: shear strain γ t (S2's plot axes carry no units). "t_0" is the first sample after t = 0 (the
//! jittered lattice starts without overlaps, hence without bridges). Windows: "early" the first third of the
//! samples after t_0, "late" the last third.
use crate::core::hash::{CacheKey, KeyHasher};
use crate::core::schema::{DType::*, TableSchema, col};
use crate::core::validate::{ConfigIssue, Validator};
use crate::dem::snapshot::StartEnd;
use crate::dem::{self, BridgeModel, DemConfig, MikamiBridge, RunLength, SceneConfig, ShearRate, WettingZone};
use crate::events::NullSink;
use crate::io::{Column, TableData};

pub static S2_RUNS: TableSchema = TableSchema {
    name: "s2_runs",
    version: 1,
    description: "Time series of every S2 shear-box case (one row per case and output time).",
    columns: &[
        col("case", Utf8, "", "case name (phi, Q_lod, WZ, shear rate)"),
        col("solid_fraction", Float64, "1", "target solid fraction"),
        col("liquid_loading", Float64, "1", "Q_lod of the wetting zone (S2 eq. 10)"),
        col("wetting_zone_dp", Float64, "1", "wetting-zone width in d_p"),
        col("shear_rate_per_s", Float64, "1/s", "shear rate"),
        col("time_s", Float64, "s", "simulation time"),
        col("strain", Float64, "1", "shear strain gamma t"),
        col("bridges_per_particle", Float64, "1", "Z_b = 2 N_b / n_p (S2 eq. 13)"),
        col("bridge_liquid_fraction", Float64, "1", "V_bf (S2 eq. 12)"),
        col("coordination_number", Float64, "1", "touching contacts per particle"),
        col("surface_liquid_m3", Float64, "m3", "total surface liquid"),
        col("bridge_liquid_m3", Float64, "m3", "total bridge liquid"),
        col("wet_particles", UInt64, "", "particles with surface liquid > 0"),
        col("bridge_volume_q50_m3", Float64, "m3", "median bridge volume"),
    ],
};

pub static S2_TRENDS: TableSchema = TableSchema {
    name: "s2_trends",
    version: 1,
    description: "S2 trends T1–T11 checked against granflow's measured series.",
    columns: &[
        col("trend", Utf8, "", "trend id T1..T11 (model.md §6.4)"),
        col("s2_reports", Utf8, "", "what S2 reports"),
        col(
            "criterion",
            Utf8,
            "",
            "the explicit test applied to the measured series",
        ),
        col("granflow_measured", Utf8, "", "what granflow measured (numbers)"),
        col("holds", Boolean, "", "the criterion is met"),
    ],
};

pub static ALL_SCHEMAS: &[&TableSchema] = &[&S2_RUNS, &S2_TRENDS];

/// Parameters: the shared base configuration plus the sweep lists.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct S2StudyParams {
    /// Base wet DEM configuration (its `run`, `output_interval_s`, `events`, solid fraction, shear rate and
    /// wetting zone are overridden per case).
    pub base: DemConfig,
    /// Run length of every case in shear strain γ t.
    pub strain: f64,
    /// Output samples per case (after t = 0).
    pub samples: u32,
    /// Shear rate of the base cases (1/s).
    pub shear_rate_per_s: f64,
    /// Factor of the "higher shear" runs (S2 gives no value). Default 2.
    pub high_shear_factor: f64,
    pub reference_solid_fraction: f64,
    pub reference_loading: f64,
    pub reference_width_dp: f64,
    /// Axis normal to the wetting slab (0 = x, the shear gradient).
    pub wetting_zone_axis: usize,
    pub solid_fractions: Vec<f64>,
    pub liquid_loadings: Vec<f64>,
    /// Widths at constant total liquid: Q_lod = reference_loading · reference_width_dp / WZ.
    pub wetting_zone_widths_dp: Vec<f64>,
}

impl Default for S2StudyParams {
    fn default() -> Self {
        let mut base = DemConfig {
            events: false,
            ..DemConfig::default()
        };
        base.liquid.bridge = BridgeModel::Mikami(MikamiBridge::default());
        Self {
            base,
            strain: 2.0,
            samples: 40,
            shear_rate_per_s: 100.0,
            high_shear_factor: 2.0,
            reference_solid_fraction: 0.4,
            reference_loading: 7.5e-4,
            reference_width_dp: 2.0,
            wetting_zone_axis: 0,
            solid_fractions: vec![0.3, 0.4, 0.5],
            liquid_loadings: vec![3.75e-4, 7.5e-4, 1.5e-3],
            wetting_zone_widths_dp: vec![2.0, 4.0, 8.0],
        }
    }
}

/// One distinct simulation.
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    pub name: String,
    pub solid_fraction: f64,
    pub loading: f64,
    pub width_dp: f64,
    pub rate: f64,
}

/// A sweep: a title and its members (label, index into the cases).
pub type Sweep = (&'static str, Vec<(String, usize)>);

impl S2StudyParams {
    /// The distinct cases and the sweeps (φ, Q_lod with high shear, WZ) referring to them.
    pub fn cases(&self) -> (Vec<Case>, Vec<Sweep>) {
        let mut cases: Vec<Case> = Vec::new();
        let mut add = |phi: f64, q: f64, wz: f64, rate: f64| {
            let c = Case {
                name: format!("phi={phi} Q={q:e} WZ={wz} rate={rate}"),
                solid_fraction: phi,
                loading: q,
                width_dp: wz,
                rate,
            };
            match cases.iter().position(|x| *x == c) {
                Some(k) => k,
                None => {
                    cases.push(c);
                    cases.len() - 1
                }
            }
        };
        let (phi0, q0, w0, g) = (
            self.reference_solid_fraction,
            self.reference_loading,
            self.reference_width_dp,
            self.shear_rate_per_s,
        );
        let phi: Vec<_> = self
            .solid_fractions
            .iter()
            .map(|&p| (format!("phi = {p}"), add(p, q0, w0, g)))
            .collect();
        let mut q: Vec<_> = self
            .liquid_loadings
            .iter()
            .map(|&x| (format!("Q_lod = {x:e}"), add(phi0, x, w0, g)))
            .collect();
        let hs: Vec<_> = self
            .liquid_loadings
            .iter()
            .map(|&x| {
                let r = g * self.high_shear_factor;
                (format!("Q_lod = {x:e}, {r} 1/s"), add(phi0, x, w0, r))
            })
            .collect();
        q.extend(hs);
        let wz: Vec<_> = self
            .wetting_zone_widths_dp
            .iter()
            .map(|&w| (format!("WZ = {w} d_p"), add(phi0, q0 * w0 / w, w, g)))
            .collect();
        (
            cases,
            vec![("solid_fraction", phi), ("liquid_loading", q), ("wetting_zone", wz)],
        )
    }

    /// The DEM configuration of one case.
    pub fn case_config(&self, c: &Case) -> DemConfig {
        let mut cfg = self.base.clone();
        let SceneConfig::ShearBox(b) = &mut cfg.scene else {
            unreachable!("validate() requires a shear-box base scene")
        };
        b.solid_fraction = c.solid_fraction;
        b.shear = ShearRate::Rate { per_s: c.rate };
        cfg.liquid.wetting_zone = WettingZone::Slab {
            axis: self.wetting_zone_axis,
            width_dp: c.width_dp,
            liquid_loading: c.loading,
        };
        cfg.run = RunLength::Strain { strain: self.strain };
        cfg.output_interval_s = self.strain / c.rate.abs().max(1e-300) / self.samples.max(1) as f64;
        cfg.events = false;
        cfg
    }

    pub fn validate(&self) -> Result<(), Vec<ConfigIssue>> {
        let mut v = Validator::new();
        if !matches!(self.base.scene, SceneConfig::ShearBox(_)) {
            v.push(
                "base.scene.kind",
                "the S2 study runs the shear box: must be \"shear_box\"",
            );
        }
        v.range("strain", self.strain, 1e-4, 1e3);
        v.count("samples", self.samples as u64, 3, 10_000);
        v.range("shear_rate_per_s", self.shear_rate_per_s, 1e-3, 1e7);
        v.range("high_shear_factor", self.high_shear_factor, 1.0, 100.0);
        for (k, name) in [
            (0, "solid_fractions"),
            (1, "liquid_loadings"),
            (2, "wetting_zone_widths_dp"),
        ] {
            let list = [
                &self.solid_fractions,
                &self.liquid_loadings,
                &self.wetting_zone_widths_dp,
            ][k];
            if list.len() < 2 {
                v.push(name, format!("must list at least 2 values, got {}", list.len()));
            }
        }
        if !matches!(self.base.liquid.bridge, BridgeModel::Mikami(_)) {
            v.push(
                "base.liquid.bridge",
                "the S2 study needs a liquid-bridge model (model = \"mikami\")",
            );
        }
        let mut issues = match v.finish() {
            Ok(()) => vec![],
            Err(e) => e,
        };
        if let Err(e) = self.base.validate() {
            issues.extend(e.into_iter().map(|i| ConfigIssue {
                path: format!("base.{}", i.path),
                message: i.message,
            }));
        }
        if issues.is_empty() {
            let (cases, _) = self.cases();
            for c in &cases {
                if let Err(e) = self.case_config(c).validate() {
                    issues.extend(e.into_iter().map(|i| ConfigIssue {
                        path: format!("case `{}`: {}", c.name, i.path),
                        message: i.message,
                    }));
                }
            }
        }
        if issues.is_empty() { Ok(()) } else { Err(issues) }
    }
}

impl CacheKey for S2StudyParams {
    fn hash_into(&self, h: &mut KeyHasher) {
        let Self {
            base,
            strain,
            samples,
            shear_rate_per_s,
            high_shear_factor,
            reference_solid_fraction,
            reference_loading,
            reference_width_dp,
            wetting_zone_axis,
            solid_fractions,
            liquid_loadings,
            wetting_zone_widths_dp,
        } = self;
        h.field("base", base)
            .field("strain", strain)
            .field("samples", samples)
            .field("shear_rate_per_s", shear_rate_per_s)
            .field("high_shear_factor", high_shear_factor)
            .field("reference_solid_fraction", reference_solid_fraction)
            .field("reference_loading", reference_loading)
            .field("reference_width_dp", reference_width_dp)
            .field("wetting_zone_axis", wetting_zone_axis)
            .field("solid_fractions", solid_fractions)
            .field("liquid_loadings", liquid_loadings)
            .field("wetting_zone_widths_dp", wetting_zone_widths_dp);
    }
}

/// Measured series of one case (strain, Z̄_b, V_bf) plus cost.
#[derive(Debug, Clone, Default)]
pub struct CaseResult {
    pub strain: Vec<f64>,
    pub z: Vec<f64>,
    pub v: Vec<f64>,
    pub particles: u64,
    pub wetted: u64,
    pub steps: u64,
    pub wall_s: f64,
}

fn col_f64<'a>(t: &'a TableData, name: &str) -> &'a [f64] {
    let k = t.schema.columns.iter().position(|c| c.name == name);
    match k.map(|k| &t.columns[k]) {
        Some(Column::F64(v)) => v,
        _ => &[],
    }
}

/// Index of the base case (reference φ, Q_lod, WZ and shear rate).
pub fn base_case(p: &S2StudyParams, cases: &[Case]) -> Option<usize> {
    cases.iter().position(|c| {
        c.solid_fraction == p.reference_solid_fraction
            && c.loading == p.reference_loading
            && c.width_dp == p.reference_width_dp
            && c.rate == p.shear_rate_per_s
    })
}

/// Runs every case sequentially; appends its rows to the `s2_runs` columns. The start and end states of case
/// `capture` are returned for the pictures (read-only observation: the run is unchanged).
pub fn run_cases(
    p: &S2StudyParams,
    cases: &[Case],
    capture: Option<usize>,
    ctx_progress: &(dyn Fn(f64) + Sync),
) -> Result<(Vec<CaseResult>, TableData, StartEnd), crate::dem::DemError> {
    let mut frames = StartEnd::default();
    let mut results = Vec::new();
    let (mut name, mut phi, mut q, mut wz, mut rate, mut time, mut strain) =
        (vec![], vec![], vec![], vec![], vec![], vec![], vec![]);
    let (mut z, mut vbf, mut coord, mut surf, mut brl, mut wet, mut q50) =
        (vec![], vec![], vec![], vec![], vec![], vec![], vec![]);
    for (k, c) in cases.iter().enumerate() {
        let cfg = p.case_config(c);
        let mut prog = |f: f64| ctx_progress((k as f64 + f) / cases.len() as f64);
        let out = if capture == Some(k) {
            dem::run_observed(&cfg, &mut NullSink::default(), &mut prog, &mut frames)?
        } else {
            dem::run(&cfg, &mut NullSink::default(), &mut prog)?
        };
        let (o, l) = (&out.observables, &out.liquid);
        let t = col_f64(o, "time_s");
        let mut r = CaseResult {
            particles: out.stats.particles,
            wetted: out.wetted_particles,
            steps: out.stats.steps,
            wall_s: out.stats.wall_time_s,
            ..Default::default()
        };
        let wet_col = match l.schema.columns.iter().position(|c| c.name == "wet_particles") {
            Some(k) => match &l.columns[k] {
                Column::U64(v) => v.clone(),
                _ => vec![],
            },
            None => vec![],
        };
        for (s, &ts) in t.iter().enumerate() {
            let g = ts * c.rate;
            let (zz, vv) = (
                col_f64(o, "bridges_per_particle")[s],
                col_f64(o, "bridge_liquid_fraction")[s],
            );
            r.strain.push(g);
            r.z.push(zz);
            r.v.push(vv);
            name.push(c.name.clone());
            phi.push(c.solid_fraction);
            q.push(c.loading);
            wz.push(c.width_dp);
            rate.push(c.rate);
            time.push(ts);
            strain.push(g);
            z.push(zz);
            vbf.push(vv);
            coord.push(col_f64(o, "coordination_number")[s]);
            surf.push(col_f64(l, "surface_liquid_m3")[s]);
            brl.push(col_f64(l, "bridge_liquid_m3")[s]);
            wet.push(wet_col.get(s).copied().unwrap_or(0));
            q50.push(col_f64(l, "bridge_volume_q50_m3")[s]);
        }
        results.push(r);
    }
    let table = TableData::named(
        &S2_RUNS,
        vec![
            ("case", Column::Str(name)),
            ("solid_fraction", Column::F64(phi)),
            ("liquid_loading", Column::F64(q)),
            ("wetting_zone_dp", Column::F64(wz)),
            ("shear_rate_per_s", Column::F64(rate)),
            ("time_s", Column::F64(time)),
            ("strain", Column::F64(strain)),
            ("bridges_per_particle", Column::F64(z)),
            ("bridge_liquid_fraction", Column::F64(vbf)),
            ("coordination_number", Column::F64(coord)),
            ("surface_liquid_m3", Column::F64(surf)),
            ("bridge_liquid_m3", Column::F64(brl)),
            ("wet_particles", Column::U64(wet)),
            ("bridge_volume_q50_m3", Column::F64(q50)),
        ],
    )
    .expect("the s2_runs columns match the schema");
    Ok((results, table, frames))
}

mod trends;
pub use trends::{Trend, evaluate_trends};

/// Everything one S2 study run produced.
#[derive(Debug)]
pub struct S2Results {
    pub cases: Vec<Case>,
    pub sweeps: Vec<Sweep>,
    pub results: Vec<CaseResult>,
    /// The `s2_runs` table.
    pub runs: TableData,
    pub trends: Vec<Trend>,
    /// Index of the base case, whose start and end states are in `frames`.
    pub base: Option<usize>,
    pub frames: StartEnd,
}

/// Runs every case of `p` and evaluates the trends; `progress` receives the fraction done.
pub fn run_study(p: &S2StudyParams, progress: &(dyn Fn(f64) + Sync)) -> Result<S2Results, crate::dem::DemError> {
    let (cases, sweeps) = p.cases();
    let base = base_case(p, &cases);
    let (results, runs, frames) = run_cases(p, &cases, base, progress)?;
    let trends = evaluate_trends(p, &cases, &sweeps, &results);
    Ok(S2Results {
        cases,
        sweeps,
        results,
        runs,
        trends,
        base,
        frames,
    })
}

/// The `s2_trends` table.
pub fn trend_table(trends: &[Trend]) -> TableData {
    TableData::named(
        &S2_TRENDS,
        vec![
            ("trend", Column::Str(trends.iter().map(|t| t.id.to_string()).collect())),
            (
                "s2_reports",
                Column::Str(trends.iter().map(|t| t.s2.to_string()).collect()),
            ),
            (
                "criterion",
                Column::Str(trends.iter().map(|t| t.criterion.to_string()).collect()),
            ),
            (
                "granflow_measured",
                Column::Str(trends.iter().map(|t| t.measured.clone()).collect()),
            ),
            ("holds", Column::Bool(trends.iter().map(|t| t.holds).collect())),
        ],
    )
    .expect("the s2_trends columns match the schema")
}

#[cfg(test)]
mod tests;
