//! The bi-directional PBM–DEM coupling of S1 (model.md §4.3) as a library: the PBM integrates in segments; after
//! each segment the drift metrics of [`refresh`] compare its population with the one the kernel tables were built
//! from and, past a threshold (mode `drift`) or at every check (mode `fixed_interval`, the coupled reference), a
//! [`TableSource`] re-runs the DEM with particles sampled from the current population ([`sample`]) and rebuilds the
//! tables; the PBM resumes on them. Residence times can follow the DEM's axial transport ([`residence`]).
//!
//! The pipeline's `coupled_pbm` stage implements [`TableSource`] with cached nested store entries; this module
//! never touches the store or the pipeline.
pub mod library;
pub mod library_compare;
mod library_fit;
pub mod refresh;
pub mod refresh_log;
pub mod residence;
pub mod sample;
mod simulate;
#[cfg(test)]
mod tests;

pub use refresh::{RefreshConfig, RefreshMode, RefreshSource, SizeDistribution};
pub use refresh_log::REFRESH_LOG;
pub use residence::ResidenceSource;
pub use simulate::{CoupledRun, simulate};

use crate::core::hash::{CacheKey, KeyHasher};
use crate::core::validate::{ConfigIssue, Validator};
use crate::dem::DemConfig;
use crate::pbm::PbmConfig;
use crate::tables::KernelTable;

/// Parameters of a coupled PBM run.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CoupledParams {
    pub pbm: PbmConfig,
    pub refresh: RefreshConfig,
    /// Where the compartments' residence times come from.
    pub residence: ResidenceSource,
}

impl CoupledParams {
    pub fn validate(&self) -> Result<(), Vec<ConfigIssue>> {
        let mut issues = crate::core::validate::prefixed("pbm.", self.pbm.validate());
        let r = &self.refresh;
        let mut v = Validator::new();
        v.positive("refresh.check_interval_s", r.check_interval_s);
        v.range(
            "refresh.max_outside_number_fraction",
            r.max_outside_number_fraction,
            0.0,
            1.0,
        );
        v.range(
            "refresh.max_outside_mass_fraction",
            r.max_outside_mass_fraction,
            0.0,
            1.0,
        );
        v.range("refresh.max_l1_distance", r.max_l1_distance, 0.0, 2.0);
        v.range("refresh.max_d50_shift", r.max_d50_shift, 0.0, 100.0);
        v.range("refresh.max_porosity_shift", r.max_porosity_shift, 0.0, 1.0);
        v.count("refresh.max_refreshes", u64::from(r.max_refreshes), 0, 1000);
        v.count("refresh.dem_particles", u64::from(r.dem_particles), 10, 200_000);
        v.count("refresh.min_per_class", u64::from(r.min_per_class), 1, 10_000);
        if !self.pbm.needs_kernel_table() {
            v.push(
                "pbm.aggregation",
                "a coupled PBM needs mechanistic aggregation or breakage (kernel-table driven)",
            );
        }
        if let Err(e) = v.finish() {
            issues.extend(e);
        }
        if issues.is_empty() { Ok(()) } else { Err(issues) }
    }
}

impl CacheKey for CoupledParams {
    fn hash_into(&self, h: &mut KeyHasher) {
        let Self {
            pbm,
            refresh,
            residence,
        } = self;
        pbm.hash_into(h);
        h.field("refresh", refresh).field("residence", residence);
    }
}

/// The DEM run behind the kernel tables in use.
#[derive(Debug, Clone, PartialEq)]
pub struct DemState {
    /// Identity of the run (the pipeline's store key), recorded in `refresh_log`.
    pub dem_key: String,
    /// The population the tables stand for, on the PBM size cells: the DEM run's own particles for the first
    /// tables, the PBM population a refresh sampled for refreshed ones (set by [`simulate`]).
    pub reference: SizeDistribution,
    pub particles: u64,
    /// Particle-weighted mean axial velocity per screw element kind (`dem_elements`).
    pub axial: Vec<(crate::events::ElementKind, f64)>,
}

