//! `s2_study`: the S2 wet shear-box sweeps of [`crate::studies::s2`] as a stage: runs the cases at every seed,
//! writes `s2_runs`, `s2_cases`, `s2_bands`, `s2_trends` and `s2_regime`, renders the plots, pictures and
//! `s2_study.md` ([`crate::report::s2`]) and publishes them to `<project>/reports/<pipeline>/`.
//!
//! Every (case, seed) run is a nested store entry keyed by the study reduced to that run
//! ([`S2StudyParams::single_run`]), committed as soon as the run finishes: an interrupted build keeps the
//! finished runs and the next build resumes with the others; a report change re-runs no DEM.
use std::path::Path;

use crate::core::schema::TableSchema;
use crate::dem::snapshot::StartEnd;
use crate::io::read_table;
use crate::pipeline::error::StageError;
use crate::pipeline::key::Work;
use crate::pipeline::manifest::StageOutputs;
use crate::pipeline::stage::StageCtx;
use crate::pipeline::stage::StageWork;
pub use crate::studies::s2::{ALL_SCHEMAS, S2StudyParams};
use crate::studies::s2::{
    Case, RunStore, S2_CASES, S2_RUNS, SeedRun, all_tables, base_case, run_from_tables, run_study, run_tables,
};

const PICTURES_MD: &str = "pictures.md";

/// Name-and-version stand-ins for the study's evaluation tables in a run's key. A run writes only `s2_runs` and
/// `s2_cases`, whose live schemas its key hashes; the other three entered the keys of every stored run at these
/// versions (the stage's full schema list, until 2026-12-25), so they are pinned here: a version bump of
/// `s2_bands`, `s2_trends` or `s2_regime` then re-runs no DEM, and the stored runs keep their keys.
static PINNED_EVALUATION_SCHEMAS: [TableSchema; 3] = [
    TableSchema {
        name: "s2_bands",
        version: 1,
        description: "",
        columns: &[],
    },
    TableSchema {
        name: "s2_trends",
        version: 2,
        description: "",
        columns: &[],
    },
    TableSchema {
        name: "s2_regime",
        version: 1,
        description: "",
        columns: &[],
    },
];

/// The key of one run: the `s2_study` stage's kind, version, code and parameters, with the run tables' schemas
/// and the pinned evaluation schemas in the stage's table order.
struct RunWork<'a>(StageWork<'a, S2StudyStage>);

impl Work for RunWork<'_> {
    fn kind(&self) -> &'static str {
        self.0.kind()
    }
    fn version(&self) -> u32 {
        self.0.version()
    }
    fn code_fingerprint(&self) -> String {
        run_code()
    }
    fn output_schemas(&self) -> Vec<&'static TableSchema> {
        let mut v: Vec<&'static TableSchema> = vec![&S2_RUNS, &S2_CASES];
        v.extend(PINNED_EVALUATION_SCHEMAS.iter());
        v
    }
    fn params_json(&self) -> serde_json::Value {
        self.0.params_json()
    }
    fn hash_params(&self, h: &mut crate::core::hash::KeyHasher) {
        self.0.hash_params(h)
    }
}

/// The stage's runs as nested store entries.
struct NestedRuns<'a> {
    ctx: &'a StageCtx<'a>,
    p: &'a S2StudyParams,
    code: String,
}

/// The code that computes a run: the DEM and the study's run and parameter files (not its trend, regime or
/// report code, so that editing those re-runs no DEM).
fn run_code() -> String {
    crate::core::code::fingerprint_of_parts(&["granflow::dem"], &["studies/s2/run.rs", "studies/s2/params.rs"])
}

impl NestedRuns<'_> {
    /// One run's parameters, keyed as an `s2_study` stage of that single run.
    fn params(&self, c: &Case, seed: u64) -> S2StudyParams {
        self.p.single_run(c, seed)
    }
    fn key(&self, c: &Case, seed: u64) -> String {
        let p = self.params(c, seed);
        crate::pipeline::key::stage_key_with_code(&RunWork(StageWork::new(&p)), &[], &self.code)
    }
}

impl RunStore for NestedRuns<'_> {
    type Error = StageError;
    fn load(&self, c: &Case, seed: u64) -> Result<Option<SeedRun>, StageError> {
        let key = self.key(c, seed);
        if self.ctx.store.lookup(&key).is_none() {
            return Ok(None);
        }
        let dir = self.ctx.store.entry_dir(&key);
        let runs = read_table(&dir.join("s2_runs.parquet"), &S2_RUNS)?;
        let cases = read_table(&dir.join("s2_cases.parquet"), &S2_CASES)?;
        run_from_tables(&runs, &cases)
            .map(Some)
            .map_err(|source| StageError::StoredEntry {
                entry: format!("s2 run `{}` seed {seed} ({})", c.name, dir.display()),
                source,
            })
    }
    fn save(&self, c: &Case, seed: u64, run: &SeedRun, frames: Option<&StartEnd>) -> Result<(), StageError> {
        let label = format!("s2-run {} seed {seed}", c.name);
        let params = self.params(c, seed);
        self.ctx
            .nested_with_code(&label, &RunWork(StageWork::new(&params)), &[], &self.code, |dir, _| {
                let mut tables = Vec::new();
                for t in run_tables(c, run) {
                    let file = format!("{}.parquet", t.schema.name);
                    let rows = crate::io::write_table(&dir.join(&file), &t)?;
                    tables.push(crate::pipeline::stage::output_table(t.schema, file, rows));
                }
                let mut files = Vec::new();
                if let Some(f) = frames {
                    let (md, pngs) = crate::report::s2::base_pictures(dir, Some(c), f)?;
                    crate::core::atomic::write_atomic(&dir.join(PICTURES_MD), md.as_bytes()).map_err(|source| {
                        StageError::Fs {
                            path: dir.join(PICTURES_MD),
                            action: "write",
                            source,
                        }
                    })?;
                    files.push(PICTURES_MD.to_string());
                    files.extend(pngs);
                }
                Ok(StageOutputs {
                    tables,
                    files,
                    stats: serde_json::json!({ "wall_time_s": run.wall_s, "steps": run.steps }),
                    nested: vec![],
                })
            })?;
        Ok(())
    }
}

