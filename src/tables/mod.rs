//! Kernel lookup tables over granule size × porosity, the reduced-order link between DEM and PBM.
//!
//! [`KernelTable`] is plain data (no polars): for every pair of classes `(a, b)` of a size × porosity grid it holds
//! the DEM collision count, the exposure, the collision-frequency coefficient `C_ab` and the empirical distribution
//! of normal impact speeds; for every class the impact frequency per particle (breakage) and its speed
//! distribution. Classes are flattened as `c = size_class * n_porosity + porosity_class`.
//!
//! Collision-frequency coefficient (model.md §3.1, [D]): with `n_ab` new a–b contacts observed during `T` in a DEM
//! volume `V` holding `N_a`, `N_b` particles, `C_ab = n_ab V / (T N_a N_b)` for `a ≠ b` and
//! `C_aa = 2 n_aa V / (T N_a²)` (m³/s). A PBM compartment of volume `V_c` holding `F_a`, `F_b` granules then sees
//! `C_ab F_a F_b / V_c` collisions per second.
//!
//! Submodules: [`aggregate`] (the only polars user: events → [`KernelTable`]), [`schema`] and [`io`] (the table as
//! two Parquet files), [`lookup`] (the PBM's query interface with coverage/support checks), [`surrogate`] (smooth
//! fit of `ln C` for low-count pairs and bounded extrapolation), [`config`], [`poisson`] (confidence intervals).
pub mod aggregate;
pub mod config;
pub mod error;
pub mod field;
pub mod io;
pub mod lookup;
pub mod merge;
pub mod poisson;
pub mod schema;
pub mod surrogate;

pub use aggregate::{AggregateInput, BinningReport, ElementRegion, ParticlePopulation, aggregate};
pub use config::AggregateConfig;
pub use error::TableError;
pub use field::{FallbackQuality, KernelField};
pub use io::{read_kernel_table, write_kernel_table};
pub use lookup::{CoverageReport, Granules, KernelLookup, LookupPolicy};
pub use surrogate::{SurrogateModel, SurrogateState};

/// `(4/3) π`, the factor of the sphere volume.
pub const FOUR_THIRDS_PI: f64 = 4.0 / 3.0 * std::f64::consts::PI;

/// Solid volume of a granule of radius `r` (m) and porosity `eps`: `(4/3) π r³ (1 − ε)` (m³). The aggregation
/// evaluates the same expression in the same order, so table binning and [`ClassGrid::locate`] agree bit for bit.
pub fn solid_volume(radius_m: f64, porosity: f64) -> f64 {
    FOUR_THIRDS_PI * radius_m * radius_m * radius_m * (1.0 - porosity)
}

/// Number of stored quantiles of each impact-speed distribution (p = 0, 1/(NQ-1), …, 1).
pub const N_QUANTILES: usize = 21;

/// The class grid of a table: edges in granule solid volume (m³, increasing) and in porosity (increasing in
/// (0, 1)).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ClassGrid {
    pub volume_edges_m3: Vec<f64>,
    pub porosity_edges: Vec<f64>,
}

