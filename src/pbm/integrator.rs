//! Variable-step BDF of order 1–2 with Newton iterations on the analytic sparse Jacobian (faer LU, symbolic
//! analysis once; block forward substitution over compartments and quantities, [`super::block_lu`]), local error
//! control and step rejection.
//!
//! BDF2 with step ratio ω = h_n/h_{n−1} (Hairer & Wanner II, §III.5):
//! y_{n+1} − (1+ω)²/(1+2ω) y_n + ω²/(1+2ω) y_{n−1} = h (1+ω)/(1+2ω) f(y_{n+1}); BDF1 (implicit Euler) on the first two
//! steps and after every restart. Local error: BDF2 le ≈ y[t_{n−2}, …, t_{n+1}]·h²(h + h_{n−1})²/(2h + h_{n−1})
//! (third divided difference; 2/9 h³ y‴ at constant steps), BDF1 le ≈ (h/2)(f_{n+1} − f_n). Newton matrix
//! I − γh J is refactorised when γh changes by more than 30 % or J is re-evaluated (age 20 steps, slow or failed
//! convergence). A Newton failure or a singular matrix rejects the step (fresh Jacobian first, then h/4);
//! an error-test failure shrinks h by 0.9·err^{−1/(q+1)} ≥ 0.2; a significant negative value halves h.
//! Because every operator conserves the extended state exactly and a linear multistep method preserves linear
//! invariants, the balances of [`super::invariants`] hold to round-off.
use super::block_lu::NewtonLinear;
use super::config::{Method, SolverConfig};
use super::error::PbmError;
use super::invariants::{Tolerance, scales};
use super::layout::JacStore;
use super::problem::{Problem, Workspace};
use super::stats::SolverStats;
use std::time::Instant;

/// Newton convergence threshold in the weighted norm (a fraction of the local error tolerance).
const NEWTON_TOL: f64 = 0.2;
const JACOBIAN_MAX_AGE: u32 = 20;

/// States at the output times (t = 0 first) and the solver statistics.
#[derive(Debug, Clone)]
pub struct Solution {
    pub times: Vec<f64>,
    pub states: Vec<Vec<f64>>,
    /// (steps, rejections, Newton iterations, LU factorisations) reached at each output time.
    pub progress: Vec<[u64; 4]>,
    pub stats: SolverStats,
}

/// Integrates `p` to every time in `outs` (strictly increasing, > 0) with the configured method.
pub fn integrate(p: &Problem, outs: &[f64], cfg: &SolverConfig) -> Result<Solution, PbmError> {
    match cfg.method {
        Method::Bdf => bdf(p, outs, cfg),
        Method::ExplicitRk23 => super::explicit::rk23(p, outs, cfg),
    }
}

/// Output times and RHS breakpoints in (0, t_end], sorted, without duplicates.
pub fn stop_times(outs: &[f64], breaks: &[f64]) -> Vec<f64> {
    let t_end = outs.last().copied().unwrap_or(0.0);
    let mut s: Vec<f64> = outs
        .iter()
        .chain(breaks)
        .copied()
        .filter(|t| *t > 0.0 && *t <= t_end)
        .collect();
    s.sort_by(f64::total_cmp);
    s.dedup();
    s
}

/// A starting step from the scaled sizes of y0 and f(y0).
pub fn initial_step(tol: &Tolerance, y0: &[f64], f0: &[f64], first_stop: f64) -> f64 {
    let d0 = tol.norm(y0, y0);
    let d1 = tol.norm(f0, y0);
    let h = if d0 < 1e-5 || d1 < 1e-5 {
        1e-6 * first_stop
    } else {
        0.01 * d0 / d1
    };
    h.clamp(1e-12 * first_stop, 0.1 * first_stop)
}

enum Attempt {
    Converged(u32),
    Failed,
}

