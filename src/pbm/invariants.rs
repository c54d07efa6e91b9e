//! Content totals, conservation balances, tolerance scales and the positivity clip.
//!
//! Balance of quantity q (number, solid, liquid, gas) over the whole granulator:
//! error_q = [content_q(t) + out_q + lost_q − feed_q − process_q − I_q(0)] / scale_q (I_q(0) = the same sum at the
//! start, i.e. content_q(0) for a fresh run), with the accumulators of
//! [`super::layout`]; scale_q is the larger of the initial content and the amount fed or added until the end time.
use super::config::MomentControl;
use super::layout::{FEED, GAS, LIQUID, LOST, NUMBER, OUT, PROCESS, SOLID, acc};
use super::problem::Problem;
use super::stats::SolverStats;

/// (number, solid m³, liquid m³, gas m³) held in the compartments (all, or one with `only`).
pub fn content(p: &Problem, y: &[f64], only: Option<usize>) -> [f64; 4] {
    let l = p.layout;
    let np = p.grid.n_porosity();
    let mut t = [0.0; 4];
    for c in 0..l.n_comp {
        if only.is_some_and(|o| o != c) {
            continue;
        }
        let yc = &y[l.comp(c)];
        for k in 0..l.k {
            t[NUMBER] += yc[3 * k];
            t[SOLID] += yc[3 * k] * p.grid.pivots[k / np];
            t[LIQUID] += yc[3 * k + 1];
            t[GAS] += yc[3 * k + 2];
        }
    }
    t
}

/// Accumulator value of `kind` for each quantity.
pub fn accumulated(p: &Problem, y: &[f64], kind: usize) -> [f64; 4] {
    let nm = p.layout.n_main();
    [0, 1, 2, 3].map(|q| y[nm + acc(kind, q)])
}

/// Relative balance errors (number, solid, liquid, gas).
pub fn balance_errors(p: &Problem, y: &[f64], scales: &[f64; 4]) -> [f64; 4] {
    let now = content(p, y, None);
    // The conserved invariant at the start: content plus whatever the accumulators already hold (zero for a fresh
    // run, the earlier history for a segment restarted from a saved state).
    let start = content(p, &p.y0, None);
    let (o0, l0, f0, p0) = (
        accumulated(p, &p.y0, OUT),
        accumulated(p, &p.y0, LOST),
        accumulated(p, &p.y0, FEED),
        accumulated(p, &p.y0, PROCESS),
    );
    let init: [f64; 4] = [0, 1, 2, 3].map(|q| start[q] + o0[q] + l0[q] - f0[q] - p0[q]);
    let (out, lost, feed, proc_) = (
        accumulated(p, y, OUT),
        accumulated(p, y, LOST),
        accumulated(p, y, FEED),
        accumulated(p, y, PROCESS),
    );
    [0, 1, 2, 3].map(|q| (now[q] + out[q] + lost[q] - feed[q] - proc_[q] - init[q]) / scales[q])
}

/// Scale of each quantity for tolerances and relative balance errors.
pub fn scales(p: &Problem, t_end: f64) -> [f64; 4] {
    let init = content(p, &p.y0, None);
    let np = p.grid.n_porosity();
    let mut fed = [0.0; 4];
    if p.series {
        for k in 0..p.layout.k {
            fed[NUMBER] += p.feed[3 * k] * t_end;
            fed[SOLID] += p.feed[3 * k] * p.grid.pivots[k / np] * t_end;
            fed[LIQUID] += p.feed[3 * k + 1] * t_end;
            fed[GAS] += p.feed[3 * k + 2] * t_end;
        }
    }
    if let Some(s) = p.spray {
        fed[LIQUID] += s.rate * (s.end.min(t_end) - s.start).max(0.0);
    }
    let mut sc = [0.0; 4];
    for q in 0..4 {
        sc[q] = init[q].max(fed[q]);
    }
    if !(sc[NUMBER] > 0.0) {
        sc[NUMBER] = 1.0;
    }
    let vol = if sc[SOLID] > 0.0 { sc[SOLID] } else { 1.0 };
    for q in [SOLID, LIQUID, GAS] {
        if !(sc[q] > 0.0) {
            sc[q] = vol;
        }
    }
    sc
}

/// Bound of the error-per-unit-step tightening of [`MomentControl::PerUnitStep`].
const MOMENT_TIGHTENING_MAX: f64 = 30.0;

/// Factor on the moments' local error estimate of a step h over the span `span` (None: no moment control).
pub fn moment_factor(control: MomentControl, h: f64, span: f64) -> Option<f64> {
    match control {
        MomentControl::Off => None,
        MomentControl::Local => Some(1.0),
        MomentControl::PerUnitStep => Some(if h > 0.0 {
            (span / h).clamp(1.0, MOMENT_TIGHTENING_MAX)
        } else {
            MOMENT_TIGHTENING_MAX
        }),
    }
}

