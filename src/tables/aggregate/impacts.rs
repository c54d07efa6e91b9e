//! Per class: impacts of its particles (particle–particle impacts counted for each partner inside the grid, plus
//! particle–wall impacts), impact frequency per particle `f_imp,a = n_a / (T N_a)` (model.md §3.2) and the
//! impact-speed distributions of all impacts and of wall impacts.
//!
//! A particle–particle impact whose partner lies outside the grid still counts for the partner inside it: the
//! impact happened to that particle (the pair itself is dropped from the pair statistics and reported).
use crate::tables::ClassStats;

/// Raw per-class reduction from the events.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct ClassRow {
    pub class: u32,
    pub impacts: u64,
    pub wall_impacts: u64,
    pub speed_quantiles: Vec<f64>,
    pub wall_speed_quantiles: Vec<f64>,
}

/// Statistics of one class from its raw reduction (or none), its mean particle count and the window length.
pub(super) fn class_stats(row: Option<&ClassRow>, particles_mean: f64, duration_s: f64, min_count: u64) -> ClassStats {
    let impacts = row.map_or(0, |r| r.impacts);
    let wall = row.map_or(0, |r| r.wall_impacts);
    let per_particle = |n: u64| {
        if particles_mean > 0.0 {
            n as f64 / (duration_s * particles_mean)
        } else {
            0.0
        }
    };
    let zeros = || vec![0.0; crate::tables::N_QUANTILES];
    ClassStats {
        particles_mean,
        impact_count: impacts,
        impact_freq_per_s: per_particle(impacts),
        speed_quantiles_m_s: row.map_or_else(zeros, |r| r.speed_quantiles.clone()),
        covered: impacts >= min_count && particles_mean > 0.0,
        wall_impact_count: wall,
        wall_impact_freq_per_s: per_particle(wall),
        wall_speed_quantiles_m_s: row.map_or_else(zeros, |r| r.wall_speed_quantiles.clone()),
    }
}
