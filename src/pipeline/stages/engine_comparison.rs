//! `engine_comparison` stage: reads two `dem` inputs (the first `engine = "embedded"`, the second external) and
//! writes their comparison; the statistics and their comparison are [`crate::studies::engine_comparison`].
use crate::io::read_table;
use crate::pipeline::error::StageError;
use crate::pipeline::manifest::StageOutputs;
use crate::pipeline::stage::{InputArtifact, StageCtx};
pub use crate::studies::engine_comparison::{ENGINE_COMPARISON, EngineComparisonParams};
use crate::studies::engine_comparison::{RunTables, compare, to_table};

fn read_run(input: &InputArtifact) -> Result<RunTables, StageError> {
    Ok(RunTables {
        events: read_table(&input.table_path("collision_events")?, &crate::events::COLLISION_EVENTS)?,
        observables: read_table(&input.table_path("dem_observables")?, &crate::dem::DEM_OBSERVABLES)?,
        duration_s: input
            .manifest
            .outputs
            .stats
            .get("duration_s")
            .and_then(serde_json::Value::as_f64),
        elements: match input.manifest.table("dem_elements") {
            Some(_) => Some(read_table(
                &input.table_path("dem_elements")?,
                &crate::dem::DEM_ELEMENTS,
            )?),
            None => None,
        },
    })
}

/// Engine label recorded in a dem stage's parameters.
fn engine_of(input: &InputArtifact) -> String {
    match input.manifest.params.get("engine") {
        Some(serde_json::Value::String(s)) => s.clone(),
        Some(v) => v.get("name").and_then(|n| n.as_str()).unwrap_or("?").to_string(),
        None => "embedded".into(),
    }
}

pub fn run(p: &EngineComparisonParams, ctx: &StageCtx) -> Result<StageOutputs, StageError> {
    let [a, b] = ctx.inputs else {
        return Err(StageError::Input {
            input: ctx.stage.to_string(),
            problem: format!("needs exactly two dem inputs, got {}", ctx.inputs.len()),
        });
    };
    let (ea, eb) = (engine_of(a), engine_of(b));
    if ea != "embedded" || eb == "embedded" {
        return Err(StageError::Input {
            input: a.stage.clone(),
            problem: format!(
                "the first input must run engine = \"embedded\" and the second an external engine (got `{ea}`, `{eb}`)"
            ),
        });
    }
    let (ra, rb) = (read_run(a)?, read_run(b)?);
    let q = compare(&ra, &rb).map_err(|source| StageError::Comparison {
        inputs: format!("{} / {}", a.stage, b.stage),
        source,
    })?;
    let table = ctx.write(&to_table(&q, p.tolerance))?;
    let failed: Vec<&str> = q
        .iter()
        .filter(|x| x.validated && (x.ratio() - 1.0).abs() > p.tolerance)
        .map(|x| x.name.as_str())
        .collect();
    let stats = serde_json::json!({
        "granflow_stage": a.stage, "external_stage": b.stage, "external_engine": eb,
        "tolerance": p.tolerance, "outside_tolerance": failed,
        "quantities": q.iter().map(|x| serde_json::json!({
            "quantity": x.name, "granflow": x.granflow, "external": x.external, "ratio": x.ratio()
        })).collect::<Vec<_>>(),
    });
    Ok(StageOutputs {
        tables: vec![table],
        files: vec![],
        stats,
        nested: vec![],
    })
}

/// `engine_comparison`: embedded vs external DEM on the same scene.
pub struct EngineComparisonStage;

impl crate::pipeline::stage::Stage for EngineComparisonStage {
    const KIND: &'static str = "engine_comparison";
    const VERSION: u32 = 1;
    const MODULE: &'static str = module_path!();
    const SUMMARY: &'static str = "embedded vs external DEM observables on one scene -> engine_comparison";
    type Params = EngineComparisonParams;
    fn schemas() -> Vec<&'static crate::core::schema::TableSchema> {
        vec![&ENGINE_COMPARISON]
    }
    fn validate(p: &EngineComparisonParams) -> Result<(), Vec<crate::core::validate::ConfigIssue>> {
        p.validate()
    }
    fn check_inputs(_: &EngineComparisonParams, kinds: &[&str]) -> Result<(), String> {
        if kinds.len() != 2 || kinds.iter().any(|k| *k != "dem") {
            return Err(format!(
                "an engine_comparison stage takes exactly two dem inputs (embedded first, external second), got \
                 [{}]",
                kinds.join(", ")
            ));
        }
        Ok(())
    }
    fn run(p: &EngineComparisonParams, ctx: &StageCtx) -> Result<StageOutputs, StageError> {
        run(p, ctx)
    }
}

#[cfg(test)]
mod tests;
