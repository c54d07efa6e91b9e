//! The exact-solution benchmark pipeline: every case of [`super::reference`] × scheme × grid ratio, written as
//! a `benchmark_errors` table (model.md §7.6 layout).
use super::config::{MomentControl, Scheme, SolverConfig};
use super::error::PbmError;
use super::reference::{ALL_CASES, Case, run_case_with};
use super::schema::BENCHMARK_ERRORS;
use crate::io::{Column, TableData};
use serde::{Deserialize, Serialize};

pub type BenchmarkCase = Case;

/// Which benchmarks to run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BenchmarkConfig {
    /// Cases (default: all nine of §7.1–§7.3).
    pub cases: Vec<Case>,
    /// Schemes (default: cell_average and fixed_pivot).
    pub schemes: Vec<Scheme>,
    /// Grid ratios (default 2, √2, 2^¼).
    pub grid_ratios: Vec<f64>,
    /// Relative tolerance of the BDF solver (default 1e-8).
    pub rtol: f64,
    /// Moment error control of the solver (default: the solver default, `per_unit_step`, under which the moment
    /// errors are global errors of about rtol).
    pub moment_control: MomentControl,
}

impl Default for BenchmarkConfig {
    fn default() -> Self {
        Self {
            cases: ALL_CASES.to_vec(),
            schemes: vec![Scheme::CellAverage, Scheme::FixedPivot],
            grid_ratios: vec![2.0, std::f64::consts::SQRT_2, 2f64.powf(0.25)],
            rtol: 1e-8,
            moment_control: SolverConfig::default().moment_control,
        }
    }
}

impl BenchmarkConfig {
    pub fn validate(&self) -> Result<(), Vec<crate::core::ConfigIssue>> {
        let mut v = crate::core::Validator::new();
        for (k, r) in self.grid_ratios.iter().enumerate() {
            if !(r.is_finite() && *r > 1.0 && *r <= 10.0) {
                v.push(format!("grid_ratios[{k}]"), format!("must be in (1, 10], got {r}"));
            }
        }
        if !(self.rtol.is_finite() && self.rtol > 0.0 && self.rtol <= 0.1) {
            v.push("rtol", format!("must be in (0, 0.1], got {}", self.rtol));
        }
        v.finish()
    }
}

impl crate::core::hash::CacheKey for BenchmarkConfig {
    fn hash_into(&self, h: &mut crate::core::KeyHasher) {
        let Self {
            cases,
            schemes,
            grid_ratios,
            rtol,
            moment_control,
        } = self;
        h.field("cases", cases)
            .field("schemes", schemes)
            .field("grid_ratios", grid_ratios)
            .field("rtol", rtol)
            .field("moment_control", moment_control);
    }
}

/// Runs every configured benchmark. A case whose solve fails (e.g. the fixed pivot "gelling" early on a coarse grid
/// with the product kernel, Kumar et al. 2006) is kept in the table with NaN errors and the solver's error in
/// `status`, so the failure is visible instead of stopping the whole study.
pub fn run_benchmarks(cfg: &BenchmarkConfig) -> Result<TableData, PbmError> {
    cfg.validate().map_err(PbmError::InvalidConfig)?;
    let (mut case, mut scheme, mut ratio) = (Vec::new(), Vec::new(), Vec::new());
    let (mut e0, mut e1, mut e2, mut dn, mut time, mut steps) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut status = Vec::new();
    for &c in &cfg.cases {
        for &s in &cfg.schemes {
            for &r in &cfg.grid_ratios {
                let res = match run_case_with(c, s, r, cfg.rtol, |sv| sv.moment_control = cfg.moment_control) {
                    Ok(res) => {
                        status.push("ok".to_string());
                        res
                    }
                    Err(e @ (PbmError::StepTooSmall { .. } | PbmError::MaxSteps { .. })) => {
                        status.push(e.to_string());
                        case.push(c.name().to_string());
                        scheme.push(scheme_name(s));
                        ratio.push(r);
                        for v in [&mut e0, &mut e1, &mut e2, &mut dn, &mut time] {
                            v.push(f64::NAN);
                        }
                        steps.push(0);
                        continue;
                    }
                    Err(e) => return Err(e),
                };
                case.push(c.name().to_string());
                scheme.push(scheme_name(s));
                ratio.push(r);
                e0.push(res.moment_errors[0]);
                e1.push(res.moment_errors[1]);
                e2.push(res.moment_errors[2]);
                dn.push(res.density_error);
                time.push(res.stats.wall_time_s);
                steps.push(res.stats.steps);
            }
        }
    }
    let t = TableData::named(
        &BENCHMARK_ERRORS,
        vec![
            ("case", Column::Str(case)),
            ("scheme", Column::Str(scheme)),
            ("grid_ratio", Column::F64(ratio)),
            ("m0_rel_error", Column::F64(e0)),
            ("m1_rel_error", Column::F64(e1)),
            ("m2_rel_error", Column::F64(e2)),
            ("density_error", Column::F64(dn)),
            ("run_time_s", Column::F64(time)),
            ("steps", Column::U64(steps)),
            ("status", Column::Str(status)),
        ],
    )
    .expect("the writer names every schema column once");
    t.validate()?;
    Ok(t)
}

fn scheme_name(s: Scheme) -> String {
    match s {
        Scheme::CellAverage => "cell_average".to_string(),
        Scheme::FixedPivot => "fixed_pivot".to_string(),
    }
}
