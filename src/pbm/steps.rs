//! Step bookkeeping shared by the time integrators (the variable-order BDF [`super::bdf`] and the explicit RK23
//! [`super::explicit`], siblings that both import this and nothing of each other): the stop times (outputs and
//! right-hand-side breakpoints), the starting step, the step limit and the solution record.
use super::config::SolverConfig;
use super::invariants::Tolerance;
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

/// The output record shared by the integrators: the state at t = 0 and at every output time, with the solver
/// statistics reached there.
pub struct Record {
    times: Vec<f64>,
    states: Vec<Vec<f64>>,
    progress: Vec<[u64; 4]>,
    next_out: usize,
}

impl Record {
    pub fn new(y0: &[f64]) -> Self {
        Self {
            times: vec![0.0],
            states: vec![y0.to_vec()],
            progress: vec![[0u64; 4]],
            next_out: 0,
        }
    }

    /// Records `y` at `t` for every output time ≤ t not yet recorded.
    pub fn reach(&mut self, outs: &[f64], t: f64, y: &[f64], stats: &SolverStats) {
        while self.next_out < outs.len() && outs[self.next_out] <= t {
            self.times.push(t);
            self.states.push(y.to_vec());
            self.progress.push([
                stats.steps,
                stats.rejections,
                stats.newton_iterations,
                stats.lu_factorisations,
            ]);
            self.next_out += 1;
        }
    }

    pub fn finish(self, stats: SolverStats) -> Solution {
        Solution {
            times: self.times,
            states: self.states,
            progress: self.progress,
            stats,
        }
    }
}

/// The largest step of `cfg` (`max_step_s` = 0 means unlimited).
pub fn max_step(cfg: &SolverConfig) -> f64 {
    if cfg.max_step_s > 0.0 {
        cfg.max_step_s
    } else {
        f64::INFINITY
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
