//! The query interface the PBM uses: collision-frequency coefficients for arbitrary granules, refusing queries
//! outside the table's coverage or support unless the policy allows the surrogate there, and a coverage report of
//! a population (used by the DEM-refresh logic, model.md §4.3).
//!
//! Rules of [`KernelLookup::coeff`], for granules `(v_a, ε_a)`, `(v_b, ε_b)`:
//! 1. both inside the grid and their pair covered → the table's `C_ab` (piecewise constant per class pair);
//! 2. both inside, pair not covered → the surrogate if `fill_uncovered` and a surrogate is fitted, else
//!    [`TableError::NotCovered`];
//! 3. a granule outside the grid → the surrogate if `allow_extrapolation`, a surrogate is fitted and the granule
//!    lies within `max_volume_factor` (multiplicative, volume) and `max_porosity_distance` (absolute, porosity) of
//!    the grid, else [`TableError::OutOfSupport`] with the distance outside.
use super::{ClassGrid, KernelTable, OutOfSupport, SurrogateModel, TableError};

/// What the lookup may do beyond covered table entries.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LookupPolicy {
    /// Use the surrogate for granules outside the grid (within the bounds below).
    pub allow_extrapolation: bool,
    /// Largest multiplicative distance of a volume beyond the grid's volume range (≥ 1).
    pub max_volume_factor: f64,
    /// Largest absolute distance of a porosity outside the grid's porosity range.
    pub max_porosity_distance: f64,
    /// Use the surrogate for pairs inside the grid with too few collisions.
    pub fill_uncovered: bool,
}

impl Default for LookupPolicy {
    /// Strict: covered pairs, surrogate fill inside the grid, no extrapolation.
    fn default() -> Self {
        Self {
            allow_extrapolation: false,
            max_volume_factor: 1.0,
            max_porosity_distance: 0.0,
            fill_uncovered: true,
        }
    }
}

/// Lookup over a borrowed kernel table.
#[derive(Debug, Clone)]
pub struct KernelLookup<'t> {
    table: &'t KernelTable,
    policy: LookupPolicy,
}

/// A population entry for [`KernelLookup::coverage_report`]: `number` granules of solid volume `volume_m3` and
/// porosity `porosity` (e.g. one PBM cell).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Granules {
    pub volume_m3: f64,
    pub porosity: f64,
    pub number: f64,
}

/// How much of a population the table does not cover. Fractions are of the total number and of the total solid
/// volume (∝ mass at constant solid density); pair fractions weight pairs by `F_a F_b`.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct CoverageReport {
    pub number_outside_grid: f64,
    pub mass_outside_grid: f64,
    /// Outside the grid or in a class whose impact statistics are not covered (breakage).
    pub number_uncovered_class: f64,
    pub mass_uncovered_class: f64,
    /// Granule pairs (weight `F_a F_b`) whose pair is not covered or has a partner outside the grid (aggregation).
    pub pair_fraction_uncovered: f64,
    /// Largest multiplicative distance beyond the volume range among the granules (1 inside).
    pub max_volume_factor: f64,
    /// Largest absolute distance outside the porosity range (0 inside).
    pub max_porosity_distance: f64,
}

impl<'t> KernelLookup<'t> {
    pub fn new(table: &'t KernelTable, policy: LookupPolicy) -> Self {
        Self { table, policy }
    }

    pub fn table(&self) -> &KernelTable {
        self.table
    }

    fn grid(&self) -> &ClassGrid {
        &self.table.grid
    }

    fn surrogate(&self) -> Option<&SurrogateModel> {
        self.table.surrogate.model()
    }

    /// Class of a granule, or how far outside the grid it lies.
    pub fn class_of(&self, volume_m3: f64, porosity: f64) -> Result<usize, OutOfSupport> {
        self.grid()
            .locate(volume_m3, porosity)
            .map(|(s, p)| self.grid().class(s, p))
    }

