//! Weighted least squares of the PBM's free constants against measurements at one or more operating points.
//!
//! Residuals are r_m = (y_model − y_meas)/σ_m for fractions, porosity and moisture, and
//! r_m = ln(d_model/d_meas)/σ_rel,m for d-values, with σ_m the row's `std_error` or the `sigma` default. The
//! search runs in the fit coordinates φ (ln θ on `log` parameters, θ on `linear` ones):
//!
//! 1. Nelder–Mead (argmin, Lagarias et al. 1998 coefficients) on φ scaled to the unit box of the bounds, points
//!    outside the box clamped and penalised;
//! 2. a Levenberg–Marquardt polish from the Nelder–Mead optimum with central-difference Jacobians, every PBM run of
//!    a Jacobian in parallel (rayon);
//! 3. the covariance at the optimum, Cov_φ = s² (JᵀJ)⁻¹ with s² = Σr²/(n − p) (the reduced χ², as SciPy's
//!    `curve_fit` with `absolute_sigma = False`): standard errors, correlations, and the delta-method spread of
//!    every predicted quantity, Var y = g Cov_φ gᵀ with g = ∂y/∂φ from the same runs.
//!
//! Every PBM run is cached by its operating point and the bit pattern of θ, so the optimiser never pays twice.
use super::error::CalibrationError;
use super::measurements::{Measurement, Quantity};
use super::params::{FreeParameter, OperatingPoint, access};
use super::predict::Observed;
use crate::pbm::PbmConfig;
use crate::tables::KernelTable;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::sync::{Arc, Mutex};

/// Default standard errors where a measurement row gives none.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Sigma {
    /// Sieve mass fraction (absolute, default 0.01).
    pub mass_fraction: f64,
    /// Cumulative fraction q3 (absolute, default 0.01).
    pub q3: f64,
    /// d10/d50/d90, relative (default 0.05).
    pub d_relative: f64,
    /// Mean porosity (absolute, default 0.01).
    pub porosity: f64,
    /// Moisture in % w/w (absolute, default 0.2).
    pub moisture_percent_ww: f64,
}

impl Default for Sigma {
    fn default() -> Self {
        Self {
            mass_fraction: 0.01,
            q3: 0.01,
            d_relative: 0.05,
            porosity: 0.01,
            moisture_percent_ww: 0.2,
        }
    }
}

/// Optimiser settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FitSettings {
    /// Nelder–Mead iterations (default 120; 0 skips straight to the polish).
    pub max_iterations: u64,
    /// Nelder–Mead stops when the standard deviation of the simplex's χ² values falls below this (default 1e-3).
    pub simplex_tolerance: f64,
    /// Levenberg–Marquardt Jacobians after Nelder–Mead (default 4).
    pub polish_steps: u32,
    /// Central-difference step in φ (default 0.01: 1 % on log parameters; linear ones use this × (upper − lower)).
    pub jacobian_step: f64,
}

impl Default for FitSettings {
    fn default() -> Self {
        Self {
            max_iterations: 120,
            simplex_tolerance: 1e-3,
            polish_steps: 4,
            jacobian_step: 0.01,
        }
    }
}

/// A measurement bound to its operating point and compartment.
#[derive(Debug, Clone)]
pub struct Bound {
    pub m: Measurement,
    pub op: usize,
    /// 1-based compartment.
    pub compartment: u32,
    /// Standard error in the residual's unit (absolute, or relative for d-values).
    pub sigma: f64,
}

/// Everything one fit needs. PBM runs are cached by (operating point, θ bits).
pub struct Model {
    pub base: PbmConfig,
    tables: Vec<KernelTable>,
    of_comp: Vec<usize>,
    pub ops: Vec<OperatingPoint>,
    pub params: Vec<FreeParameter>,
    pub data: Vec<Bound>,
    cache: Mutex<RunCache>,
    /// PBM runs actually solved (cache misses).
    pub runs: Mutex<u64>,
}

/// Solved runs by (operating point, bit patterns of θ).
type RunCache = HashMap<(usize, Vec<u64>), Arc<Run>>;

/// One PBM run's observables per compartment (index c − 1), or why it failed.
pub type Run = Result<Vec<Option<Observed>>, String>;

