//! [`AggregateConfig`]: parameters of the aggregation stage (collision events → kernel table), with documented
//! defaults, validation and the stage cache key.
use super::ClassGrid;
use super::lookup::LookupPolicy;
use crate::core::hash::{CacheKey, KeyHasher};
use crate::core::{ConfigIssue, Validator};

/// Parameters of the aggregation stage.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AggregateConfig {
    /// The PBM's class grid the events are re-binned onto (not the DEM's own classes).
    pub grid: GridSpec,
    /// Start-up transient (s) discarded at the beginning of the input's time window: only events with
    /// `t0 + skip_transient_s ≤ t_first_s < t1` count, and `T = t1 − t0 − skip_transient_s` (before the
    /// stationarity cut). Default 0.
    pub skip_transient_s: f64,
    /// Start of the stationary window after the fixed skip: `mser5` (default) truncates the start-up transient
    /// found by the MSER-5 rule in the collision rate and the mean squared impact speed of the selected events
    /// ([`super::aggregate::stationary`]); `off` counts from `t0 + skip_transient_s`. The window used is recorded
    /// in the table's provenance (`aggregate.window`).
    pub stationarity: Stationarity,
    /// Which screw element's events to use (tag `element` of the events). Default `any`.
    pub element: ElementSelect,
    /// Which axial slice (compartment) of the DEM domain to use. Default `all`. With a slice, the DEM volume and
    /// particle counts given as input must be those of the slice.
    pub axial: AxialSelect,
    /// Minimum number of collisions (pairs) or impacts (classes) to trust a statistic. Default 30 (Poisson relative
    /// 95 % half-width ≈ 36 %).
    pub min_count: u64,
    /// Confidence level of the Poisson interval on `C_ab`, in (0, 1). Default 0.95.
    pub confidence: f64,
    /// Smooth model of `ln C_ab` for low-count pairs and bounded extrapolation. Default `linear_log` with 5 folds.
    pub surrogate: SurrogateSpec,
    /// Let [`super::KernelLookup`] answer queries outside the grid from the surrogate (within the bounds below).
    /// Default false. The PBM does not read this: it resolves every table onto its cells with the fitted fallbacks
    /// of [`super::field`], and reports their share in `pbm_summary`.
    pub allow_extrapolation: bool,
    /// Largest factor by which a queried volume may lie beyond the grid's volume range when extrapolating (≥ 1).
    /// Default 2.
    pub max_volume_factor: f64,
    /// Largest absolute distance by which a queried porosity may lie outside the porosity range when extrapolating.
    /// Default 0.05.
    pub max_porosity_distance: f64,
    /// polars engine. Default `streaming`.
    pub engine: EngineChoice,
}

impl Default for AggregateConfig {
    fn default() -> Self {
        Self {
            grid: GridSpec::default(),
            skip_transient_s: 0.0,
            stationarity: Stationarity::Mser5,
            element: ElementSelect::Any,
            axial: AxialSelect::All,
            min_count: 30,
            confidence: 0.95,
            surrogate: SurrogateSpec::default(),
            allow_extrapolation: false,
            max_volume_factor: 2.0,
            max_porosity_distance: 0.05,
            engine: EngineChoice::Streaming,
        }
    }
}

/// How the start of the counted window is chosen (see [`AggregateConfig::stationarity`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stationarity {
    /// Count from `t0 + skip_transient_s`.
    Off,
    /// Also truncate the transient the MSER-5 rule finds (White 1997).
    Mser5,
}

/// The target class grid.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum GridSpec {
    /// Explicit edges: solid volume (m³, > 0, increasing) and porosity (in [0, 1], increasing).
    Edges {
        volume_edges_m3: Vec<f64>,
        porosity_edges: Vec<f64>,
    },
    /// Geometric volume grid `v_k = v_min r^k`, `k = 0..=n_size` (model.md §2.3, R1: 16 classes, v₀ = 5e-16 m³,
    /// r = 3) and explicit porosity edges.
    Geometric {
        v_min_m3: f64,
        ratio: f64,
        n_size: u32,
        porosity_edges: Vec<f64>,
    },
}

impl Default for GridSpec {
    /// R1's size grid (16 classes from 5e-16 m³, ratio 3) × porosity classes [0.15, 0.3, 0.45, 0.6].
    fn default() -> Self {
        GridSpec::Geometric {
            v_min_m3: 5e-16,
            ratio: 3.0,
            n_size: 16,
            porosity_edges: vec![0.15, 0.3, 0.45, 0.6],
        }
    }
}

