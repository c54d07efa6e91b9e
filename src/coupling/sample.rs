//! The PBM → DEM hand-over of a refresh: the DEM configuration of a re-run with particles sampled from the current
//! PBM population ([`super::refresh::sample_classes`]) in the scene of the run before.
use super::CouplingError;
use super::refresh::sample_classes;
use crate::dem::{DemConfig, SceneConfig};
use crate::pbm::CellPopulation;
use crate::tables::AggregateConfig;

/// Shortest side of a refreshed shear box in largest particle diameters.
pub const MIN_SIDE_DMAX: f64 = 3.0;

/// The DEM configuration of a refresh: `base` with the particle classes sampled from `pop` (about `n_particles` of
/// them, at least `min_per_class` per sampled class) at the scene's own fill, never lowered: a sample the DEM
/// cannot pack fails there with the numbers ([`crate::dem::DemError::RandomPackingFailed`]). The shear box is
/// resized (same aspect ratio) to keep the particle count, or larger for large granules; in the kneading zone the geometry fixes the free volume, so the particle
/// count follows from the fill.
pub fn refresh_dem(
    base: &DemConfig,
    pop: &[CellPopulation],
    n_particles: u32,
    min_per_class: u32,
) -> Result<DemConfig, CouplingError> {
    let (classes, d_ref) = sample_classes(pop, n_particles, min_per_class)?;
    if classes.is_empty() {
        return Err(CouplingError::EmptyPopulation);
    }
    let mut dem = base.clone();
    dem.particles.diameter_m = d_ref;
    dem.particles.classes = classes;
    if let SceneConfig::ShearBox(b) = &mut dem.scene {
        // The box keeps its aspect ratio and holds about `n_particles` at its fill, but no side is shorter than
        // MIN_SIDE_DMAX largest diameters (the neighbour cut-off needs two per side; a wide sample's largest
        // granules decide), in which case the particle count grows with the box.
        let mean_v: f64 = dem
            .particles
            .classes
            .iter()
            .map(|c| c.number_fraction * std::f64::consts::PI / 6.0 * (c.diameter_m / d_ref).powi(3))
            .sum();
        let d_max = dem.particles.classes.iter().map(|c| c.diameter_m).fold(0.0, f64::max) / d_ref;
        let volume = f64::from(n_particles) * mean_v / b.solid_fraction;
        let sides = [b.length_x_dp, b.length_y_dp, b.length_z_dp];
        let mut scale = (volume / (sides[0] * sides[1] * sides[2])).cbrt();
        let shortest = sides.iter().copied().fold(f64::INFINITY, f64::min) * scale;
        if shortest < MIN_SIDE_DMAX * d_max {
            scale *= MIN_SIDE_DMAX * d_max / shortest;
        }
        let round = |x: f64| (x * scale * 100.0).ceil() / 100.0;
        (b.length_x_dp, b.length_y_dp, b.length_z_dp) = (round(sides[0]), round(sides[1]), round(sides[2]));
    }
    Ok(dem)
}

/// `agg` with its class grid extended, at its own spacing, over every particle class of `dem`: a mass-aware sample
/// can hold granules beyond the configured classes, which on the original grid would fall outside the refreshed
/// table again.
pub fn covering_sample(agg: &AggregateConfig, dem: &DemConfig) -> AggregateConfig {
    let solid = |c: &crate::dem::ParticleClass| std::f64::consts::PI / 6.0 * c.diameter_m.powi(3) * (1.0 - c.porosity);
    let classes = &dem.particles.classes;
    let (v_lo, v_hi) = classes.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), c| {
        (lo.min(solid(c)), hi.max(solid(c)))
    });
    let (e_lo, e_hi) = classes
        .iter()
        .fold((1.0f64, 0.0f64), |(lo, hi), c| (lo.min(c.porosity), hi.max(c.porosity)));
    let mut out = agg.clone();
    out.grid = agg.grid.covering(v_lo * 0.999, v_hi * 1.001, e_lo, e_hi);
    out
}
