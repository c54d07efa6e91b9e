//! Drift metrics of the bi-directional coupling (S1's central idea, model.md §4.3) and the PBM → DEM hand-over.
//!
//! While the PBM integrates, it is compared with the population the current kernel table was built from:
//! (a) the fractions of granule number and solid volume in classes the table does not cover (outside its grid, or
//! a class or pair with too few collisions); (b) the L1 distance between the normalised solid-volume size
//! distributions, ‖q_now − q_ref‖₁ ∈ [0, 2] on the PBM size cells, and the relative shift of the volume-median
//! solid-equivalent diameter d50; (c) the shift of the mean granule porosity. Past any configured threshold the DEM
//! is re-run with particles sampled from the current population.
use super::CouplingError;
use crate::dem::ParticleClass;
use crate::pbm::CellPopulation;
use crate::tables::KernelTable;
use crate::tables::lookup::{Granules, KernelLookup, LookupPolicy};

/// A population on the PBM size cells (solid volume per cell and mean porosity): [`crate::psd::SolidPsd`].
pub type SizeDistribution = crate::psd::SolidPsd;

/// The distribution of a PBM population on the size cells `edges`.
pub fn of_population(pop: &[CellPopulation], edges: &[f64]) -> SizeDistribution {
    SizeDistribution::from_cells(
        edges,
        pop.iter()
            .map(|c| (c.size_bin, c.number * c.solid_volume_m3, c.porosity)),
    )
}

/// The distribution of a DEM particle population (classes and counts) on the size cells `edges`.
pub fn of_dem(classes: &[ParticleClass], counts: &[f64], edges: &[f64]) -> SizeDistribution {
    SizeDistribution::from_spheres(
        edges,
        classes.iter().zip(counts).map(|(c, &n)| (c.diameter_m, c.porosity, n)),
    )
}

/// Refresh thresholds and behaviour.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RefreshConfig {
    /// `drift`: re-run the DEM when a metric passes its threshold; `fixed_interval`: at every check (the coupled
    /// reference, "full coupling"); `off`: table-only — stop with an error when the population leaves coverage,
    /// unless `allow_extrapolation`.
    pub mode: RefreshMode,
    /// Time between metric checks (s); the PBM pauses at each check. Default 1 s.
    pub check_interval_s: f64,
    /// Largest fraction of granule number outside the table's coverage. Default 0.05.
    pub max_outside_number_fraction: f64,
    /// Largest fraction of solid volume outside the table's coverage. Default 0.10.
    pub max_outside_mass_fraction: f64,
    /// Largest L1 distance between the normalised size distributions (0 … 2). Default 0.5.
    pub max_l1_distance: f64,
    /// Largest relative shift of d50 since the last DEM run. Default 0.3.
    pub max_d50_shift: f64,
    /// Largest absolute shift of the mean porosity. Default 0.05.
    pub max_porosity_shift: f64,
    /// Most DEM refreshes in one run. Default 10.
    pub max_refreshes: u32,
    /// DEM particles sampled from the PBM population at a refresh (the box size follows). Default 600.
    pub dem_particles: u32,
    /// Fewest DEM particles of each sampled class (the cells holding 99 % of the solid mass). Default 5.
    pub min_per_class: u32,
    /// Table-only mode may continue outside coverage (on the tables' fitted fallbacks, `tables::field`) instead of
    /// stopping. Default false.
    pub allow_extrapolation: bool,
    /// Where refreshed tables come from: `dem` re-runs the DEM on the sampled population; `library` builds them
    /// from a `merge_tables` input's runs for the sampled population, rescaled to its `d32` (no DEM; the first
    /// table too comes from the library, for the input DEM's population; `coupling::library`). Default `dem`.
    pub source: RefreshSource,
}

/// Where refreshed kernel tables come from (see [`RefreshConfig::source`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RefreshSource {
    #[default]
    Dem,
    Library,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RefreshMode {
    Drift,
    FixedInterval,
    Off,
}

impl Default for RefreshConfig {
    fn default() -> Self {
        Self {
            mode: RefreshMode::Drift,
            check_interval_s: 1.0,
            max_outside_number_fraction: 0.05,
            max_outside_mass_fraction: 0.10,
            max_l1_distance: 0.5,
            max_d50_shift: 0.3,
            max_porosity_shift: 0.05,
            max_refreshes: 10,
            dem_particles: 600,
            min_per_class: 5,
            allow_extrapolation: false,
            source: RefreshSource::Dem,
        }
    }
}

/// Metric values at one check.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Metrics {
    pub outside_number: f64,
    pub outside_mass: f64,
    pub l1: f64,
    pub d50_m: f64,
    pub d50_shift: f64,
    pub porosity_shift: f64,
    pub mean_porosity: f64,
}