    /// Collision-frequency coefficient `C` (m³/s) for two granules, see the module docs for the rules.
    pub fn coeff(&self, v_a: f64, eps_a: f64, v_b: f64, eps_b: f64) -> Result<f64, TableError> {
        match (self.class_of(v_a, eps_a), self.class_of(v_b, eps_b)) {
            (Ok(a), Ok(b)) => {
                let p = self.table.pair(a, b);
                if p.covered {
                    return Ok(p.collision_coeff_m3_s);
                }
                match self.surrogate() {
                    Some(m) if self.policy.fill_uncovered => Ok(m.predict(v_a, eps_a, v_b, eps_b)),
                    _ => Err(TableError::NotCovered {
                        class_a: a.min(b),
                        class_b: a.max(b),
                        count: p.count,
                        min_count: self.table.min_count,
                    }),
                }
            }
            (ra, rb) => {
                for r in [ra, rb] {
                    if let Err(out) = r {
                        self.check_extrapolation(out)?;
                    }
                }
                let m = self.surrogate().filter(|_| self.policy.allow_extrapolation);
                match (m, ra, rb) {
                    (Some(m), _, _) => Ok(m.predict(v_a, eps_a.clamp(0.0, 1.0), v_b, eps_b.clamp(0.0, 1.0))),
                    (None, Err(out), _) | (None, _, Err(out)) => Err(TableError::OutOfSupport(out)),
                    (None, Ok(_), Ok(_)) => unreachable!("handled by the first match arm"),
                }
            }
        }
    }

    /// `Ok` when the policy lets the surrogate answer for a granule this far outside the grid.
    fn check_extrapolation(&self, out: OutOfSupport) -> Result<(), TableError> {
        let p = self.policy;
        let within = out.volume_factor <= p.max_volume_factor && out.porosity_distance <= p.max_porosity_distance;
        if p.allow_extrapolation && self.surrogate().is_some() && within && out.volume_m3 > 0.0 {
            Ok(())
        } else {
            Err(TableError::OutOfSupport(out))
        }
    }

