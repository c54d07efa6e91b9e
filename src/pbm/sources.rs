//! Consolidation (§3.3), liquid addition (§3.4) and compartment transport (§2.2).
//!
//! Consolidation: dε/dt = −c(ε − ε_min) at fixed solid and liquid — Verkoeijen et al. (2002)'s relaxation,
//! applied on both sides of ε_min as model.md §3.3 writes it. (A one-sided rate c·max(ε − ε_min, 0) puts a kink
//! at the equilibrium every consolidated cell approaches; with k·τ = 1e4 the iterates straddle it, the chord
//! Jacobian has the slope of the wrong side and the Newton iteration failed 2689 times in 2856 steps. No granule
//! starts below ε_min — [`super::config`] rejects feed and hold-up porosities below it — and newborn porosities
//! lie between their parents', so the lower side only ever sees the integrator's error.) With pore volume P = l_int + g and
//! ε = P/(s+P), dP/dt = −c(1−ε_min)(s+P)/s·[P − ε_min s/(1−ε_min)] (the §3.3 bracket); gas changes by dP/dt when
//! the pores are below saturation and by dP/dt/(1+S_g) when saturated (pore liquid S_g g shrinks with the gas
//! and the squeezed liquid becomes surface liquid). Lumped per cell this is homogeneous of degree one in
//! (F, L, G). Granules drift down the porosity bins by an upwind finite-volume flux: from bin p to p−1 at rate
//! κ_p = c·max(0, ε_{p−½} − ε_min)/Δε_p, carrying their own liquid and gas — number, solid and liquid are
//! conserved exactly and gas decreases by exactly the consolidated amount (the `process` gas accumulator).
//! The switch of the gas rate from dP/dt to dP/dt/(1+S_g) at saturation (l = S_g g) is a jump of the right-hand
//! side; lumped cells that sit at the threshold (fed from the bin above while consolidating) would make the step
//! size collapse, so the factor σ = 1 + S_g·w blends over x = l/(S_g g) ∈ [1 − δ, 1 + δ] with the C¹ smoothstep w
//! (δ = [`SATURATION_BAND`]); the gas removed is still exactly what the `process` accumulator counts.
use super::grid::Grid;
use super::layout::{CompJac, FEED, GAS, LIQUID, N_ACC, NUMBER, OUT, PROCESS, QF, QG, QL, SOLID, acc};
use super::mechanism::{BlockMask, Content, Mechanism, Scratch, Site};

/// Largest granule porosity the consolidation rate sees: the per-granule pore volume p̄ = (l_int + g)/F is capped
/// at the value of this porosity (smoothly, over the last 10 % below it). Real granules never reach it; in a nearly empty cell (F → 0 with G from
/// round-off) the uncapped rate k F (s + p̄)(p̄ − ε′s) ≈ k G²/F is unbounded and its Jacobian entries explode.
pub const POROSITY_CAP: f64 = 0.95;

/// Half-width δ of the saturation blend of the consolidation gas rate (relative to the saturation liquid S_g g).
pub const SATURATION_BAND: f64 = 0.1;

/// Saturation weight w(x) (0 below 1 − δ, 1 above 1 + δ, smoothstep between) and dw/dx.
fn saturation_weight(x: f64) -> (f64, f64) {
    let t = (x - (1.0 - SATURATION_BAND)) / (2.0 * SATURATION_BAND);
    if t <= 0.0 {
        (0.0, 0.0)
    } else if t >= 1.0 {
        (1.0, 0.0)
    } else {
        (t * t * (3.0 - 2.0 * t), 6.0 * t * (1.0 - t) / (2.0 * SATURATION_BAND))
    }
}

