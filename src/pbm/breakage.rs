//! Binary breakage with uniform daughters b(v|v′) = 2/v′ (model.md §2.2, §3.2, §7.2) on the size × porosity grid.
//!
//! A parent at pivot x_k′ of porosity bin p breaks at rate S F; its fragments are uniform on [0, x_k′] and carry
//! liquid and gas in proportion to their solid, so they keep the parent's porosity and stay in bin p. Cell
//! average: the fragments landing in size cell i (count 2|Λ_i ∩ [0, x_k′]|/x_k′, solid ∫v·2/x_k′) are collected per
//! cell and shared by the lever of [`super::split`]; fixed pivot: n_ik = (x_{i+1} − x_{i−1})/x_k (i < k),
//! (x_k − x_{k−1})/x_k (i = k), the closed form of the §7.4 integrals for b = 2/v′ (x_{−1} = 0). The smallest size
//! cell does not break. Solid, liquid and gas are conserved exactly; number grows by the fragments created.
use super::config::{BreakageModel, MaterialConfig, Scheme};
use super::grid::Grid;
use super::kernels::{breakage_speed, power_selection};
use super::layout::{CompJac, N_ACC, NUMBER, PROCESS, QF, QG, QL, acc};
use super::mechanism::{BlockMask, Content, Mechanism, Scratch, Site};
use super::split::{G_I, G_N, L_I, L_N, N_I, N_N, Neighbour, S_N, Split, deposit, split};
use crate::tables::KernelField;
use std::sync::Arc;

impl Mechanism for Breakage {
    /// Breakage is linear in (F, L, G) and its rates do not depend on the state, so it acts on the raw content: a
    /// negative cell breaks into negative fragments and decays at its own selection rate. Through F⁺ a negative
    /// cell would have no death term and stay negative, and the positive-side Jacobian of `Problem::eval` would
    /// be wrong for it: at BDF orders 3–5 on Ziff–McGrady case 2 (S = v², fixed pivot, r = 2, rtol 1e-8) that
    /// gave 9 888 Newton failures and negative contents of 7 700 absolute tolerances in 25 522 steps, against 379
    /// steps on the raw content.
    fn apply(
        &self,
        at: Site<'_>,
        y: Content<'_>,
        dy: &mut [f64],
        accs: &mut [f64; N_ACC],
        jac: Option<&mut CompJac<'_>>,
        ws: &mut Scratch,
    ) {
        let ws = ws.get::<BrkWork>(at.slot);
        self.rates(at.c, at.grid, y.raw, dy, accs, jac, ws);
    }

    /// Fragments keep their parent's porosity bin: every pair of cells in the same bin.
    fn pattern(&self, _c: usize, grid: &Grid, mask: &mut BlockMask) {
        mask.set_pairs(grid.n_cells(), grid.n_porosity(), true);
    }
}

#[derive(Debug, Clone)]
pub struct Breakage {
    scheme: Scheme,
    /// Selection rate per cell, per compartment (1/s).
    sel: Vec<Vec<f64>>,
    /// Cell average: fragment count and solid in size cell i per breakage of a parent at pivot k (n_size²,
    /// index i·n + k).
    count: Vec<f64>,
    vol: Vec<f64>,
    /// Fixed pivot n_ik.
    nfp: Vec<f64>,
    /// Net number change per event (Σ_i fragments − 1) per parent size.
    net: Vec<f64>,
    n: usize,
}

#[derive(Debug, Clone, Default)]
pub struct BrkWork {
    births: Vec<[f64; 4]>,
    splits: Vec<Split>,
}

