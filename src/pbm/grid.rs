//! The 2-D grid: granule solid volume on a geometric grid (cell edges 0, v_min, v_min·r, …, pivots at cell
//! mid-points, model.md §7.6) × porosity bins; and the per-granule pore bookkeeping of §2.1.
//!
//! Porosity definition used everywhere (model.md §2.1): a granule with solid s, liquid l and pore gas g holds pore
//! liquid l_int = min(S_g·g, l) and surface liquid l_ext = l − l_int; its pore volume is P = l_int + g and its
//! porosity ε = P/(s + P). The envelope (solid + pore) volume s + P gives the granule diameter. ε depends only on
//! the ratios l/s and g/s, so splitting a newborn's liquid and gas in proportion to its solid keeps its porosity.
use super::config::GridConfig;

/// Size × porosity grid with cells flattened as `k = size * n_porosity + porosity`.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    /// Size-cell edges in m³, `edges[0] = 0`, length `n_size + 1`.
    pub edges: Vec<f64>,
    /// Pivot (representative) solid volume of each size cell, the cell mid-point.
    pub pivots: Vec<f64>,
    /// Porosity bin edges.
    pub porosity_edges: Vec<f64>,
    /// Porosity bin mid-points (used for empty cells and for the class of mechanistic kernels).
    pub porosity_mid: Vec<f64>,
}

impl Grid {
    pub fn new(cfg: &GridConfig) -> Self {
        let mut edges = Vec::with_capacity(cfg.n_size + 1);
        edges.push(0.0);
        for k in 0..cfg.n_size {
            edges.push(cfg.min_volume_m3 * cfg.ratio.powi(k as i32));
        }
        Self::from_edges(edges, cfg.porosity_edges.clone())
    }

    /// A grid from explicit size edges (starting at 0) and porosity edges.
    pub fn from_edges(edges: Vec<f64>, porosity_edges: Vec<f64>) -> Self {
        let pivots = edges.windows(2).map(|w| 0.5 * (w[0] + w[1])).collect();
        let porosity_mid = porosity_edges.windows(2).map(|w| 0.5 * (w[0] + w[1])).collect();
        Self {
            edges,
            pivots,
            porosity_edges,
            porosity_mid,
        }
    }

    pub fn n_size(&self) -> usize {
        self.pivots.len()
    }
    pub fn n_porosity(&self) -> usize {
        self.porosity_mid.len()
    }
    pub fn n_cells(&self) -> usize {
        self.n_size() * self.n_porosity()
    }
    pub fn cell(&self, size: usize, porosity: usize) -> usize {
        size * self.n_porosity() + porosity
    }
    /// Upper edge of the last size cell: births beyond it leave the grid (counted as lost).
    pub fn top_edge(&self) -> f64 {
        self.edges[self.n_size()]
    }
    /// A virtual pivot above the last one (geometric continuation) receiving the part of a cell-average or
    /// fixed-pivot lever that would go beyond the grid; that part is counted as lost.
    pub fn virtual_pivot(&self) -> f64 {
        let n = self.n_size();
        if n >= 2 && self.pivots[n - 2] > 0.0 {
            self.pivots[n - 1] * self.pivots[n - 1] / self.pivots[n - 2]
        } else {
            2.0 * self.pivots[n - 1]
        }
    }
    /// The size cell holding `v` (`edges[i] <= v < edges[i+1]`), or `None` at or beyond the top edge.
    pub fn size_cell(&self, v: f64) -> Option<usize> {
        if !(v < self.top_edge()) {
            return None;
        }
        let k = self.edges.partition_point(|&e| e <= v);
        Some(k.saturating_sub(1).min(self.n_size() - 1))
    }
    /// The porosity bin holding `eps`; porosities outside the edges go to the first or last bin.
    pub fn porosity_bin(&self, eps: f64) -> usize {
        let k = self.porosity_edges.partition_point(|&e| e <= eps);
        k.saturating_sub(1).min(self.n_porosity() - 1)
    }
}

/// Pore liquid l_int = min(S_g·g, l) (model.md §2.1), never negative.
pub fn pore_liquid(l: f64, g: f64, sg: f64) -> f64 {
    (sg * g).min(l).max(0.0)
}

/// Porosity ε = (l_int + g)/(s + l_int + g) of a granule (or of lumped totals: the formula is homogeneous).
pub fn porosity(s: f64, l: f64, g: f64, sg: f64) -> f64 {
    let p = pore_liquid(l, g, sg) + g.max(0.0);
    if s + p > 0.0 { p / (s + p) } else { 0.0 }
}

/// Pore gas g of a granule with solid `s`, liquid `l` and porosity `eps`: pore volume P = s·ε/(1−ε) holds
/// l_int = min(S_g g, l); saturated (l ≥ S_g g): P = (1+S_g) g, otherwise P = l + g (and g ≥ 0).
pub fn gas_for_porosity(s: f64, l: f64, eps: f64, sg: f64) -> f64 {
    let p = s * eps / (1.0 - eps);
    if l * (1.0 + sg) >= sg * p {
        p / (1.0 + sg)
    } else {
        (p - l).max(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn geometric_edges_and_midpoint_pivots() {
        let g = Grid::new(&GridConfig {
            min_volume_m3: 1.0,
            ratio: 2.0,
            n_size: 4,
            porosity_edges: vec![0.1, 0.5, 0.9],
        });
        assert_eq!(g.edges, vec![0.0, 1.0, 2.0, 4.0, 8.0]);
        assert_eq!(g.pivots, vec![0.5, 1.5, 3.0, 6.0]);
        assert_eq!(g.size_cell(1.0), Some(1));
        assert_eq!(g.size_cell(7.9), Some(3));
        assert_eq!(g.size_cell(8.0), None);
        assert_eq!(g.porosity_bin(0.05), 0);
        assert_eq!(g.porosity_bin(0.7), 1);
        assert!((g.virtual_pivot() - 12.0).abs() < 1e-12);
    }

    #[test]
    fn gas_for_porosity_inverts_porosity() {
        for &(s, l, eps, sg) in &[
            (1.0, 0.0, 0.4, 0.5),
            (1.0, 0.1, 0.4, 0.5),
            (1.0, 2.0, 0.3, 0.5),
            (2.0, 0.3, 0.6, 0.0),
        ] {
            let g = gas_for_porosity(s, l, eps, sg);
            assert!((porosity(s, l, g, sg) - eps).abs() < 1e-12, "{s} {l} {eps} {sg}");
        }
    }
}