pub fn metrics(pop: &[CellPopulation], table: &KernelTable, reference: &SizeDistribution, edges: &[f64]) -> Metrics {
    let lookup = KernelLookup::new(table, LookupPolicy::default());
    let granules: Vec<Granules> = pop
        .iter()
        .map(|c| Granules {
            volume_m3: c.solid_volume_m3,
            porosity: c.porosity,
            number: c.number,
        })
        .collect();
    let cov = lookup.coverage_report(&granules);
    let now = of_population(pop, edges);
    let (d_now, d_ref) = (now.d50_solid_m(), reference.d50_solid_m());
    Metrics {
        outside_number: cov.number_uncovered_class,
        outside_mass: cov.mass_uncovered_class,
        l1: now.l1(reference),
        d50_m: d_now,
        d50_shift: if d_ref > 0.0 { (d_now / d_ref - 1.0).abs() } else { 0.0 },
        porosity_shift: (now.mean_porosity - reference.mean_porosity).abs(),
        mean_porosity: now.mean_porosity,
    }
}

/// The first threshold a metric passes, as the trigger name.
pub fn trigger(m: &Metrics, cfg: &RefreshConfig) -> Option<&'static str> {
    if m.outside_number > cfg.max_outside_number_fraction || m.outside_mass > cfg.max_outside_mass_fraction {
        Some("coverage")
    } else if m.l1 > cfg.max_l1_distance {
        Some("distance")
    } else if m.d50_shift > cfg.max_d50_shift {
        Some("d50")
    } else if m.porosity_shift > cfg.max_porosity_shift {
        Some("porosity")
    } else {
        None
    }
}

/// Rounds to `digits` significant digits (keeps sampled DEM populations, and so their cache keys, stable under
/// round-off-level changes of the PBM state).
fn round_sig(x: f64, digits: i32) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return 0.0;
    }
    let p = 10f64.powi(digits - 1 - x.abs().log10().floor() as i32);
    (x * p).round() / p
}

/// Share of the PBM's solid mass the DEM sample of a refresh represents (issue: mass-aware samples).
pub const MASS_COVERAGE: f64 = 0.99;

/// DEM particle classes sampled from a PBM population, mass-aware: the heaviest cells (by solid mass F·s) that
/// together hold [`MASS_COVERAGE`] of the solid are sampled, whatever their size (no size-ratio cap: the DEM packs
/// wide mixtures by random sequential addition), each with at least `min_per_class` of the `n_particles`; the
/// rest are shared by number (largest remainder). Kernel tables stay unbiased: their exposure counts the DEM's
/// own particles per class, so over-sampling the few large granules only buys statistics. Each class has the
/// cell's envelope diameter (6 s/(π(1−ε)))^⅓, porosity (rounded to 0.01) and surface liquid (3 significant digits).
/// Returns the classes and the reference diameter (number-weighted over the sampled cells), or
/// [`CouplingError::SampleTooSmall`] when the sampled cells need more than `n_particles`.
pub fn sample_classes(
    pop: &[CellPopulation],
    n_particles: u32,
    min_per_class: u32,
) -> Result<(Vec<ParticleClass>, f64), CouplingError> {
    let env =
        |c: &CellPopulation| (6.0 * c.solid_volume_m3 / (std::f64::consts::PI * (1.0 - c.porosity).max(0.05))).cbrt();
    // Numbers and masses at 3 significant digits: a PBM solved along a different step sequence (e.g. one more
    // output time) differs at the tolerance level, and that must not change the sample (the refresh DEM's key).
    let number = |c: &CellPopulation| round_sig(c.number.max(0.0), 3);
    let mass = |c: &CellPopulation| round_sig(c.number.max(0.0) * c.solid_volume_m3, 3);
    let total: f64 = pop.iter().map(mass).sum();
    if total.is_nan() || total <= 0.0 {
        return Err(CouplingError::EmptyPopulation);
    }
    let mut by_mass: Vec<usize> = (0..pop.len()).filter(|&i| mass(&pop[i]) > 0.0).collect();
    by_mass.sort_by(|&a, &b| mass(&pop[b]).total_cmp(&mass(&pop[a])).then(a.cmp(&b)));
    let mut keep = Vec::new();
    let mut acc = 0.0;
    for i in by_mass {
        if acc >= MASS_COVERAGE * total {
            break;
        }
        acc += mass(&pop[i]);
        keep.push(i);
    }
    keep.sort_unstable();
    let kept: Vec<&CellPopulation> = keep.iter().map(|&i| &pop[i]).collect();
    let k = kept.len() as u32;
    if k * min_per_class > n_particles {
        return Err(CouplingError::SampleTooSmall {
            classes: kept.len(),
            min_per_class,
            particles: n_particles,
            mass_fraction: MASS_COVERAGE,
        });
    }
    let n_kept: f64 = kept.iter().map(|c| number(c)).sum();
    let d3: f64 = kept.iter().map(|c| number(c) * env(c).powi(3)).sum::<f64>() / n_kept;
    let d_ref = round_sig(d3.cbrt(), 3);
    let free = f64::from(n_particles - k * min_per_class);
    let exact: Vec<f64> = kept.iter().map(|c| number(c) / n_kept * free).collect();
    let mut counts: Vec<u32> = exact.iter().map(|x| min_per_class + x.floor() as u32).collect();
    let mut rest: u32 = n_particles.saturating_sub(counts.iter().sum::<u32>());
    let mut order: Vec<usize> = (0..exact.len()).collect();
    order.sort_by(|&a, &b| {
        (exact[b] - exact[b].floor())
            .total_cmp(&(exact[a] - exact[a].floor()))
            .then(a.cmp(&b))
    });
    for &i in order.iter().cycle().take(order.len() * 2) {
        if rest == 0 {
            break;
        }
        counts[i] += 1;
        rest -= 1;
    }
    let total: u32 = counts.iter().sum();
    let classes = kept
        .iter()
        .zip(&counts)
        .filter(|(_, n)| **n > 0)
        .map(|(c, &n)| ParticleClass {
            diameter_m: round_sig(env(c), 4),
            number_fraction: f64::from(n) / f64::from(total),
            porosity: (c.porosity * 100.0).round() / 100.0,
            liquid_m3: round_sig(c.surface_liquid_m3, 3),
            size_class: c.size_bin as u32,
            porosity_class: 0,
        })
        .collect();
    Ok((classes, d_ref))
}