impl Breakage {
    /// Selection rates from the model: power law on the pivot, or mechanistic β_b·f_imp·P(U > U_break) with the
    /// cell's impact statistics (table class or fallback, [`KernelField`]) and U_break at the bin's mid porosity and dry envelope density ρ_s(1−ε).
    pub fn new(
        model: &BreakageModel,
        scheme: Scheme,
        grid: &Grid,
        scales: &[f64],
        tables: &[Arc<KernelField>],
        of_comp: &[usize],
        mat: &MaterialConfig,
    ) -> Self {
        let n = grid.n_size();
        let np = grid.n_porosity();
        let x = &grid.pivots;
        let e = &grid.edges;
        let base = |table: Option<&Arc<KernelField>>| -> Vec<f64> {
            (0..grid.n_cells())
                .map(|c| {
                    let (i, p) = (c / np, c % np);
                    if i == 0 {
                        return 0.0;
                    }
                    match (model, table) {
                        (BreakageModel::Power(b), _) => power_selection(b, x[i]),
                        (BreakageModel::Mechanistic(b), Some(f)) => {
                            let eps = grid.porosity_mid[p];
                            let rho = mat.solid_density_kg_m3 * (1.0 - eps);
                            let u = breakage_speed(b, rho, eps, mat.binder_viscosity_pa_s);
                            b.beta_b * f.impact_freq(c) * f.impact_exceed(c, u)
                        }
                        _ => 0.0,
                    }
                })
                .collect()
        };
        let bases: Vec<Vec<f64>> = if tables.is_empty() {
            vec![base(None)]
        } else {
            tables.iter().map(|t| base(Some(t))).collect()
        };
        let sel = scales
            .iter()
            .enumerate()
            .map(|(c, s)| {
                let b = &bases[of_comp.get(c).copied().unwrap_or(0).min(bases.len() - 1)];
                b.iter().map(|b| b * s).collect()
            })
            .collect();
        let mut count = vec![0.0; n * n];
        let mut vol = vec![0.0; n * n];
        let mut nfp = vec![0.0; n * n];
        let mut net = vec![0.0; n];
        for k in 1..n {
            for i in 0..=k {
                let (lo, hi) = (e[i], e[i + 1].min(x[k]));
                if hi > lo {
                    count[i * n + k] = 2.0 * (hi - lo) / x[k];
                    vol[i * n + k] = (hi * hi - lo * lo) / x[k];
                }
                let below = if i == 0 { 0.0 } else { x[i - 1] };
                nfp[i * n + k] = if i < k {
                    (x[i + 1] - below) / x[k]
                } else {
                    (x[k] - below) / x[k]
                };
            }
            let table_k: f64 = (0..=k)
                .map(|i| {
                    if scheme == Scheme::CellAverage {
                        count[i * n + k]
                    } else {
                        nfp[i * n + k]
                    }
                })
                .sum();
            net[k] = table_k - 1.0;
        }
        Self {
            scheme,
            sel,
            count,
            vol,
            nfp,
            net,
            n,
        }
    }

