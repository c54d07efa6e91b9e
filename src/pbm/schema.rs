//! Output schemas of the PBM stage (SI units, unit suffixes in column names). Conservation errors are relative
//! balances of the whole granulator (see `invariants.rs`), repeated on every compartment row of a time.
use crate::core::schema::{DType::*, TableSchema, col};

pub const SCHEMA_VERSION: u32 = 1;

pub static PBM_STATE: TableSchema = TableSchema {
    name: "pbm_state",
    version: 2,
    description: "Cell contents of the size × porosity PBM at each output time, one row per compartment and cell.",
    columns: &[
        col("time_s", Float64, "s", "output time"),
        col("compartment", UInt32, "", "compartment index, 1 = feed end"),
        col("size_bin", UInt32, "", "size cell index, 0 = smallest"),
        col("porosity_bin", UInt32, "", "porosity bin index, 0 = lowest porosity"),
        col("solid_volume_m3", Float64, "m3", "pivot solid volume of the size cell"),
        col(
            "porosity",
            Float64,
            "1",
            "granule porosity (l_int+g)/(s+l_int+g) of the cell's mean granule; bin mid-point if empty",
        ),
        col("number", Float64, "1", "number of granules in the cell"),
        col("liquid_m3", Float64, "m3", "total liquid (pore + surface) of the cell"),
        col("gas_m3", Float64, "m3", "total pore gas of the cell"),
        col(
            "diameter_solid_m",
            Float64,
            "m",
            "solid-equivalent diameter of the pivot, (6 v/π)^(1/3)",
        ),
        col(
            "diameter_envelope_m",
            Float64,
            "m",
            "envelope (granule) diameter of the cell's mean granule, (6 v/(π(1 − ε)))^(1/3)",
        ),
        col(
            "volume_lower_m3",
            Float64,
            "m3",
            "lower solid-volume edge of the size cell (0 for cell 0)",
        ),
        col(
            "volume_upper_m3",
            Float64,
            "m3",
            "upper solid-volume edge of the size cell",
        ),
        col("porosity_lower", Float64, "1", "lower edge of the porosity bin"),
        col("porosity_upper", Float64, "1", "upper edge of the porosity bin"),
    ],
};

pub static PBM_PSD: TableSchema = TableSchema {
    name: "pbm_psd",
    version: 1,
    description: "Mass-based size distributions (q3, Q3) per output time, compartment and diameter bin, on the solid-equivalent and on the envelope (granule) diameter.",
    columns: &[
        col("time_s", Float64, "s", "output time"),
        col("compartment", UInt32, "", "compartment index, 1 = feed end"),
        col(
            "size_bin",
            UInt32,
            "",
            "diameter bin; bins 0 … n_size − 1 are the PBM size cells, two more above hold envelope diameters past the top cell",
        ),
        col(
            "diameter_lower_m",
            Float64,
            "m",
            "lower bin edge, (6 e_k/π)^(1/3) of the solid-volume edge (0 for bin 0)",
        ),
        col("diameter_upper_m", Float64, "m", "upper bin edge"),
        col(
            "solid_volume_m3",
            Float64,
            "m3",
            "solid volume of the size cell (summed over porosity bins; 0 in the two extra bins)",
        ),
        col(
            "mass_fraction_solid",
            Float64,
            "1",
            "solid-mass fraction with solid-equivalent diameter in the bin",
        ),
        col(
            "cumulative_solid",
            Float64,
            "1",
            "Q3 of the solid-equivalent diameter at the upper edge",
        ),
        col(
            "q3_per_ln_d_solid",
            Float64,
            "1",
            "q3 density per unit ln d (bin 0 uses the geometric continuation v_1/r as its lower edge)",
        ),
        col(
            "mass_fraction_envelope",
            Float64,
            "1",
            "solid-mass fraction with envelope diameter in the bin (each cell spread uniformly in ln d over its width at its porosity; beyond the last bin lumped into it)",
        ),
        col(
            "cumulative_envelope",
            Float64,
            "1",
            "Q3 of the envelope diameter at the upper edge",
        ),
        col(
            "q3_per_ln_d_envelope",
            Float64,
            "1",
            "q3 density of the envelope diameter per unit ln d",
        ),
    ],
};

