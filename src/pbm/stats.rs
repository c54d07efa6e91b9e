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
    /// Newton-matrix factorisations by cause: first step, step/order change beyond the γ-ratio bound, age,
    /// Newton trouble (failure or a fresh Jacobian).
    pub lu_by_cause: [u64; 4],
    /// Jacobian evaluations by the same causes (step change never re-evaluates J).
    pub jacobian_by_cause: [u64; 4],
    pub rhs_evaluations: u64,
    pub jacobian_evaluations: u64,
    /// Largest −y/atol over the accepted steps (BDF; 0 when nothing went below zero): negative contents are kept
    /// (they are empty cells to the mechanisms), and this says how far below zero, in absolute tolerances.
    pub negative_excess: f64,
    /// Amounts added by clipping round-off negatives to zero (number, liquid m³, gas m³; explicit method).
    pub clipped_number: f64,
    pub clipped_liquid_m3: f64,
    pub clipped_gas_m3: f64,
    /// Non-zeros of the iteration matrix (0 for explicit runs).
    pub jacobian_nnz: u64,
    /// PBM cells outside the kernel tables' grids (their kernels come from the fitted fallbacks).
    pub kernel_table_clamped_cells: u64,
    /// PBM cell pairs whose collision kernel comes from a fallback rather than a covered table entry.
    pub kernel_surrogate_pairs: u64,
    /// Largest cross-validated RMSE of `ln` among the fallback models in use (≈ their relative error; 0 if none).
    pub kernel_fallback_cv_rmse_ln: f64,
    pub wall_time_s: f64,
    /// Wall time split of the implicit method: right-hand sides (Newton iterations), Jacobian evaluations,
    /// factorisations of the Newton matrix and the Newton solves.
    pub time_rhs_s: f64,
    pub time_jacobian_s: f64,
    pub time_factor_s: f64,
    pub time_solve_s: f64,
    /// Accepted steps per BDF order (index 0 = order 1).
    pub steps_by_order: [u64; 5],
}

/// Why the Newton matrix (or the Jacobian) was rebuilt.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SetupCause {
    Start = 0,
    StepChange = 1,
    Age = 2,
    NewtonFailure = 3,
}

impl SetupCause {
    pub const NAMES: [&'static str; 4] = ["start", "step_change", "age", "newton_failure"];
}

impl SolverStats {
    pub fn count_lu(&mut self, why: SetupCause) {
        self.lu_by_cause[why as usize] += 1;
    }
    pub fn count_jacobian(&mut self, why: SetupCause) {
        self.jacobian_by_cause[why as usize] += 1;
    }
}
