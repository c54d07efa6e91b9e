//! `s2_study`: the S2 wet shear-box sweeps of [`crate::studies::s2`] as a stage: runs the cases, writes `s2_runs`
//! and `s2_trends`, renders the plots, pictures and `s2_study.md` ([`crate::report::s2`]) and publishes them to
//! `<project>/reports/<pipeline>/`.
use crate::core::schema::TableSchema;
use crate::pipeline::error::StageError;
use crate::pipeline::manifest::StageOutputs;
use crate::pipeline::stage::StageCtx;
pub use crate::studies::s2::{ALL_SCHEMAS, S2StudyParams};
use crate::studies::s2::{run_study, trend_table};

pub fn run(p: &S2StudyParams, ctx: &StageCtx) -> Result<StageOutputs, StageError> {
    let r = run_study(p, ctx.progress)?;
    let runs_out = ctx.write(&r.runs)?;
    let trends_out = ctx.write(&trend_table(&r.trends))?;
    let files = crate::report::s2::render(ctx.out_dir, p, &r)?;
    let (cases, results, trends) = (&r.cases, &r.results, &r.trends);
    // Publish a copy to <project>/reports/<pipeline>/ (atomically; listed by `pipeline build`).
    let target = ctx.publish(&files)?;
    let stats = serde_json::json!({
        "cases": cases.iter().zip(results).map(|(c, r)| serde_json::json!({
            "case": c.name, "particles": r.particles, "wetted": r.wetted, "steps": r.steps, "wall_time_s": r.wall_s,
        })).collect::<Vec<_>>(),
        "trends_holding": trends.iter().filter(|t| t.holds).count(),
        "trends": trends.len(),
        "published": target.display().to_string(),
    });
    Ok(StageOutputs {
        tables: vec![runs_out, trends_out],
        files,
        stats,
        nested: vec![],
    })
}

/// `s2_study`: the S2 wet shear-box sweeps and trend verdicts.
pub struct S2StudyStage;

impl crate::pipeline::stage::Stage for S2StudyStage {
    const KIND: &'static str = "s2_study";
    const VERSION: u32 = 1;
    const MODULE: &'static str = module_path!();
    const SUMMARY: &'static str = "S2 wet shear-box sweeps and trends T1-T11 -> s2_runs, s2_trends, s2_study.md";
    type Params = S2StudyParams;
    fn schemas() -> Vec<&'static TableSchema> {
        ALL_SCHEMAS.to_vec()
    }
    fn validate(p: &S2StudyParams) -> Result<(), Vec<crate::core::validate::ConfigIssue>> {
        p.validate()
    }
    fn check_inputs(_: &S2StudyParams, kinds: &[&str]) -> Result<(), String> {
        crate::pipeline::stage::no_inputs(Self::KIND, kinds)
    }
    fn run(p: &S2StudyParams, ctx: &StageCtx) -> Result<StageOutputs, StageError> {
        run(p, ctx)
    }
}
