//! Surrogate of the collision-frequency coefficient: ordinary least squares (linfa-linear `LinearRegression`) of
//! `ln C_ab` on symmetric features of the partners' solid volumes and porosities, fitted on the covered pairs at
//! their classes' representative points (geometric-mean volume, mid porosity):
//!
//! `ln C = β₀ + β₁ ln(v_a + v_b) + β₂ ln(v_a v_b) + β₃ ln(v_a^{1/3} + v_b^{1/3}) + β₄ (ε_a + ε_b) + β₅ (ε_a − ε_b)²`
//!
//! so the common kernel shapes are represented exactly: constant, sum/Golovin `(v_a + v_b)^γ`, product
//! `(v_a v_b)^γ`, and collision cross-section `(d_a + d_b)^k` times size power laws (model.md §3.1 and the
//! empirical `β₀ (V + V′)^γ` kernel kept in R1). Features that are constant or linearly dependent on the
//! training set are never used (Gram–Schmidt on the centred columns). Features enter by forward selection on the
//! cross-validated error ([`fit`]), so only those that improve held-out predictions are kept. The fit is unweighted
//! (covered pairs all have `count ≥ min_count`, so their `ln C` noise is at most `1/√min_count`).
//!
//! **Physics prior.** The model is fitted to `ln C − k ln(v_a^{1/3} + v_b^{1/3})`, i.e. relative to the
//! collision cross-section law `C ∝ (d_a + d_b)^k` (hard-sphere kinetic theory: the collision frequency of a pair
//! is `π σ_ab² g_ab` times a mean relative speed, σ_ab = (d_a + d_b)/2; Chapman & Cowling 1970, Jenkins & Savage
//! 1983 for granular flows). `k` is the aggregate parameter
//! `surrogate.diameter_exponent`, default
//! [`DEFAULT_DIAMETER_EXPONENT`] = 2; `k = 0` is the plain fit. Forward selection still adds `ln(v_a^{1/3} +
//! v_b^{1/3})` when the data resolve another exponent, so a wide table fits its own law; a table over a narrow
//! size range (a feed-only DEM run, whose few classes cannot resolve any size dependence) then extrapolates along
//! the cross-section law instead of as a constant, which would stop large granules growing. On the quickstart's
//! refreshed tables (granules 0.3–2 mm) the fitted exponent of `d_a + d_b` is 2.1.
//!
//! Quality: `k`-fold cross validation (pair `i` of the training set in fold `i mod k`), reporting the RMSE of the
//! held-out `ln C` predictions of the selected model; stored in the table metadata. The surrogate fills low-count
//! pairs and serves bounded extrapolation in the PBM lookup.
use super::KernelTable;
use linfa::prelude::*;
use linfa_linear::LinearRegression;
use ndarray::{Array1, Array2, Axis};

/// One regressor of the surrogate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Feature {
    /// `ln(v_a + v_b)`
    LnVolumeSum,
    /// `ln(v_a v_b)`
    LnVolumeProduct,
    /// `ln(v_a^{1/3} + v_b^{1/3})` (diameter sum up to a constant)
    LnDiameterSum,
    /// `ε_a + ε_b`
    PorositySum,
    /// `(ε_a − ε_b)²`
    PorosityDiffSq,
}

impl Feature {
    pub const ALL: [Feature; 5] = [
        Feature::LnVolumeSum,
        Feature::LnVolumeProduct,
        Feature::LnDiameterSum,
        Feature::PorositySum,
        Feature::PorosityDiffSq,
    ];

    pub fn eval(self, v_a: f64, eps_a: f64, v_b: f64, eps_b: f64) -> f64 {
        match self {
            Feature::LnVolumeSum => (v_a + v_b).ln(),
            Feature::LnVolumeProduct => v_a.ln() + v_b.ln(),
            Feature::LnDiameterSum => (v_a.cbrt() + v_b.cbrt()).ln(),
            Feature::PorositySum => eps_a + eps_b,
            Feature::PorosityDiffSq => (eps_a - eps_b) * (eps_a - eps_b),
        }
    }
}