impl GridSpec {
    pub fn to_grid(&self) -> ClassGrid {
        match self {
            GridSpec::Edges {
                volume_edges_m3,
                porosity_edges,
            } => ClassGrid {
                volume_edges_m3: volume_edges_m3.clone(),
                porosity_edges: porosity_edges.clone(),
            },
            GridSpec::Geometric {
                v_min_m3,
                ratio,
                n_size,
                porosity_edges,
            } => ClassGrid {
                volume_edges_m3: (0..=*n_size).map(|k| v_min_m3 * ratio.powi(k as i32)).collect(),
                porosity_edges: porosity_edges.clone(),
            },
        }
    }

    /// This grid extended (never shrunk) so that solid volumes in `[v_lo, v_hi]` and porosities in
    /// `[eps_lo, eps_hi]` fall inside: geometric grids by whole ratio steps at either end, explicit edges by their
    /// end ratios; porosity edges by their end widths (within [0, 1]). A refreshed DEM sample that reaches past
    /// the configured classes is then binned onto classes of the same spacing instead of falling outside.
    pub fn covering(&self, v_lo: f64, v_hi: f64, eps_lo: f64, eps_hi: f64) -> GridSpec {
        let extend_porosity = |e: &[f64]| -> Vec<f64> {
            let mut e = e.to_vec();
            if e.len() < 2 {
                return e;
            }
            while e[0] > eps_lo && e[0] > 0.0 {
                let w = e[1] - e[0];
                e.insert(0, (e[0] - w).max(0.0));
            }
            while e[e.len() - 1] < eps_hi && e[e.len() - 1] < 1.0 {
                let n = e.len();
                let w = e[n - 1] - e[n - 2];
                e.push((e[n - 1] + w).min(1.0));
            }
            e
        };
        match self {
            GridSpec::Geometric {
                v_min_m3,
                ratio,
                n_size,
                porosity_edges,
            } => {
                let (mut v0, mut n) = (*v_min_m3, *n_size);
                while v0 > v_lo && v_lo > 0.0 {
                    v0 /= ratio;
                    n += 1;
                }
                while v0 * ratio.powi(n as i32) < v_hi {
                    n += 1;
                }
                GridSpec::Geometric {
                    v_min_m3: v0,
                    ratio: *ratio,
                    n_size: n,
                    porosity_edges: extend_porosity(porosity_edges),
                }
            }
            GridSpec::Edges {
                volume_edges_m3,
                porosity_edges,
            } => {
                let mut e = volume_edges_m3.clone();
                if e.len() >= 2 {
                    while e[0] > v_lo && v_lo > 0.0 {
                        e.insert(0, e[0] * e[0] / e[1]);
                    }
                    while e[e.len() - 1] < v_hi {
                        let n = e.len();
                        e.push(e[n - 1] * e[n - 1] / e[n - 2]);
                    }
                }
                GridSpec::Edges {
                    volume_edges_m3: e,
                    porosity_edges: extend_porosity(porosity_edges),
                }
            }
        }
    }

    fn validate_into(&self, v: &mut Validator) {
        let porosity_edges = match self {
            GridSpec::Edges {
                volume_edges_m3,
                porosity_edges,
            } => {
                check_edges(v, "grid.volume_edges_m3", volume_edges_m3, 0.0, f64::INFINITY, false);
                porosity_edges
            }
            GridSpec::Geometric {
                v_min_m3,
                ratio,
                n_size,
                porosity_edges,
            } => {
                v.positive("grid.v_min_m3", *v_min_m3);
                v.open_range("grid.ratio", *ratio, 1.0, 1e6);
                v.count("grid.n_size", u64::from(*n_size), 1, 256);
                porosity_edges
            }
        };
        check_edges(v, "grid.porosity_edges", porosity_edges, 0.0, 1.0, true);
    }
}