/// Smoothed min(x, 1) over the same band: m(x) = x below 1 − δ, 1 above 1 + δ, x − (x − 1 + δ)²/(4δ) between
/// (C¹), and m′(x). The pore liquid of a lumped cell is l_int = S_g g · m(l/(S_g g)); the kink of
/// min(S_g g, l) at saturation made the Newton iteration fail in the stiff consolidation variant, where the bottom
/// bin's gas sits at that threshold.
fn saturation_min(x: f64) -> (f64, f64) {
    let a = 1.0 - SATURATION_BAND;
    if x <= a {
        (x, 1.0)
    } else if x >= 1.0 + SATURATION_BAND {
        (1.0, 0.0)
    } else {
        let u = x - a;
        (x - u * u / (4.0 * SATURATION_BAND), 1.0 - u / (2.0 * SATURATION_BAND))
    }
}

/// Consolidation of every compartment (`None`: off there).
#[derive(Debug, Clone)]
pub struct Consolidations(pub Vec<Option<Consolidation>>);

impl Mechanism for Consolidations {
    /// On the raw content: the rate is smooth through F, L, G ≤ 0 by construction ([`Consolidation::rates`]).
    fn apply(
        &self,
        at: Site<'_>,
        y: Content<'_>,
        dy: &mut [f64],
        accs: &mut [f64; N_ACC],
        jac: Option<&mut CompJac<'_>>,
        _ws: &mut Scratch,
    ) {
        if let Some(k) = &self.0[at.c] {
            k.rates(at.grid, y.raw, dy, accs, jac);
        }
    }

    /// The gas rate of a cell depends on its own number, liquid and gas; the bin flux moves all three one bin down.
    fn pattern(&self, c: usize, grid: &Grid, mask: &mut BlockMask) {
        if self.0[c].is_none() {
            return;
        }
        let np = grid.n_porosity();
        for a in 0..grid.n_cells() {
            mask.set(3 * a + QG, 3 * a + QF);
            mask.set(3 * a + QG, 3 * a + QL);
            if a % np > 0 {
                for q in [QF, QL, QG] {
                    mask.set(3 * (a - 1) + q, 3 * a + q);
                }
            }
        }
    }
}

/// Consolidation rate parameters of one compartment.
#[derive(Debug, Clone, Copy)]
pub struct Consolidation {
    pub rate: f64,
    pub min_porosity: f64,
    pub sg: f64,
}

