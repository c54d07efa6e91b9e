//! A kernel table resolved onto the cells of a PBM grid: every cell pair gets a collision-frequency coefficient
//! and an impact-speed distribution, every cell an impact frequency and impact-speed distribution, each either
//! **measured** (a covered table entry) or **surrogate** (a fitted power law), never a silent zero.
//!
//! Rules, for PBM cells at `(v, ε)` (pivot solid volume, bin mid porosity):
//! 1. both cells inside the table grid and their class pair covered → the table's `C_ab` and speed quantiles;
//! 2. otherwise → the table's `ln C` surrogate ([`super::surrogate`]), and a speed distribution of the pooled
//!    measured shape scaled by a fitted median: `P(u < x) = Q̄(x / ũ(v_a, ε_a, v_b, ε_b))`, where `Q̄` is the
//!    count-weighted mean of the covered pairs' quantile functions divided by their medians (a mean of quantile
//!    functions is a quantile function) and `ln ũ` is fitted by the same cross-validated forward selection as
//!    `ln C` (power laws in the volumes and the diameter sum, linear in porosity: relative impact speeds in a
//!    shear flow scale with the granules' size, γ̇ (d_a + d_b)/2);
//! 3. likewise per cell for the breakage statistics: covered class → its impact frequency and speed quantiles,
//!    otherwise fitted `ln f_imp` and `ln ũ` (class points `[v, ε, v, ε]`) with the pooled class shape.
//!
//! A table whose `C` surrogate is not fitted (disabled or too few covered pairs) cannot serve cells of rule 2:
//! [`KernelField::resolve`] fails with [`TableError::NoFallback`] naming the cells, so the user widens the DEM
//! population, refreshes the table or enables the surrogate. Power laws extrapolate monotonically in log size,
//! which is what the PBM needs from granules that grow past the sampled classes (a zero there is a growth
//! ceiling). The cross-validated RMSE of every fallback model is kept ([`FallbackQuality`]).
use super::surrogate::{fit_points, representative_point};
use super::{KernelTable, N_QUANTILES, SurrogateModel, SurrogateState, TableError, quantile_cdf};

/// Folds of the cross validation of the speed and frequency fallback models.
const FOLDS: u32 = 5;
/// Index of the median among the stored quantiles (p = 0.5).
const MEDIAN: usize = (N_QUANTILES - 1) / 2;

/// Where an impact-speed distribution comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Speed {
    /// The quantiles of table pair (or class) `i`.
    Table(u32),
    /// The pooled shape scaled by this median speed (m/s).
    Scaled(f64),
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct PairKernel {
    coeff: f64,
    speed: Speed,
    measured: bool,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct CellKernel {
    impact_freq: f64,
    speed: Speed,
    measured: bool,
}

/// Cross-validated RMSE of `ln` of each fallback model (≈ its relative error); `None` where no model was needed.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct FallbackQuality {
    pub coeff_cv_rmse_ln: Option<f64>,
    pub pair_speed_cv_rmse_ln: Option<f64>,
    pub impact_freq_cv_rmse_ln: Option<f64>,
    pub impact_speed_cv_rmse_ln: Option<f64>,
}

/// Kernel values of one table on the cells of a PBM grid (see the module docs).
#[derive(Debug, Clone)]
pub struct KernelField {
    table: KernelTable,
    n: usize,
    /// Upper triangle `a ≤ b`, row-major.
    pairs: Vec<PairKernel>,
    cells: Vec<CellKernel>,
    pair_shape: Vec<f64>,
    class_shape: Vec<f64>,
    pub quality: FallbackQuality,
    /// Cells outside the table grid.
    pub cells_outside: usize,
    /// Cell pairs evaluated on the surrogate.
    pub pairs_on_surrogate: usize,
}