/// A fitted surrogate `C(v_a, ε_a, v_b, ε_b) = exp(intercept + Σ_k coefficients[k] · features[k](…))`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SurrogateModel {
    pub features: Vec<Feature>,
    #[serde(with = "super::io::exact_f64_vec")]
    pub coefficients: Vec<f64>,
    #[serde(with = "super::io::exact_f64")]
    pub intercept: f64,
    /// Covered pairs it was fitted on.
    pub n_train: usize,
    pub folds: u32,
    /// Cross-validated root-mean-square error of `ln C` (dimensionless; ≈ relative error of `C`).
    #[serde(with = "super::io::exact_f64")]
    pub cv_rmse_ln: f64,
    /// Exponent `k` of the prior `(v_a^{1/3} + v_b^{1/3})^k` the features are fitted relative to (0: none).
    #[serde(default)]
    pub diameter_exponent: f64,
}

impl SurrogateModel {
    /// Predicted `C` (m³/s) for granules of solid volumes `v_a`, `v_b` (m³, > 0) and porosities `eps_a`, `eps_b`.
    pub fn predict(&self, v_a: f64, eps_a: f64, v_b: f64, eps_b: f64) -> f64 {
        let z: f64 = self
            .features
            .iter()
            .zip(&self.coefficients)
            .map(|(f, c)| c * f.eval(v_a, eps_a, v_b, eps_b))
            .sum();
        let prior = prior(self.diameter_exponent, &[v_a, eps_a, v_b, eps_b]);
        (self.intercept + z + prior).exp()
    }
}

/// Whether a table carries a usable surrogate, and if not, why.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "state", rename_all = "snake_case")]
pub enum SurrogateState {
    /// Disabled in the configuration.
    Off,
    /// Not enough covered pairs to fit and cross-validate.
    TooFewPairs {
        covered: usize,
        required: usize,
    },
    /// The least-squares problem of a cross-validation fold was singular.
    Singular {
        covered: usize,
    },
    Fitted(SurrogateModel),
}

impl SurrogateState {
    pub fn model(&self) -> Option<&SurrogateModel> {
        if let SurrogateState::Fitted(m) = self {
            Some(m)
        } else {
            None
        }
    }
}

/// Relative reduction of the cross-validated RMSE a feature must bring to enter the model.
pub const MIN_CV_GAIN: f64 = 0.02;

pub use super::config::DEFAULT_DIAMETER_EXPONENT;

/// `k ln(v_a^{1/3} + v_b^{1/3})`, the prior's contribution to `ln C` at a point (0 for `k = 0`).
fn prior(k: f64, point: &[f64; 4]) -> f64 {
    if k == 0.0 {
        0.0
    } else {
        k * Feature::LnDiameterSum.eval(point[0], point[1], point[2], point[3])
    }
}

/// Fits the surrogate to the covered pairs of `table`: forward selection over [`Feature::ALL`] starting from the
/// intercept-only (constant-kernel) model, adding at each step the linearly independent feature with the lowest
/// `folds`-fold cross-validated RMSE of `ln C`, as long as it lowers that RMSE by at least [`MIN_CV_GAIN`]
/// (relative). Parsimony keeps extrapolation stable on narrow grids where the log-volume features are nearly
/// collinear.
pub fn fit(table: &KernelTable, folds: u32, diameter_exponent: f64) -> SurrogateState {
    let n = table.grid.n_classes();
    let mut points = Vec::new();
    let mut y = Vec::new();
    for a in 0..n {
        for b in a..n {
            let p = table.pair(a, b);
            if p.covered && p.collision_coeff_m3_s > 0.0 {
                points.push(representative_point(table, a, b));
                y.push(p.collision_coeff_m3_s.ln());
            }
        }
    }
    fit_monotone(&points, y, folds, diameter_exponent, true)
}

/// The forward-selection fit of [`fit`] for any positive quantity: `ln_y[i]` is the logarithm of the value
/// observed at `points[i] = [v_a, ε_a, v_b, ε_b]` (a class statistic passes `[v, ε, v, ε]`; features that are
/// constant or collinear there are skipped), fitted relative to the prior `(v_a^{1/3} + v_b^{1/3})^diameter_exponent`.
/// The result predicts `exp(ln y)`.
///
/// With a prior (`diameter_exponent ≠ 0`) the plain fit (no prior) is selected too, and replaces the prior's
/// model only when its cross-validated RMSE is lower by [`MIN_CV_GAIN`] (and by more than round-off): data that resolve another law (e.g. a
/// pure volume-sum kernel) keep it, data that cannot tell keep the prior.
pub fn fit_points(points: &[[f64; 4]], y: Vec<f64>, folds: u32, diameter_exponent: f64) -> SurrogateState {
    fit_monotone(points, y, folds, diameter_exponent, false)
}

