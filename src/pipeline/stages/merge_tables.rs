//! `merge_tables`: a kernel-table library — the tables of several aggregate stages (a designed set of DEM runs
//! on one class grid) pooled into one `kernel_table` / `kernel_classes` ([`crate::tables::merge`]).
use crate::core::hash::{CacheKey, KeyHasher};
use crate::core::validate::{ConfigIssue, Validator};
use crate::pipeline::error::StageError;
use crate::pipeline::manifest::StageOutputs;
use crate::pipeline::stage::StageCtx;
use crate::tables::config::SurrogateSpec;

/// Parameters of the pooled table.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MergeParams {
    /// Collisions (pairs) or impacts (classes) a pooled statistic needs to count as covered. Default 30.
    pub min_count: u64,
    /// Confidence level of the pooled Poisson intervals, in (0, 1). Default 0.95.
    pub confidence: f64,
    /// Surrogate refitted on the pooled table. Default `linear_log` with 5 folds.
    pub surrogate: SurrogateSpec,
}

impl Default for MergeParams {
    fn default() -> Self {
        Self {
            min_count: 30,
            confidence: 0.95,
            surrogate: SurrogateSpec::default(),
        }
    }
}

impl CacheKey for MergeParams {
    fn hash_into(&self, h: &mut KeyHasher) {
        let Self {
            min_count,
            confidence,
            surrogate,
        } = self;
        h.field("min_count", min_count)
            .field("confidence", confidence)
            .field("surrogate", surrogate);
    }
}

pub fn run(p: &MergeParams, ctx: &StageCtx) -> Result<StageOutputs, StageError> {
    let mut tables = Vec::new();
    for input in ctx.inputs_of_kind("aggregate") {
        let mut t = crate::tables::io::read_kernel_table(&input.dir)?;
        t.provenance.push(("aggregate_stage".into(), input.stage.clone()));
        tables.push(t);
    }
    (ctx.progress)(0.5);
    let merged = crate::tables::merge::merge(&tables, p.min_count, p.confidence, p.surrogate)?;
    let covered = merged.pairs.iter().filter(|x| x.covered).count();
    let outputs = super::aggregate::write_table_outputs(ctx.out_dir, &merged)?;
    (ctx.progress)(1.0);
    Ok(StageOutputs {
        tables: outputs,
        files: vec![],
        stats: serde_json::json!({
            "merged_tables": tables.len(),
            "pairs": merged.pairs.len(),
            "pairs_covered": covered,
            "dem_duration_s": merged.dem_duration_s,
        }),
        nested: vec![],
    })
}

/// `merge_tables`: several aggregate stages' kernel tables pooled into one library table.
pub struct MergeTablesStage;

impl crate::pipeline::stage::Stage for MergeTablesStage {
    const KIND: &'static str = "merge_tables";
    const VERSION: u32 = 1;
    const MODULE: &'static str = module_path!();
    const SUMMARY: &'static str =
        "kernel tables of several DEM runs on one grid pooled into a library table (kernel_table, kernel_classes)";
    type Params = MergeParams;
    fn schemas() -> Vec<&'static crate::core::schema::TableSchema> {
        crate::tables::schema::ALL_SCHEMAS.to_vec()
    }
    fn validate(p: &MergeParams) -> Result<(), Vec<ConfigIssue>> {
        let mut v = Validator::new();
        v.count("min_count", p.min_count, 1, 1_000_000_000);
        v.open_range("confidence", p.confidence, 0.0, 1.0);
        if let SurrogateSpec::LinearLog {
            folds,
            diameter_exponent,
        } = p.surrogate
        {
            v.count("surrogate.folds", u64::from(folds), 2, 20);
            v.range("surrogate.diameter_exponent", diameter_exponent, 0.0, 4.0);
        }
        v.finish()
    }
    fn check_inputs(_: &MergeParams, kinds: &[&str]) -> Result<(), String> {
        if !kinds.is_empty() && kinds.iter().all(|k| *k == "aggregate") {
            Ok(())
        } else {
            Err(format!(
                "a merge_tables stage reads one or more aggregate stages (on one class grid), got [{}]",
                kinds.join(", ")
            ))
        }
    }
    fn run(p: &MergeParams, ctx: &StageCtx) -> Result<StageOutputs, StageError> {
        run(p, ctx)
    }
}
