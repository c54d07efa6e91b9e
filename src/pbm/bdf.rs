//! Variable-order (1–5), variable-step BDF in the quasi-constant-step backward-difference form of Shampine &
//! Reichelt (1997, SIAM J. Sci. Comput. 18, 1–22; the method of MATLAB's ode15s and SciPy's `BDF`), with the
//! Newton-matrix and Jacobian reuse policy of CVODE (Hindmarsh et al. 2005, ACM TOMS 31, 363–396, §2.1 and the
//! CVODE user guide, "linear solver setup").
//!
//! State: the modified divided differences D₀ = y_n, D_j = ∇ʲ y_n (j ≤ q + 2) at the current step h. A step of
//! order q predicts y⁽⁰⁾ = Σ_{j≤q} D_j and solves the corrector
//! `d − (h/α_q) f(y⁽⁰⁾ + d) + ψ = 0`, ψ = (1/α_q) Σ_{j=1..q} γ_j D_j, γ_j = Σ_{i≤j} 1/i, α_q = γ_q,
//! by a simplified Newton iteration on M = I − c J (c = h/α_q). The local error is C_q·d with C_q = 1/(q+1)
//! (weighted RMS norm ≤ 1 to accept, and, under `solver.moment_control`, the same estimate of each compartment's
//! number, solid, liquid and gas moment, [`Tolerance::with_moments`]); after q+1 equal steps the order moves to the neighbour whose estimated
//! step factor (error norms of orders q−1, q, q+1 from D_q, d, ∇d) is largest, and h changes by that factor
//! (≤ 10). A step-size change rescales D by the matrices R(ρ)·U of Shampine & Reichelt (§3.1).
//!
//! Reuse (CVODE): J is kept until Newton fails with a stale J, or after [`JAC_MAX_AGE`] steps; M = I − c J is
//! refactorised only when J changes, when |c/c_LU − 1| > [`GAMMA_RATIO_MAX`], after [`LU_MAX_AGE`] steps, or
//! after a Newton failure; with a stale c the Newton correction is scaled by 2/(1 + c/c_LU) (CVODE's `crate`
//! correction for BDF). Setups are counted by cause in [`SolverStats`].
//!
//! Conservation: every operator is exactly conservative on the extended state (accumulators included), so any
//! invariant w with wᵀf ≡ 0 also has wᵀJ = 0; the predictor, ψ and each Newton correction then keep wᵀy fixed
//! to round-off for any (stale) J. Negative values are neither clipped (that would create mass) nor rejected
//! (a value that went negative inside an accepted step — the RMS error norm lets one component reach ~√n times
//! its tolerance — cannot be removed by any later step size, so a positivity rule stalls the step size): the
//! mechanisms see max(y, 0) ([`super::problem`]), so a slightly negative cell is an empty one, and the largest
//! negative value relative to its absolute tolerance is reported (`negative_excess`).
use super::block_lu::NewtonLinear;
use super::config::SolverConfig;
use super::error::PbmError;
use super::invariants::{Tolerance, moment_factor, scales};
use super::layout::JacStore;
use super::problem::{Problem, Workspace};
use super::stats::{SetupCause, SolverStats};
use super::steps::{Record, Solution, initial_step, max_step, stop_times};
use std::time::Instant;