/// [`fit_points`], with `monotone`: only models whose value never falls as either partner grows
/// ([`is_monotone`]) are admitted (the collision coefficient of a pair: a larger partner has a larger
/// cross-section, and no collision mechanism makes a larger granule meet a given partner less often).
fn fit_monotone(
    points: &[[f64; 4]],
    y: Vec<f64>,
    folds: u32,
    diameter_exponent: f64,
    monotone: bool,
) -> SurrogateState {
    let with_prior = select(points, &y, folds, diameter_exponent, monotone);
    if diameter_exponent == 0.0 {
        return with_prior;
    }
    match (with_prior, select(points, &y, folds, 0.0, monotone)) {
        (SurrogateState::Fitted(p), SurrogateState::Fitted(q))
            if q.cv_rmse_ln + 1e-9 < p.cv_rmse_ln * (1.0 - MIN_CV_GAIN) =>
        {
            SurrogateState::Fitted(q)
        }
        (p, _) => p,
    }
}

/// Forward selection relative to one prior exponent (see [`fit_points`]).
fn select(points: &[[f64; 4]], y: &[f64], folds: u32, diameter_exponent: f64, monotone: bool) -> SurrogateState {
    let k = folds.max(2) as usize;
    let m = points.len();
    let y = Array1::from_iter(y.iter().zip(points).map(|(y, p)| y - prior(diameter_exponent, p)));
    let Some(mut best) = cross_validate(points, &y, &[], k) else {
        return SurrogateState::TooFewPairs {
            covered: m,
            required: required_pairs(0, k),
        };
    };
    let mut selected: Vec<Feature> = Vec::new();
    while best > 1e-12 {
        let mut round: Option<(Feature, f64)> = None;
        for f in Feature::ALL.into_iter().filter(|f| !selected.contains(f)) {
            let mut trial = selected.clone();
            trial.push(f);
            if !independent(points, &trial) {
                continue;
            }
            if monotone
                && !least_squares(&design(points, &trial), &y)
                    .is_some_and(|(c, _)| is_monotone(&trial, c.as_slice().unwrap_or(&[]), diameter_exponent))
            {
                continue;
            }
            if let Some(cv) = cross_validate(points, &y, &trial, k)
                && round.is_none_or(|(_, b)| cv < b)
            {
                round = Some((f, cv));
            }
        }
        match round {
            Some((f, cv)) if cv < best * (1.0 - MIN_CV_GAIN) => {
                selected.push(f);
                best = cv;
            }
            _ => break,
        }
    }
    let Some((c, b0)) = least_squares(&design(points, &selected), &y) else {
        return SurrogateState::Singular { covered: m };
    };
    SurrogateState::Fitted(SurrogateModel {
        features: selected,
        coefficients: c.to_vec(),
        intercept: b0,
        n_train: m,
        folds: k as u32,
        cv_rmse_ln: best,
        diameter_exponent,
    })
}

/// Whether `exp(Σ c_k f_k + k_prior ln(d_a + d_b))` never decreases as one partner's volume grows at fixed
/// porosities: `∂ ln C / ∂ ln v_a = β_sum s + β_prod + (β_diam + k_prior) t / 3 ≥ 0` with `s = v_a / (v_a + v_b)`
/// and `t = d_a / (d_a + d_b)`, checked over volume ratios `e^±60` (every grid's range; by symmetry for `v_b`
/// too).
pub fn is_monotone(features: &[Feature], coefficients: &[f64], diameter_exponent: f64) -> bool {
    let beta = |f: Feature| {
        features
            .iter()
            .zip(coefficients)
            .filter(|(g, _)| **g == f)
            .map(|(_, c)| *c)
            .sum::<f64>()
    };
    let (b_sum, b_prod) = (beta(Feature::LnVolumeSum), beta(Feature::LnVolumeProduct));
    let b_diam = beta(Feature::LnDiameterSum) + diameter_exponent;
    (-600..=600).all(|i| {
        let r = (f64::from(i) / 10.0).exp();
        let (s, t) = (r / (1.0 + r), r.cbrt() / (1.0 + r.cbrt()));
        b_sum * s + b_prod + b_diam * t / 3.0 >= -1e-12
    })
}

