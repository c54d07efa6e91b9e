//! One calibration from configuration to tables: bind the measurements, fit, predict every operating point
//! (held-out ones too), bands, tables.
use super::error::CalibrationError;
use super::fit::{FitSettings, Model, Sigma};
use super::measurements::Measurement;
use super::params::{FreeParameter, OperatingPoint, access};
use super::synthetic::SyntheticSettings;
use crate::core::hash::{CacheKey, KeyHasher};
use crate::core::validate::{ConfigIssue, Validator, prefixed};
use crate::io::TableData;
use crate::pbm::PbmConfig;
use crate::tables::KernelTable;
use serde::{Deserialize, Serialize};

/// `[stages.<name>.params]` of a `calibrate` stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CalibrateConfig {
    /// The PBM every operating point starts from (its fitted constants are the parameters' start values).
    pub pbm: PbmConfig,
    /// Operating points, matched by name against the measurements.
    pub operating_points: Vec<OperatingPoint>,
    /// The constants to fit.
    pub parameters: Vec<FreeParameter>,
    /// Standard errors of measurements that give none.
    pub sigma: Sigma,
    pub fit: FitSettings,
    /// Kernel-table resamples for the DEM-statistics share of the bands (default 8; 0: none).
    pub table_resamples: usize,
    /// Seed of the table resampling.
    pub seed: u64,
}

impl Default for CalibrateConfig {
    fn default() -> Self {
        Self {
            pbm: PbmConfig::default(),
            operating_points: Vec::new(),
            parameters: Vec::new(),
            sigma: Sigma::default(),
            fit: FitSettings::default(),
            table_resamples: 8,
            seed: 1,
        }
    }
}

/// Shared checks of a base PBM with operating points and parameters.
fn validate_common(pbm: &PbmConfig, ops: &[OperatingPoint], params: &[FreeParameter], v: &mut Validator) {
    v.issues.extend(prefixed("pbm.", pbm.validate()));
    if ops.is_empty() {
        v.push("operating_points", "must list at least one operating point");
    }
    for (k, o) in ops.iter().enumerate() {
        o.validate_into(&format!("operating_points[{k}]"), v);
        if ops[..k].iter().any(|x| x.name == o.name) {
            v.push(
                format!("operating_points[{k}].name"),
                format!("`{}` is listed twice", o.name),
            );
        }
        if let Err(e) = o.apply(pbm) {
            v.push(format!("operating_points[{k}]"), e);
        }
    }
    if params.is_empty() {
        v.push("parameters", "must list at least one constant to fit");
    }
    if let Some(k) = params.iter().position(|p| p.name == "material.binder_viscosity_pa_s")
        && let Some(o) = ops.iter().position(|o| o.binder_viscosity_pa_s.is_some())
    {
        v.push(
            format!("parameters[{k}].name"),
            format!("binder viscosity cannot be fitted while operating_points[{o}] sets its own binder_viscosity_pa_s"),
        );
    }
    for (k, p) in params.iter().enumerate() {
        let at = format!("parameters[{k}]");
        p.validate_into(&at, v);
        if params[..k].iter().any(|x| x.name == p.name) {
            v.push(format!("{at}.name"), format!("`{}` is listed twice", p.name));
        }
        if super::params::FITTABLE.contains(&p.name.as_str())
            && let Err(e) = access(&mut pbm.clone(), &p.name, None)
        {
            v.push(format!("{at}.name"), e);
        }
    }
}

impl CalibrateConfig {
    pub fn validate(&self) -> Result<(), Vec<ConfigIssue>> {
        let mut v = Validator::new();
        validate_common(&self.pbm, &self.operating_points, &self.parameters, &mut v);
        if !self.operating_points.iter().any(|o| !o.holdout) {
            v.push(
                "operating_points",
                "every operating point is a holdout: at least one must be fitted",
            );
        }
        let s = &self.sigma;
        for (k, x) in [
            ("mass_fraction", s.mass_fraction),
            ("q3", s.q3),
            ("d_relative", s.d_relative),
            ("porosity", s.porosity),
            ("moisture_percent_ww", s.moisture_percent_ww),
        ] {
            v.open_range(&format!("sigma.{k}"), x, 0.0, 10.0);
        }
        v.count("fit.max_iterations", self.fit.max_iterations, 0, 10_000);
        v.open_range("fit.simplex_tolerance", self.fit.simplex_tolerance, 0.0, 1e6);
        v.count("fit.polish_steps", self.fit.polish_steps as u64, 0, 50);
        v.open_range("fit.jacobian_step", self.fit.jacobian_step, 0.0, 0.5);
        v.count("table_resamples", self.table_resamples as u64, 0, 200);
        v.finish()
    }

    /// The start of the search: each parameter's `initial`, else the base PBM's value clamped into the bounds.
    pub fn initial(&self) -> Vec<f64> {
        self.parameters
            .iter()
            .map(|p| {
                p.initial.unwrap_or_else(|| {
                    access(&mut self.pbm.clone(), &p.name, None).map_or(p.lower, |x| x.clamp(p.lower, p.upper))
                })
            })
            .collect()
    }
}

