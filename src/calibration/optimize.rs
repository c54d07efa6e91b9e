//! The search (argmin Nelder–Mead, then a Levenberg–Marquardt polish) and the covariance at the optimum
//! (`fit.rs` states the method).
use super::error::CalibrationError;
use super::fit::{FitSettings, Model, ssr};
use argmin::core::{CostFunction, Executor, State};
use argmin::solver::neldermead::NelderMead;

/// The outcome of a fit.
#[derive(Debug, Clone)]
pub struct FitResult {
    pub initial: Vec<f64>,
    pub theta: Vec<f64>,
    /// Fit coordinates at the optimum.
    pub phi: Vec<f64>,
    /// Standard errors in φ (NaN when not identifiable).
    pub se_phi: Vec<f64>,
    pub correlation: Vec<Vec<f64>>,
    /// Covariance in φ.
    pub cov_phi: Vec<Vec<f64>>,
    pub chi2_initial: f64,
    pub chi2: f64,
    pub n_residuals: usize,
    /// s² = χ²/(n − p) (NaN when n ≤ p).
    pub reduced_chi2: f64,
    pub nelder_mead_iterations: u64,
    pub polish_steps: u32,
    /// Parameters at (within 1e-6 of) a bound.
    pub at_bound: Vec<bool>,
    /// Residual Jacobian at the optimum (rows: residuals) and (JᵀJ)⁻¹ (unscaled; NaN when singular).
    pub jacobian: Vec<Vec<f64>>,
    /// Residuals at the optimum.
    pub residuals: Vec<f64>,
    pub jtj_inv: Vec<Vec<f64>>,
}

/// Nelder–Mead cost on the unit box u ∈ [0, 1]^p of the φ bounds: χ² at the clamped point plus a penalty on
/// the distance outside.
struct UnitBoxCost<'a> {
    model: &'a Model,
}

impl UnitBoxCost<'_> {
    fn phi(&self, u: &[f64]) -> Vec<f64> {
        self.model
            .params
            .iter()
            .zip(u)
            .map(|(p, &x)| {
                let (lo, hi) = p.phi_bounds();
                lo + x.clamp(0.0, 1.0) * (hi - lo)
            })
            .collect()
    }
}

impl CostFunction for UnitBoxCost<'_> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, u: &Vec<f64>) -> Result<f64, argmin::core::Error> {
        let outside: f64 = u.iter().map(|x| (x - x.clamp(0.0, 1.0)).powi(2)).sum();
        let theta = self.model.theta_of(&self.phi(u));
        let chi2 = match self.model.residuals(&theta) {
            Ok(r) => ssr(&r),
            // A PBM that fails at a trial point is a bad point, not the end of the fit.
            Err(_) => 1e12,
        };
        Ok(chi2 + 1e6 * outside)
    }
}

/// Solves the normal equations (JᵀJ + λ diag JᵀJ) δ = −Jᵀr with faer (partial-pivoting LU).
fn lm_step(j: &[Vec<f64>], r: &[f64], lambda: f64) -> Vec<f64> {
    let p = j.first().map_or(0, Vec::len);
    let jtj = normal_matrix(j);
    let a = faer::Mat::from_fn(p, p, |a, b| {
        jtj[a][b] + if a == b { lambda * jtj[a][a].max(1e-12) } else { 0.0 }
    });
    let g = faer::Mat::from_fn(p, 1, |a, _| -j.iter().zip(r).map(|(row, ri)| row[a] * ri).sum::<f64>());
    let x = faer::linalg::solvers::Solve::solve(&a.partial_piv_lu(), &g);
    (0..p).map(|k| x[(k, 0)]).collect()
}

fn normal_matrix(j: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let p = j.first().map_or(0, Vec::len);
    (0..p)
        .map(|a| (0..p).map(|b| j.iter().map(|row| row[a] * row[b]).sum()).collect())
        .collect()
}

/// (JᵀJ)⁻¹ by faer's full-pivoting LU; `None` when singular or not positive on the diagonal.
fn inverse(m: &[Vec<f64>]) -> Option<Vec<Vec<f64>>> {
    let p = m.len();
    let a = faer::Mat::from_fn(p, p, |x, y| m[x][y]);
    let inv = faer::linalg::solvers::Solve::solve(&a.full_piv_lu(), &faer::Mat::<f64>::identity(p, p));
    let out: Vec<Vec<f64>> = (0..p).map(|x| (0..p).map(|y| inv[(x, y)]).collect()).collect();
    let ok = out.iter().flatten().all(|v| v.is_finite()) && (0..p).all(|k| out[k][k] > 0.0);
    ok.then_some(out)
}

