//! The aggregation stage: `collision_events` Parquet files → [`KernelTable`] (the only polars user in the crate).
//!
//! Pipeline (lazy, projection and predicate pushdown into the Parquet reader, streaming engine by default): select
//! events with `t0 + skip ≤ t_first_s < t1` (and the chosen screw element / axial slice), re-bin both partners onto
//! the target grid from radius and porosity (solid volume `(4/3) π r³ (1 − ε)`, [`scan`]), then reduce in two
//! `group_by` queries ([`reduce`]): counts and a fixed log-spaced impact-speed histogram per (kind, class pair,
//! speed bin), folded into (i) per unordered class pair: count, speed quantiles, bridge count ([`collision_rate`]),
//! (ii) per class: impacts from both sides of particle–particle events plus wall impacts ([`impacts`]), (iii) the
//! [`BinningReport`] of what fell outside the grid; and integer mantissa sums of the bridge volumes per pair. The
//! exposure, `C_ab`, its Garwood interval and the frequencies follow in plain Rust (model.md §3.1, §3.2;
//! definitions in [`crate::tables`]).
//!
//! Memory is bounded by the number of (pair, speed bin) groups, not by the number of events: the speed quantiles
//! come from the histogram ([`histogram`]) with a relative resolution of [`SPEED_BIN_RELATIVE_WIDTH`] (0.50 %).
//!
//! Determinism: counts and mantissa sums are integers, extremes are min/max, groups are sorted by key before
//! collecting and every float statistic is computed in Rust from the sorted groups. Results are therefore identical
//! for any thread count and either engine (`deterministic_across_runs_and_engines`).
//!
//! Events still open at the end of the run (`open_at_end`) are real collisions (their first touch lies in the
//! window) and are counted. [`synthetic`] writes event files with known rates for the tests and the benchmark.
mod collision_rate;
mod histogram;
mod impacts;
mod reduce;
mod scan;
pub mod stationary;
pub mod synthetic;
#[cfg(test)]
mod tests;

use super::config::{AggregateConfig, Stationarity, SurrogateSpec};
use super::{ClassGrid, KernelTable, SurrogateState, TableError, solid_volume, surrogate};
use collision_rate::{exposure, pair_stats};
pub use histogram::{SPEED_BIN_HI_M_S, SPEED_BIN_LO_M_S, SPEED_BIN_RELATIVE_WIDTH, SPEED_BINS_PER_EFOLD};
use impacts::class_stats;
use std::path::PathBuf;

/// How many DEM particles each class of the target grid holds (`N_a` of model.md §3.1).
#[derive(Debug, Clone, PartialEq)]
pub enum ParticlePopulation {
    /// Mean number of particles per class of the *target* grid over the window (length `grid.n_classes()`).
    MeanPerClass(Vec<f64>),
    /// Radius and porosity of every DEM particle of a constant population; binned here with
    /// [`ClassGrid::locate`] (particles outside the grid are counted in [`BinningReport::particles_outside`]).
    Particles { radii_m: Vec<f64>, porosities: Vec<f64> },
    /// DEM particle classes (radius, porosity) with their time-averaged (fractional) counts.
    Classes {
        radii_m: Vec<f64>,
        porosities: Vec<f64>,
        counts: Vec<f64>,
    },
}

/// One screw element of a kneading-zone run: its free volume and the particles that were inside it. A table of one
/// element type's events is normalised by these (C_ab = n_ab V_e / (T N_a,e N_b,e), issue 17 §4), not by the whole
/// domain: dividing one element's collisions by all particles and the whole volume biases C_ab by
/// (particle share)² / (volume share).
#[derive(Debug, Clone, PartialEq)]
pub struct ElementRegion {
    pub kind: crate::events::ElementKind,
    pub volume_m3: f64,
    /// Radius and porosity of each DEM class and its time-averaged number of particles inside the element.
    pub radii_m: Vec<f64>,
    pub porosities: Vec<f64>,
    pub counts: Vec<f64>,
}

/// What the aggregation reads besides its configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct AggregateInput {
    /// `collision_events` Parquet files of one DEM run (or several runs of the same state).
    pub events: Vec<PathBuf>,
    /// Volume `V` of the DEM domain (or of the selected axial slice), m³.
    pub dem_volume_m3: f64,
    /// Time span `(t0, t1)` of the recorded run, s; the configuration's transient is skipped from `t0`.
    pub window: (f64, f64),
    pub particles: ParticlePopulation,
    /// The screw elements of a kneading-zone run (empty otherwise): element-selected tables are normalised by the
    /// selected elements' volume and particles.
    pub elements: Vec<ElementRegion>,
    /// Copied into the table (then `aggregate.config` is appended): DEM stage cache key, parameters, … (key, value).
    pub provenance: Vec<(String, String)>,
}