pub const MAX_ORDER: usize = 5;
const MIN_FACTOR: f64 = 0.2;
const MAX_FACTOR: f64 = 10.0;
/// A change of h by less than this factor (upwards) is not made: it would cost a refactorisation for nothing.
const KEEP_FACTOR: f64 = 1.2;
/// Refactorise M when c moved by more than this fraction since the factorisation (CVODE's DGMAX).
const GAMMA_RATIO_MAX: f64 = 0.3;
/// Refactorise M at least every this many steps (CVODE's MSBP).
const LU_MAX_AGE: u64 = 20;
/// Re-evaluate J at least every this many steps (CVODE's MSBJ).
const JAC_MAX_AGE: u64 = 50;
/// The corrector has converged when its estimated remaining error, ‖Δ‖·min(1, rate) in the weighted RMS norm
/// of the error test, is below this (CVODE's nlscoef = 0.1, Hindmarsh et al. 2005 §2.1, applied to y itself,
/// not divided by the error constant). SciPy's `BDF` asks for min(0.03, √rtol) — 1e-4 at rtol 1e-8 — which
/// sits below the round-off of the solve in cells whose content is far below their absolute tolerance, so
/// Newton "diverged" on noise there (20 037 failures on Ziff–McGrady case 2).
const NEWTON_TOL: f64 = 0.1;
/// The iteration has diverged when a correction exceeds this multiple of the previous one (CVODE's RDIV).
const NEWTON_DIVERGENCE: f64 = 2.0;

/// γ_j = Σ_{i=1..j} 1/i.
fn gamma(j: usize) -> f64 {
    (1..=j).map(|i| 1.0 / i as f64).sum()
}

/// Local error constant of order q.
fn error_const(q: usize) -> f64 {
    1.0 / (q as f64 + 1.0)
}

/// Rescales the differences D₀…D_q of a step h to the step ρh (Shampine & Reichelt 1997, §3.1: D ← (R·U)ᵀ D).
fn change_d(d: &mut [f64], n: usize, order: usize, factor: f64) {
    let r = r_matrix(order, factor);
    let u = r_matrix(order, 1.0);
    let m = order + 1;
    let mut ru = vec![0.0; m * m];
    for i in 0..m {
        for j in 0..m {
            ru[i * m + j] = (0..m).map(|k| r[i * m + k] * u[k * m + j]).sum();
        }
    }
    let mut col = vec![0.0; m];
    for x in 0..n {
        for (j, cj) in col.iter_mut().enumerate() {
            *cj = (0..m).map(|i| ru[i * m + j] * d[i * n + x]).sum();
        }
        for (j, cj) in col.iter().enumerate() {
            d[j * n + x] = *cj;
        }
    }
}

/// R(ρ)_{ij} = Π_{k=1..i} (k − 1 − ρ j)/k (row 0 all ones), (q+1) × (q+1), row-major.
fn r_matrix(order: usize, factor: f64) -> Vec<f64> {
    let m = order + 1;
    let mut r = vec![0.0; m * m];
    for j in 0..m {
        r[j] = 1.0;
    }
    for i in 1..m {
        for j in 0..m {
            let mij = if j == 0 {
                0.0
            } else {
                (i as f64 - 1.0 - factor * j as f64) / i as f64
            };
            r[i * m + j] = r[(i - 1) * m + j] * mij;
        }
    }
    r
}

/// The Newton matrix and the Jacobian it was built from, with their ages.
struct Linear {
    jac: JacStore,
    lu: NewtonLinear,
    /// c of the current factorisation (None: none valid).
    c_lu: Option<f64>,
    /// The Jacobian was evaluated at the current step's start (a failure cannot be blamed on its age).
    jac_current: bool,
    /// A new Jacobian is due before the next iteration, and why.
    jac_due: Option<SetupCause>,
    jac_age: u64,
    lu_age: u64,
    /// Newton contraction estimate carried between steps (CVODE's crate), reset to 1 by a new factorisation.
    rate: f64,
}

enum Newton {
    Converged(u32),
    Failed,
}