impl ClassGrid {
    pub fn n_size(&self) -> usize {
        self.volume_edges_m3.len().saturating_sub(1)
    }
    pub fn n_porosity(&self) -> usize {
        self.porosity_edges.len().saturating_sub(1)
    }
    pub fn n_classes(&self) -> usize {
        self.n_size() * self.n_porosity()
    }
    pub fn class(&self, size: usize, porosity: usize) -> usize {
        size * self.n_porosity() + porosity
    }
    /// Size and porosity class of flattened class `c`.
    pub fn class_parts(&self, c: usize) -> (usize, usize) {
        let np = self.n_porosity().max(1);
        (c / np, c % np)
    }
    /// Number of unordered class pairs `(a, b)`, `a <= b`.
    pub fn n_pairs(&self) -> usize {
        let n = self.n_classes();
        n * (n + 1) / 2
    }
    /// Representative solid volume of a size class: the geometric mean of its edges (m³).
    pub fn volume_center(&self, size: usize) -> f64 {
        (self.volume_edges_m3[size] * self.volume_edges_m3[size + 1]).sqrt()
    }
    /// Representative porosity of a porosity class: the midpoint of its edges.
    pub fn porosity_center(&self, porosity: usize) -> f64 {
        0.5 * (self.porosity_edges[porosity] + self.porosity_edges[porosity + 1])
    }
    /// Size and porosity class of a granule, or how far outside the grid it lies.
    pub fn locate(&self, volume_m3: f64, porosity: f64) -> Result<(usize, usize), OutOfSupport> {
        let s = locate_1d(&self.volume_edges_m3, volume_m3, true);
        let p = locate_1d(&self.porosity_edges, porosity, false);
        match (s, p) {
            (Ok(s), Ok(p)) => Ok((s, p)),
            _ => Err(OutOfSupport {
                volume_m3,
                porosity,
                volume_factor: s.err().unwrap_or(1.0),
                porosity_distance: p.err().map_or(0.0, |d| d),
            }),
        }
    }
}

/// Index of the cell of `edges` holding `x` (the last edge belongs to the last cell); on failure the distance
/// outside: with `multiplicative` (volumes) the factor beyond the nearest edge (infinite for `x ≤ 0`), otherwise
/// (porosity) the absolute distance.
fn locate_1d(edges: &[f64], x: f64, multiplicative: bool) -> Result<usize, f64> {
    let n = edges.len();
    if n < 2 || !x.is_finite() {
        return Err(f64::INFINITY);
    }
    if x < edges[0] {
        let ratio = edges[0] > 0.0 && x > 0.0;
        return Err(match (multiplicative, ratio) {
            (true, true) => edges[0] / x,
            (true, false) => f64::INFINITY,
            (false, _) => edges[0] - x,
        });
    }
    if x > edges[n - 1] {
        return Err(if multiplicative {
            x / edges[n - 1]
        } else {
            x - edges[n - 1]
        });
    }
    let k = edges.partition_point(|&e| e <= x);
    Ok(k.saturating_sub(1).min(n - 2))
}

/// A query outside the table's support, and by how much.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error(
    "granule (solid volume {volume_m3:.3e} m3, porosity {porosity:.3}) lies outside the kernel table \
     (volume off by a factor {volume_factor:.3}, porosity by {porosity_distance:.3})"
)]
pub struct OutOfSupport {
    pub volume_m3: f64,
    pub porosity: f64,
    pub volume_factor: f64,
    pub porosity_distance: f64,
}

/// Statistics of one class pair `(a, b)` with `a <= b`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PairStats {
    /// Collisions observed.
    pub count: u64,
    /// Collision-frequency coefficient `C_ab` (m³/s), see module docs.
    pub collision_coeff_m3_s: f64,
    /// Poisson 95 % confidence interval of `C_ab`.
    pub coeff_lo_m3_s: f64,
    pub coeff_hi_m3_s: f64,
    /// Quantiles of the normal impact speed (m/s) at p = k/(N_QUANTILES-1).
    pub speed_quantiles_m_s: Vec<f64>,
    /// Enough collisions to trust (count ≥ the table's `min_count`, both classes populated).
    pub covered: bool,
    /// Particle-pair exposure `E_ab = T N_a N_b / V` (`a ≠ b`) or `T N_a² / (2V)` (`a = b`) in s/m³, so that
    /// `C_ab = count / E_ab`; 0 when a class holds no particles (then `C` and its interval are stored as 0).
    pub exposure_s_per_m3: f64,
    /// Collisions during which a liquid bridge formed.
    pub bridge_count: u64,
    /// Mean liquid-bridge volume over the collisions that formed one (m³; 0 if none).
    pub bridge_volume_mean_m3: f64,
    /// Surrogate prediction of `C_ab` (m³/s) at the classes' representative volumes and porosities; 0 when the
    /// table has no fitted surrogate.
    pub surrogate_coeff_m3_s: f64,
}