/// `k`-fold cross-validated RMSE of `ln C` for a feature set (pair `i` in fold `i mod k`); `None` when a training
/// fold has fewer than `p + 2` points or its least-squares problem is singular.
fn cross_validate(points: &[[f64; 4]], y: &Array1<f64>, features: &[Feature], k: usize) -> Option<f64> {
    let m = points.len();
    if m < required_pairs(features.len(), k) {
        return None;
    }
    let x = design(points, features);
    let mut sq = 0.0;
    for fold in 0..k {
        let train: Vec<usize> = (0..m).filter(|i| i % k != fold).collect();
        let (c, b0) = least_squares(&x.select(Axis(0), &train), &y.select(Axis(0), &train))?;
        for i in (0..m).filter(|i| i % k == fold) {
            let pred = b0 + x.row(i).dot(&c);
            sq += (pred - y[i]) * (pred - y[i]);
        }
    }
    Some((sq / m as f64).sqrt())
}

/// Sets every pair's `surrogate_coeff_m3_s` from the table's surrogate (0 without one).
pub fn fill(table: &mut KernelTable) {
    let n = table.grid.n_classes();
    for a in 0..n {
        for b in a..n {
            let c = match table.surrogate.model() {
                Some(m) => {
                    let [va, ea, vb, eb] = representative_point(table, a, b);
                    m.predict(va, ea, vb, eb)
                }
                None => 0.0,
            };
            let k = table.pair_index(a, b);
            table.pairs[k].surrogate_coeff_m3_s = c;
        }
    }
}

/// `[v_a, ε_a, v_b, ε_b]` at the classes' representative points.
pub(crate) fn representative_point(table: &KernelTable, a: usize, b: usize) -> [f64; 4] {
    let g = &table.grid;
    let (sa, pa) = g.class_parts(a);
    let (sb, pb) = g.class_parts(b);
    [
        g.volume_center(sa),
        g.porosity_center(pa),
        g.volume_center(sb),
        g.porosity_center(pb),
    ]
}

/// Smallest training set for which every cross-validation training fold has at least `p + 2` points.
fn required_pairs(p: usize, k: usize) -> usize {
    (1..)
        .find(|&m: &usize| m - m.div_ceil(k) >= p + 2)
        .unwrap_or(usize::MAX)
}

fn design(points: &[[f64; 4]], features: &[Feature]) -> Array2<f64> {
    Array2::from_shape_fn((points.len(), features.len()), |(i, j)| {
        let [va, ea, vb, eb] = points[i];
        features[j].eval(va, ea, vb, eb)
    })
}

/// Whether the features' centred columns are non-constant and linearly independent on the training points
/// (Gram–Schmidt, relative tolerance 1e-8).
fn independent(points: &[[f64; 4]], features: &[Feature]) -> bool {
    let mut basis: Vec<Array1<f64>> = Vec::new();
    for &f in features {
        let mut col = design(points, &[f]).column(0).to_owned();
        let Some(mean) = col.mean() else { return false };
        col -= mean;
        let norm0 = col.dot(&col).sqrt();
        if !(norm0.is_finite() && norm0 > 1e-12 * (1.0 + mean.abs()) * (points.len() as f64).sqrt()) {
            return false;
        }
        for q in &basis {
            let r = col.dot(q);
            col.scaled_add(-r, q);
        }
        let norm = col.dot(&col).sqrt();
        if norm <= 1e-8 * norm0 {
            return false;
        }
        basis.push(col / norm);
    }
    true
}