    #[allow(clippy::too_many_arguments)]
    #[allow(clippy::too_many_arguments)]
    fn rates(
        &self,
        c: usize,
        grid: &Grid,
        y: &[f64],
        dy: &mut [f64],
        accs: &mut [f64; N_ACC],
        mut jac: Option<&mut CompJac<'_>>,
        ws: &mut BrkWork,
    ) {
        let sel = &self.sel[c];
        let (n, np) = (self.n, grid.n_porosity());
        let x = &grid.pivots;
        for p in 0..np {
            // Deaths.
            for k in 1..n {
                let cell = grid.cell(k, p);
                let s = sel[cell];
                if s == 0.0 {
                    continue;
                }
                for q in [QF, QL, QG] {
                    dy[3 * cell + q] -= s * y[3 * cell + q];
                }
                accs[acc(PROCESS, NUMBER)] += s * self.net[k] * y[3 * cell];
                if let Some(j) = jac.as_deref_mut() {
                    for q in [QF, QL, QG] {
                        j.add(3 * cell + q, 3 * cell + q, -s);
                    }
                    j.acc(acc(PROCESS, NUMBER), 3 * cell + QF, s * self.net[k]);
                }
            }
            match self.scheme {
                Scheme::FixedPivot => {
                    for i in 0..n {
                        let ti = grid.cell(i, p);
                        for k in i.max(1)..n {
                            let pc = grid.cell(k, p);
                            let r = sel[pc] * self.nfp[i * n + k];
                            if r == 0.0 {
                                continue;
                            }
                            let share = x[i] / x[k];
                            dy[3 * ti + QF] += r * y[3 * pc];
                            dy[3 * ti + QL] += r * share * y[3 * pc + 1];
                            dy[3 * ti + QG] += r * share * y[3 * pc + 2];
                            if let Some(j) = jac.as_deref_mut() {
                                j.add(3 * ti + QF, 3 * pc + QF, r);
                                j.add(3 * ti + QL, 3 * pc + QL, r * share);
                                j.add(3 * ti + QG, 3 * pc + QG, r * share);
                            }
                        }
                    }
                }
                Scheme::CellAverage => {
                    // Births from parents of positive and of negative number are collected and split apart:
                    // each sum has one sign, so its mean volume lies inside the cell, and the lever (positively
                    // homogeneous of degree 1) applied to the negated negative sum, negated again, is the same
                    // linear map a positive parent gets. The operator is then exactly conservative for any sign.
                    ws.births.clear();
                    ws.births.resize(2 * n, [0.0; 4]);
                    for i in 0..n {
                        for k in i.max(1)..n {
                            let pc = grid.cell(k, p);
                            let s = sel[pc];
                            if s == 0.0 || self.count[i * n + k] == 0.0 {
                                continue;
                            }
                            let f = y[3 * pc];
                            let (t, sign) = if f < 0.0 {
                                (&mut ws.births[n + i], -1.0)
                            } else {
                                (&mut ws.births[i], 1.0)
                            };
                            let w = sign * s * self.vol[i * n + k] / x[k];
                            t[0] += sign * s * self.count[i * n + k] * f;
                            t[1] += sign * s * self.vol[i * n + k] * f;
                            t[2] += w * y[3 * pc + 1];
                            t[3] += w * y[3 * pc + 2];
                        }
                    }
                    ws.splits.clear();
                    for (half, sign) in [(0, 1.0), (n, -1.0)] {
                        for i in 0..n {
                            let [b, v, lb, gb] = ws.births[half + i];
                            let mut sp = split(grid, i, b, v, lb, gb);
                            if b > 0.0 {
                                if sign < 0.0 {
                                    sp.out.iter_mut().for_each(|o| *o = -*o);
                                }
                                deposit(grid, i, p, &sp, dy, accs);
                            }
                            ws.splits.push(sp);
                        }
                    }
                    let Some(j) = jac.as_deref_mut() else {
                        continue;
                    };
                    for i in 0..n {
                        let ti = grid.cell(i, p);
                        for k in i.max(1)..n {
                            let pc = grid.cell(k, p);
                            let s = sel[pc];
                            if s == 0.0 || self.count[i * n + k] == 0.0 {
                                continue;
                            }
                            // d(−split(−x))/dx = split′(−x): the negative half's derivatives as they are.
                            let sp = &ws.splits[if y[3 * pc] < 0.0 { n + i } else { i }];
                            let w = s * self.vol[i * n + k] / x[k];
                            let partials = [
                                (
                                    3 * pc + QF,
                                    [s * self.count[i * n + k], s * self.vol[i * n + k], 0.0, 0.0],
                                ),
                                (3 * pc + QL, [0.0, 0.0, w, 0.0]),
                                (3 * pc + QG, [0.0, 0.0, 0.0, w]),
                            ];
                            for (col, d) in partials {
                                let chain = |o: usize| sp.d[o].iter().zip(d.iter()).map(|(a, b)| a * b).sum::<f64>();
                                j.add(3 * ti + QF, col, chain(N_I));
                                j.add(3 * ti + QL, col, chain(L_I));
                                j.add(3 * ti + QG, col, chain(G_I));
                                match sp.nb {
                                    Neighbour::Size(m) => {
                                        let tm = grid.cell(m, p);
                                        j.add(3 * tm + QF, col, chain(N_N));
                                        j.add(3 * tm + QL, col, chain(L_N));
                                        j.add(3 * tm + QG, col, chain(G_N));
                                    }
                                    Neighbour::Lost | Neighbour::None => {
                                        use super::layout::{GAS, LIQUID, LOST, SOLID};
                                        j.acc(acc(LOST, NUMBER), col, chain(N_N));
                                        j.acc(acc(LOST, SOLID), col, chain(S_N));
                                        j.acc(acc(LOST, LIQUID), col, chain(L_N));
                                        j.acc(acc(LOST, GAS), col, chain(G_N));
                                    }
                                }
                            }
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pbm::config::{GridConfig, PowerBreakage};

    #[test]
    fn fragment_tables_conserve_solid() {
        let g = Grid::new(&GridConfig {
            min_volume_m3: 1.0,
            ratio: 1.5,
            n_size: 12,
            porosity_edges: vec![0.1, 0.9],
        });
        let model = BreakageModel::Power(PowerBreakage {
            s0: 1.0,
            exponent: 1.0,
            reference_volume_m3: 1.0,
        });
        for scheme in [Scheme::CellAverage, Scheme::FixedPivot] {
            let b = Breakage::new(&model, scheme, &g, &[1.0], &[], &[], &MaterialConfig::default());
            let n = g.n_size();
            for k in 1..n {
                if scheme == Scheme::CellAverage {
                    let c: f64 = (0..=k).map(|i| b.count[i * n + k]).sum();
                    let v: f64 = (0..=k).map(|i| b.vol[i * n + k]).sum();
                    assert!((c - 2.0).abs() < 1e-13 && (v - g.pivots[k]).abs() < 1e-12 * g.pivots[k]);
                } else {
                    let v: f64 = (0..=k).map(|i| b.nfp[i * n + k] * g.pivots[i]).sum();
                    assert!((v - g.pivots[k]).abs() < 1e-12 * g.pivots[k], "{k}: {v}");
                }
            }
        }
    }
}