#[cfg(test)]
mod tests {
    use super::*;
    fn cell(bin: usize, s: f64, n: f64) -> CellPopulation {
        CellPopulation {
            size_bin: bin,
            solid_volume_m3: s,
            porosity: 0.4,
            number: n,
            liquid_m3: 0.0,
            surface_liquid_m3: 0.0,
        }
    }
    #[test]
    fn distance_and_d50_of_shifted_distributions() {
        let edges = vec![0.0, 1.0, 2.0, 4.0, 8.0];
        let a = of_population(&[cell(1, 1.5, 1.0)], &edges);
        let b = of_population(&[cell(2, 3.0, 0.5)], &edges);
        assert!(
            (a.l1(&b) - 2.0).abs() < 1e-12,
            "disjoint distributions are at distance 2"
        );
        assert_eq!(a.l1(&a), 0.0);
        assert!(b.d50_solid_m() > a.d50_solid_m());
        assert!((a.mean_porosity - 0.4).abs() < 1e-12);
    }
    #[test]
    fn sampling_preserves_the_particle_count_and_number_fractions() {
        let pop = [cell(0, 1e-11, 700.0), cell(1, 2e-11, 200.0), cell(2, 4e-11, 100.0)];
        let (classes, d_ref) = sample_classes(&pop, 600, 5).unwrap();
        let total: f64 = classes.iter().map(|c| c.number_fraction).sum();
        assert!((total - 1.0).abs() < 1e-12);
        assert_eq!(classes.len(), 3);
        assert!((classes[0].number_fraction - 0.7).abs() < 0.01);
        assert!(d_ref > 0.0);
        // Round-off-level changes of the population give the same classes (stable DEM cache keys).
        let pop2 = [
            cell(0, 1e-11, 700.0 * (1.0 + 1e-9)),
            cell(1, 2e-11, 200.0),
            cell(2, 4e-11, 100.0),
        ];
        assert_eq!(sample_classes(&pop2, 600, 5).unwrap(), (classes, d_ref));
    }
    #[test]
    fn sampling_keeps_the_heavy_tail_whatever_its_size() {
        // By number the 10x-diameter granules are 0.1 % of the population, by mass 50 %; the lightest cell
        // holds < 1 % of the mass and is left out.
        let pop = [cell(0, 1e-15, 10.0), cell(1, 1e-12, 100_000.0), cell(2, 1e-9, 100.0)];
        let (classes, _) = sample_classes(&pop, 500, 8).unwrap();
        assert_eq!(classes.len(), 2);
        let big = classes.iter().find(|c| c.size_class == 2).unwrap();
        assert!(big.number_fraction * 500.0 >= 8.0 - 1e-9, "{big:?}");
        let d: Vec<f64> = classes.iter().map(|c| c.diameter_m).collect();
        assert!(d[1] / d[0] > 9.9, "{d:?}");
        // Too many classes for the particles: a clear error with the numbers.
        let many: Vec<CellPopulation> = (0..30).map(|i| cell(i, 1e-12 * (i + 1) as f64, 10.0)).collect();
        let e = sample_classes(&many, 100, 5).unwrap_err();
        assert!(
            matches!(
                e,
                CouplingError::SampleTooSmall {
                    min_per_class: 5,
                    particles: 100,
                    ..
                }
            ),
            "{e}"
        );
    }
}
