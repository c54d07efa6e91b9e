//! Exact solutions of model.md §7 as shared fixtures: each [`Case`] yields its PBM configuration on the §7.6 grid
//! (cells [0, 1e-6] and 1e-6·r^k up to 1e8, pivots at mid-points, lever-rule initial lumping, N0 = v0 = 1, unit
//! kernel constants) and its exact moments and cell numbers, and [`run_case`] runs any scheme on it.
use super::config::{
    AggregationModel, AnalyticAggregation, BreakageModel, Distribution, PbmConfig, PowerBreakage, Scheme, Transport,
};
use super::error::PbmError;
use super::grid::Grid;
use super::initial::gauss_legendre;
use super::integrator::integrate;
use super::problem::Problem;

/// The exact-solution cases of §7.1–§7.3.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Case {
    /// β = 1, exponential IC, T = 18 (M0/N0 = 0.1).
    Constant,
    /// β = u + v, T = ln 10 (M0/N0 = 0.1).
    Sum,
    /// β = u v, T = 0.4 (M2 = 10).
    Product,
    /// β = 1 on the bivariate exponential in (solid, pore gas), T = 8.
    BivariateConstant,
    /// S = v, exponential IC, t = 10.
    ZiffMcGrady1,
    /// S = v², exponential IC, t = 10.
    ZiffMcGrady2,
    /// S = v, δ(v − L) at the pivot nearest 1, t = 2.
    ZiffMcGrady3,
    /// S = v², δ(v − L), t = 2.
    ZiffMcGrady4,
    /// β = 1, S = 2v, exponential IC, t = 1 (N → N∞ = 2).
    AggregationBreakage,
}

pub const ALL_CASES: [Case; 9] = [
    Case::Constant,
    Case::Sum,
    Case::Product,
    Case::BivariateConstant,
    Case::ZiffMcGrady1,
    Case::ZiffMcGrady2,
    Case::ZiffMcGrady3,
    Case::ZiffMcGrady4,
    Case::AggregationBreakage,
];