impl KernelField {
    /// Resolves `table` onto PBM cells at `points[i] = (v_i, ε_i)`.
    pub fn resolve(table: &KernelTable, points: &[(f64, f64)]) -> Result<Self, TableError> {
        let n = points.len();
        let class: Vec<Option<usize>> = points
            .iter()
            .map(|&(v, e)| table.grid.locate(v, e).ok().map(|(s, p)| table.grid.class(s, p)))
            .collect();
        let cells_outside = class.iter().filter(|c| c.is_none()).count();
        let mut need_pair = Vec::new();
        for a in 0..n {
            for b in a..n {
                if !matches!((class[a], class[b]), (Some(x), Some(y)) if table.pair(x, y).covered) {
                    need_pair.push((a, b));
                }
            }
        }
        let need_cell: Vec<usize> = (0..n)
            .filter(|&c| !class[c].is_some_and(|x| table.classes[x].covered))
            .collect();
        let mut quality = FallbackQuality::default();
        let pair_models = if need_pair.is_empty() {
            None
        } else {
            let coeff = match &table.surrogate {
                SurrogateState::Fitted(m) => m.clone(),
                other => return Err(no_fallback("collision coefficient", other, points, &need_pair)),
            };
            quality.coeff_cv_rmse_ln = Some(coeff.cv_rmse_ln);
            let (speed, shape) =
                pair_speed_model(table).map_err(|s| no_fallback("pair speed", &s, points, &need_pair))?;
            quality.pair_speed_cv_rmse_ln = Some(speed.cv_rmse_ln);
            Some((coeff, speed, shape))
        };
        let cell_models = if need_cell.is_empty() {
            None
        } else {
            let cells: Vec<(usize, usize)> = need_cell.iter().map(|&c| (c, c)).collect();
            let (freq, speed, shape) =
                class_models(table).map_err(|(what, s)| no_fallback(what, &s, points, &cells))?;
            quality.impact_freq_cv_rmse_ln = Some(freq.cv_rmse_ln);
            quality.impact_speed_cv_rmse_ln = Some(speed.cv_rmse_ln);
            Some((freq, speed, shape))
        };
        let mut pairs = Vec::with_capacity(n * (n + 1) / 2);
        for a in 0..n {
            let (va, ea) = points[a];
            for b in a..n {
                let (vb, eb) = points[b];
                let measured = match (class[a], class[b]) {
                    (Some(x), Some(y)) if table.pair(x, y).covered => Some(table.pair_index(x, y)),
                    _ => None,
                };
                pairs.push(match (measured, &pair_models) {
                    (Some(i), _) => PairKernel {
                        coeff: table.pairs[i].collision_coeff_m3_s,
                        speed: Speed::Table(i as u32),
                        measured: true,
                    },
                    (None, Some((coeff, speed, _))) => {
                        let (ea, eb) = (ea.clamp(0.0, 1.0), eb.clamp(0.0, 1.0));
                        PairKernel {
                            coeff: coeff.predict(va, ea, vb, eb),
                            speed: Speed::Scaled(speed.predict(va, ea, vb, eb)),
                            measured: false,
                        }
                    }
                    (None, None) => unreachable!("pair models exist whenever a pair needs them"),
                });
            }
        }
        let cells = (0..n)
            .map(|c| {
                let (v, e) = points[c];
                match (class[c].filter(|&x| table.classes[x].covered), &cell_models) {
                    (Some(x), _) => CellKernel {
                        impact_freq: table.classes[x].impact_freq_per_s,
                        speed: Speed::Table(x as u32),
                        measured: true,
                    },
                    (None, Some((freq, speed, _))) => {
                        let e = e.clamp(0.0, 1.0);
                        CellKernel {
                            impact_freq: freq.predict(v, e, v, e),
                            speed: Speed::Scaled(speed.predict(v, e, v, e)),
                            measured: false,
                        }
                    }
                    (None, None) => unreachable!("cell models exist whenever a cell needs them"),
                }
            })
            .collect();
        Ok(Self {
            table: table.clone(),
            n,
            pairs,
            cells,
            pair_shape: pair_models.map(|m| m.2).unwrap_or_default(),
            class_shape: cell_models.map(|m| m.2).unwrap_or_default(),
            quality,
            cells_outside,
            pairs_on_surrogate: need_pair.len(),
        })
    }

    /// The table this field was resolved from.
    pub fn table(&self) -> &KernelTable {
        &self.table
    }

    fn pair(&self, a: usize, b: usize) -> &PairKernel {
        let (a, b) = if a <= b { (a, b) } else { (b, a) };
        &self.pairs[a * self.n - a * (a + 1) / 2 + b]
    }

    /// `C` (m³/s) of PBM cells `a`, `b`.
    pub fn coeff(&self, a: usize, b: usize) -> f64 {
        self.pair(a, b).coeff
    }

    /// Whether the pair's kernel comes from a covered table entry.
    pub fn pair_measured(&self, a: usize, b: usize) -> bool {
        self.pair(a, b).measured
    }

    /// Whether the cell's impact statistics come from a covered table class.
    pub fn cell_measured(&self, c: usize) -> bool {
        self.cells[c].measured
    }

    /// P(normal impact speed < u) of pair `a`, `b`.
    pub fn speed_cdf(&self, a: usize, b: usize, u: f64) -> f64 {
        match self.pair(a, b).speed {
            Speed::Table(i) => quantile_cdf(&self.table.pairs[i as usize].speed_quantiles_m_s, u),
            Speed::Scaled(m) => quantile_cdf(&self.pair_shape, u / m),
        }
    }

    /// Impacts per granule per second of cell `c` (particle and wall impacts).
    pub fn impact_freq(&self, c: usize) -> f64 {
        self.cells[c].impact_freq
    }

    /// P(impact speed > u) for impacts of a granule of cell `c`.
    pub fn impact_exceed(&self, c: usize, u: f64) -> f64 {
        1.0 - match self.cells[c].speed {
            Speed::Table(i) => quantile_cdf(&self.table.classes[i as usize].speed_quantiles_m_s, u),
            Speed::Scaled(m) => quantile_cdf(&self.class_shape, u / m),
        }
    }
}