/// New kernel tables from a DEM re-run, and what they cost.
#[derive(Debug, Clone)]
pub struct Rebuilt {
    /// One table per table in use, aggregated as the originals were.
    pub tables: Vec<KernelTable>,
    pub state: DemState,
    /// DEM particle-steps computed for this rebuild (0 when an earlier identical run was reused).
    pub particle_steps: u64,
    /// Wall time this rebuild spent (0 when reused).
    pub wall_s: f64,
    /// Wall time of the DEM and aggregation as first computed, also when reused (the honest cost of a refresh).
    pub build_wall_s: f64,
    pub reused: bool,
}

/// Where refreshed kernel tables come from: runs the DEM configuration and aggregates its events as the tables in
/// use were aggregated.
pub trait TableSource {
    fn rebuild(&mut self, dem: DemConfig, edges: &[f64]) -> Result<Rebuilt, CouplingError>;
}

#[derive(Debug, thiserror::Error)]
pub enum CouplingError {
    #[error("PBM: {0}")]
    Pbm(#[from] crate::pbm::PbmError),
    #[error("DEM: {0}")]
    Dem(#[from] crate::dem::DemError),
    #[error("kernel tables: {0}")]
    Table(#[from] crate::tables::TableError),
    /// The table source failed (e.g. the store could not be written); its own error, unchanged.
    #[error(transparent)]
    Source(Box<dyn std::error::Error + Send + Sync>),
    #[error(
        "compartments[{compartment}] takes its residence time from the DEM, but the DEM run has no `{}` element",
        element.as_str()
    )]
    ResidenceNoElement {
        compartment: usize,
        element: crate::events::ElementKind,
    },
    #[error(
        "compartments[{compartment}]: the DEM's mean axial velocity in `{}` elements is {velocity_m_s:.3e} m/s \
         (no net forward transport), so no residence time follows; run the DEM longer or use residence = \
         {{ model = \"config\" }}",
        element.as_str()
    )]
    ResidenceNoTransport {
        compartment: usize,
        element: crate::events::ElementKind,
        velocity_m_s: f64,
    },
    /// With the DEM's residence times a compartment's steady hold-up exceeds the densest packing.
    #[error("compartments[{compartment}].holdup_volume_m3 with the DEM's residence time: {message}")]
    HoldupOverfull { compartment: usize, message: String },
    #[error("a kernel-table library serves sheared-box refreshes only (its runs are sheared boxes)")]
    LibraryScene,
    #[error("a kernel-table library needs a sheared box with a finite, non-zero shear rate, got {shear_per_s} 1/s")]
    LibraryShear { shear_per_s: f64 },
    #[error("empty PBM population at a refresh")]
    EmptyPopulation,
    #[error(
        "refresh sample: the {classes} PBM cells holding {:.0} % of the solid mass need {min_per_class} particles \
         each, more than refresh.dem_particles = {particles}; raise dem_particles or lower refresh.min_per_class",
        100.0 * mass_fraction
    )]
    SampleTooSmall {
        classes: usize,
        min_per_class: u32,
        particles: u32,
        mass_fraction: f64,
    },
    #[error("no kernel table")]
    NoTable,
    #[error(
        "at t = {t_s} s the population left the kernel table's coverage: {:.1} % of granules and {:.1} % of solid \
         volume lie in classes the table does not cover (limits {:.1} % / {:.1} %), d50 = {d50_m:.3e} m; rebuild the \
         tables (refresh.mode = \"drift\") or set refresh.allow_extrapolation = true",
        100.0 * outside_number, 100.0 * outside_mass, 100.0 * max_number, 100.0 * max_mass
    )]
    LeftCoverage {
        t_s: f64,
        outside_number: f64,
        outside_mass: f64,
        max_number: f64,
        max_mass: f64,
        d50_m: f64,
    },
}