impl Consolidation {
    pub fn rates(
        &self,
        grid: &Grid,
        y: &[f64],
        dy: &mut [f64],
        accs: &mut [f64; N_ACC],
        mut jac: Option<&mut CompJac<'_>>,
    ) {
        if self.rate == 0.0 {
            return;
        }
        let (c, em, sg) = (self.rate, self.min_porosity, self.sg);
        let em_r = em / (1.0 - em);
        let np = grid.n_porosity();
        for cell in 0..grid.n_cells() {
            let (i, p) = (cell / np, cell % np);
            let s = grid.pivots[i];
            let (f, l, g) = (y[3 * cell], y[3 * cell + 1], y[3 * cell + 2]);
            if f > 1e-250 {
                // Pore liquid l_int = S_g g m(l/(S_g g)) (smoothed min(S_g g, l)), continued linearly through
                // g ≤ 0 (a round-off of a nearly empty bin) so the rate stays smooth there. Per-granule pore
                // volume p̄ = φ(P/F) with the cap φ(u) = p_cap m(u/p_cap) (the same C¹ smoothed min, so a nearly
                // empty cell whose P/F crosses the cap does not switch the Jacobian); the factor (s + p̄) =
                // s/(1 − ε) is held at s for p̄ < 0, so the rate is linear, not quadratic, in a negative p̄ and
                // stays bounded for F → 0.
                let x = if sg > 0.0 && g > 0.0 {
                    l / (sg * g)
                } else {
                    f64::INFINITY
                };
                let (m, dm) = saturation_min(x);
                let lint = if x.is_finite() { sg * g * m } else { (sg * g).min(l) };
                let p_cap = s * POROSITY_CAP / (1.0 - POROSITY_CAP);
                let raw = (lint + g) / f;
                let (mc, dmc) = saturation_min(raw / p_cap);
                let pbar = p_cap * mc;
                let pp = pbar.max(0.0);
                let ex = pbar - em_r * s;
                let (w, dw) = saturation_weight(x);
                let sigma = 1.0 + sg * w;
                let k = c * (1.0 - em) / (s * sigma);
                // r = k (F s + P)(P − ε' F s)/F = k F (s + p̄)(p̄ − ε' s).
                let r = k * f * (s + pp) * ex;
                dy[3 * cell + QG] -= r;
                accs[acc(PROCESS, GAS)] -= r;
                if let Some(j) = jac.as_deref_mut() {
                    // ∂r/∂F at fixed P and ∂r/∂P: with A = (s + p̄⁺) + [p̄ > 0](p̄ − ε′s) = ∂r/∂p̄ /(kF) and
                    // φ′ = m′(P/(F p_cap)): ∂r/∂P = k A φ′, ∂r/∂F = k[(s + p̄⁺)(p̄ − ε′s) − A φ′ P/F].
                    let a = (s + pp) + if pbar > 0.0 { ex } else { 0.0 };
                    let (dr_df, dr_dp) = (k * ((s + pp) * ex - a * dmc * raw), k * a * dmc);
                    // P = S_g g m(x) + g: ∂P/∂l = m′, ∂P/∂g = 1 + S_g (m − x m′); outside the band (or g ≤ 0)
                    // the two branches of min(S_g g, l).
                    let (dp_dl, dp_dg) = if x.is_finite() {
                        (dm, 1.0 + sg * (m - x * dm))
                    } else if sg * g <= l {
                        (0.0, 1.0 + sg)
                    } else {
                        (1.0, 1.0)
                    };
                    // σ depends on x = l/(S_g g): ∂r/∂σ = −r/σ, ∂σ/∂x = S_g w'(x) (only inside the blend).
                    let (dx_l, dx_g) = if dw > 0.0 {
                        let dr_dx = -r / sigma * sg * dw;
                        (dr_dx / (sg * g), -dr_dx * x / g)
                    } else {
                        (0.0, 0.0)
                    };
                    let d_l = dr_dp * dp_dl + dx_l;
                    let d_g = dr_dp * dp_dg + dx_g;
                    for (col, d) in [(QF, dr_df), (QL, d_l), (QG, d_g)] {
                        j.add(3 * cell + QG, 3 * cell + col, -d);
                        j.acc(acc(PROCESS, GAS), 3 * cell + col, -d);
                    }
                }
            }
            if p > 0 {
                let kappa =
                    c * (grid.porosity_edges[p] - em).max(0.0) / (grid.porosity_edges[p + 1] - grid.porosity_edges[p]);
                if kappa > 0.0 {
                    let down = grid.cell(i, p - 1);
                    for q in [QF, QL, QG] {
                        let flux = kappa * y[3 * cell + q];
                        dy[3 * cell + q] -= flux;
                        dy[3 * down + q] += flux;
                        if let Some(j) = jac.as_deref_mut() {
                            j.add(3 * cell + q, 3 * cell + q, -kappa);
                            j.add(3 * down + q, 3 * cell + q, kappa);
                        }
                    }
                }
            }
        }
    }
}

/// Liquid addition Q_l into one compartment, per granule in proportion to solid: L_k gains Q F_k x_k / Σ F x.
#[derive(Debug, Clone, Copy)]
pub struct LiquidSpray {
    pub compartment: usize,
    pub start: f64,
    pub end: f64,
    pub rate: f64,
}

impl LiquidSpray {
    /// Active on (start, end]; the integrators pass the midpoint of the current step.
    pub fn active(&self, t: f64) -> bool {
        t > self.start && t <= self.end && self.rate > 0.0
    }

    fn rates(&self, grid: &Grid, y: &[f64], dy: &mut [f64], accs: &mut [f64; N_ACC], jac: Option<&mut CompJac<'_>>) {
        let np = grid.n_porosity();
        let x = |cell: usize| grid.pivots[cell / np];
        let total: f64 = (0..grid.n_cells()).map(|k| y[3 * k].max(0.0) * x(k)).sum();
        if total <= 0.0 {
            return;
        }
        let q = self.rate;
        for k in 0..grid.n_cells() {
            dy[3 * k + QL] += q * y[3 * k].max(0.0) * x(k) / total;
        }
        accs[acc(PROCESS, LIQUID)] += q;
        if let Some(j) = jac {
            for a in 0..grid.n_cells() {
                let fa = y[3 * a].max(0.0);
                for b in 0..grid.n_cells() {
                    let mut d = -q * fa * x(a) * x(b) / (total * total);
                    if a == b {
                        d += q * x(a) / total;
                    }
                    j.add(3 * a + QL, 3 * b + QF, d);
                }
            }
        }
    }
}