pub static PBM_SUMMARY: TableSchema = TableSchema {
    name: "pbm_summary",
    version: 3,
    description: "Moments, size quantiles, porosity, liquid, conservation errors and solver statistics per output time and compartment.",
    columns: &[
        col("time_s", Float64, "s", "output time"),
        col("compartment", UInt32, "", "compartment index, 1 = feed end"),
        col("m0", Float64, "1", "number of granules (zeroth moment in solid volume)"),
        col("m1_m3", Float64, "m3", "total solid volume (first moment)"),
        col("m2_m6", Float64, "m6", "second moment of solid volume"),
        col(
            "d10_envelope_m",
            Float64,
            "m",
            "10 % quantile of the envelope-volume-weighted distribution of envelope diameter (6(s+P)/π)^(1/3)",
        ),
        col(
            "d50_envelope_m",
            Float64,
            "m",
            "median of the envelope-volume-weighted envelope diameter",
        ),
        col(
            "d90_envelope_m",
            Float64,
            "m",
            "90 % quantile of the envelope-volume-weighted envelope diameter",
        ),
        col(
            "mean_porosity",
            Float64,
            "1",
            "total pore volume / total envelope volume",
        ),
        col(
            "mean_liquid_m3",
            Float64,
            "m3",
            "liquid per granule (total liquid / m0)",
        ),
        col(
            "moisture_percent_ww",
            Float64,
            "%",
            "liquid mass over wet granule mass, 100 ρ_l L / (ρ_s S + ρ_l L), in % w/w (0 when empty)",
        ),
        col("surface_liquid_m3", Float64, "m3", "total surface liquid Σ(l − l_int)"),
        col(
            "pore_liquid_m3",
            Float64,
            "m3",
            "total pore liquid Σ l_int, l_int = min(S_g g, l)",
        ),
        col(
            "number_error",
            Float64,
            "1",
            "relative number balance error of the whole granulator",
        ),
        col("solid_error", Float64, "1", "relative solid balance error"),
        col("liquid_error", Float64, "1", "relative liquid balance error"),
        col("gas_error", Float64, "1", "relative gas balance error"),
        col(
            "lost_number",
            Float64,
            "1",
            "cumulative number of granules born beyond the top of the grid",
        ),
        col(
            "lost_solid_m3",
            Float64,
            "m3",
            "cumulative solid booked outside the grid: births beyond its top (> 0) and the solid difference of fragments lighter than its smallest pivot (either sign, round-off size)",
        ),
        col(
            "outflow_solid_m3",
            Float64,
            "m3",
            "cumulative solid discharged from the last compartment",
        ),
        col(
            "surrogate_collision_fraction",
            Float64,
            "1",
            "share of the compartment's collision rate Σ C_ab F_a F_b from kernel-table fallbacks (surrogate) rather than covered table entries; 0 with analytic kernels",
        ),
        col(
            "surrogate_mass_fraction",
            Float64,
            "1",
            "share of the compartment's solid in cells whose impact statistics come from kernel-table fallbacks (outside the table grid or in uncovered classes); 0 with analytic kernels",
        ),
        col("steps", UInt64, "", "accepted steps until this time"),
        col(
            "rejections",
            UInt64,
            "",
            "rejected step attempts until this time (whole run for the last row)",
        ),
        col("newton_iterations", UInt64, "", "Newton iterations of the whole run"),
        col(
            "lu_factorisations",
            UInt64,
            "",
            "numeric LU factorisations of the whole run",
        ),
    ],
};

pub static BENCHMARK_ERRORS: TableSchema = TableSchema {
    name: "benchmark_errors",
    version: SCHEMA_VERSION,
    description: "Errors of the PBM against the exact solutions of model.md §7 per case, scheme and grid ratio.",
    columns: &[
        col(
            "case",
            Utf8,
            "",
            "exact-solution case (constant, sum, product, bivariate_constant, ziff_mcgrady_1..4, aggregation_breakage)",
        ),
        col("scheme", Utf8, "", "cell_average | fixed_pivot"),
        col("grid_ratio", Float64, "1", "ratio of consecutive size-cell edges"),
        col("m0_rel_error", Float64, "1", "(M0 − exact)/exact at the final time"),
        col("m1_rel_error", Float64, "1", "(M1 − exact)/exact"),
        col(
            "m2_rel_error",
            Float64,
            "1",
            "(M2 − exact)/exact (M11 for the bivariate case)",
        ),
        col(
            "density_error",
            Float64,
            "1",
            "mass-weighted mean of |N_i − N_i,exact|/N_i,exact over cells (§7.6); NaN where not computed",
        ),
        col("run_time_s", Float64, "s", "wall time of the solve"),
        col("steps", UInt64, "", "accepted steps"),
        col(
            "status",
            Utf8,
            "",
            "ok, or the solver error that stopped this case (its errors are then NaN)",
        ),
    ],
};

pub static STIFF_CASES: TableSchema = TableSchema {
    name: "stiff_cases",
    version: SCHEMA_VERSION,
    description: "Stiff and extreme PBM cases solved by the implicit BDF and the explicit RK23.",
    columns: &[
        col("case", Utf8, "", "case name"),
        col("method", Utf8, "", "bdf | explicit_rk23"),
        col("finite", Boolean, "", "every value of every output state is finite"),
        col(
            "non_negative",
            Boolean,
            "",
            "no number, liquid or gas below −atol (empty to the solver tolerance) at any output",
        ),
        col(
            "number_error",
            Float64,
            "1",
            "largest relative number balance error over the outputs",
        ),
        col("solid_error", Float64, "1", "largest relative solid balance error"),
        col("liquid_error", Float64, "1", "largest relative liquid balance error"),
        col("gas_error", Float64, "1", "largest relative gas balance error"),
        col(
            "steps",
            UInt64,
            "",
            "accepted steps (up to the failure for incomplete runs)",
        ),
        col("rejections", UInt64, "", "rejected step attempts"),
        col("run_time_s", Float64, "s", "wall time"),
        col(
            "completed",
            Boolean,
            "",
            "reached the final time (false: step limit or step-size failure)",
        ),
    ],
};

pub static ALL_SCHEMAS: &[&TableSchema] = &[&PBM_STATE, &PBM_PSD, &PBM_SUMMARY, &BENCHMARK_ERRORS, &STIFF_CASES];