/// A (key, value) line of a table's provenance.
type Note = (String, String);

/// Volume and particle population that normalise a table of `config`'s events, and a note for the provenance
/// when they are those of the selected screw elements.
fn normalisation(
    config: &AggregateConfig,
    input: &AggregateInput,
) -> Result<(f64, ParticlePopulation, Vec<Note>), TableError> {
    let Some(kind) = config.element.screw_element().filter(|_| !input.elements.is_empty()) else {
        return Ok((input.dem_volume_m3, input.particles.clone(), Vec::new()));
    };
    let regions: Vec<&ElementRegion> = input.elements.iter().filter(|r| r.kind == kind).collect();
    if regions.is_empty() {
        return Err(TableError::NoElementRegion { element: kind.as_str() });
    }
    let volume: f64 = regions.iter().map(|r| r.volume_m3).sum();
    let (mut radii_m, mut porosities, mut counts) = (Vec::new(), Vec::new(), Vec::new());
    for r in &regions {
        radii_m.extend_from_slice(&r.radii_m);
        porosities.extend_from_slice(&r.porosities);
        counts.extend_from_slice(&r.counts);
    }
    let note = format!(
        "{} element(s) of kind {}: volume {volume:.6e} m³, {:.2} particles (time average) of {:.6e} m³ and {:.2} in \
         the whole domain",
        regions.len(),
        kind.as_str(),
        counts.iter().sum::<f64>(),
        input.dem_volume_m3,
        match &input.particles {
            ParticlePopulation::MeanPerClass(v) => v.iter().sum::<f64>(),
            ParticlePopulation::Particles { radii_m, .. } => radii_m.len() as f64,
            ParticlePopulation::Classes { counts, .. } => counts.iter().sum::<f64>(),
        }
    );
    Ok((
        volume,
        ParticlePopulation::Classes {
            radii_m,
            porosities,
            counts,
        },
        vec![("aggregate.normalisation".into(), note)],
    ))
}

/// Where the selected events went. `total = non_finite + particle_events + wall_events`; the `outside_*` and
/// `porosity_outside` counts are per particle side (two per particle–particle event, one per wall event).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub struct BinningReport {
    /// Events in the time window and selection.
    pub total: u64,
    /// Finite particle–particle events.
    pub particle_events: u64,
    /// Finite particle–wall events.
    pub wall_events: u64,
    /// Events with a non-finite radius, porosity or speed (excluded from every statistic).
    pub non_finite: u64,
    /// Particle sides with a solid volume below the first volume edge.
    pub outside_low: u64,
    /// Particle sides with a solid volume above the last volume edge.
    pub outside_high: u64,
    /// Particle sides inside the volume range whose porosity lies outside the porosity edges.
    pub porosity_outside: u64,
    /// Particle–particle events left out of the pair statistics because a partner lies outside the grid.
    pub pairs_dropped: u64,
    /// Particles of a [`ParticlePopulation::Particles`] list outside the grid (not counted in any `N_a`).
    pub particles_outside: u64,
}

