//! Shared time-integration bookkeeping: method dispatch, the stop times (outputs and right-hand-side
//! breakpoints), the starting step and the solution record. The methods are siblings: the variable-order BDF
//! ([`super::bdf`]) and the explicit RK23 ([`super::explicit`]).
use super::config::{Method, SolverConfig};
use super::error::PbmError;
use super::invariants::Tolerance;
use super::problem::Problem;
use super::stats::SolverStats;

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
        Method::Bdf => super::bdf::integrate(p, outs, cfg),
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