/// The compartment a measurement `position` names: `outlet` is the last one.
pub fn compartment_of(cfg: &PbmConfig, position: &str) -> Option<u32> {
    let n = cfg.compartments.len() as u32;
    if position == "outlet" {
        return Some(n);
    }
    cfg.compartments
        .iter()
        .position(|c| c.name == position)
        .map(|k| k as u32 + 1)
}

fn sigma_of(m: &Measurement, s: &Sigma) -> f64 {
    let own = m.std_error;
    match m.quantity {
        Quantity::D10 | Quantity::D50 | Quantity::D90 => {
            if own.is_finite() {
                own / m.value
            } else {
                s.d_relative
            }
        }
        _ if own.is_finite() => own,
        Quantity::MassFraction => s.mass_fraction,
        Quantity::Q3 => s.q3,
        Quantity::Porosity => s.porosity,
        Quantity::Moisture => s.moisture_percent_ww,
    }
}

impl Model {
    /// Binds measurements to operating points and positions; every measurement's operating point must be listed
    /// and every listed point measured.
    pub fn new(
        base: PbmConfig,
        tables: Vec<KernelTable>,
        of_comp: Vec<usize>,
        ops: Vec<OperatingPoint>,
        params: Vec<FreeParameter>,
        measurements: Vec<Measurement>,
        sigma: &Sigma,
    ) -> Result<Self, CalibrationError> {
        let mut data = Vec::new();
        for m in measurements {
            let Some(op) = ops.iter().position(|o| o.name == m.operating_point) else {
                let names: Vec<&str> = ops.iter().map(|o| o.name.as_str()).collect();
                return Err(CalibrationError::Data(format!(
                    "{} line {}: operating point `{}` is not among `operating_points` ({})",
                    m.source,
                    m.line,
                    m.operating_point,
                    names.join(", ")
                )));
            };
            let Some(compartment) = compartment_of(&base, &m.position) else {
                let names: Vec<&str> = base.compartments.iter().map(|c| c.name.as_str()).collect();
                return Err(CalibrationError::Data(format!(
                    "{} line {}: position `{}` is neither `outlet` nor a compartment ({})",
                    m.source,
                    m.line,
                    m.position,
                    names.join(", ")
                )));
            };
            let sigma = sigma_of(&m, sigma);
            data.push(Bound {
                m,
                op,
                compartment,
                sigma,
            });
        }
        for p in &params {
            access(&mut base.clone(), &p.name, None).map_err(CalibrationError::Data)?;
        }
        Ok(Self {
            base,
            tables,
            of_comp,
            ops,
            params,
            data,
            cache: Mutex::new(HashMap::new()),
            runs: Mutex::new(0),
        })
    }

    /// Every operating point has measurements (a calibration needs them; synthetic data generation does not).
    pub fn check_all_measured(&self) -> Result<(), CalibrationError> {
        for (k, o) in self.ops.iter().enumerate() {
            if !self.data.iter().any(|b| b.op == k) {
                return Err(CalibrationError::Data(format!(
                    "operating point `{}` has no measurements",
                    o.name
                )));
            }
        }
        if !self.data.iter().any(|b| !self.ops[b.op].holdout) {
            return Err(CalibrationError::Data(
                "every operating point is a holdout: nothing left to fit".into(),
            ));
        }
        Ok(())
    }

    /// The configuration of operating point `op` at parameters θ.
    pub fn config(&self, op: usize, theta: &[f64]) -> Result<PbmConfig, String> {
        let mut c = self.ops[op].apply(&self.base)?;
        for (p, &v) in self.params.iter().zip(theta) {
            access(&mut c, &p.name, Some(v))?;
        }
        // Only the final state is observed.
        if let Some(&t) = c.output_times_s.last() {
            c.output_times_s = vec![t];
        }
        Ok(c)
    }

