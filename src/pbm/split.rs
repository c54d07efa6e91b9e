//! The cell-average lever of Kumar et al. (2006) extended to lumped liquid and gas (model.md §7.4).
//!
//! Newborns collected in cell (i, p) — count B, solid V, liquid L_b, gas G_b — are shared between pivot x_i and
//! the neighbour x_n on the side of their mean v̄ = V/B: n_i = (V − x_n B)/(x_i − x_n), n_n = B − n_i, so number
//! and solid are exact. Liquid and gas follow the solid share φ = x_i n_i / V, which keeps every newborn's
//! porosity (ε depends only on l/s and g/s), hence the porosity bin p. Beyond the last pivot the neighbour is a
//! virtual pivot and its share is counted as lost. Below the first pivot (no neighbour) the births stay at x_0
//! with their number, and the solid difference V − x_0 B (negative: fragments lighter than the smallest pivot)
//! is booked to the `lost` solid accumulator — a discretisation effect of the grid's bottom edge, reported so
//! the solid balance closes (dropping it left a solid balance error of 1.2e-10 on Ziff–McGrady case 2).
use super::grid::Grid;
use super::layout::{LOST, N_ACC, QF, QG, QL, acc};

/// Where the neighbour share goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Neighbour {
    Size(usize),
    Lost,
    None,
}

/// Outputs (n_i, L_i, G_i, n_n, σ_n, L_n, G_n) and their derivatives with respect to (B, V, L_b, G_b).
#[derive(Debug, Clone, Copy)]
pub struct Split {
    pub nb: Neighbour,
    pub out: [f64; 7],
    pub d: [[f64; 4]; 7],
}

pub const N_I: usize = 0;
pub const L_I: usize = 1;
pub const G_I: usize = 2;
pub const N_N: usize = 3;
pub const S_N: usize = 4;
pub const L_N: usize = 5;
pub const G_N: usize = 6;

/// Lever split of births (B, V, L_b, G_b) collected in size cell `i`.
pub fn split(grid: &Grid, i: usize, b: f64, v: f64, lb: f64, gb: f64) -> Split {
    let n = grid.n_size();
    let xi = grid.pivots[i];
    let (nb, xn) = if b > 0.0 && v >= xi * b {
        if i + 1 < n {
            (Neighbour::Size(i + 1), grid.pivots[i + 1])
        } else {
            (Neighbour::Lost, grid.virtual_pivot())
        }
    } else if b > 0.0 && i > 0 {
        (Neighbour::Size(i - 1), grid.pivots[i - 1])
    } else {
        (Neighbour::None, xi)
    };
    // n_i and its derivatives (dB, dV); clamp to λ ∈ [0, 1] (only round-off or the first cell can leave it).
    let (ni, dni_b, dni_v) = if nb == Neighbour::None {
        (b, 1.0, 0.0)
    } else {
        let den = xi - xn;
        let ni = (v - xn * b) / den;
        if ni < 0.0 {
            (0.0, 0.0, 0.0)
        } else if ni > b {
            (b, 1.0, 0.0)
        } else {
            (ni, -xn / den, 1.0 / den)
        }
    };
    let si = xi * ni;
    // Births below 1e-250 (far tails) keep φ = 1 so the derivatives stay finite.
    let (phi, dphi_b, dphi_v) = if v > 1e-250 {
        let phi = (si / v).clamp(0.0, 1.0);
        (phi, xi * dni_b / v, (xi * dni_v - phi) / v)
    } else {
        (1.0, 0.0, 0.0)
    };
    let mut d = [[0.0; 4]; 7];
    d[N_I] = [dni_b, dni_v, 0.0, 0.0];
    d[L_I] = [lb * dphi_b, lb * dphi_v, phi, 0.0];
    d[G_I] = [gb * dphi_b, gb * dphi_v, 0.0, phi];
    d[N_N] = [1.0 - dni_b, -dni_v, 0.0, 0.0];
    d[S_N] = [-xi * dni_b, 1.0 - xi * dni_v, 0.0, 0.0];
    d[L_N] = [-lb * dphi_b, -lb * dphi_v, 1.0 - phi, 0.0];
    d[G_N] = [-gb * dphi_b, -gb * dphi_v, 0.0, 1.0 - phi];
    let out = [
        ni,
        lb * phi,
        gb * phi,
        b - ni,
        v - si,
        lb * (1.0 - phi),
        gb * (1.0 - phi),
    ];
    Split { nb, out, d }
}

/// Adds `v` = (number, solid, liquid, gas) to the `lost` accumulators.
pub fn lose(accs: &mut [f64; N_ACC], v: [f64; 4]) {
    for (m, x) in v.into_iter().enumerate() {
        accs[acc(LOST, m)] += x;
    }
}

/// Deposits the split births of target (i, p) into the rates (neighbour share beyond the grid into `lost`).
pub fn deposit(grid: &Grid, i: usize, p: usize, sp: &Split, dy: &mut [f64], accs: &mut [f64; N_ACC]) {
    let ti = grid.cell(i, p);
    dy[3 * ti + QF] += sp.out[N_I];
    dy[3 * ti + QL] += sp.out[L_I];
    dy[3 * ti + QG] += sp.out[G_I];
    match sp.nb {
        Neighbour::Size(j) => {
            let tj = grid.cell(j, p);
            dy[3 * tj + QF] += sp.out[N_N];
            dy[3 * tj + QL] += sp.out[L_N];
            dy[3 * tj + QG] += sp.out[G_N];
        }
        Neighbour::Lost | Neighbour::None => lose(accs, [sp.out[N_N], sp.out[S_N], sp.out[L_N], sp.out[G_N]]),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pbm::config::GridConfig;

    #[test]
    fn split_conserves_and_matches_finite_differences() {
        let g = Grid::new(&GridConfig {
            min_volume_m3: 1.0,
            ratio: 2.0,
            n_size: 5,
            porosity_edges: vec![0.1, 0.9],
        });
        for &(i, b, v, l, gg) in &[
            (2usize, 2.0, 7.0, 0.3, 0.5),
            (2, 2.0, 5.0, 0.3, 0.5),
            (4, 1.0, 13.0, 0.1, 0.2),
        ] {
            let s = split(&g, i, b, v, l, gg);
            assert!((s.out[N_I] + s.out[N_N] - b).abs() < 1e-14);
            assert!((s.out[N_I] * g.pivots[i] + s.out[S_N] - v).abs() < 1e-13);
            if let Neighbour::Size(j) = s.nb {
                assert!((s.out[S_N] - s.out[N_N] * g.pivots[j]).abs() < 1e-12);
            }
            let x = [b, v, l, gg];
            for a in 0..4 {
                let mut xp = x;
                let eps = 1e-7 * x[a];
                xp[a] += eps;
                let sp = split(&g, i, xp[0], xp[1], xp[2], xp[3]);
                for o in 0..7 {
                    let fd = (sp.out[o] - s.out[o]) / eps;
                    assert!(
                        (fd - s.d[o][a]).abs() < 1e-5 * (1.0 + fd.abs()),
                        "out {o} arg {a}: {fd} vs {}",
                        s.d[o][a]
                    );
                }
            }
        }
    }
}
