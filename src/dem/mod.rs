//! Embedded discrete element engine (S2 §2.1, §2.3.1; model.md §6): soft spheres with spring–dashpot–slider
//! contacts in a Lees–Edwards sheared periodic box, pushing one [`CollisionEvent`](crate::events::CollisionEvent)
//! per contact lifetime into an [`EventSink`] and sampling a `dem_observables` time series. Imports `core`,
//! `io` (the `TableData` it returns) and `events` (the sink contract) only; it never touches files.
//!
//! Key equations: F_n = k_n δ − η_n v_n, F_t = −k_t ξ − η_t v_t with |F_t| ≤ μ|F_n| (S2 eq. 1–2);
//! η_n = −2 ln e √(m* k_n)/√(π² + ln² e) (inverse of S2 eq. 6); Δt = f · π r √(ρ/G)/(0.1631ν + 0.8766)
//! (S2 eq. 15); γ* = γ d_p^{3/2}/√(k_n/ρ_p) (S2 eq. 14). Axes: x shear gradient, y spanwise, z flow.
//!
//! Wet DEM (S2 §2.2, model.md §6.2): with `liquid.bridge = mikami` a bridge forms when two particles touch and at
//! least one carries surface liquid, fills by Mohan model C towards V_b = ½(φ_i L_i + φ_j L_j) (S2 eq. 7–9, 11),
//! pulls with the Mikami capillary force, and ruptures at the Lian distance (1 + θ/2) V_b^{1/3}, returning its
//! liquid 50/50; the contact (and its collision event) ends at rupture. After the parallel pair evaluation each
//! particle gives its bridges their liquid in pair order (in the force gather) and each bridge takes the same
//! rounded amounts, so Σ L + Σ V_b is conserved to round-off and results do not depend on the thread count
//! ([`contact::liquid_bridge`], [`liquid`]).
//!
//! Entry point: [`run`]. Lower-level pieces ([`World`], [`setup::build`], checkpoints) are public for tests,
//! benchmarks and later scenes.
pub mod boundary;
pub mod checkpoint;
pub mod config;
pub mod contact;
pub mod contacts;
pub mod engine;
pub mod error;
pub mod geometry;
pub mod integrate;
pub mod liquid;
pub mod liquid_state;
pub mod neighbor;
pub mod observe;
pub mod packing;
pub(crate) mod pair_out;
mod pair_sums;
pub mod particles;
pub mod phase;
pub mod rng;
pub mod schema;
pub mod setup;
pub mod snapshot;
pub mod vec3;
pub mod walls;
pub mod world;

#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_box;
#[cfg(test)]
mod tests_phase;
#[cfg(test)]
pub(crate) mod tests_tsg;
#[cfg(test)]
mod tests_wet;

pub use config::{
    BridgeModel, ContactConfig, DemConfig, MaterialConfig, MikamiBridge, ModulusCorrelation, ParticleClass,
    ParticlesConfig, RayleighModulus, RestitutionCorrelation, RunLength, SceneConfig, ShearBoxConfig, ShearRate,
};
pub use error::DemError;
pub use liquid::{LiquidConfig, WettingZone};
pub use schema::{ALL_SCHEMAS, DEM_ELEMENTS, DEM_LIQUID, DEM_OBSERVABLES};
pub use world::{StepExecutor, TEAM_MAX_PARTICLES, World, set_step_executor};

use crate::events::{EventSink, NullSink};
use std::time::Instant;

/// Run statistics (written into the stage manifest).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DemStats {
    pub steps: u64,
    pub particles: u64,
    pub dt_s: f64,
    pub rayleigh_time_s: f64,
    /// Shortest binary contact time at the characteristic velocity (s).
    pub contact_time_s: f64,
    pub shear_rate_per_s: f64,
    pub wall_time_s: f64,
    pub particle_steps_per_s: f64,
    /// Events handed to the sink (ended contacts plus contacts open at the end); 0 with events off.
    pub events: u64,
    /// Contacts that ended during the run (counted whether or not events are on).
    pub contacts_ended: u64,
    pub open_at_end: u64,
    pub neighbor_builds: u64,
    pub threads: usize,
    /// The sink asked to stop before the planned end.
    pub stopped_by_sink: bool,
}

/// Where the particles of one screw element were: its free volume and time-averaged particles per DEM class.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ElementExposure {
    pub kind: crate::events::ElementKind,
    pub z_start_m: f64,
    pub z_end_m: f64,
    /// Volume inside the barrel and outside the screws between `z_start_m` and `z_end_m`.
    pub free_volume_m3: f64,
    /// Time-averaged number of particles of each DEM class inside the element (aligned with the run's classes).
    pub particles_per_class: Vec<f64>,
}