impl Case {
    pub fn name(self) -> &'static str {
        match self {
            Case::Constant => "constant",
            Case::Sum => "sum",
            Case::Product => "product",
            Case::BivariateConstant => "bivariate_constant",
            Case::ZiffMcGrady1 => "ziff_mcgrady_1",
            Case::ZiffMcGrady2 => "ziff_mcgrady_2",
            Case::ZiffMcGrady3 => "ziff_mcgrady_3",
            Case::ZiffMcGrady4 => "ziff_mcgrady_4",
            Case::AggregationBreakage => "aggregation_breakage",
        }
    }

    pub fn t_end(self) -> f64 {
        match self {
            Case::Constant => 18.0,
            Case::Sum => 10f64.ln(),
            Case::Product => 0.4,
            Case::BivariateConstant => 8.0,
            Case::ZiffMcGrady1 | Case::ZiffMcGrady2 => 10.0,
            Case::ZiffMcGrady3 | Case::ZiffMcGrady4 => 2.0,
            Case::AggregationBreakage => 1.0,
        }
    }

    fn is_delta(self) -> bool {
        matches!(self, Case::ZiffMcGrady3 | Case::ZiffMcGrady4)
    }

    /// The §7.6 grid for ratio `r` (one porosity bin, or 6 for the bivariate case).
    pub fn grid(self, r: f64) -> Grid {
        // The bivariate case has 6 porosity bins, so it uses the shorter range [1e-4, 1e4] to stay small.
        let (lo, hi) = if self == Case::BivariateConstant {
            (1e-4, 1e4)
        } else {
            (1e-6, 1e8)
        };
        let mut edges = vec![0.0];
        let mut e = lo;
        while e < hi * (1.0 + 1e-12) {
            edges.push(e);
            e *= r;
        }
        let por = if self == Case::BivariateConstant {
            (0..7).map(|k| 0.05 + 0.9 * k as f64 / 6.0).collect()
        } else {
            vec![0.01, 0.99]
        };
        Grid::from_edges(edges, por)
    }

    /// δ location L: the pivot of the cell holding 1.
    pub fn delta_volume(self, grid: &Grid) -> f64 {
        grid.size_cell(1.0).map_or(1.0, |i| grid.pivots[i])
    }

    pub fn config(self, scheme: Scheme, grid: &Grid, rtol: f64) -> PbmConfig {
        let mut cfg = PbmConfig {
            transport: Transport::Closed,
            scheme,
            ..PbmConfig::default()
        };
        cfg.compartments.truncate(1);
        cfg.compartments[0].aggregation_scale = 1.0;
        cfg.compartments[0].breakage_scale = 1.0;
        cfg.material.pore_saturation = 0.0;
        cfg.consolidation = super::config::ConsolidationModel::None;
        cfg.liquid_addition = super::config::LiquidAddition::None;
        cfg.feed = Distribution::None;
        cfg.solver.rtol = rtol;
        cfg.solver.atol = 1e-4 * rtol;
        cfg.output_times_s = vec![self.t_end()];
        let unit = AnalyticAggregation {
            beta0: 1.0,
            reference_volume_m3: 1.0,
        };
        let power = |k: f64, s0: f64| {
            BreakageModel::Power(PowerBreakage {
                s0,
                exponent: k,
                reference_volume_m3: 1.0,
            })
        };
        cfg.initial = Distribution::Exponential {
            number: 1.0,
            mean_volume_m3: 1.0,
            porosity: 0.0,
            liquid_to_solid: 0.0,
        };
        cfg.aggregation = AggregationModel::None;
        cfg.breakage = BreakageModel::None;
        match self {
            Case::Constant => cfg.aggregation = AggregationModel::Constant(unit),
            Case::Sum => cfg.aggregation = AggregationModel::Sum(unit),
            Case::Product => cfg.aggregation = AggregationModel::Product(unit),
            Case::BivariateConstant => {
                cfg.aggregation = AggregationModel::Constant(unit);
                cfg.initial = Distribution::BivariateExponential {
                    number: 1.0,
                    mean_volume_m3: 1.0,
                    mean_gas_m3: 1.0,
                };
            }
            Case::ZiffMcGrady1 => cfg.breakage = power(1.0, 1.0),
            Case::ZiffMcGrady2 => cfg.breakage = power(2.0, 1.0),
            Case::ZiffMcGrady3 | Case::ZiffMcGrady4 => {
                cfg.breakage = power(if self == Case::ZiffMcGrady3 { 1.0 } else { 2.0 }, 1.0);
                cfg.initial = Distribution::Monodisperse {
                    number: 1.0,
                    volume_m3: self.delta_volume(grid),
                    porosity: 0.0,
                    liquid_to_solid: 0.0,
                };
            }
            Case::AggregationBreakage => {
                cfg.aggregation = AggregationModel::Constant(unit);
                cfg.breakage = power(1.0, 2.0);
            }
        }
        cfg
    }

    /// Continuous part of the exact number density n(v, t) (None for the bivariate case).
    pub fn density(self, v: f64, t: f64, l: f64) -> Option<f64> {
        Some(match self {
            Case::Constant => 4.0 / (t + 2.0).powi(2) * (-2.0 * v / (t + 2.0)).exp(),
            Case::Sum => {
                let tau = 1.0 - (-t).exp();
                let z = 2.0 * v * tau.sqrt();
                (1.0 - tau) * (-(1.0 + tau) * v + z).exp() * bessel_i1_scaled(z) / (v * tau.sqrt())
            }
            Case::Product => product_density(v, t),
            Case::BivariateConstant => return None,
            Case::ZiffMcGrady1 => (1.0 + t).powi(2) * (-(1.0 + t) * v).exp(),
            Case::ZiffMcGrady2 => (-t * v * v - v).exp() * (1.0 + 2.0 * t * (1.0 + v)),
            Case::ZiffMcGrady3 => {
                if v < l {
                    (-t * v).exp() * (2.0 * t + t * t * (l - v))
                } else {
                    0.0
                }
            }
            Case::ZiffMcGrady4 => {
                if v < l {
                    2.0 * t * l * (-t * v * v).exp()
                } else {
                    0.0
                }
            }
            Case::AggregationBreakage => {
                let n = agg_brk_number(t);
                n * n * (-n * v).exp()
            }
        })
    }

    /// Number of the δ part (at v = L) at time t.
    pub fn delta_number(self, t: f64, l: f64) -> f64 {
        match self {
            Case::ZiffMcGrady3 => (-t * l).exp(),
            Case::ZiffMcGrady4 => (-t * l * l).exp(),
            _ => 0.0,
        }
    }

    /// Exact (M0, M1, M2) at time t (M2 → M11 = Σ s·g for the bivariate case); closed forms where §7 gives them,
    /// quadrature of the exact density otherwise.
    pub fn moments(self, t: f64, grid: &Grid) -> [f64; 3] {
        let l = self.delta_volume(grid);
        match self {
            Case::Constant => [2.0 / (t + 2.0), 1.0, 2.0 + t],
            Case::Sum => [(-t).exp(), 1.0, 2.0 * (2.0 * t).exp()],
            Case::Product => [1.0 - t / 2.0, 1.0, 2.0 / (1.0 - 2.0 * t)],
            Case::BivariateConstant => [2.0 / (t + 2.0), 1.0, 1.0 + t],
            Case::ZiffMcGrady1 => [1.0 + t, 1.0, 2.0 / (1.0 + t)],
            Case::AggregationBreakage => {
                let n = agg_brk_number(t);
                [n, 1.0, 2.0 / n]
            }
            Case::ZiffMcGrady2 | Case::ZiffMcGrady3 | Case::ZiffMcGrady4 => {
                let hi = if self.is_delta() { l } else { 60.0 };
                let mut m = [0.0; 3];
                let panels = 400;
                for k in 0..panels {
                    let (a, b) = (hi * k as f64 / panels as f64, hi * (k + 1) as f64 / panels as f64);
                    let f = |v: f64| self.density(v, t, l).unwrap_or(0.0);
                    let (m0, m1) = gauss_legendre(a, b, |v| (f(v), f(v) * v));
                    let (m2, _) = gauss_legendre(a, b, |v| (f(v) * v * v, 0.0));
                    m[0] += m0;
                    m[1] += m1;
                    m[2] += m2;
                }
                let d = self.delta_number(t, l);
                [m[0] + d, m[1] + d * l, m[2] + d * l * l]
            }
        }
    }

    /// Exact number and solid in every size cell at time t (δ part included), or None (bivariate).
    pub fn cell_numbers(self, t: f64, grid: &Grid) -> Option<Vec<(f64, f64)>> {
        let l = self.delta_volume(grid);
        self.density(1.0, t, l)?;
        let mut out: Vec<(f64, f64)> = grid
            .edges
            .windows(2)
            .map(|w| {
                let mut s = (0.0, 0.0);
                let sub = 8;
                for k in 0..sub {
                    let a = w[0] + (w[1] - w[0]) * k as f64 / sub as f64;
                    let b = w[0] + (w[1] - w[0]) * (k + 1) as f64 / sub as f64;
                    let r = gauss_legendre(a, b, |v| {
                        let n = self.density(v, t, l).unwrap_or(0.0);
                        (n, n * v)
                    });
                    s.0 += r.0;
                    s.1 += r.1;
                }
                s
            })
            .collect();
        if let Some(i) = grid.size_cell(l).filter(|_| self.is_delta()) {
            let d = self.delta_number(t, l);
            out[i].0 += d;
            out[i].1 += d * l;
        }
        Some(out)
    }
}