/// Local error weights. Number unknowns: atol_F = atol · (number scale). Liquid and gas unknowns of a cell with
/// pivot solid volume x: atol_F · x, the liquid or gas of atol_F granules of that size — so one tolerance in
/// granules holds for all three unknowns of a cell. (A single liquid/gas tolerance for the whole grid, atol ·
/// total gas, is the gas of ~10⁻⁶ of the largest granules: round-off contents of nearly empty large cells then
/// dominated the Newton and error norms and the step size collapsed.)
///
/// The error tests also bound the local error of each compartment's moments (number, solid, liquid, gas):
/// [`Tolerance::moment_norm`], combined with the per-unknown norm by the maximum, as CVODES combines the state
/// and quadrature norms when quadrature errors are controlled (Hindmarsh et al. 2005, ACM TOMS 31:363, §2.3;
/// `errconQ`). The RMS norm over unknowns alone lets a moment's error exceed rtol by up to √(unknowns per
/// significant unknown): the identically zero liquid and gas of a dry case and the empty cells dilute it.
#[derive(Debug, Clone)]
pub struct Tolerance {
    pub rtol: f64,
    pub atol: Vec<f64>,
    /// Absolute tolerance of each compartment moment (4 per compartment: the sums of the unknowns' atol).
    moment_atol: Vec<f64>,
    /// Pivot solid volume of each cell of a compartment (the solid moment's weights of the number unknowns).
    cell_volume: Vec<f64>,
}

impl Tolerance {
    pub fn new(p: &Problem, rtol: f64, atol: f64, scales: &[f64; 4]) -> Self {
        let nm = p.layout.n_main();
        let k = p.layout.k;
        let np = p.grid.n_porosity();
        let atol_f = atol * scales[NUMBER];
        let abs: Vec<f64> = (0..nm)
            .map(|i| {
                let cell = (i / 3) % k;
                if i % 3 == 0 {
                    atol_f
                } else {
                    atol_f * p.grid.pivots[cell / np]
                }
            })
            .collect();
        let cell_volume: Vec<f64> = (0..k).map(|cell| p.grid.pivots[cell / np]).collect();
        let mut moment_atol = vec![0.0; 4 * p.layout.n_comp];
        for (i, a) in abs.iter().enumerate() {
            let (c, cell) = (i / (3 * k), (i / 3) % k);
            let m = &mut moment_atol[4 * c..4 * c + 4];
            match i % 3 {
                0 => {
                    m[NUMBER] += a;
                    m[SOLID] += a * cell_volume[cell];
                }
                1 => m[LIQUID] += a,
                _ => m[GAS] += a,
            }
        }
        Self {
            rtol,
            atol: abs,
            moment_atol,
            cell_volume,
        }
    }
    /// The error test's norm of the local error estimate `factor · v`: the per-unknown RMS norm `unknowns`
    /// (already computed by the caller) or the moments' norm under `control`, whichever is larger.
    pub fn with_moments(&self, unknowns: f64, control: Option<f64>, factor: f64, v: &[f64], y: &[f64]) -> f64 {
        match control {
            None => unknowns,
            Some(m) => unknowns.max(self.moment_norm(factor * m, v, y)),
        }
    }
    /// Weighted RMS norm of `factor ·` the compartment moments of `v` (number, solid, liquid, gas of each
    /// compartment), weights rtol·|moment of `y`| + the moment's atol.
    pub fn moment_norm(&self, factor: f64, v: &[f64], y: &[f64]) -> f64 {
        let k = self.cell_volume.len();
        let n_comp = self.moment_atol.len() / 4;
        let mut s = 0.0;
        for c in 0..n_comp {
            let (mut mv, mut my) = ([0.0f64; 4], [0.0f64; 4]);
            let base = 3 * k * c;
            for (cell, x) in self.cell_volume.iter().enumerate() {
                let i = base + 3 * cell;
                mv[NUMBER] += v[i];
                my[NUMBER] += y[i];
                mv[SOLID] += v[i] * x;
                my[SOLID] += y[i] * x;
                mv[LIQUID] += v[i + 1];
                my[LIQUID] += y[i + 1];
                mv[GAS] += v[i + 2];
                my[GAS] += y[i + 2];
            }
            for q in 0..4 {
                let w = factor * mv[q] / (self.moment_atol[4 * c + q] + self.rtol * my[q].abs());
                s += w * w;
            }
        }
        (s / (4 * n_comp).max(1) as f64).sqrt()
    }
    /// Weighted RMS norm of `v` over the compartment unknowns, weights from `y`.
    pub fn norm(&self, v: &[f64], y: &[f64]) -> f64 {
        let n = self.atol.len();
        let s: f64 = (0..n)
            .map(|i| {
                let w = v[i] / (self.atol[i] + self.rtol * y[i].abs());
                w * w
            })
            .sum();
        (s / n.max(1) as f64).sqrt()
    }
    /// Explicit method: clips negatives above −atol_i to zero (recording the amounts); `false` if a value lies below
    /// −atol_i (significant: the step is rejected). The BDF keeps negatives (see [`super::bdf`]).
    pub fn clip(&self, y: &mut [f64], stats: &mut SolverStats) -> bool {
        if (0..self.atol.len()).any(|i| y[i] < -self.atol[i]) {
            return false;
        }
        for i in 0..self.atol.len() {
            if y[i] < 0.0 {
                match i % 3 {
                    0 => stats.clipped_number -= y[i],
                    1 => stats.clipped_liquid_m3 -= y[i],
                    _ => stats.clipped_gas_m3 -= y[i],
                }
                y[i] = 0.0;
            }
        }
        true
    }
}