/// Edges: at least two, finite, strictly increasing, inside `(lo, hi)` (or `[lo, hi]` when `closed`).
fn check_edges(v: &mut Validator, path: &str, edges: &[f64], lo: f64, hi: f64, closed: bool) {
    if edges.len() < 2 {
        v.push(path, format!("needs at least 2 edges, got {}", edges.len()));
    }
    for (k, &e) in edges.iter().enumerate() {
        let inside = if closed { e >= lo && e <= hi } else { e > lo && e < hi };
        if !(e.is_finite() && inside) {
            let (l, r) = if closed { ('[', ']') } else { ('(', ')') };
            v.push(
                format!("{path}[{k}]"),
                format!("must be a finite number in {l}{lo}, {hi}{r}, got {e}"),
            );
        }
    }
    if edges.windows(2).any(|w| w[1] <= w[0]) {
        v.push(path, "must be strictly increasing");
    }
}

/// Screw-element selection on the events' `element` tag.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ElementSelect {
    /// All events.
    Any,
    /// Events tagged `none` (scenes without screws).
    None,
    Conveying,
    Kneading,
}

impl ElementSelect {
    /// The element kind to keep, or `None` for all events.
    pub fn kind(self) -> Option<crate::events::ElementKind> {
        use crate::events::ElementKind;
        match self {
            ElementSelect::Any => Option::None,
            ElementSelect::None => Some(ElementKind::None),
            ElementSelect::Conveying => Some(ElementKind::Conveying),
            ElementSelect::Kneading => Some(ElementKind::Kneading),
        }
    }
    /// The screw element a table of this selection describes: `None` for all events and for scenes without
    /// screws (both stand for the whole scene).
    pub fn screw_element(self) -> Option<crate::events::ElementKind> {
        self.kind().filter(|k| *k != crate::events::ElementKind::None)
    }
}

/// Axial (screw-axis) selection of events by the contact point at first touch.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum AxialSelect {
    All,
    /// `lo_m ≤ axial_position_m < hi_m`.
    Range {
        lo_m: f64,
        hi_m: f64,
    },
}

/// Surrogate model choice.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum SurrogateSpec {
    None,
    /// Ordinary least squares of `ln C` on symmetric log-volume and porosity features
    /// ([`super::surrogate`]), `folds`-fold cross-validated (2..=20), relative to the collision cross-section
    /// prior `C ∝ (d_a + d_b)^diameter_exponent` (0..=4; default 2, hard-sphere kinetic theory; 0 = no prior).
    LinearLog {
        folds: u32,
        #[serde(default = "default_diameter_exponent")]
        diameter_exponent: f64,
    },
}

/// Default exponent of the surrogate's collision cross-section prior `C ∝ (d_a + d_b)^k` (hard-sphere kinetic
/// theory; [`super::surrogate`]).
pub const DEFAULT_DIAMETER_EXPONENT: f64 = 2.0;

fn default_diameter_exponent() -> f64 {
    DEFAULT_DIAMETER_EXPONENT
}

impl Default for SurrogateSpec {
    fn default() -> Self {
        SurrogateSpec::LinearLog {
            folds: 5,
            diameter_exponent: DEFAULT_DIAMETER_EXPONENT,
        }
    }
}

/// polars execution engine.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EngineChoice {
    /// The streaming engine (bounded memory for the scan/filter/binning part).
    Streaming,
    InMemory,
}

impl AggregateConfig {
    pub fn validate(&self) -> Result<(), Vec<ConfigIssue>> {
        let mut v = Validator::new();
        self.grid.validate_into(&mut v);
        v.non_negative("skip_transient_s", self.skip_transient_s);
        if let AxialSelect::Range { lo_m, hi_m } = self.axial
            && !(lo_m.is_finite() && hi_m.is_finite() && lo_m < hi_m)
        {
            v.push("axial", format!("range needs finite lo_m < hi_m, got [{lo_m}, {hi_m})"));
        }
        v.count("min_count", self.min_count, 1, u64::MAX);
        v.open_range("confidence", self.confidence, 0.0, 1.0);
        if let SurrogateSpec::LinearLog {
            folds,
            diameter_exponent,
        } = self.surrogate
        {
            v.count("surrogate.folds", u64::from(folds), 2, 20);
            v.range("surrogate.diameter_exponent", diameter_exponent, 0.0, 4.0);
        }
        v.range("max_volume_factor", self.max_volume_factor, 1.0, 1e6);
        v.range("max_porosity_distance", self.max_porosity_distance, 0.0, 1.0);
        v.finish()
    }

    /// The lookup policy these parameters imply (fill uncovered pairs from the surrogate when one is fitted).
    pub fn lookup_policy(&self) -> LookupPolicy {
        LookupPolicy {
            allow_extrapolation: self.allow_extrapolation,
            max_volume_factor: self.max_volume_factor,
            max_porosity_distance: self.max_porosity_distance,
            fill_uncovered: true,
        }
    }
}