impl PairStats {
    /// Fraction of the collisions that formed a liquid bridge (0 without collisions).
    pub fn bridge_fraction(&self) -> f64 {
        if self.count == 0 {
            0.0
        } else {
            self.bridge_count as f64 / self.count as f64
        }
    }
}

/// Statistics of one class: impacts per particle per second (particle and wall impacts) and their speeds.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ClassStats {
    pub particles_mean: f64,
    pub impact_count: u64,
    pub impact_freq_per_s: f64,
    pub speed_quantiles_m_s: Vec<f64>,
    /// `impact_count ≥ min_count` and the class is populated.
    pub covered: bool,
    /// Particle–wall impacts of particles of this class (included in `impact_count`).
    pub wall_impact_count: u64,
    /// Wall impacts per particle per second.
    pub wall_impact_freq_per_s: f64,
    /// Quantiles of the wall-impact normal speed (m/s; zeros without wall impacts).
    pub wall_speed_quantiles_m_s: Vec<f64>,
}

/// A kernel table: grid, DEM volume and duration, per-pair and per-class statistics, provenance.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct KernelTable {
    pub grid: ClassGrid,
    pub dem_volume_m3: f64,
    pub dem_duration_s: f64,
    pub min_count: u64,
    /// Pairs stored for `a <= b`, index [`KernelTable::pair_index`].
    pub pairs: Vec<PairStats>,
    pub classes: Vec<ClassStats>,
    /// Provenance (DEM stage cache key, parameters, …).
    pub provenance: Vec<(String, String)>,
    /// Smooth fit of `ln C_ab` used to fill low-count pairs and for bounded extrapolation.
    pub surrogate: SurrogateState,
}

impl KernelTable {
    /// Index of the unordered pair `(a, b)` in `pairs` (upper triangle, row-major).
    pub fn pair_index(&self, a: usize, b: usize) -> usize {
        let n = self.grid.n_classes();
        let (a, b) = if a <= b { (a, b) } else { (b, a) };
        a * n - a * (a + 1) / 2 + b
    }
    pub fn pair(&self, a: usize, b: usize) -> &PairStats {
        &self.pairs[self.pair_index(a, b)]
    }
    /// `C_ab` in m³/s.
    pub fn collision_coeff(&self, a: usize, b: usize) -> f64 {
        self.pair(a, b).collision_coeff_m3_s
    }
    /// P(normal impact speed < u) for pair (a, b), from the stored empirical quantiles (linear between them).
    pub fn speed_cdf(&self, a: usize, b: usize, u: f64) -> f64 {
        quantile_cdf(&self.pair(a, b).speed_quantiles_m_s, u)
    }
    /// P(impact speed > u) for impacts of a particle of class `a`.
    pub fn impact_exceed(&self, a: usize, u: f64) -> f64 {
        1.0 - quantile_cdf(&self.classes[a].speed_quantiles_m_s, u)
    }

    /// An analytic table for tests and analytic studies: constant `C_ab = coeff`, impact frequency `f_imp` for every
    /// class and impact speeds uniform on `[0, u_max]`, every class covered, with the exact constant surrogate.
    pub fn uniform(grid: ClassGrid, coeff: f64, f_imp: f64, u_max: f64) -> Self {
        let n = grid.n_classes();
        let q: Vec<f64> = (0..N_QUANTILES)
            .map(|k| u_max * k as f64 / (N_QUANTILES - 1) as f64)
            .collect();
        let pairs = (0..n * (n + 1) / 2)
            .map(|_| PairStats {
                count: 1000,
                collision_coeff_m3_s: coeff,
                coeff_lo_m3_s: coeff,
                coeff_hi_m3_s: coeff,
                speed_quantiles_m_s: q.clone(),
                covered: true,
                exposure_s_per_m3: if coeff > 0.0 { 1000.0 / coeff } else { 0.0 },
                bridge_count: 0,
                bridge_volume_mean_m3: 0.0,
                surrogate_coeff_m3_s: 0.0,
            })
            .collect();
        let classes = (0..n)
            .map(|_| ClassStats {
                particles_mean: 1.0,
                impact_count: 1000,
                impact_freq_per_s: f_imp,
                speed_quantiles_m_s: q.clone(),
                covered: true,
                wall_impact_count: 0,
                wall_impact_freq_per_s: 0.0,
                wall_speed_quantiles_m_s: vec![0.0; N_QUANTILES],
            })
            .collect();
        Self {
            grid,
            dem_volume_m3: 1.0,
            dem_duration_s: 1.0,
            min_count: 1,
            pairs,
            classes,
            provenance: Vec::new(),
            surrogate: constant_surrogate(coeff, n * (n + 1) / 2),
        }
    }
}