impl Mechanism for LiquidSpray {
    /// On the raw content; the share of each cell uses F⁺ (a negative cell receives no liquid).
    fn apply(
        &self,
        at: Site<'_>,
        y: Content<'_>,
        dy: &mut [f64],
        accs: &mut [f64; N_ACC],
        jac: Option<&mut CompJac<'_>>,
        _ws: &mut Scratch,
    ) {
        if at.c == self.compartment && self.active(at.t) {
            self.rates(at.grid, y.raw, dy, accs, jac);
        }
    }

    /// Each cell's liquid gain depends on the number of every cell (the solid share).
    fn pattern(&self, c: usize, grid: &Grid, mask: &mut BlockMask) {
        if c != self.compartment {
            return;
        }
        for a in 0..grid.n_cells() {
            for b in 0..grid.n_cells() {
                mask.set(3 * a + QL, 3 * b + QF);
            }
        }
    }
}

/// First-order transport out of compartment `c` (rate y/τ) into the next one, or out of the granulator.
pub fn transport(
    grid: &Grid,
    tau: f64,
    last: bool,
    y: &[f64],
    dy_here: &mut [f64],
    dy_next: Option<&mut [f64]>,
    accs: &mut [f64; N_ACC],
) {
    let r = 1.0 / tau;
    for (j, v) in y.iter().enumerate() {
        dy_here[j] -= r * v;
    }
    match dy_next {
        Some(next) => next.iter_mut().zip(y).for_each(|(d, v)| *d += r * v),
        None if last => {
            let np = grid.n_porosity();
            for k in 0..grid.n_cells() {
                accs[acc(OUT, NUMBER)] += r * y[3 * k];
                accs[acc(OUT, SOLID)] += r * y[3 * k] * grid.pivots[k / np];
                accs[acc(OUT, LIQUID)] += r * y[3 * k + 1];
                accs[acc(OUT, GAS)] += r * y[3 * k + 2];
            }
        }
        None => {}
    }
}

/// Jacobian of [`transport`]: diagonal −1/τ_c in compartment c, +1/τ_c into c+1 (written by the caller via
/// `next`), and the outflow accumulator rows for the last compartment.
pub fn transport_jac(grid: &Grid, tau: f64, last: bool, here: &mut CompJac<'_>) {
    let r = 1.0 / tau;
    let np = grid.n_porosity();
    for k in 0..grid.n_cells() {
        for q in [QF, QL, QG] {
            here.add(3 * k + q, 3 * k + q, -r);
        }
        if last {
            here.acc(acc(OUT, NUMBER), 3 * k + QF, r);
            here.acc(acc(OUT, SOLID), 3 * k + QF, r * grid.pivots[k / np]);
            here.acc(acc(OUT, LIQUID), 3 * k + QL, r);
            here.acc(acc(OUT, GAS), 3 * k + QG, r);
        }
    }
}

/// Feed into compartment 1: constant rates per unknown plus the feed accumulators.
pub fn feed(grid: &Grid, rates: &[f64], dy: &mut [f64], accs: &mut [f64; N_ACC]) {
    let np = grid.n_porosity();
    for (d, r) in dy.iter_mut().zip(rates) {
        *d += r;
    }
    for k in 0..grid.n_cells() {
        accs[acc(FEED, NUMBER)] += rates[3 * k];
        accs[acc(FEED, SOLID)] += rates[3 * k] * grid.pivots[k / np];
        accs[acc(FEED, LIQUID)] += rates[3 * k + 1];
        accs[acc(FEED, GAS)] += rates[3 * k + 2];
    }
}