/// Everything a DEM run returns besides the events.
#[derive(Debug, Clone)]
pub struct DemOutput {
    /// `dem_observables` table.
    pub observables: crate::io::TableData,
    /// `dem_liquid` table (same sampling times; all zero for dry runs).
    pub liquid: crate::io::TableData,
    /// Particles wetted by the wetting zone.
    pub wetted_particles: u64,
    pub stats: DemStats,
    pub domain_volume_m3: f64,
    pub duration_s: f64,
    pub particles_per_class: Vec<f64>,
    /// `dem_elements` table (kneading zone only).
    pub elements: Option<crate::io::TableData>,
    /// Per screw element: free volume and time-averaged particles per class (kneading-zone scenes only).
    pub element_exposure: Vec<ElementExposure>,
}

/// Runs one DEM simulation. Events go to `sink` when `config.events` is set (otherwise the sink receives none);
/// `sink.finish()` is called at the end either way. `progress` receives the fraction done (0–1) about every 1 %.
/// The thread count is that of the caller's rayon pool; results do not depend on it.
pub fn run(config: &DemConfig, sink: &mut dyn EventSink, progress: &mut dyn FnMut(f64)) -> Result<DemOutput, DemError> {
    run_observed(config, sink, progress, &mut snapshot::NoFrames)
}

/// [`run`] with a [`snapshot::FrameObserver`] asked after the initial state and after every step whether it wants
/// the state, and then handed `&World` (read-only: observing never changes the trajectory).
pub fn run_observed<O: snapshot::FrameObserver + ?Sized>(
    config: &DemConfig,
    sink: &mut dyn EventSink,
    progress: &mut dyn FnMut(f64),
    observer: &mut O,
) -> Result<DemOutput, O::Error> {
    let start = Instant::now();
    let mut null = NullSink::default();
    let events_on = config.events;
    let target: &mut dyn EventSink = if events_on { &mut *sink } else { &mut null };
    let setup = setup::build(config, target)?;
    let mut world = setup.world;
    let dt = world.dt;
    let phase::Phase {
        rows,
        liquid_rows,
        stopped,
    } = phase::run_phase(
        &mut world,
        setup.steps,
        config.output_interval_s,
        target,
        progress,
        observer,
    )?;
    let open = if stopped { 0 } else { world.flush_open_contacts(target)? };
    let events = if events_on {
        sink.finish().map_err(DemError::from)?
    } else {
        sink.finish().map_err(DemError::from)?;
        0
    };
    progress(1.0);
    let wall = start.elapsed().as_secs_f64();
    let n = world.particles.len() as u64;
    let stats = DemStats {
        steps: world.step,
        particles: n,
        dt_s: dt,
        rayleigh_time_s: setup.rayleigh_time,
        contact_time_s: setup.contact_time,
        shear_rate_per_s: setup.shear_rate,
        wall_time_s: wall,
        particle_steps_per_s: if wall > 0.0 {
            (n * world.step) as f64 / wall
        } else {
            0.0
        },
        events,
        contacts_ended: world.ended_contacts,
        open_at_end: open,
        neighbor_builds: world.neighbors.builds,
        threads: rayon::current_num_threads(),
        stopped_by_sink: stopped,
    };
    Ok(DemOutput {
        observables: observe::to_table(&rows),
        liquid: liquid_state::to_table(&liquid_rows),
        wetted_particles: setup.wetted as u64,
        stats,
        domain_volume_m3: world
            .walls
            .as_ref()
            .map_or_else(|| world.bx.volume(), |w| w.free_volume),
        duration_s: world.time,
        particles_per_class: setup.particles_per_class,
        elements: world
            .walls
            .as_ref()
            .map(|w| setup::kneading::elements_table(w, world.dt)),
        element_exposure: world
            .walls
            .as_ref()
            .map(|w| setup::kneading::element_exposure(w))
            .unwrap_or_default(),
    })
}

/// The dry S2 shear box (Table 1): d_p = 1 mm, E = 3.45e9 Pa, ν = 0.33, e_n = 0.9, μ = 0.1, lactose density
/// 1540 kg/m³ (S2 gives none), φ = 0.4 in a 20 × 5 × 20 d_p box (1528 particles; see [`ShearBoxConfig`] for why
/// the spanwise length is 5 d_p), γ* = 1, the LIGGGHTS Hooke spring–dashpot–slider, Δt = 0.2 dt_r, 10 strain
/// units. Note that γ* = 1 with the Table 1 stiffness is γ ≈ 2.1e5 1/s, i.e. a very soft regime (contact time
/// ≈ shear time, strain ≈ 0.05 per step).
pub fn shear_box_dry_s2() -> DemConfig {
    DemConfig {
        run: RunLength::Strain { strain: 10.0 },
        output_interval_s: 1e-6,
        ..DemConfig::default()
    }
}