/// OLS with intercept on centred columns (better conditioned), returning `(coefficients, intercept)` in the raw
/// feature space; `None` when linfa reports a singular problem or the result is not finite.
fn least_squares(x: &Array2<f64>, y: &Array1<f64>) -> Option<(Array1<f64>, f64)> {
    if x.ncols() == 0 {
        return y.mean().map(|mean| (Array1::zeros(0), mean));
    }
    let means = x.mean_axis(Axis(0))?;
    let xc = x - &means;
    let model = LinearRegression::new().fit(&Dataset::new(xc, y.clone())).ok()?;
    let c = model.params().clone();
    let b0 = model.intercept() - c.dot(&means);
    (c.iter().all(|v| v.is_finite()) && b0.is_finite()).then_some((c, b0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tables::{ClassGrid, KernelTable};

    /// A table whose every pair holds `C = c0 (v_a + v_b)^γ · noise(a, b)` at the representative points.
    fn power_law_table(gamma: f64, noise: impl Fn(usize, usize) -> f64) -> KernelTable {
        let grid = ClassGrid {
            volume_edges_m3: (0..=8).map(|k| 1e-12 * 2f64.powi(k)).collect(),
            porosity_edges: vec![0.2, 0.35, 0.5],
        };
        let mut t = KernelTable::uniform(grid, 1.0, 1.0, 1.0);
        let n = t.grid.n_classes();
        for a in 0..n {
            for b in a..n {
                let [va, _, vb, _] = representative_point(&t, a, b);
                let k = t.pair_index(a, b);
                t.pairs[k].collision_coeff_m3_s = 3e-3 * (va + vb).powf(gamma) * noise(a, b);
            }
        }
        t
    }

    #[test]
    fn recovers_a_power_law_in_the_volume_sum() {
        let gamma = 0.7;
        let t = power_law_table(gamma, |_, _| 1.0);
        let SurrogateState::Fitted(m) = fit(&t, 5, 0.0) else {
            panic!("not fitted: {:?}", fit(&t, 5, 0.0))
        };
        assert_eq!(m.n_train, t.pairs.len());
        assert!(m.cv_rmse_ln < 1e-9, "cv rmse {}", m.cv_rmse_ln);
        assert_eq!(m.features, vec![Feature::LnVolumeSum]);
        assert!((m.coefficients[0] - gamma).abs() < 1e-9);
        // Exact law recovered off the grid points too (extrapolation by a factor 2 beyond the last edge).
        for (va, vb) in [(3e-12, 7e-11), (5.12e-10, 5.12e-10), (1.3e-12, 2e-12)] {
            let want = 3e-3 * f64::powf(va + vb, gamma);
            let got = m.predict(va, 0.3, vb, 0.45);
            assert!((got / want - 1.0).abs() < 1e-8, "{got} vs {want}");
        }
    }

    #[test]
    fn cv_error_reflects_noise_level() {
        // Deterministic pseudo-random multiplicative scatter with ln-noise RMS 0.05 (0.05 √2 sin(·)).
        let noise = |a: usize, b: usize| (0.05 * 2f64.sqrt() * (12.9898 * a as f64 + 78.233 * b as f64).sin()).exp();
        let t = power_law_table(1.0, noise);
        let m = fit(&t, 5, 0.0).model().cloned().unwrap();
        assert!(m.cv_rmse_ln > 0.035 && m.cv_rmse_ln < 0.07, "cv rmse {}", m.cv_rmse_ln);
        let mut t = t;
        t.surrogate = SurrogateState::Fitted(m.clone());
        fill(&mut t);
        let p = t.pair(3, 10);
        assert!((p.surrogate_coeff_m3_s / p.collision_coeff_m3_s).ln().abs() < 0.15);
    }

    /// A table of `sizes` volume classes (ratio 2 from 8e-12 m³, one porosity class) holding
    /// `C = 1e-7 (d_a + d_b)^k / (2 d_0)^k · noise`, d = v^{1/3}.
    fn diameter_law_table(sizes: i32, k: f64, noise: impl Fn(usize, usize) -> f64) -> KernelTable {
        let grid = ClassGrid {
            volume_edges_m3: (0..=sizes).map(|j| 8e-12 * 2f64.powi(j)).collect(),
            porosity_edges: vec![0.3, 0.6],
        };
        let mut t = KernelTable::uniform(grid, 1.0, 1.0, 1.0);
        let n = t.grid.n_classes();
        for a in 0..n {
            for b in a..n {
                let [va, _, vb, _] = representative_point(&t, a, b);
                let j = t.pair_index(a, b);
                t.pairs[j].collision_coeff_m3_s = law(k, va, vb) * noise(a, b);
            }
        }
        t
    }

    fn law(k: f64, va: f64, vb: f64) -> f64 {
        1e-7 * ((va.cbrt() + vb.cbrt()) / (2.0 * 8e-12f64.cbrt())).powf(k)
    }

    /// A feed-only table (3 size classes, ±10 % scatter) cannot resolve a size dependence: without the prior the
    /// fit picks a spurious law and is off by more than 40 % for a small–large pair of granules 64× the largest
    /// class volume; with the prior it extrapolates along (d_a + d_b)² within 25 % of the true law (exponent 2.1).
    #[test]
    fn the_cross_section_prior_extrapolates_a_narrow_table() {
        let noise = |a: usize, b: usize| 1.0 + 0.1 * (12.9898 * a as f64 + 78.233 * b as f64).sin();
        let t = diameter_law_table(3, 2.1, noise);
        let plain = fit(&t, 5, 0.0).model().cloned().unwrap();
        let prior = fit(&t, 5, DEFAULT_DIAMETER_EXPONENT).model().cloned().unwrap();
        // The plain fit finds a spurious product law on 6 noisy pairs (CV 0.042); the prior alone does better.
        assert_eq!(prior.diameter_exponent, DEFAULT_DIAMETER_EXPONENT);
        assert!(
            prior.features.is_empty(),
            "narrow table: the prior alone, got {:?}",
            prior.features
        );
        assert!(prior.cv_rmse_ln < plain.cv_rmse_ln);
        let (vs, vl) = (1.1e-11, 64.0 * 4e-11);
        let want = law(2.1, vs, vl);
        let p0 = plain.predict(vs, 0.45, vl, 0.45);
        assert!((p0 / want - 1.0).abs() > 0.4, "no prior: {p0:.3e} vs {want:.3e}");
        for (va, vb) in [(vs, vl), (vl, vl)] {
            let (want, p2) = (law(2.1, va, vb), prior.predict(va, 0.45, vb, 0.45));
            assert!((p2 / want - 1.0).abs() < 0.25, "prior: {p2:.3e} vs {want:.3e}");
        }
    }

    /// On a wide exact table the data decide: the fit adds `ln(d_a + d_b)` and recovers exponent 2.6 exactly.
    #[test]
    fn a_wide_table_overrides_the_prior() {
        let t = diameter_law_table(8, 2.6, |_, _| 1.0);
        let m = fit(&t, 5, DEFAULT_DIAMETER_EXPONENT).model().cloned().unwrap();
        assert_eq!(m.features, vec![Feature::LnDiameterSum]);
        assert!((m.coefficients[0] - 0.6).abs() < 1e-9, "{:?}", m.coefficients);
        for (va, vb) in [(3e-12, 7e-9), (4e-9, 4e-9)] {
            assert!((m.predict(va, 0.4, vb, 0.4) / law(2.6, va, vb) - 1.0).abs() < 1e-9);
        }
    }

    #[test]
    fn too_few_pairs_is_reported() {
        let mut t = power_law_table(1.0, |_, _| 1.0);
        for (k, p) in t.pairs.iter_mut().enumerate() {
            p.covered = k < 2;
        }
        assert!(matches!(
            fit(&t, 5, DEFAULT_DIAMETER_EXPONENT),
            SurrogateState::TooFewPairs {
                covered: 2,
                required: 3
            }
        ));
    }

    /// The seven covered near-diagonal pairs of a refresh table (size ratio ≤ 4) whose unconstrained surrogate
    /// kept `ln(v_a v_b)` −42.9, `ln(v_a + v_b)` −48.7, `ln(d_a + d_b)` +404.5 and predicted C(class 0, class 7) =
    /// 7.4e7 m³/s, stalling the PBM: that model is not monotone; the pair fit now only admits monotone ones and
    /// extrapolates to the measured order of magnitude.
    #[test]
    fn the_pair_surrogate_is_monotone_and_extrapolates_a_narrow_table_sanely() {
        let bad = [Feature::LnVolumeProduct, Feature::LnVolumeSum, Feature::LnDiameterSum];
        assert!(!is_monotone(&bad, &[-42.87, -48.72, 404.51], 0.0));
        assert!(is_monotone(&[], &[], DEFAULT_DIAMETER_EXPONENT));
        assert!(!is_monotone(
            &[Feature::LnVolumeProduct],
            &[-0.1],
            DEFAULT_DIAMETER_EXPONENT
        ));
        let v = |k: i32| 2e-12 * 2f64.powf(f64::from(k) + 0.5);
        let pairs = [
            (2, 2, 2.650768613304091e-8),
            (2, 3, 2.7421744275559564e-8),
            (2, 4, 3.088950574498635e-8),
            (3, 3, 3.309520860843396e-8),
            (3, 4, 3.176779175225456e-8),
            (3, 5, 3.7324040819511626e-8),
            (4, 4, 4.963390003293428e-8),
        ];
        let points: Vec<[f64; 4]> = pairs.iter().map(|&(a, b, _)| [v(a), 0.45, v(b), 0.45]).collect();
        let y: Vec<f64> = pairs.iter().map(|p: &(i32, i32, f64)| p.2.ln()).collect();
        for k in [0.0, DEFAULT_DIAMETER_EXPONENT] {
            let m = fit_monotone(&points, y.clone(), 5, k, true).model().cloned().unwrap();
            assert!(is_monotone(&m.features, &m.coefficients, m.diameter_exponent), "{m:?}");
            for (a, b) in [(0, 7), (0, 6), (1, 7), (7, 7)] {
                let c = m.predict(v(a), 0.45, v(b), 0.45);
                assert!(c > 1e-9 && c < 1e-6, "C({a}, {b}) = {c:e}: {m:?}");
            }
        }
    }
}
