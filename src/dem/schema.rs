//! Output schemas of the DEM stage. The `collision_events` table belongs to `events`; the DEM itself writes the
//! `dem_observables` time series (one row per output interval; SI units, unit suffix in the column name).
use crate::core::schema::{DType::*, TableSchema, col};

/// Time series of bulk observables of a DEM run. Stresses use the compression-positive convention
/// σ = (1/V) [Σ_p m v′ ⊗ v′ + Σ_c b ⊗ F], v′ the velocity relative to the imposed shear flow, b = x_i − x_j the
/// branch vector and F the force on i. `bridges_per_particle` is Z̄_b = 2 N_b / n_p with every bridge counted once
/// (S2 eq. 13), `bridge_liquid_fraction` is V_bf (S2 eq. 12); see `dem::liquid_state`.
pub static DEM_OBSERVABLES: TableSchema = TableSchema {
    name: "dem_observables",
    version: 1,
    description: "Bulk observables of a DEM run, one row per output interval (first row at t = 0).",
    columns: &[
        col("time_s", Float64, "s", "simulation time"),
        col("step", UInt64, "", "time-step index"),
        col("particles", UInt64, "", "number of particles"),
        col(
            "coordination_number",
            Float64,
            "1",
            "mean contacts per particle, 2 × contacts / particles",
        ),
        col(
            "granular_temperature_m2_s2",
            Float64,
            "m2/s2",
            "⟨|v − u(x)|²⟩/3, fluctuation about the imposed shear flow",
        ),
        col(
            "stress_xx_pa",
            Float64,
            "Pa",
            "stress xx (kinetic + contact, compression positive)",
        ),
        col("stress_yy_pa", Float64, "Pa", "stress yy"),
        col("stress_zz_pa", Float64, "Pa", "stress zz"),
        col("stress_xy_pa", Float64, "Pa", "stress xy"),
        col(
            "stress_xz_pa",
            Float64,
            "Pa",
            "stress xz (gradient x, flow z: the shear stress of the box)",
        ),
        col("stress_yz_pa", Float64, "Pa", "stress yz"),
        col(
            "collision_rate_per_s",
            Float64,
            "1/s",
            "contacts ended per unit time over the preceding interval",
        ),
        col(
            "kinetic_energy_j",
            Float64,
            "J",
            "translational + rotational kinetic energy in the lab frame",
        ),
        col("solid_fraction", Float64, "1", "particle volume / box volume"),
        col(
            "bridges_per_particle",
            Float64,
            "1",
            "liquid bridges per particle (0 for dry runs)",
        ),
        col(
            "bridge_liquid_fraction",
            Float64,
            "1",
            "liquid in bridges / (bridge + surface liquid) (0 for dry runs)",
        ),
    ],
};

/// Liquid distribution of a wet DEM run, one row per output interval (first row at t = 0): totals and
/// quantiles (linear interpolation of order statistics) of the per-particle surface liquid and of the live
/// bridge volumes.
pub static DEM_LIQUID: TableSchema = TableSchema {
    name: "dem_liquid",
    version: 1,
    description: "Surface and bridge liquid of a DEM run, one row per output interval (first row at t = 0).",
    columns: &[
        col("time_s", Float64, "s", "simulation time"),
        col("step", UInt64, "", "time-step index"),
        col(
            "surface_liquid_m3",
            Float64,
            "m3",
            "total surface liquid on the particles",
        ),
        col("bridge_liquid_m3", Float64, "m3", "total liquid in live bridges"),
        col("bridges", UInt64, "", "live liquid bridges, each counted once"),
        col("wet_particles", UInt64, "", "particles with surface liquid > 0"),
        col(
            "surface_liquid_q10_m3",
            Float64,
            "m3",
            "10 % quantile of surface liquid over particles",
        ),
        col("surface_liquid_q50_m3", Float64, "m3", "median surface liquid"),
        col(
            "surface_liquid_q90_m3",
            Float64,
            "m3",
            "90 % quantile of surface liquid",
        ),
        col("surface_liquid_max_m3", Float64, "m3", "largest surface liquid"),
        col(
            "bridge_volume_q10_m3",
            Float64,
            "m3",
            "10 % quantile of bridge volume over live bridges (0 if none)",
        ),
        col("bridge_volume_q50_m3", Float64, "m3", "median bridge volume"),
        col("bridge_volume_q90_m3", Float64, "m3", "90 % quantile of bridge volume"),
        col("bridge_volume_max_m3", Float64, "m3", "largest bridge volume"),
    ],
};

/// Every schema the DEM stage owns.
pub static ALL_SCHEMAS: &[&TableSchema] = &[&DEM_OBSERVABLES, &DEM_ELEMENTS, &DEM_LIQUID];

/// Per screw element of a kneading-zone run (Issue 6; model.md §4.1 "axial velocity / residence time per
/// compartment"): time averages over every force evaluation of the run.
pub static DEM_ELEMENTS: TableSchema = TableSchema {
    name: "dem_elements",
    version: 1,
    description: "Per screw element of a kneading-zone DEM run: axial transport and collision counts.",
    columns: &[
        col("element", UInt32, "", "element index from z = 0 upward"),
        col("kind", Utf8, "", "kneading or conveying"),
        col("z_start_m", Float64, "m", "element start"),
        col("z_end_m", Float64, "m", "element end"),
        col(
            "mean_particles",
            Float64,
            "1",
            "time-averaged number of particles in the element",
        ),
        col(
            "mean_axial_velocity_m_s",
            Float64,
            "m/s",
            "time-averaged mean particle v_z in the element",
        ),
        col(
            "residence_time_s",
            Float64,
            "s",
            "length / mean axial velocity (negative: net backflow; infinite: no net transport)",
        ),
        col(
            "pp_collisions",
            UInt64,
            "",
            "particle-particle contacts ended, by first-touch z",
        ),
        col(
            "wall_collisions",
            UInt64,
            "",
            "particle-wall contacts ended, by first-touch z",
        ),
        col(
            "pp_collision_frequency_per_s",
            Float64,
            "1/s",
            "pp_collisions / (mean_particles x duration): collisions per particle per second",
        ),
    ],
};