    /// Fractions of a population outside the table's grid / coverage (see [`CoverageReport`]).
    pub fn coverage_report(&self, population: &[Granules]) -> CoverageReport {
        let t = self.table;
        let mut r = CoverageReport {
            max_volume_factor: 1.0,
            ..Default::default()
        };
        let (mut n_tot, mut m_tot) = (0.0, 0.0);
        let mut located: Vec<(Option<usize>, f64)> = Vec::with_capacity(population.len());
        for g in population {
            let mass = g.number * g.volume_m3.max(0.0);
            n_tot += g.number;
            m_tot += mass;
            match self.class_of(g.volume_m3, g.porosity) {
                Ok(c) => {
                    if !t.classes[c].covered {
                        r.number_uncovered_class += g.number;
                        r.mass_uncovered_class += mass;
                    }
                    located.push((Some(c), g.number));
                }
                Err(out) => {
                    r.number_outside_grid += g.number;
                    r.mass_outside_grid += mass;
                    r.number_uncovered_class += g.number;
                    r.mass_uncovered_class += mass;
                    r.max_volume_factor = r.max_volume_factor.max(out.volume_factor);
                    r.max_porosity_distance = r.max_porosity_distance.max(out.porosity_distance);
                    located.push((None, g.number));
                }
            }
        }
        let (mut w_tot, mut w_bad) = (0.0, 0.0);
        for (i, &(ca, fa)) in located.iter().enumerate() {
            for &(cb, fb) in &located[i..] {
                let w = fa * fb;
                w_tot += w;
                let ok = matches!((ca, cb), (Some(a), Some(b)) if t.pair(a, b).covered);
                if !ok {
                    w_bad += w;
                }
            }
        }
        let frac = |x: f64, tot: f64| if tot > 0.0 { x / tot } else { 0.0 };
        r.number_outside_grid = frac(r.number_outside_grid, n_tot);
        r.mass_outside_grid = frac(r.mass_outside_grid, m_tot);
        r.number_uncovered_class = frac(r.number_uncovered_class, n_tot);
        r.mass_uncovered_class = frac(r.mass_uncovered_class, m_tot);
        r.pair_fraction_uncovered = frac(w_bad, w_tot);
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tables::{ClassGrid, SurrogateState, surrogate};

    fn table() -> KernelTable {
        let grid = ClassGrid {
            volume_edges_m3: vec![1e-12, 2e-12, 4e-12, 8e-12],
            porosity_edges: vec![0.2, 0.5],
        };
        let mut t = KernelTable::uniform(grid, 2e-6, 1.0, 1.0);
        let k = t.pair_index(0, 2);
        t.pairs[k].covered = false;
        t.pairs[k].count = 3;
        t.classes[2].covered = false;
        t.surrogate = SurrogateState::Off;
        t
    }

    fn with_surrogate(mut t: KernelTable) -> KernelTable {
        t.surrogate = SurrogateState::Fitted(SurrogateModel {
            features: vec![surrogate::Feature::LnVolumeSum],
            coefficients: vec![1.0],
            intercept: (1e-6_f64).ln(),
            n_train: 5,
            folds: 5,
            cv_rmse_ln: 0.01,
            diameter_exponent: 0.0,
        });
        t
    }

    #[test]
    fn covered_pairs_come_from_the_table() {
        let t = table();
        let l = KernelLookup::new(&t, LookupPolicy::default());
        assert_eq!(l.coeff(1.5e-12, 0.3, 3e-12, 0.3).unwrap(), 2e-6);
        // The last edge belongs to the last class: (8e-12, 0.5) is class 2.
        assert_eq!(l.coeff(8e-12, 0.5, 5e-12, 0.2).unwrap(), 2e-6);
    }

    #[test]
    fn uncovered_and_out_of_support_queries_are_refused_with_distance() {
        let t = table();
        let l = KernelLookup::new(&t, LookupPolicy::default());
        let e = l.coeff(1.5e-12, 0.3, 5e-12, 0.3);
        assert!(
            matches!(
                e,
                Err(TableError::NotCovered {
                    class_a: 0,
                    class_b: 2,
                    count: 3,
                    ..
                })
            ),
            "{e:?}"
        );
        match l.coeff(3e-11, 0.3, 1.5e-12, 0.3) {
            Err(TableError::OutOfSupport(o)) => assert!((o.volume_factor - 3.75).abs() < 1e-12),
            other => panic!("{other:?}"),
        }
        match l.coeff(1.5e-12, 0.6, 1.5e-12, 0.3) {
            Err(TableError::OutOfSupport(o)) => assert!((o.porosity_distance - 0.1).abs() < 1e-12),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn surrogate_fills_and_extrapolates_within_bounds_only() {
        let t = with_surrogate(table());
        let strict = KernelLookup::new(&t, LookupPolicy::default());
        // Uncovered pair inside the grid: surrogate C = 1e-6 (v_a + v_b) / (1 m³).
        let c = strict.coeff(1.5e-12, 0.3, 6e-12, 0.3).unwrap();
        assert!((c / (1e-6 * 7.5e-12) - 1.0).abs() < 1e-12);
        assert!(matches!(
            strict.coeff(1.2e-11, 0.3, 1.5e-12, 0.3),
            Err(TableError::OutOfSupport(_))
        ));
        let policy = LookupPolicy {
            allow_extrapolation: true,
            max_volume_factor: 2.0,
            max_porosity_distance: 0.05,
            ..Default::default()
        };
        let l = KernelLookup::new(&t, policy);
        let c = l.coeff(1.2e-11, 0.3, 1.5e-12, 0.3).unwrap();
        assert!((c / (1e-6 * 1.35e-11) - 1.0).abs() < 1e-12);
        match l.coeff(2e-11, 0.3, 1.5e-12, 0.3) {
            Err(TableError::OutOfSupport(o)) => assert!((o.volume_factor - 2.5).abs() < 1e-12),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn coverage_report_fractions() {
        let t = table();
        let l = KernelLookup::new(&t, LookupPolicy::default());
        let pop = [
            Granules {
                volume_m3: 1.5e-12,
                porosity: 0.3,
                number: 10.0,
            }, // class 0
            Granules {
                volume_m3: 6e-12,
                porosity: 0.3,
                number: 10.0,
            }, // class 2 (uncovered class)
            Granules {
                volume_m3: 1.6e-11,
                porosity: 0.3,
                number: 5.0,
            }, // outside, factor 2
        ];
        let r = l.coverage_report(&pop);
        assert!((r.number_outside_grid - 5.0 / 25.0).abs() < 1e-12);
        let m_tot = 10.0 * 1.5e-12 + 10.0 * 6e-12 + 5.0 * 1.6e-11;
        assert!((r.mass_outside_grid - 8e-11 / m_tot).abs() < 1e-12);
        assert!((r.number_uncovered_class - 15.0 / 25.0).abs() < 1e-12);
        // Pairs: (0,0) 100 ok, (0,2) 100 uncovered, (2,2) 100 ok, (·,out) 50+50+25 uncovered.
        assert!((r.pair_fraction_uncovered - 225.0 / 425.0).abs() < 1e-12);
        assert!((r.max_volume_factor - 2.0).abs() < 1e-12);
    }
}
