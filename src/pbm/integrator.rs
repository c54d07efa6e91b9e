//! Method dispatch of the time integration: the configured method's integrator (siblings over the shared step
//! bookkeeping of [`super::steps`]).
use super::config::{Method, SolverConfig};
use super::error::PbmError;
use super::problem::Problem;
pub use super::steps::Solution;

/// Integrates `p` to every time in `outs` (strictly increasing, > 0) with the configured method.
pub fn integrate(p: &Problem, outs: &[f64], cfg: &SolverConfig) -> Result<Solution, PbmError> {
    match cfg.method {
        Method::Bdf => super::bdf::integrate(p, outs, cfg),
        Method::ExplicitRk23 => super::explicit::rk23(p, outs, cfg),
    }
}
