//! The PBM → DEM hand-over of a refresh: the DEM configuration of a re-run with particles sampled from the current
//! PBM population ([`super::refresh::sample_classes`]) in the scene of the run before.
use super::CouplingError;
use super::refresh::sample_classes;
use crate::dem::{DemConfig, SceneConfig};
use crate::pbm::{CLOSE_PACKING, CellPopulation};

/// Largest ratio between a sampled DEM class diameter and the reference diameter (classes beyond are left out of
/// the DEM sample; their coverage is then judged by the table's bounded extrapolation).
pub const MAX_SIZE_RATIO: f64 = 2.0;

/// Safety margin on the densest packing ([`CLOSE_PACKING`]): the embedded DEM packs its start on a lattice sized by
/// the largest particle, with wall clearances and jitter, so a sample's start fill is capped at 90 % of
/// `CLOSE_PACKING · (mean d³)/d_max³`. The margin is a chosen value, not a measured one; the kneading zone may still
/// need [`fit_kneading_fill`].
pub const PACKING_MARGIN: f64 = 0.9;

/// The DEM configuration of a refresh: `base` with the particle classes sampled from `pop` (about `n_particles` of
/// them), the start fill capped at what the lattice can hold (3 decimals, so cache keys stay stable), the shear box
/// resized to keep the particle count, the kneading zone's fill lowered until its packing succeeds.
pub fn refresh_dem(base: &DemConfig, pop: &[CellPopulation], n_particles: u32) -> Result<DemConfig, CouplingError> {
    let (classes, d_ref) = sample_classes(pop, n_particles, MAX_SIZE_RATIO);
    if classes.is_empty() {
        return Err(CouplingError::EmptyPopulation);
    }
    let mut dem = base.clone();
    dem.particles.diameter_m = d_ref;
    dem.particles.classes = classes;
    let d_max = dem.particles.classes.iter().map(|c| c.diameter_m).fold(0.0, f64::max);
    let mean_d3: f64 = dem
        .particles
        .classes
        .iter()
        .map(|c| c.number_fraction * c.diameter_m.powi(3))
        .sum();
    let phi_fit = PACKING_MARGIN * CLOSE_PACKING * mean_d3 / d_max.powi(3);
    let cap = |phi: f64| (phi.min(phi_fit) * 1000.0).floor() / 1000.0;
    // Shear box: keep roughly the requested particle count by scaling the box (in reference diameters) to the
    // sampled sizes. Kneading zone: the geometry fixes the free volume, so the particle count follows from it.
    if let SceneConfig::KneadingZone(k) = &mut dem.scene {
        k.solid_fraction = cap(k.solid_fraction);
    }
    fit_kneading_fill(&mut dem);
    if let SceneConfig::ShearBox(b) = &mut dem.scene {
        b.solid_fraction = cap(b.solid_fraction);
        let mean_v: f64 = dem
            .particles
            .classes
            .iter()
            .map(|c| c.number_fraction * std::f64::consts::PI / 6.0 * (c.diameter_m / d_ref).powi(3))
            .sum();
        let volume = f64::from(n_particles) * mean_v / b.solid_fraction;
        let side = (volume / b.length_y_dp).sqrt();
        b.length_x_dp = (side * 100.0).round() / 100.0;
        b.length_z_dp = b.length_x_dp;
    }
    Ok(dem)
}

/// The kneading zone packs on a lattice with wall clearances, so a sample with larger granules may not fit at the
/// configured fill: lower the solid fraction (to 3 decimals, so keys stay stable) until the packing succeeds. Only
/// the setup is built (cheap); the caller runs the DEM.
pub fn fit_kneading_fill(dem: &mut DemConfig) {
    for _ in 0..8 {
        let SceneConfig::KneadingZone(k) = &mut dem.scene else {
            return;
        };
        let phi = k.solid_fraction;
        match crate::dem::setup::build(dem, &mut crate::events::NullSink::default()) {
            Err(crate::dem::DemError::PackingInfeasible { particles, sites, .. }) if particles > 0 => {
                let shrink = 0.95 * sites as f64 / particles as f64;
                if let SceneConfig::KneadingZone(k) = &mut dem.scene {
                    k.solid_fraction = ((phi * shrink.min(0.95)) * 1000.0).floor() / 1000.0;
                }
            }
            _ => return,
        }
    }
}