impl CacheKey for AggregateConfig {
    fn hash_into(&self, h: &mut KeyHasher) {
        let Self {
            grid,
            skip_transient_s,
            stationarity,
            element,
            axial,
            min_count,
            confidence,
            surrogate,
            allow_extrapolation,
            max_volume_factor,
            max_porosity_distance,
            engine,
        } = self;
        h.field("grid", grid)
            .field("skip_transient_s", skip_transient_s)
            .field("stationarity", stationarity)
            .field("element", element)
            .field("axial", axial)
            .field("min_count", min_count)
            .field("confidence", confidence)
            .field("surrogate", surrogate)
            .field("allow_extrapolation", allow_extrapolation)
            .field("max_volume_factor", max_volume_factor)
            .field("max_porosity_distance", max_porosity_distance)
            .field("engine", engine);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_valid_and_round_trips_through_toml() {
        let c = AggregateConfig::default();
        c.validate().unwrap();
        let s = toml::to_string(&c).unwrap();
        let back: AggregateConfig = toml::from_str(&s).unwrap();
        assert_eq!(back, c);
        let g = c.grid.to_grid();
        assert_eq!(g.n_size(), 16);
        assert!((g.volume_edges_m3[16] / 5e-16 - 3f64.powi(16)).abs() < 1e-6);
    }

    #[test]
    fn invalid_values_name_their_keys() {
        let c = AggregateConfig {
            grid: GridSpec::Edges {
                volume_edges_m3: vec![1e-9, 1e-10],
                porosity_edges: vec![0.2, 1.5],
            },
            min_count: 0,
            confidence: 1.0,
            surrogate: SurrogateSpec::LinearLog {
                folds: 1,
                diameter_exponent: 5.0,
            },
            max_volume_factor: 0.5,
            ..Default::default()
        };
        let issues = c.validate().unwrap_err();
        let paths: Vec<&str> = issues.iter().map(|i| i.path.as_str()).collect();
        for p in [
            "grid.volume_edges_m3",
            "grid.porosity_edges[1]",
            "min_count",
            "confidence",
            "surrogate.folds",
            "surrogate.diameter_exponent",
            "max_volume_factor",
        ] {
            assert!(paths.contains(&p), "{p} missing from {paths:?}");
        }
        let unknown = toml::from_str::<AggregateConfig>("min_cnt = 3");
        assert!(unknown.is_err());
    }

    #[test]
    fn cache_key_changes_with_every_parameter() {
        let key = |c: &AggregateConfig| {
            let mut h = KeyHasher::new();
            c.hash_into(&mut h);
            h.finish()
        };
        let base = AggregateConfig::default();
        let variants = [
            AggregateConfig {
                skip_transient_s: 0.1,
                ..base.clone()
            },
            AggregateConfig {
                min_count: 31,
                ..base.clone()
            },
            AggregateConfig {
                element: ElementSelect::Kneading,
                ..base.clone()
            },
            AggregateConfig {
                allow_extrapolation: true,
                ..base.clone()
            },
            AggregateConfig {
                engine: EngineChoice::InMemory,
                ..base.clone()
            },
        ];
        for v in &variants {
            assert_ne!(key(v), key(&base));
        }
        assert_eq!(key(&base), key(&base.clone()));
    }

    #[test]
    fn covering_extends_a_grid_by_its_own_spacing() {
        let g = GridSpec::Geometric {
            v_min_m3: 2e-12,
            ratio: 2.0,
            n_size: 8,
            porosity_edges: vec![0.3, 0.6],
        };
        // Inside: unchanged.
        assert_eq!(g.covering(3e-12, 5e-10, 0.35, 0.5), g);
        let GridSpec::Geometric {
            v_min_m3,
            n_size,
            porosity_edges,
            ..
        } = g.covering(9e-13, 3e-9, 0.2, 0.95)
        else {
            unreachable!()
        };
        assert!((v_min_m3 - 5e-13).abs() < 1e-25);
        assert_eq!(n_size, 8 + 2 + 3); // 5e-13 · 2^13 = 4.1e-9 ≥ 3e-9
        assert_eq!(porosity_edges, vec![0.0, 0.3, 0.6, 0.8999999999999999, 1.0]);
    }
}
