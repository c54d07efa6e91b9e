//! Solver statistics, part of every output.
use serde::Serialize;

#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct SolverStats {
    /// "bdf" or "explicit_rk23".
    pub method: &'static str,
    /// Accepted steps.
    pub steps: u64,
    /// Rejected step attempts (error test, Newton failure, singular matrix or a significant negative value).
    pub rejections: u64,
    pub error_test_failures: u64,
    pub newton_failures: u64,
    pub positivity_rejections: u64,
    pub newton_iterations: u64,
    pub lu_factorisations: u64,
    pub rhs_evaluations: u64,
    pub jacobian_evaluations: u64,
    /// Amounts added by clipping round-off negatives to zero (number, liquid m³, gas m³).
    pub clipped_number: f64,
    pub clipped_liquid_m3: f64,
    pub clipped_gas_m3: f64,
    /// Non-zeros of the iteration matrix (0 for explicit runs).
    pub jacobian_nnz: u64,
    /// PBM cells outside the kernel table's grid that were mapped to the nearest table class.
    pub kernel_table_clamped_cells: u64,
    pub wall_time_s: f64,
}
