//! `pbm_benchmarks` and `stiff_cases`: the PBM verification studies as stages (exact-solution errors of
//! model.md §7 for every case, scheme and grid ratio; the stiff and extreme matrix, implicit vs explicit).
use crate::core::hash::{CacheKey, KeyHasher};
use crate::core::validate::{ConfigIssue, Validator};
use crate::pbm::{BenchmarkConfig, StiffConfig};
use crate::pipeline::error::StageError;
use crate::pipeline::manifest::StageOutputs;
use crate::pipeline::stage::StageCtx;

pub fn run_benchmarks(cfg: &BenchmarkConfig, ctx: &StageCtx) -> Result<StageOutputs, StageError> {
    (ctx.progress)(0.01);
    let table = crate::pbm::run_benchmarks(cfg)?;
    let t = ctx.write(&table)?;
    Ok(StageOutputs {
        tables: vec![t],
        files: vec![],
        stats: serde_json::json!({}),
        nested: vec![],
    })
}

pub fn run_stiff(cfg: &StiffConfig, ctx: &StageCtx) -> Result<StageOutputs, StageError> {
    (ctx.progress)(0.01);
    let table = crate::pbm::run_stiff_cases(cfg)?;
    let t = ctx.write(&table)?;
    Ok(StageOutputs {
        tables: vec![t],
        files: vec![],
        stats: serde_json::json!({}),
        nested: vec![],
    })
}

/// Validation of the stiff-case study parameters.
pub fn validate_stiff(cfg: &StiffConfig) -> Result<(), Vec<ConfigIssue>> {
    let mut v = Validator::new();
    v.count("explicit_max_steps", cfg.explicit_max_steps, 10, 100_000_000);
    v.range("rtol", cfg.rtol, 1e-14, 0.1);
    v.finish()
}

impl CacheKey for StiffConfig {
    fn hash_into(&self, h: &mut KeyHasher) {
        let Self {
            explicit_max_steps,
            rtol,
        } = self;
        h.field("explicit_max_steps", explicit_max_steps).field("rtol", rtol);
    }
}