    /// The PBM run of operating point `op` at θ (cached), optionally on other tables (then not cached). `runs`
    /// counts distinct cached runs plus uncached ones, so it does not depend on thread timing.
    pub fn run(&self, op: usize, theta: &[f64], tables: Option<&[KernelTable]>) -> Arc<Run> {
        let key = (op, theta.iter().map(|x| x.to_bits()).collect::<Vec<_>>());
        if tables.is_none()
            && let Some(r) = self.cache.lock().expect("cache lock").get(&key)
        {
            return r.clone();
        }
        let run = Arc::new(self.solve(op, theta, tables.unwrap_or(&self.tables)));
        if tables.is_some() {
            *self.runs.lock().expect("run counter") += 1;
            return run;
        }
        let mut cache = self.cache.lock().expect("cache lock");
        if let Some(r) = cache.get(&key) {
            return r.clone();
        }
        *self.runs.lock().expect("run counter") += 1;
        cache.insert(key, run.clone());
        run
    }

    fn solve(&self, op: usize, theta: &[f64], tables: &[KernelTable]) -> Run {
        let cfg = self.config(op, theta)?;
        let refs = crate::pbm::table_refs(tables, &self.of_comp);
        let out = crate::pbm::run(&cfg, &refs).map_err(|e| e.to_string())?;
        let (rs, rl) = (cfg.material.solid_density_kg_m3, cfg.material.liquid_density_kg_m3);
        Ok((1..=cfg.compartments.len() as u32)
            .map(|c| Observed::from_state(&out.state, c, cfg.grid.ratio, rs, rl))
            .collect())
    }

    /// Operating points whose measurements enter the fit.
    pub fn fit_ops(&self) -> Vec<usize> {
        (0..self.ops.len()).filter(|&k| !self.ops[k].holdout).collect()
    }

    /// The model value of every measurement of the listed operating points (NaN where a run failed or the
    /// compartment is empty), runs in parallel.
    pub fn predictions(&self, ops: &[usize], theta: &[f64]) -> Result<Vec<f64>, CalibrationError> {
        let runs: Vec<Arc<Run>> = ops.par_iter().map(|&o| self.run(o, theta, None)).collect();
        self.values_of(ops, &runs)
    }

    /// Normalised residuals of the fitted measurements at θ on other kernel tables (sequential, uncached).
    pub fn residuals_on(&self, theta: &[f64], tables: &[KernelTable]) -> Result<Vec<f64>, CalibrationError> {
        let ops = self.fit_ops();
        let runs: Vec<Arc<Run>> = ops.iter().map(|&o| self.run(o, theta, Some(tables))).collect();
        let pred = self.values_of(&ops, &runs)?;
        Ok(self
            .data
            .iter()
            .filter(|b| ops.contains(&b.op))
            .zip(pred)
            .map(|(b, y)| residual(b, y))
            .collect())
    }

    fn values_of(&self, ops: &[usize], runs: &[Arc<Run>]) -> Result<Vec<f64>, CalibrationError> {
        let mut out = Vec::new();
        for b in self.data.iter().filter(|b| ops.contains(&b.op)) {
            let k = ops.iter().position(|&o| o == b.op).expect("listed");
            let obs = match runs[k].as_ref() {
                Ok(v) => v[b.compartment as usize - 1].as_ref(),
                Err(e) => return Err(CalibrationError::Pbm(self.ops[b.op].name.clone(), e.clone())),
            };
            out.push(obs.map_or(f64::NAN, |o| o.value_of(&b.m)));
        }
        Ok(out)
    }

    /// Normalised residuals of the fitted measurements at θ.
    pub fn residuals(&self, theta: &[f64]) -> Result<Vec<f64>, CalibrationError> {
        let ops = self.fit_ops();
        let pred = self.predictions(&ops, theta)?;
        Ok(self
            .data
            .iter()
            .filter(|b| ops.contains(&b.op))
            .zip(pred)
            .map(|(b, y)| residual(b, y))
            .collect())
    }

    pub fn theta_of(&self, phi: &[f64]) -> Vec<f64> {
        self.params
            .iter()
            .zip(phi)
            .map(|(p, &x)| {
                let (lo, hi) = p.phi_bounds();
                p.from_phi(x.clamp(lo, hi))
            })
            .collect()
    }

    /// Central-difference steps in φ.
    pub fn steps(&self, h: f64) -> Vec<f64> {
        self.params
            .iter()
            .map(|p| match p.scale {
                super::params::ParamScale::Log => h,
                super::params::ParamScale::Linear => h * (p.upper - p.lower),
            })
            .collect()
    }

