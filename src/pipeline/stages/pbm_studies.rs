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

/// `pbm_benchmarks`: exact-solution errors of the PBM schemes.
pub struct BenchmarksStage;

impl crate::pipeline::stage::Stage for BenchmarksStage {
    const KIND: &'static str = "pbm_benchmarks";
    const VERSION: u32 = 1;
    const MODULE: &'static str = module_path!();
    const SUMMARY: &'static str = "PBM schemes against exact solutions (model.md section 7) -> benchmark_errors";
    type Params = BenchmarkConfig;
    fn schemas() -> Vec<&'static crate::core::schema::TableSchema> {
        vec![&crate::pbm::BENCHMARK_ERRORS]
    }
    fn validate(p: &BenchmarkConfig) -> Result<(), Vec<ConfigIssue>> {
        p.validate()
    }
    fn check_inputs(_: &BenchmarkConfig, kinds: &[&str]) -> Result<(), String> {
        crate::pipeline::stage::no_inputs(Self::KIND, kinds)
    }
    fn run(p: &BenchmarkConfig, ctx: &StageCtx) -> Result<StageOutputs, StageError> {
        run_benchmarks(p, ctx)
    }
}

/// `stiff_cases`: stiff and extreme PBM cases, implicit vs explicit.
pub struct StiffStage;

impl crate::pipeline::stage::Stage for StiffStage {
    const KIND: &'static str = "stiff_cases";
    const VERSION: u32 = 1;
    const MODULE: &'static str = module_path!();
    const SUMMARY: &'static str = "stiff and extreme PBM cases, implicit vs explicit -> stiff_cases";
    type Params = StiffConfig;
    fn schemas() -> Vec<&'static crate::core::schema::TableSchema> {
        vec![&crate::pbm::STIFF_CASES]
    }
    fn validate(p: &StiffConfig) -> Result<(), Vec<ConfigIssue>> {
        validate_stiff(p)
    }
    fn check_inputs(_: &StiffConfig, kinds: &[&str]) -> Result<(), String> {
        crate::pipeline::stage::no_inputs(Self::KIND, kinds)
    }
    fn run(p: &StiffConfig, ctx: &StageCtx) -> Result<StageOutputs, StageError> {
        run_stiff(p, ctx)
    }
}