/// Builds the kernel table of the events in `input` on the grid of `config`.
pub fn aggregate(config: &AggregateConfig, input: &AggregateInput) -> Result<(KernelTable, BinningReport), TableError> {
    config
        .validate()
        .map_err(|issues| TableError::InvalidConfig { issues })?;
    if input.events.is_empty() {
        return Err(TableError::NoEventFiles);
    }
    if !(input.dem_volume_m3.is_finite() && input.dem_volume_m3 > 0.0) {
        return Err(TableError::NonPositive {
            what: "dem_volume_m3",
            value: input.dem_volume_m3,
        });
    }
    let (start, t1) = (input.window.0 + config.skip_transient_s, input.window.1);
    if !(start.is_finite() && t1.is_finite() && t1 > start) {
        return Err(TableError::EmptyWindow { t0_s: start, t1_s: t1 });
    }
    let grid = config.grid.to_grid();
    let (volume, population, mut notes) = normalisation(config, input)?;
    let (particles, particles_outside) = particle_means(&grid, &population)?;

    let mut sel = scan::Selection {
        config,
        t0_s: start,
        t1_s: t1,
    };
    let window = match config.stationarity {
        Stationarity::Off => format!("[{start:.6e}, {t1:.6e}) s (fixed skip, no stationarity detection)"),
        Stationarity::Mser5 => {
            let w = stationary::detect(&input.events, &sel, config.engine)?;
            if !w.stationary {
                tracing::warn!(window = %w.describe(start), "DEM run not stationary: kernel table from its last half");
            }
            sel.t0_s = w.t0_s;
            w.describe(start)
        }
    };
    notes.push(("aggregate.window".into(), window));
    let duration = t1 - sel.t0_s;
    let reduce::Reduction {
        mut report,
        pairs: pair_rows,
        classes: class_rows,
    } = reduce::reduce(&input.events, &sel, &grid, config.engine)?;
    report.particles_outside = particles_outside;

    let n = grid.n_classes();
    let mut class_row = vec![None; n];
    for r in &class_rows {
        class_row[r.class as usize] = Some(r);
    }
    let mut classes = Vec::with_capacity(n);
    for (c, row) in class_row.iter().enumerate() {
        let stats = class_stats(*row, particles[c], duration, config.min_count);
        if stats.impact_count > 0 && particles[c] <= 0.0 {
            return Err(TableError::ImpactsWithoutParticles {
                class: c,
                impacts: stats.impact_count,
            });
        }
        classes.push(stats);
    }

    let mut pairs = Vec::with_capacity(grid.n_pairs());
    let mut rows = pair_rows.iter().peekable();
    for a in 0..n {
        for b in a..n {
            let row = rows.next_if(|r| (r.a as usize, r.b as usize) == (a, b));
            let e = exposure(duration, volume, particles[a], particles[b], a == b);
            pairs.push(pair_stats(row, e, config.min_count, config.confidence));
        }
    }

    let mut table = KernelTable {
        grid,
        dem_volume_m3: volume,
        dem_duration_s: duration,
        min_count: config.min_count,
        pairs,
        classes,
        provenance: provenance(config, input, notes),
        surrogate: SurrogateState::Off,
    };
    if let SurrogateSpec::LinearLog {
        folds,
        diameter_exponent,
    } = config.surrogate
    {
        table.surrogate = surrogate::fit(&table, folds, diameter_exponent);
        surrogate::fill(&mut table);
    }
    Ok((table, report))
}

/// The input's provenance, the aggregation's notes (normalisation, window) and its parameters
/// (`aggregate.config`, JSON).
fn provenance(config: &AggregateConfig, input: &AggregateInput, notes: Vec<(String, String)>) -> Vec<(String, String)> {
    let mut p = input.provenance.clone();
    p.extend(notes);
    p.push((
        "aggregate.config".into(),
        serde_json::to_string(config).unwrap_or_default(),
    ));
    p
}

/// Mean particle count per class of `grid` and the number of listed particles outside it.
fn particle_means(grid: &ClassGrid, pop: &ParticlePopulation) -> Result<(Vec<f64>, u64), TableError> {
    let n = grid.n_classes();
    match pop {
        ParticlePopulation::MeanPerClass(v) => {
            if v.len() != n {
                return Err(TableError::ParticleCountLength {
                    expected: n,
                    found: v.len(),
                });
            }
            if let Some((class, &value)) = v.iter().enumerate().find(|(_, x)| !(x.is_finite() && **x >= 0.0)) {
                return Err(TableError::BadParticleCount { class, value });
            }
            Ok((v.clone(), 0))
        }
        ParticlePopulation::Particles { radii_m, porosities } => {
            if radii_m.len() != porosities.len() {
                return Err(TableError::ParticleListLength {
                    radii: radii_m.len(),
                    porosities: porosities.len(),
                });
            }
            let mut counts = vec![0.0; n];
            let mut outside = 0;
            for (&r, &eps) in radii_m.iter().zip(porosities) {
                match grid.locate(solid_volume(r, eps), eps) {
                    Ok((s, p)) => counts[grid.class(s, p)] += 1.0,
                    Err(_) => outside += 1,
                }
            }
            Ok((counts, outside))
        }
        ParticlePopulation::Classes {
            radii_m,
            porosities,
            counts: weights,
        } => {
            if radii_m.len() != porosities.len() {
                return Err(TableError::ParticleListLength {
                    radii: radii_m.len(),
                    porosities: porosities.len(),
                });
            }
            if weights.len() != radii_m.len() {
                return Err(TableError::ParticleCountLength {
                    expected: radii_m.len(),
                    found: weights.len(),
                });
            }
            let mut counts = vec![0.0; n];
            let mut outside = 0.0;
            for ((&r, &eps), &w) in radii_m.iter().zip(porosities).zip(weights) {
                match grid.locate(solid_volume(r, eps), eps) {
                    Ok((s, p)) => counts[grid.class(s, p)] += w,
                    Err(_) => outside += w,
                }
            }
            Ok((counts, f64::round(outside) as u64))
        }
    }
}