/// Integrates `p` to every time in `outs` with the variable-order BDF.
pub fn integrate(p: &Problem, outs: &[f64], cfg: &SolverConfig) -> Result<Solution, PbmError> {
    let clock = Instant::now();
    let n = p.n();
    let t_end = outs.last().copied().unwrap_or(0.0);
    let sc = scales(p, t_end);
    let tol = Tolerance::new(p, cfg.rtol, cfg.atol, &sc);
    let nm = tol.atol.len();
    let max_order = (cfg.max_order as usize).clamp(1, MAX_ORDER);
    let newton_tol = (10.0 * f64::EPSILON / cfg.rtol).max(NEWTON_TOL);
    let lu = NewtonLinear::new(p).map_err(|_| PbmError::SingularMatrix { t: 0.0, h: 0.0 })?;
    let mut lin = Linear {
        jac: JacStore::new(p.layout),
        lu,
        c_lu: None,
        jac_current: false,
        jac_due: Some(SetupCause::Start),
        jac_age: 0,
        lu_age: 0,
        rate: 1.0,
    };
    let mut ws = Workspace::default();
    let mut stats = SolverStats {
        method: "bdf",
        jacobian_nnz: lin.lu.nnz() as u64,
        ..Default::default()
    };
    let breaks = p.breakpoints();
    let stops = stop_times(outs, &breaks);
    let hmax = max_step(cfg);
    let mut record = Record::new(&p.y0);

    let rows = MAX_ORDER + 3;
    let mut dd = vec![0.0; rows * n];
    let (mut f, mut y, mut d, mut psi, mut delta, mut err) = (
        vec![0.0; n],
        vec![0.0; n],
        vec![0.0; n],
        vec![0.0; n],
        vec![0.0; n],
        vec![0.0; nm],
    );
    let mut scale = vec![0.0; nm];
    let mut scratch = vec![0.0; n];
    let mut t = 0.0f64;
    let first = stops.first().copied().unwrap_or(1.0);
    dd[..n].copy_from_slice(&p.y0);
    p.rhs(0.5e-6 * first, &p.y0, &mut f, &mut ws);
    stats.rhs_evaluations += 1;
    let mut h = initial_step(&tol, &p.y0, &f, first).min(hmax);
    for x in 0..n {
        dd[n + x] = h * f[x];
    }
    let mut order = 1usize;
    let mut n_equal = 0usize;
    let mut si = 0;
    // Step to restore after landing on a stop time.
    let mut h_before_landing: Option<f64> = None;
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
        // Land exactly on the next stop (output time or breakpoint); stretch by up to 10 % to avoid a sliver.
        let mut hits = false;
        if t + 1.1 * h >= target || h > hmax {
            let want = (target - t).min(hmax);
            hits = want >= target - t;
            if want != h {
                if h_before_landing.is_none() && hits {
                    h_before_landing = Some(h);
                }
                change_d(&mut dd, n, order, want / h);
                h = want;
                n_equal = 0;
            }
        }
        let t_new = if hits { target } else { t + h };
        let tm = t + 0.5 * h;
        // Predictor, ψ and the error weights.
        let alpha = gamma(order);
        let c = h / alpha;
        y.iter_mut().for_each(|v| *v = 0.0);
        psi.iter_mut().for_each(|v| *v = 0.0);
        for j in 0..=order {
            let row = &dd[j * n..(j + 1) * n];
            let g = gamma(j) / alpha;
            for x in 0..n {
                y[x] += row[x];
                if j > 0 {
                    psi[x] += g * row[x];
                }
            }
        }
        for x in 0..nm {
            scale[x] = tol.atol[x] + tol.rtol * y[x].abs();
        }
        let attempt = newton(
            p,
            &mut lin,
            &mut stats,
            &mut ws,
            cfg,
            tm,
            c,
            newton_tol,
            &scale,
            &psi,
            &mut y,
            &mut d,
            &mut f,
            &mut delta,
            &mut scratch,
        );
        match attempt {
            Newton::Converged(iters) => {
                // Error test.
                let ec = error_const(order);
                for x in 0..nm {
                    let w = tol.atol[x] + tol.rtol * y[x].abs();
                    err[x] = ec * d[x] / w;
                }
                let mc = moment_factor(cfg.moment_control, h, t_end);
                let err_norm = tol.with_moments(rms(&err), mc, ec, &d, &y);
                if !(err_norm <= 1.0) {
                    if tracing::enabled!(tracing::Level::TRACE) {
                        trace_worst(p, "error test failed", t, h, order, &err);
                    }
                    stats.error_test_failures += 1;
                    stats.rejections += 1;
                    let safety = 0.9 * (2 * cfg.max_newton_iterations + 1) as f64
                        / (2 * cfg.max_newton_iterations + iters) as f64;
                    let factor = if err_norm.is_finite() {
                        (safety * err_norm.powf(-1.0 / (order as f64 + 1.0))).max(MIN_FACTOR)
                    } else {
                        MIN_FACTOR
                    };
                    change_d(&mut dd, n, order, factor);
                    h *= factor;
                    n_equal = 0;
                    continue;
                }
                // Accept: update the differences.
                t = t_new;
                for x in 0..nm {
                    stats.negative_excess = stats.negative_excess.max(-y[x] / tol.atol[x]);
                }
                stats.steps += 1;
                stats.steps_by_order[order - 1] += 1;
                lin.jac_age += 1;
                lin.lu_age += 1;
                lin.jac_current = false;
                n_equal += 1;
                {
                    let (lo, hi) = dd.split_at_mut((order + 2) * n);
                    let dq1 = &mut lo[(order + 1) * n..];
                    let dq2 = &mut hi[..n];
                    for x in 0..n {
                        dq2[x] = d[x] - dq1[x];
                        dq1[x] = d[x];
                    }
                }
                for i in (0..=order).rev() {
                    let (lo, hi) = dd.split_at_mut((i + 1) * n);
                    let di = &mut lo[i * n..];
                    for x in 0..n {
                        di[x] += hi[x];
                    }
                }
                debug_assert!(
                    dd[..n]
                        .iter()
                        .zip(&y)
                        .all(|(a, b)| (a - b).abs() <= 1e-9 * (1.0 + b.abs()))
                );
                if hits {
                    si += 1;
                    record.reach(outs, t, &dd[..n], &stats);
                    if breaks.contains(&t) {
                        // Restart at order 1 in the new regime.
                        let hr = h_before_landing.take().unwrap_or(h).min(hmax);
                        p.rhs(t + 0.5 * hr, &dd[..n], &mut f, &mut ws);
                        stats.rhs_evaluations += 1;
                        h = hr;
                        for x in 0..n {
                            dd[n + x] = h * f[x];
                        }
                        dd[2 * n..].iter_mut().for_each(|v| *v = 0.0);
                        order = 1;
                        n_equal = 0;
                        lin.jac_current = false;
                        continue;
                    }
                    if let Some(hb) = h_before_landing.take() {
                        let factor = (hb / h).min(MAX_FACTOR);
                        if factor > 1.0 {
                            change_d(&mut dd, n, order, factor);
                            h *= factor;
                            n_equal = 0;
                        }
                    }
                    continue;
                }
                if n_equal < order + 1 {
                    continue;
                }
                // Order and step selection (error norms of orders q−1, q, q+1).
                for x in 0..nm {
                    scale[x] = tol.atol[x] + tol.rtol * dd[x].abs();
                }
                let norm_of = |row: usize, k: usize| -> f64 {
                    let ek = error_const(k);
                    let r = &dd[row * n..row * n + nm];
                    let s: f64 = (0..nm)
                        .map(|x| {
                            let v = ek * r[x] / scale[x];
                            v * v
                        })
                        .sum();
                    tol.with_moments((s / nm as f64).sqrt(), mc, ek, r, &dd[..n])
                };
                let e_m = if order > 1 {
                    norm_of(order, order - 1)
                } else {
                    f64::INFINITY
                };
                let e_p = if order < max_order {
                    norm_of(order + 2, order + 1)
                } else {
                    f64::INFINITY
                };
                let fac = |e: f64, k: usize| {
                    if e > 0.0 {
                        e.powf(-1.0 / k as f64)
                    } else {
                        f64::INFINITY
                    }
                };
                let cands = [fac(e_m, order), fac(err_norm, order + 1), fac(e_p, order + 2)];
                let mut best = 1;
                for (i, v) in cands.iter().enumerate() {
                    if *v > cands[best] {
                        best = i;
                    }
                }
                let safety =
                    0.9 * (2 * cfg.max_newton_iterations + 1) as f64 / (2 * cfg.max_newton_iterations + iters) as f64;
                let mut factor = (safety * cands[best]).min(MAX_FACTOR);
                if h * factor > hmax {
                    factor = hmax / h;
                }
                if best == 1 && (1.0..KEEP_FACTOR).contains(&factor) {
                    continue;
                }
                order = order + best - 1;
                change_d(&mut dd, n, order, factor);
                h *= factor;
                n_equal = 0;
            }
            Newton::Failed => {
                stats.newton_failures += 1;
                stats.rejections += 1;
                if !lin.jac_current {
                    // Retry the same step with a fresh Jacobian (and a new factorisation).
                    lin.c_lu = None;
                    lin.jac_due = Some(SetupCause::NewtonFailure);
                    continue;
                }
                change_d(&mut dd, n, order, 0.25);
                h *= 0.25;
                n_equal = 0;
                lin.c_lu = None;
            }
        }
    }
    stats.wall_time_s = clock.elapsed().as_secs_f64();
    Ok(record.finish(stats))
}