/// N(t) of the combined case: N∞(N0 + N∞ tanh kt)/(N∞ + N0 tanh kt), N0 = 1, N∞ = 2, k = 1 (§7.3).
fn agg_brk_number(t: f64) -> f64 {
    let (n0, ninf) = (1.0, 2.0);
    let th = (t * ninf / 2.0).tanh();
    ninf * (n0 + ninf * th) / (ninf + n0 * th)
}

/// e^{−z} I_1(z): power series for z ≤ 30, Hankel asymptotic series above.
pub fn bessel_i1_scaled(z: f64) -> f64 {
    if z <= 0.0 {
        return 0.0;
    }
    if z <= 30.0 {
        let mut term = z / 2.0;
        let mut sum = term;
        let q = z * z / 4.0;
        for k in 1..200 {
            term *= q / (k as f64 * (k as f64 + 1.0));
            sum += term;
            if term < 1e-17 * sum {
                break;
            }
        }
        sum * (-z).exp()
    } else {
        let mu = 4.0;
        let mut term = 1.0;
        let mut sum = 1.0;
        for k in 1..12 {
            let kk = (2 * k - 1) as f64;
            term *= -(mu - kk * kk) / (k as f64 * 8.0 * z);
            sum += term;
        }
        sum / (2.0 * std::f64::consts::PI * z).sqrt()
    }
}

/// Product-kernel density (N0 = v0 = 1): e^{−(1+T)x} Σ_j (T x³)^j / ((j+1)!(2j+1)!), summed in log space.
fn product_density(x: f64, t: f64) -> f64 {
    // Largest term ≈ e^{3x(T/4)^{1/3}}: below e^{−800} overall the density underflows (and the series is long).
    if x <= 0.0 || -(1.0 + t) * x + 3.0 * x * (t / 4.0).cbrt() + 3.0 * x.ln().max(0.0) < -800.0 {
        return 0.0;
    }
    let lt = (t * x * x * x).ln();
    let (mut log_term, mut best, mut terms) = (0.0f64, 0.0f64, Vec::new());
    let mut j = 0usize;
    loop {
        terms.push(log_term);
        best = best.max(log_term);
        if log_term < best - 50.0 || j > 2_000_000 {
            break;
        }
        let jf = j as f64;
        log_term += lt - (jf + 2.0).ln() - (2.0 * jf + 2.0).ln() - (2.0 * jf + 3.0).ln();
        j += 1;
    }
    let s: f64 = terms.iter().map(|l| (l - best).exp()).sum();
    (-(1.0 + t) * x + best + s.ln()).exp()
}