/// Count-weighted mean of `(quantiles / median)` over `(count, quantiles)` sets with a positive median.
fn pooled_shape<'a>(sets: impl Iterator<Item = (u64, &'a [f64])>) -> Option<Vec<f64>> {
    let mut acc = vec![0.0; N_QUANTILES];
    let mut w = 0.0;
    for (count, q) in sets {
        if q.len() == N_QUANTILES && q[MEDIAN] > 0.0 && count > 0 {
            for (s, x) in acc.iter_mut().zip(q) {
                *s += count as f64 * x / q[MEDIAN];
            }
            w += count as f64;
        }
    }
    (w > 0.0).then(|| acc.into_iter().map(|s| s / w).collect())
}

fn fitted(state: SurrogateState) -> Result<SurrogateModel, SurrogateState> {
    match state {
        SurrogateState::Fitted(m) => Ok(m),
        other => Err(other),
    }
}

/// The median-speed model and pooled shape of the covered pairs.
fn pair_speed_model(t: &KernelTable) -> Result<(SurrogateModel, Vec<f64>), SurrogateState> {
    let n = t.grid.n_classes();
    let (mut pts, mut y) = (Vec::new(), Vec::new());
    for a in 0..n {
        for b in a..n {
            let p = t.pair(a, b);
            if p.covered && p.speed_quantiles_m_s.get(MEDIAN).is_some_and(|m| *m > 0.0) {
                pts.push(representative_point(t, a, b));
                y.push(p.speed_quantiles_m_s[MEDIAN].ln());
            }
        }
    }
    let covered = pts.len();
    let model = fitted(fit_points(&pts, y, FOLDS, 0.0))?;
    let shape = pooled_shape(
        t.pairs
            .iter()
            .filter(|p| p.covered)
            .map(|p| (p.count, p.speed_quantiles_m_s.as_slice())),
    )
    .ok_or(SurrogateState::TooFewPairs { covered, required: 1 })?;
    Ok((model, shape))
}

/// Impact-frequency and median-speed models and the pooled shape of the covered classes.
type ClassModels = (SurrogateModel, SurrogateModel, Vec<f64>);

fn class_models(t: &KernelTable) -> Result<ClassModels, (&'static str, SurrogateState)> {
    let (mut pf, mut yf, mut ps, mut ys) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (c, s) in t.classes.iter().enumerate().filter(|(_, s)| s.covered) {
        let [v, e, _, _] = representative_point(t, c, c);
        if s.impact_freq_per_s > 0.0 {
            pf.push([v, e, v, e]);
            yf.push(s.impact_freq_per_s.ln());
        }
        if s.speed_quantiles_m_s.get(MEDIAN).is_some_and(|m| *m > 0.0) {
            ps.push([v, e, v, e]);
            ys.push(s.speed_quantiles_m_s[MEDIAN].ln());
        }
    }
    let covered = ps.len();
    // A granule's impact frequency sums its pairs' rates, so it follows their cross-section prior (∝ d^k for a
    // granule much larger than its partners); speeds have none.
    let k = t
        .surrogate
        .model()
        .map_or(super::surrogate::DEFAULT_DIAMETER_EXPONENT, |m| m.diameter_exponent);
    let freq = fitted(fit_points(&pf, yf, FOLDS, k)).map_err(|s| ("impact frequency", s))?;
    let speed = fitted(fit_points(&ps, ys, FOLDS, 0.0)).map_err(|s| ("impact speed", s))?;
    let shape = pooled_shape(
        t.classes
            .iter()
            .filter(|c| c.covered)
            .map(|c| (c.impact_count, c.speed_quantiles_m_s.as_slice())),
    )
    .ok_or(("impact speed", SurrogateState::TooFewPairs { covered, required: 1 }))?;
    Ok((freq, speed, shape))
}

fn no_fallback(
    what: &'static str,
    state: &SurrogateState,
    points: &[(f64, f64)],
    need: &[(usize, usize)],
) -> TableError {
    let mut cells: Vec<usize> = need.iter().flat_map(|&(a, b)| [a, b]).collect();
    cells.sort_unstable();
    cells.dedup();
    TableError::NoFallback {
        what,
        state: match state {
            SurrogateState::Off => "the surrogate is disabled (surrogate.model = \"none\")".into(),
            SurrogateState::TooFewPairs { covered, required } => {
                format!("{covered} covered entries, at least {required} needed to fit it")
            }
            SurrogateState::Singular { covered } => format!("its fit on {covered} covered entries is singular"),
            SurrogateState::Fitted(_) => "fitted".into(),
        },
        cells: cells.len(),
        examples: cells
            .iter()
            .take(4)
            .map(|&c| format!("(v = {:.3e} m3, porosity {:.3})", points[c].0, points[c].1))
            .collect::<Vec<_>>()
            .join(", "),
    }
}

#[cfg(test)]
#[path = "field_tests.rs"]
mod tests;