/// Logs (at TRACE level) the four unknowns with the largest weighted value in `w` — where a rejected step's
/// error or Newton correction sits (compartment, size cell, porosity bin, quantity 0/1/2 = number/liquid/gas).
fn trace_worst(p: &Problem, what: &str, t: f64, h: f64, order: usize, w: &[f64]) {
    let mut idx: Vec<usize> = (0..w.len()).collect();
    idx.sort_by(|a, b| w[*b].abs().total_cmp(&w[*a].abs()));
    let k3 = 3 * p.layout.k;
    let np = p.grid.n_porosity();
    let worst: Vec<String> = idx
        .iter()
        .take(4)
        .map(|&x| {
            let (comp, cell, q) = (x / k3, (x % k3) / 3, x % 3);
            format!("c{comp} i{} p{} q{q}: {:.2e}", cell / np, cell % np, w[x])
        })
        .collect();
    tracing::trace!(t, h, order, worst = %worst.join(", "), "{what}");
}

fn rms(v: &[f64]) -> f64 {
    let s: f64 = v.iter().map(|x| x * x).sum();
    (s / v.len().max(1) as f64).sqrt()
}

/// Simplified Newton iteration on d (y = y⁽⁰⁾ + d): solves (I − c_LU J) Δ = c f(y) − ψ − d, with the setup
/// policy of the module doc. `y` holds the predictor on entry and the corrected value on return.
#[allow(clippy::too_many_arguments)]
fn newton(
    p: &Problem,
    lin: &mut Linear,
    stats: &mut SolverStats,
    ws: &mut Workspace,
    cfg: &SolverConfig,
    tm: f64,
    c: f64,
    tol: f64,
    scale: &[f64],
    psi: &[f64],
    y: &mut [f64],
    d: &mut [f64],
    f: &mut [f64],
    delta: &mut [f64],
    scratch: &mut [f64],
) -> Newton {
    let n = y.len();
    let nm = scale.len();
    // Setup.
    let mut cause = None;
    if lin.jac_due.is_none() && lin.jac_age >= JAC_MAX_AGE {
        lin.jac_due = Some(SetupCause::Age);
    }
    if let Some(why) = lin.jac_due.take() {
        let clock = Instant::now();
        p.jacobian(tm, y, scratch, &mut lin.jac, ws);
        stats.time_jacobian_s += clock.elapsed().as_secs_f64();
        stats.jacobian_evaluations += 1;
        stats.rhs_evaluations += 1;
        stats.count_jacobian(why);
        lin.jac_current = true;
        lin.jac_age = 0;
        cause = Some(why);
    }
    if cause.is_none() {
        cause = match lin.c_lu {
            None => Some(SetupCause::NewtonFailure),
            Some(_) if lin.lu_age >= LU_MAX_AGE => Some(SetupCause::Age),
            Some(cl) if (c / cl - 1.0).abs() > GAMMA_RATIO_MAX => Some(SetupCause::StepChange),
            _ => None,
        };
    }
    if let Some(why) = cause {
        stats.lu_factorisations += 1;
        stats.count_lu(why);
        let clock = Instant::now();
        let ok = lin.lu.factor(&lin.jac, c).is_ok();
        stats.time_factor_s += clock.elapsed().as_secs_f64();
        if !ok {
            lin.c_lu = None;
            return Newton::Failed;
        }
        lin.c_lu = Some(c);
        lin.lu_age = 0;
        lin.rate = 1.0;
    }
    let c_lu = lin.c_lu.unwrap_or(c);
    let ratio = c / c_lu;
    let correction = 2.0 / (1.0 + ratio);
    d.iter_mut().for_each(|v| *v = 0.0);
    let mut prev = f64::INFINITY;
    let maxit = cfg.max_newton_iterations;
    for it in 0..maxit {
        let clock = Instant::now();
        p.rhs(tm, y, f, ws);
        stats.time_rhs_s += clock.elapsed().as_secs_f64();
        stats.rhs_evaluations += 1;
        if !f.iter().all(|v| v.is_finite()) {
            return Newton::Failed;
        }
        for x in 0..n {
            delta[x] = c * f[x] - psi[x] - d[x];
        }
        let clock = Instant::now();
        let ok = lin.lu.solve_in_place(&lin.jac, delta).is_ok();
        stats.time_solve_s += clock.elapsed().as_secs_f64();
        if !ok {
            return Newton::Failed;
        }
        if ratio != 1.0 {
            delta.iter_mut().for_each(|v| *v *= correction);
        }
        stats.newton_iterations += 1;
        let s: f64 = (0..nm)
            .map(|x| {
                let w = delta[x] / scale[x];
                w * w
            })
            .sum();
        let nrm = (s / nm.max(1) as f64).sqrt();
        if !nrm.is_finite() {
            return Newton::Failed;
        }
        if it > 0 && nrm > NEWTON_DIVERGENCE * prev {
            if tracing::enabled!(tracing::Level::TRACE) {
                let w: Vec<f64> = (0..nm).map(|x| delta[x] / scale[x]).collect();
                trace_worst(p, "Newton iteration diverged", tm, c, it as usize, &w);
            }
            return Newton::Failed;
        }
        for x in 0..n {
            y[x] += delta[x];
            d[x] += delta[x];
        }
        if it > 0 {
            lin.rate = (nrm / prev).max(0.3 * lin.rate);
        }
        if nrm == 0.0 || nrm * lin.rate.min(1.0) <= tol {
            return Newton::Converged(it + 1);
        }
        prev = nrm;
    }
    Newton::Failed
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rescaling the differences of a polynomial of degree ≤ q reproduces the differences at the new step.
    #[test]
    fn change_d_is_exact_for_polynomials() {
        // y(t) = 1 + 2t − t² + 0.5t³ sampled backwards from t = 1 with step h, order 3.
        let y = |t: f64| 1.0 + 2.0 * t - t * t + 0.5 * t * t * t;
        let diffs = |h: f64| {
            let v: Vec<f64> = (0..4).map(|k| y(1.0 - k as f64 * h)).collect();
            // Backward differences ∇ʲ y at t = 1.
            let mut rows = vec![v.clone()];
            for j in 1..4 {
                let prev: &Vec<f64> = &rows[j - 1];
                rows.push((0..4 - j).map(|k| prev[k] - prev[k + 1]).collect());
            }
            rows.iter().map(|r| r[0]).collect::<Vec<f64>>()
        };
        let (h, rho) = (0.1, 0.37);
        let mut d = diffs(h);
        d.extend([0.0; 4]);
        change_d(&mut d, 1, 3, rho);
        let want = diffs(rho * h);
        for j in 0..4 {
            assert!((d[j] - want[j]).abs() < 1e-13, "D{j}: {} vs {}", d[j], want[j]);
        }
    }
}