    /// ∂y/∂φ of the given per-op quantities by central differences, all 2p · n_ops runs in parallel. `f` maps one
    /// run's observables of an operating point to a vector; returns J[op][output][param].
    pub fn jacobian_of<F>(
        &self,
        ops: &[usize],
        phi: &[f64],
        h: &[f64],
        f: F,
    ) -> Result<Vec<Vec<Vec<f64>>>, CalibrationError>
    where
        F: Fn(usize, &[Option<Observed>]) -> Vec<f64> + Sync,
    {
        let p = phi.len();
        let jobs: Vec<(usize, usize, f64)> = ops
            .iter()
            .flat_map(|&o| (0..p).flat_map(move |k| [(o, k, 1.0), (o, k, -1.0)]))
            .collect();
        let vals: Vec<Result<Vec<f64>, CalibrationError>> = jobs
            .par_iter()
            .map(|&(o, k, s)| {
                let mut x = phi.to_vec();
                x[k] += s * h[k];
                let run = self.run(o, &self.theta_of(&x), None);
                match run.as_ref() {
                    Ok(obs) => Ok(f(o, obs)),
                    Err(e) => Err(CalibrationError::Pbm(self.ops[o].name.clone(), e.clone())),
                }
            })
            .collect();
        let mut out = Vec::new();
        for (i, &o) in ops.iter().enumerate() {
            let _ = o;
            let base = 2 * p * i;
            let n_out = vals[base].as_ref().map_err(Clone::clone)?.len();
            let mut jo = vec![vec![0.0; p]; n_out];
            for k in 0..p {
                let plus = vals[base + 2 * k].as_ref().map_err(Clone::clone)?;
                let minus = vals[base + 2 * k + 1].as_ref().map_err(Clone::clone)?;
                // A step clamped at a bound still differences over the actual φ interval.
                let (lo, hi) = self.params[k].phi_bounds();
                let span = (phi[k] + h[k]).min(hi) - (phi[k] - h[k]).max(lo);
                for (r, row) in jo.iter_mut().enumerate() {
                    row[k] = (plus[r] - minus[r]) / span;
                }
            }
            out.push(jo);
        }
        Ok(out)
    }

    /// Jacobian of the fitted residuals at φ (rows: residuals, columns: parameters).
    pub fn residual_jacobian(&self, phi: &[f64], h: &[f64]) -> Result<Vec<Vec<f64>>, CalibrationError> {
        let ops = self.fit_ops();
        let per_op = self.jacobian_of(&ops, phi, h, |o, obs| {
            self.data
                .iter()
                .filter(|b| b.op == o)
                .map(|b| {
                    residual(
                        b,
                        obs[b.compartment as usize - 1]
                            .as_ref()
                            .map_or(f64::NAN, |x| x.value_of(&b.m)),
                    )
                })
                .collect()
        })?;
        // Residual order: data order filtered to fit ops; rebuild it from the per-op blocks.
        let mut next = vec![0usize; self.ops.len()];
        let mut rows = Vec::new();
        for b in self.data.iter().filter(|b| ops.contains(&b.op)) {
            let i = ops.iter().position(|&o| o == b.op).expect("listed");
            rows.push(per_op[i][next[b.op]].clone());
            next[b.op] += 1;
        }
        Ok(rows)
    }
}

/// The normalised residual of one measurement given the model value (NaN when the model has none).
pub fn raw_residual(b: &Bound, y: f64) -> f64 {
    let d = match b.m.quantity {
        Quantity::D10 | Quantity::D50 | Quantity::D90 => (y / b.m.value).ln(),
        _ => y - b.m.value,
    };
    d / b.sigma
}

/// The residual the optimiser minimises: a failed or empty prediction counts as a large misfit (1e3), so the
/// search moves away from it. Jacobians use [`raw_residual`], so such a point gives a NaN derivative (and NaN
/// standard errors) rather than a huge finite one.
pub fn residual(b: &Bound, y: f64) -> f64 {
    let r = raw_residual(b, y);
    if r.is_finite() { r } else { 1e3 }
}

pub fn ssr(r: &[f64]) -> f64 {
    r.iter().map(|x| x * x).sum()
}