/// Fits the model's parameters from their initial values.
pub fn fit(model: &Model, initial: &[f64], s: &FitSettings) -> Result<FitResult, CalibrationError> {
    let p = model.params.len();
    let to_u = |phi: &[f64]| -> Vec<f64> {
        model
            .params
            .iter()
            .zip(phi)
            .map(|(q, &x)| {
                let (lo, hi) = q.phi_bounds();
                (x - lo) / (hi - lo)
            })
            .collect()
    };
    let phi0: Vec<f64> = model.params.iter().zip(initial).map(|(q, &t)| q.to_phi(t)).collect();
    let chi2_initial = ssr(&model.residuals(initial)?);
    let mut phi = phi0.clone();
    let mut iterations = 0;
    if s.max_iterations > 0 {
        let u0 = to_u(&phi0);
        let mut simplex = vec![u0.clone()];
        for k in 0..p {
            let mut v = u0.clone();
            v[k] += if v[k] + 0.15 <= 1.0 { 0.15 } else { -0.15 };
            simplex.push(v);
        }
        let solver = NelderMead::new(simplex)
            .with_sd_tolerance(s.simplex_tolerance)
            .map_err(|e| CalibrationError::Optimiser(e.to_string()))?;
        let cost = UnitBoxCost { model };
        let res = Executor::new(UnitBoxCost { model }, solver)
            .configure(|st| st.max_iters(s.max_iterations))
            .run()
            .map_err(|e| CalibrationError::Optimiser(e.to_string()))?;
        iterations = res.state().get_iter();
        if let Some(u) = res.state().get_best_param() {
            phi = cost.phi(u);
        }
    }
    // Levenberg–Marquardt polish.
    let h = model.steps(s.jacobian_step);
    let mut r = model.residuals(&model.theta_of(&phi))?;
    let mut lambda = 1e-3;
    let mut polish = 0;
    for _ in 0..s.polish_steps {
        let j = model.residual_jacobian(&phi, &h)?;
        polish += 1;
        let mut improved = false;
        for _ in 0..6 {
            let d = lm_step(&j, &r, lambda);
            // A NaN derivative (a perturbed run without a prediction) ends the polish at the current point.
            if d.iter().any(|x| !x.is_finite()) {
                break;
            }
            let trial: Vec<f64> = model
                .params
                .iter()
                .zip(phi.iter().zip(&d))
                .map(|(q, (x, dx))| {
                    let (lo, hi) = q.phi_bounds();
                    (x + dx).clamp(lo, hi)
                })
                .collect();
            let rt = match model.residuals(&model.theta_of(&trial)) {
                Ok(v) => v,
                Err(_) => {
                    lambda *= 10.0;
                    continue;
                }
            };
            if ssr(&rt) < ssr(&r) {
                let gain = ssr(&r) - ssr(&rt);
                phi = trial;
                r = rt;
                lambda = (lambda / 10.0).max(1e-7);
                improved = gain > 1e-6 * (1.0 + ssr(&r));
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    // Covariance at the optimum.
    let j = model.residual_jacobian(&phi, &h)?;
    let n = r.len();
    let chi2 = ssr(&r);
    let reduced_chi2 = if n > p { chi2 / (n - p) as f64 } else { f64::NAN };
    let at_bound: Vec<bool> = model
        .params
        .iter()
        .zip(&phi)
        .map(|(q, &x)| {
            let (lo, hi) = q.phi_bounds();
            (x - lo).abs() < 1e-6 * (hi - lo) || (hi - x).abs() < 1e-6 * (hi - lo)
        })
        .collect();
    let inv = inverse(&normal_matrix(&j));
    let jtj_inv = inv.clone().unwrap_or_else(|| vec![vec![f64::NAN; p]; p]);
    let (cov_phi, se_phi, correlation) = match inv {
        Some(inv) if reduced_chi2.is_finite() => {
            let cov: Vec<Vec<f64>> = inv
                .iter()
                .map(|row| row.iter().map(|v| v * reduced_chi2).collect())
                .collect();
            let se: Vec<f64> = (0..p).map(|k| cov[k][k].sqrt()).collect();
            let corr = (0..p)
                .map(|a| (0..p).map(|b| cov[a][b] / (se[a] * se[b])).collect())
                .collect();
            (cov, se, corr)
        }
        _ => (
            vec![vec![f64::NAN; p]; p],
            vec![f64::NAN; p],
            vec![vec![f64::NAN; p]; p],
        ),
    };
    Ok(FitResult {
        initial: initial.to_vec(),
        theta: model.theta_of(&phi),
        phi,
        se_phi,
        correlation,
        cov_phi,
        chi2_initial,
        chi2,
        n_residuals: n,
        reduced_chi2,
        nelder_mead_iterations: iterations,
        polish_steps: polish,
        at_bound,
        jacobian: j,
        residuals: r,
        jtj_inv,
    })
}

/// The refit other tables would give, to first order: φ̂ + δ with δ = −(JᵀJ)⁻¹ Jᵀ (r′ − r̂), r′ the residuals
/// at φ̂ on the other tables and r̂ those of the fit (so an optimum that is not stationary, e.g. at a bound, does
/// not shift every refit alike), clamped into the bounds. NaN when JᵀJ is singular.
pub fn refit_step(model: &Model, res: &FitResult, r: &[f64]) -> Vec<f64> {
    let p = res.phi.len();
    let g: Vec<f64> = (0..p)
        .map(|a| {
            res.jacobian
                .iter()
                .zip(r.iter().zip(&res.residuals))
                .map(|(row, (ri, r0))| row[a] * (ri - r0))
                .sum()
        })
        .collect();
    (0..p)
        .map(|a| {
            let d: f64 = -(0..p).map(|b| res.jtj_inv[a][b] * g[b]).sum::<f64>();
            let (lo, hi) = model.params[a].phi_bounds();
            if d.is_finite() {
                (res.phi[a] + d).clamp(lo, hi)
            } else {
                f64::NAN
            }
        })
        .collect()
}
