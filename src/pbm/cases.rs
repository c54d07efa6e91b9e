//! Named problem definitions shared by the solver benchmark (`pipeline bench pbm`), the SciPy cross-check and the
//! robustness tests.
use super::config::{
    AggregationModel, AnalyticAggregation, BreakageModel, CompartmentConfig, ConsolidationModel,
    ConstantLiquidAddition, Distribution, ExponentialConsolidation, GridConfig, LiquidAddition, PbmConfig, Scheme,
    Transport,
};

/// Feed: 15 kg/h of 1500 kg/m³ powder (2.78e-6 m³/s of solid), log-normal by number with median 60 µm and
/// geometric standard deviation 1.5 — its small tail reaches the bottom cells of the default grid (v_min 1e-14 m³,
/// 27 µm).
pub const FEED_SOLID_M3_S: f64 = 15.0 / 3600.0 / 1500.0;

/// The twin-screw-sized solver benchmark: 6 compartments in series (τ = 2 s each), a log-normal feed and the
/// matching log-normal hold-up at t = 0, sum-kernel aggregation (β = β₀(u+v)/v_ref, stronger in the two kneading
/// blocks), exponential consolidation (rate k per s, scaled like aggregation), L/S 0.1 (w/w) sprayed into the
/// first compartment, 60 s, rtol 1e-6. `n_size` size cells cover the same volume range as 40 cells at r = √2
/// (r = 2^(20/n_size)) and `n_porosity` bins split ε ∈ [0.15, 0.75]. `consolidation_k_tau` is k·τ (k τ = 0.2
/// for the ordinary case, 1e4 for the stiff variant).
pub fn twin_screw_bench(n_size: usize, n_porosity: usize, consolidation_k_tau: f64) -> PbmConfig {
    let tau = 2.0;
    let scale = [0.1, 0.3, 1.0, 0.1, 1.0, 0.1];
    let names = ["feed", "wetting", "kneading 1", "conveying", "kneading 2", "discharge"];
    let compartments = names
        .iter()
        .zip(scale)
        .map(|(n, s)| CompartmentConfig {
            name: (*n).to_string(),
            residence_time_s: tau,
            aggregation_scale: s,
            consolidation_scale: 1.0,
            ..CompartmentConfig::default()
        })
        .collect();
    let lognormal = |solid: f64| Distribution::Lognormal {
        solid_volume_m3: solid,
        median_diameter_m: 60e-6,
        geometric_std: 1.5,
        porosity: 0.6,
        liquid_to_solid: 0.0,
    };
    PbmConfig {
        grid: GridConfig {
            min_volume_m3: 1e-14,
            ratio: 2f64.powf(20.0 / n_size as f64),
            n_size,
            porosity_edges: (0..=n_porosity)
                .map(|k| 0.15 + 0.6 * k as f64 / n_porosity as f64)
                .collect(),
        },
        compartments,
        transport: Transport::Series,
        feed: lognormal(FEED_SOLID_M3_S),
        initial: lognormal(FEED_SOLID_M3_S * tau),
        aggregation: AggregationModel::Sum(AnalyticAggregation {
            beta0: 2e-7,
            reference_volume_m3: 1e-12,
        }),
        breakage: BreakageModel::None,
        consolidation: ConsolidationModel::Exponential(ExponentialConsolidation {
            rate_per_s: consolidation_k_tau / tau,
            min_porosity: 0.2,
        }),
        liquid_addition: LiquidAddition::Constant(ConstantLiquidAddition {
            compartment: 1,
            start_s: 0.0,
            end_s: 60.0,
            rate_m3_s: 0.1 * 15.0 / 3600.0 / 1000.0,
        }),
        scheme: Scheme::CellAverage,
        output_times_s: (1..=12).map(|k| 5.0 * k as f64).collect(),
        ..PbmConfig::default()
    }
}