/// Copies the base-case pictures from its run entry into `out`; returns their Markdown and file names.
fn base_pictures(
    ctx: &StageCtx,
    runs: &NestedRuns,
    c: &Case,
    seed: u64,
    out: &Path,
) -> Result<(String, Vec<String>), StageError> {
    let key = runs.key(c, seed);
    let dir = ctx.store.entry_dir(&key);
    let (Ok(md), Some(manifest)) = (std::fs::read_to_string(dir.join(PICTURES_MD)), ctx.store.lookup(&key)) else {
        return Ok((String::new(), vec![]));
    };
    let files: Vec<String> = manifest
        .outputs
        .files
        .into_iter()
        .filter(|f| f.ends_with(".png"))
        .collect();
    for f in &files {
        std::fs::copy(dir.join(f), out.join(f)).map_err(|source| StageError::Fs {
            path: dir.join(f),
            action: "copy",
            source,
        })?;
    }
    Ok((md, files))
}

pub fn run(p: &S2StudyParams, ctx: &StageCtx) -> Result<StageOutputs, StageError> {
    let store = NestedRuns {
        ctx,
        p,
        code: run_code(),
    };
    let r = run_study(p, ctx.progress, &store)?;
    let mut tables = Vec::new();
    for t in all_tables(&r) {
        tables.push(ctx.write(&t)?);
    }
    let pictures = match base_case(p, &r.cases) {
        Some(k) => base_pictures(ctx, &store, &r.cases[k], p.seeds[0], ctx.out_dir)?,
        None => (String::new(), vec![]),
    };
    let files = crate::report::s2::render(ctx.out_dir, p, &r, pictures)?;
    let (cases, results, trends) = (&r.cases, &r.results, &r.trends);
    let main = p.reading().label();
    // Publish a copy to <project>/reports/<pipeline>/ (atomically; listed by `pipeline build`).
    let target = ctx.publish(&files)?;
    let nested: Vec<String> = cases
        .iter()
        .flat_map(|c| p.seeds.iter().map(|&s| store.key(c, s)))
        .collect();
    let stats = serde_json::json!({
        "cases": cases.iter().zip(results).map(|(c, r)| serde_json::json!({
            "case": c.name,
            "seeds": r.seeds.len(),
            "particles": r.seeds.first().map_or(0, |s| s.particles),
            "steps": r.seeds.first().map_or(0, |s| s.steps),
            "wall_time_s": r.seeds.iter().map(|s| s.wall_s).sum::<f64>(),
        })).collect::<Vec<_>>(),
        "trends_holding": trends.iter().filter(|t| t.reading == main && t.holds()).count(),
        "trends": trends.iter().filter(|t| t.reading == main).count(),
        "study_wall_time_s": r.wall_s,
        "published": target.display().to_string(),
    });
    Ok(StageOutputs {
        tables,
        files,
        stats,
        nested,
    })
}

/// `s2_study`: the S2 wet shear-box sweeps and trend verdicts.
pub struct S2StudyStage;

impl crate::pipeline::stage::Stage for S2StudyStage {
    const KIND: &'static str = "s2_study";
    const VERSION: u32 = 2;
    const MODULE: &'static str = module_path!();
    const SUMMARY: &'static str = "S2 wet shear-box sweeps at several seeds, trends T1-T11 with bands, regime map -> s2_runs, s2_trends, s2_regime, s2_study.md";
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::stage::Stage;

    /// A run's key hashes the live schemas of the tables it writes and the pinned evaluation schemas, in the
    /// stage's table order (the order the stored runs were keyed in).
    #[test]
    fn run_keys_hash_the_live_run_schemas_and_pin_the_evaluation_ones() {
        let p = S2StudyParams::default();
        let w = RunWork(StageWork::new(&p));
        let schemas = w.output_schemas();
        let names: Vec<&str> = schemas.iter().map(|s| s.name).collect();
        let all: Vec<&str> = ALL_SCHEMAS.iter().map(|s| s.name).collect();
        assert_eq!(names, all);
        assert!(std::ptr::eq(schemas[0], &S2_RUNS) && std::ptr::eq(schemas[1], &S2_CASES));
        // The evaluation entries are the pinned stand-ins, never the live schemas (whose version bumps must not
        // re-key the runs).
        for (k, s) in schemas.iter().enumerate().skip(2) {
            assert!(!std::ptr::eq(*s, ALL_SCHEMAS[k]) && s.columns.is_empty(), "{}", s.name);
        }
        assert_eq!((w.kind(), w.version()), (S2StudyStage::KIND, S2StudyStage::VERSION));
    }
}