impl CacheKey for CalibrateConfig {
    fn hash_into(&self, h: &mut KeyHasher) {
        let Self {
            pbm,
            operating_points,
            parameters,
            sigma,
            fit,
            table_resamples,
            seed,
        } = self;
        pbm.hash_into(h);
        h.field("operating_points", operating_points)
            .field("parameters", parameters)
            .field("sigma", sigma)
            .field("fit", fit)
            .field("table_resamples", table_resamples)
            .field("seed", seed);
    }
}

/// The tables and figures of one calibration.
#[derive(Debug)]
pub struct CalibrationOutput {
    pub tables: Vec<TableData>,
    pub stats: serde_json::Value,
}

/// Runs a calibration on kernel tables (`tables`, compartment c reading `tables[of_comp[c]]`).
pub fn calibrate(
    cfg: &CalibrateConfig,
    tables: Vec<KernelTable>,
    of_comp: Vec<usize>,
    measurements: Vec<Measurement>,
    progress: &(dyn Fn(f64) + Sync),
) -> Result<CalibrationOutput, CalibrationError> {
    let t0 = std::time::Instant::now();
    let model = Model::new(
        cfg.pbm.clone(),
        tables.clone(),
        of_comp,
        cfg.operating_points.clone(),
        cfg.parameters.clone(),
        measurements,
        &cfg.sigma,
    )?;
    model.check_all_measured()?;
    let initial = cfg.initial();
    let result = super::optimize::fit(&model, &initial, &cfg.fit)?;
    progress(0.7);
    let fit_wall = t0.elapsed().as_secs_f64();
    let runs_fit = *model.runs.lock().expect("run counter");
    let all: Vec<usize> = (0..model.ops.len()).collect();
    let pred = model.predictions(&all, &result.theta)?;
    let init = model.predictions(&all, &initial)?;
    // `predictions` lists values in data order when given every operating point.
    let h = model.steps(cfg.fit.jacobian_step);
    let spread = super::bands::table_spread(&model, &result, &tables, cfg.table_resamples, cfg.seed);
    let bands = super::bands::bands(&model, &result, &h, &spread)?;
    progress(0.95);
    let out = vec![
        super::tables::calibration_table(&model, &result, &spread),
        super::tables::fit_table(&model, &pred, &init),
        super::tables::points_table(&model, &bands),
        super::tables::correlation_table(&model, &result),
    ];
    let stats = serde_json::json!({
        "chi2_initial": result.chi2_initial,
        "chi2": result.chi2,
        "reduced_chi2": result.reduced_chi2,
        "n_residuals": result.n_residuals,
        "nelder_mead_iterations": result.nelder_mead_iterations,
        "polish_steps": result.polish_steps,
        "pbm_runs_fit": runs_fit,
        "pbm_runs_total": *model.runs.lock().expect("run counter"),
        "fit_wall_s": fit_wall,
        "wall_s": t0.elapsed().as_secs_f64(),
    });
    Ok(CalibrationOutput { tables: out, stats })
}

/// `[stages.<name>.params]` of a `synthetic_measurements` stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct SyntheticConfig {
    /// The PBM the data come from.
    pub pbm: PbmConfig,
    pub operating_points: Vec<OperatingPoint>,
    /// The known constants (name, value); `lower`/`upper` only bound the value.
    pub truth: Vec<FreeParameter>,
    pub data: SyntheticSettings,
    /// Stem of the published CSV files (`<stem>_sieves.csv`, `<stem>_porosity.csv`; default `synthetic`).
    pub file_stem: String,
}

impl SyntheticConfig {
    pub fn validate(&self) -> Result<(), Vec<ConfigIssue>> {
        let mut v = Validator::new();
        validate_common(&self.pbm, &self.operating_points, &self.truth, &mut v);
        for (k, p) in self.truth.iter().enumerate() {
            if p.truth.is_none() {
                v.push(format!("truth[{k}].truth"), "must give the known value");
            }
        }
        let s = &self.data.sieves_um;
        if s.is_empty() || s.windows(2).any(|w| w[1] <= w[0]) || s[0] <= 0.0 {
            v.push("data.sieves_um", "must be positive and strictly increasing");
        }
        v.range("data.mass_fraction_noise", self.data.mass_fraction_noise, 0.0, 0.2);
        v.range("data.porosity_noise", self.data.porosity_noise, 0.0, 0.2);
        if !self
            .file_stem
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
        {
            v.push("file_stem", "letters, digits, `_` and `-` only");
        }
        v.finish()
    }
}

impl CacheKey for SyntheticConfig {
    fn hash_into(&self, h: &mut KeyHasher) {
        let Self {
            pbm,
            operating_points,
            truth,
            data,
            file_stem,
        } = self;
        pbm.hash_into(h);
        h.field("operating_points", operating_points)
            .field("truth", truth)
            .field("data", data)
            .field("file_stem", file_stem);
    }
}

/// Synthetic measurements at the configured truth.
pub fn synthesize(
    cfg: &SyntheticConfig,
    tables: Vec<KernelTable>,
    of_comp: Vec<usize>,
) -> Result<Vec<Measurement>, CalibrationError> {
    let model = Model::new(
        cfg.pbm.clone(),
        tables,
        of_comp,
        cfg.operating_points.clone(),
        cfg.truth.clone(),
        Vec::new(),
        &Sigma::default(),
    )?;
    let truth: Vec<f64> = cfg.truth.iter().map(|p| p.truth.unwrap_or(f64::NAN)).collect();
    super::synthetic::generate(&model, &truth, &cfg.data)
}