/// The intercept-only surrogate `C = coeff` of an analytic table (exact, so its cross-validated error is 0);
/// [`SurrogateState::Off`] for `coeff ≤ 0`, which has no logarithm.
fn constant_surrogate(coeff: f64, n_train: usize) -> SurrogateState {
    if coeff > 0.0 {
        SurrogateState::Fitted(SurrogateModel {
            features: Vec::new(),
            coefficients: Vec::new(),
            intercept: coeff.ln(),
            n_train,
            folds: 5,
            cv_rmse_ln: 0.0,
            diameter_exponent: 0.0,
        })
    } else {
        SurrogateState::Off
    }
}

/// Relative half-width over which tied quantiles are spread in [`quantile_cdf`].
pub const TIE_SPREAD: f64 = 0.05;

/// Empirical CDF from quantiles `q[k]` at `p_k = k/(m-1)`, linear between them; 0 below the first, 1 above the
/// last. Tied quantiles (a class pair with few impacts, or a speed that repeats) would make the CDF jump, and with it
/// the mechanistic aggregation kernel Ψ_ab = P(u < u_crit) as the granules' liquid layer moves u_crit across the
/// tied speed: a discontinuous PBM right-hand side on which Newton diverges at any step size. A run of `r > 1` equal
/// values `v` is therefore spread evenly over `v(1 ± TIE_SPREAD)`, kept within a third of the gap to the
/// neighbouring values so that the points stay strictly increasing; the CDF is then continuous (and piecewise
/// linear) wherever the quantiles are positive, and unchanged where they are distinct.
pub fn quantile_cdf(q: &[f64], u: f64) -> f64 {
    let m = q.len();
    if m == 0 {
        return 0.0;
    }
    if m == 1 {
        // One impact speed: a ramp over v(1 ± TIE_SPREAD).
        let (lo, hi) = (q[0] * (1.0 - TIE_SPREAD), q[0] * (1.0 + TIE_SPREAD));
        return if u < lo {
            0.0
        } else if u >= hi {
            1.0
        } else {
            (u - lo) / (hi - lo)
        };
    }
    // Position of point k after spreading its run of ties.
    let x = |k: usize| -> f64 {
        let v = q[k];
        let (mut i, mut j) = (k, k + 1);
        while i > 0 && q[i - 1] == v {
            i -= 1;
        }
        while j < m && q[j] == v {
            j += 1;
        }
        if j - i == 1 {
            return v;
        }
        let mut lo = v - TIE_SPREAD * v.abs();
        let mut hi = v + TIE_SPREAD * v.abs();
        if i > 0 {
            lo = lo.max(v - (v - q[i - 1]) / 3.0);
        }
        if j < m {
            hi = hi.min(v + (q[j] - v) / 3.0);
        }
        lo + (hi - lo) * (k - i) as f64 / (j - i - 1) as f64
    };
    if u < x(0) {
        return 0.0;
    }
    if u >= x(m - 1) {
        return 1.0;
    }
    // Largest k with x(k) <= u (x is non-decreasing: strictly where the quantiles are positive).
    let (mut lo_k, mut hi_k) = (0, m - 1);
    while hi_k - lo_k > 1 {
        let mid = (lo_k + hi_k) / 2;
        if x(mid) <= u {
            lo_k = mid;
        } else {
            hi_k = mid;
        }
    }
    let (a, b) = (x(lo_k), x(lo_k + 1));
    let frac = if b > a { (u - a) / (b - a) } else { 1.0 };
    (lo_k as f64 + frac) / (m - 1) as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn pair_index_is_a_bijection_on_the_upper_triangle() {
        let g = ClassGrid {
            volume_edges_m3: vec![1.0, 2.0, 4.0, 8.0],
            porosity_edges: vec![0.2, 0.35, 0.5],
        };
        let t = KernelTable::uniform(g, 1.0, 1.0, 1.0);
        let n = t.grid.n_classes();
        let mut seen = vec![false; t.pairs.len()];
        for a in 0..n {
            for b in a..n {
                let k = t.pair_index(a, b);
                assert!(!seen[k]);
                seen[k] = true;
                assert_eq!(k, t.pair_index(b, a));
            }
        }
        assert!(seen.iter().all(|&s| s));
    }
    #[test]
    fn cdf_of_tied_quantiles_is_continuous_and_monotone() {
        // Ties inside, at the top, and a single-impact pair: no jump larger than the slope allows.
        for q in [
            vec![0.1, 0.2, 0.2, 0.2, 0.5],
            vec![0.1, 0.3, 0.3],
            vec![0.4, 0.4, 0.4, 0.4],
            vec![0.25],
        ] {
            let n = 200_000;
            let mut prev = quantile_cdf(&q, 0.0);
            let mut max_jump: f64 = 0.0;
            for k in 1..=n {
                let u = 0.6 * k as f64 / n as f64;
                let c = quantile_cdf(&q, u);
                assert!(c >= prev - 1e-15, "{q:?}: not monotone at {u}");
                max_jump = max_jump.max(c - prev);
                prev = c;
            }
            assert!(max_jump < 1e-3, "{q:?}: jump {max_jump}");
            assert_eq!(prev, 1.0);
        }
        // Distinct quantiles are untouched; a tied run keeps its probability mass around the tied speed.
        assert!((quantile_cdf(&[0.1, 0.2, 0.3, 0.3], 0.15) - 0.5 / 3.0).abs() < 1e-12);
        let q = [0.1, 0.2, 0.2, 0.2, 0.5];
        assert!((quantile_cdf(&q, 0.2 * (1.0 - TIE_SPREAD)) - 0.25).abs() < 1e-12);
        assert!((quantile_cdf(&q, 0.2 * (1.0 + TIE_SPREAD)) - 0.75).abs() < 1e-12);
    }

    #[test]
    fn cdf_of_uniform_quantiles() {
        let q: Vec<f64> = (0..N_QUANTILES).map(|k| k as f64 / 20.0).collect();
        assert!((quantile_cdf(&q, 0.37) - 0.37).abs() < 1e-12);
        assert_eq!(quantile_cdf(&q, -1.0), 0.0);
        assert_eq!(quantile_cdf(&q, 2.0), 1.0);
    }
    #[test]
    fn locate_reports_distance_outside() {
        let g = ClassGrid {
            volume_edges_m3: vec![1.0, 2.0, 4.0],
            porosity_edges: vec![0.2, 0.5],
        };
        assert_eq!(g.locate(3.0, 0.3), Ok((1, 0)));
        assert_eq!(g.locate(4.0, 0.5), Ok((1, 0)));
        let e = g.locate(8.0, 0.3).unwrap_err();
        assert!((e.volume_factor - 2.0).abs() < 1e-12);
        assert_eq!(e.porosity_distance, 0.0);
        let e = g.locate(0.25, 0.6).unwrap_err();
        assert!((e.volume_factor - 4.0).abs() < 1e-12);
        assert!((e.porosity_distance - 0.1).abs() < 1e-12);
        assert_eq!(g.locate(-1.0, 0.3).unwrap_err().volume_factor, f64::INFINITY);
    }
}