/// Errors of one scheme on one case.
#[derive(Debug, Clone)]
pub struct CaseResult {
    pub case: Case,
    pub scheme: Scheme,
    pub ratio: f64,
    /// Relative errors of M0, M1, M2 (M11 for the bivariate case).
    pub moment_errors: [f64; 3],
    /// Solid balance error (content + `lost` against the start, relative): round-off for a conservative scheme,
    /// whereas M1 against the exact solution also carries the grid's bottom-edge effect.
    pub solid_balance: f64,
    /// Mass-weighted mean relative cell-number error (§7.6), NaN for the bivariate case.
    pub density_error: f64,
    /// Relative change of the second (gas) coordinate total: exactly conserved by aggregation.
    pub gas_error: f64,
    pub stats: super::stats::SolverStats,
}

pub fn run_case(case: Case, scheme: Scheme, ratio: f64, rtol: f64) -> Result<CaseResult, PbmError> {
    run_case_with(case, scheme, ratio, rtol, |_| {})
}

/// [`run_case`] with the solver settings adjusted by `solver` (orders, tolerances; for studies of the integrator).
pub fn run_case_with(
    case: Case,
    scheme: Scheme,
    ratio: f64,
    rtol: f64,
    solver: impl FnOnce(&mut super::config::SolverConfig),
) -> Result<CaseResult, PbmError> {
    let grid = case.grid(ratio);
    let mut cfg = case.config(scheme, &grid, rtol);
    solver(&mut cfg.solver);
    let p = Problem::with_grid(&cfg, grid, &[])?;
    let sol = integrate(&p, &cfg.output_times_s, &cfg.solver)?;
    let y = sol.states.last().ok_or(PbmError::NonFinite {
        what: "solution",
        t: 0.0,
    })?;
    let g = &p.grid;
    let np = g.n_porosity();
    let ns = g.n_size();
    let mut n_i = vec![0.0; ns];
    let mut m = [0.0; 3];
    let (mut gas0, mut gas1) = (0.0, 0.0);
    for k in 0..g.n_cells() {
        let x = g.pivots[k / np];
        let f = y[3 * k];
        n_i[k / np] += f;
        m[0] += f;
        m[1] += f * x;
        m[2] += if case == Case::BivariateConstant {
            x * y[3 * k + 2]
        } else {
            f * x * x
        };
        gas0 += p.y0[3 * k + 2];
        gas1 += y[3 * k + 2];
    }
    let t = case.t_end();
    let exact = case.moments(t, g);
    let moment_errors = [0, 1, 2].map(|q| (m[q] - exact[q]) / exact[q]);
    let density_error = match case.cell_numbers(t, g) {
        None => f64::NAN,
        Some(cells) => {
            let mass: f64 = cells.iter().map(|c| c.1).sum();
            cells
                .iter()
                .zip(&n_i)
                .filter(|(c, _)| c.0 > 1e-300)
                .map(|(c, n)| c.1 / mass * ((n - c.0) / c.0).abs())
                .sum()
        }
    };
    let gas_error = if gas0 > 0.0 { (gas1 - gas0) / gas0 } else { 0.0 };
    let sc = super::invariants::scales(&p, t);
    let solid_balance = super::invariants::balance_errors(&p, y, &sc)[super::layout::SOLID];
    Ok(CaseResult {
        case,
        scheme,
        ratio,
        moment_errors,
        density_error,
        gas_error,
        solid_balance,
        stats: sol.stats,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn special_functions() {
        // I1(1) = 0.565159103992485, I1(40) = 6.3123e15 (scaled: I1(z)e^{-z}).
        assert!((bessel_i1_scaled(1.0) - 0.565_159_103_992_485 * (-1f64).exp()).abs() < 1e-14);
        let z = 40.0;
        let series = {
            let (mut term, mut sum) = (z / 2.0, z / 2.0);
            for k in 1..300 {
                term *= z * z / 4.0 / (k as f64 * (k as f64 + 1.0));
                sum += term;
            }
            sum * (-z).exp()
        };
        assert!((bessel_i1_scaled(z) - series).abs() < 1e-12 * series);
        // Product density integrates to M0 = 1 − T/2 and M1 = 1 at T = 0.4.
        let (mut m0, mut m1) = (0.0, 0.0);
        let mut edges: Vec<f64> = (0..=20).map(|k| k as f64 / 20.0).collect();
        while *edges.last().unwrap_or(&1e6) < 2e5 {
            let e = edges[edges.len() - 1] * 1.05;
            edges.push(e);
        }
        for w in edges.windows(2) {
            let (a, b) = (w[0], w[1]);
            let r = gauss_legendre(a, b, |x| (product_density(x, 0.4), x * product_density(x, 0.4)));
            m0 += r.0;
            m1 += r.1;
        }
        assert!((m0 - 0.8).abs() < 1e-9 && (m1 - 1.0).abs() < 1e-6, "{m0} {m1}");
    }
}