fn bdf(p: &Problem, outs: &[f64], cfg: &SolverConfig) -> Result<Solution, PbmError> {
    let clock = Instant::now();
    let n = p.n();
    let t_end = outs.last().copied().unwrap_or(0.0);
    let sc = scales(p, t_end);
    let tol = Tolerance::new(p, cfg.rtol, cfg.atol, &sc);
    let mut lu = NewtonLinear::new(p).map_err(|_| PbmError::SingularMatrix { t: 0.0, h: 0.0 })?;
    let mut jac = JacStore::new(p.layout);
    let mut ws = Workspace::default();
    let mut stats = SolverStats {
        method: "bdf",
        jacobian_nnz: lu.nnz() as u64,
        ..Default::default()
    };
    let breaks = p.breakpoints();
    let stops = stop_times(outs, &breaks);
    let mut times = vec![0.0];
    let mut states = vec![p.y0.clone()];
    let mut progress = vec![[0u64; 4]];
    let hmax = if cfg.max_step_s > 0.0 {
        cfg.max_step_s
    } else {
        f64::INFINITY
    };

    let mut t = 0.0;
    let mut y = p.y0.clone();
    let mut f_n = vec![0.0; n];
    let first = stops.first().copied().unwrap_or(1.0);
    p.rhs(0.5 * 1e-6 * first, &y, &mut f_n, &mut ws);
    stats.rhs_evaluations += 1;
    let mut h = initial_step(&tol, &y, &f_n, first).min(hmax);
    let mut hist: Vec<(f64, Vec<f64>)> = vec![(t, y.clone())];
    let (mut ynew, mut f, mut delta, mut psi, mut le) =
        (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut scratch = vec![0.0; n];
    let (mut jac_valid, mut jac_age, mut lu_gh): (bool, u32, Option<f64>) = (false, 0, None);
    let mut next_out = 0;
    let mut si = 0;
    while si < stops.len() {
        let target = stops[si];
        let hmin = 1e-14 * t.abs().max(1e-10 * t_end).max(f64::MIN_POSITIVE);
        if h < hmin {
            return Err(PbmError::StepTooSmall {
                method: "bdf",
                t,
                h,
                steps: stats.steps,
            });
        }
        if stats.steps >= cfg.max_steps {
            return Err(PbmError::MaxSteps {
                method: "bdf",
                t,
                max_steps: cfg.max_steps,
            });
        }
        let mut hh = h.min(hmax);
        let hits = t + hh * (1.0 + 1e-9) >= target;
        if hits {
            hh = target - t;
        } else if t + 2.0 * hh > target {
            hh = 0.5 * (target - t);
        }
        let tm = t + 0.5 * hh;
        // Coefficients and predictor.
        let order2 = hist.len() >= 2;
        let gamma = if order2 {
            let hp = t - hist[hist.len() - 2].0;
            let w = hh / hp;
            let (a, b) = ((1.0 + w) * (1.0 + w) / (1.0 + 2.0 * w), w * w / (1.0 + 2.0 * w));
            let yp = &hist[hist.len() - 2].1;
            for i in 0..n {
                psi[i] = a * y[i] - b * yp[i];
                ynew[i] = y[i] + w * (y[i] - yp[i]);
            }
            (1.0 + w) / (1.0 + 2.0 * w)
        } else {
            psi.copy_from_slice(&y);
            ynew.copy_from_slice(&y);
            1.0
        };
        let gh = gamma * hh;
        // Newton setup and iterations.
        let attempt = (|| {
            if !jac_valid {
                p.jacobian(tm, &y, &mut scratch, &mut jac, &mut ws);
                stats.jacobian_evaluations += 1;
                stats.rhs_evaluations += 1;
                jac_valid = true;
                jac_age = 0;
                lu_gh = None;
            }
            if lu_gh.is_none_or(|g| (gh / g - 1.0).abs() > 0.3) {
                stats.lu_factorisations += 1;
                if lu.factor(&jac, gh).is_err() {
                    lu_gh = None;
                    return Attempt::Failed;
                }
                lu_gh = Some(gh);
            }
            let mut prev = f64::INFINITY;
            for it in 0..cfg.max_newton_iterations {
                p.rhs(tm, &ynew, &mut f, &mut ws);
                stats.rhs_evaluations += 1;
                for i in 0..n {
                    delta[i] = -(ynew[i] - psi[i] - gh * f[i]);
                }
                if lu.solve_in_place(&jac, &mut delta).is_err() {
                    return Attempt::Failed;
                }
                for i in 0..n {
                    ynew[i] += delta[i];
                }
                stats.newton_iterations += 1;
                let nrm = tol.norm(&delta, &ynew);
                if !nrm.is_finite() {
                    return Attempt::Failed;
                }
                if nrm <= 1e-2 * NEWTON_TOL {
                    return Attempt::Converged(it + 1);
                }
                if it > 0 {
                    let rate = nrm / prev;
                    if rate > 2.0 {
                        return Attempt::Failed;
                    }
                    if rate < 1.0 && rate / (1.0 - rate) * nrm <= NEWTON_TOL {
                        return Attempt::Converged(it + 1);
                    }
                }
                prev = nrm;
            }
            Attempt::Failed
        })();
        let iterations = match attempt {
            Attempt::Converged(k) => k,
            Attempt::Failed => {
                stats.newton_failures += 1;
                stats.rejections += 1;
                if jac_valid && jac_age > 0 {
                    // Retry the same step with a fresh Jacobian before shrinking.
                    jac_valid = false;
                    h = hh;
                } else {
                    h = 0.25 * hh;
                }
                continue;
            }
        };
        // Local error estimate.
        let q = if hist.len() >= 3 { 2.0 } else { 1.0 };
        if hist.len() >= 3 {
            let m = hist.len();
            let (t0, y0) = (&hist[m - 3].0, &hist[m - 3].1);
            let (t1, y1) = (&hist[m - 2].0, &hist[m - 2].1);
            let t3 = t + hh;
            let hp = t - t1;
            let c = hh * hh * (hh + hp) * (hh + hp) / (2.0 * hh + hp);
            for i in 0..n {
                let d01 = (y1[i] - y0[i]) / (t1 - t0);
                let d12 = (y[i] - y1[i]) / (t - t1);
                let d23 = (ynew[i] - y[i]) / (t3 - t);
                let e012 = (d12 - d01) / (t - t0);
                let e123 = (d23 - d12) / (t3 - t1);
                le[i] = c * (e123 - e012) / (t3 - t0);
            }
        } else {
            p.rhs(tm, &ynew, &mut f, &mut ws);
            stats.rhs_evaluations += 1;
            for i in 0..n {
                le[i] = 0.5 * hh * (f[i] - f_n[i]);
            }
        }
        let err = tol.norm(&le, &ynew);
        if !(err <= 1.0) {
            stats.error_test_failures += 1;
            stats.rejections += 1;
            h = hh
                * if err.is_finite() {
                    (0.9 * err.powf(-1.0 / (q + 1.0))).max(0.2)
                } else {
                    0.2
                };
            continue;
        }
        if !tol.clip(&mut ynew, &mut stats) {
            stats.positivity_rejections += 1;
            stats.rejections += 1;
            h = 0.5 * hh;
            continue;
        }
        // Accept.
        if hist.len() < 3 {
            f_n.copy_from_slice(&f);
        }
        t = if hits { target } else { t + hh };
        y.copy_from_slice(&ynew);
        stats.steps += 1;
        jac_age += 1;
        if jac_age >= JACOBIAN_MAX_AGE || iterations >= 4 {
            jac_valid = false;
        }
        hist.push((t, y.clone()));
        if hist.len() > 3 {
            hist.remove(0);
        }
        let fac = if err > 0.0 {
            (0.9 * err.powf(-1.0 / (q + 1.0))).clamp(0.2, 5.0)
        } else {
            5.0
        };
        let proposal = hh * fac;
        h = if hits {
            proposal.max(h.min(proposal * 5.0))
        } else {
            proposal
        };
        if hits {
            si += 1;
            while next_out < outs.len() && outs[next_out] <= t {
                times.push(t);
                states.push(y.clone());
                progress.push([
                    stats.steps,
                    stats.rejections,
                    stats.newton_iterations,
                    stats.lu_factorisations,
                ]);
                next_out += 1;
            }
            if breaks.contains(&t) {
                hist = vec![(t, y.clone())];
                p.rhs(t + 0.5 * h.min(hmax), &y, &mut f_n, &mut ws);
                stats.rhs_evaluations += 1;
                jac_valid = false;
            }
        }
    }
    stats.wall_time_s = clock.elapsed().as_secs_f64();
    Ok(Solution {
        times,
        states,
        progress,
        stats,
    })
}
