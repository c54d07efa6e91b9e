//! The calibration stages (`crate::calibration`): `measurements` reads measured data files into the
//! `measurements` table, `calibrate` fits the PBM's free constants to them on kernel tables,
//! `synthetic_measurements` writes synthetic-truth data for demonstrations.
use crate::calibration::run::{CalibrateConfig, SyntheticConfig};
use crate::calibration::{CalibrationError, MEASUREMENTS, Measurement, measurements};
use crate::core::hash::{CacheKey, KeyHasher};
use crate::core::schema::TableSchema;
use crate::core::validate::{ConfigIssue, Validator};
use crate::pipeline::error::{PipelineError, StageError};
use crate::pipeline::manifest::StageOutputs;
use crate::pipeline::stage::{Stage, StageCtx};
use crate::tables::KernelTable;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

impl From<CalibrationError> for StageError {
    fn from(e: CalibrationError) -> Self {
        StageError::Calibration(e)
    }
}

/// `[stages.<name>.params]` of a `measurements` stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct MeasurementsParams {
    /// CSV or Parquet files, relative to the project directory (the parent of `pipelines/`).
    pub files: Vec<String>,
    #[serde(skip)]
    pub resolved: Vec<PathBuf>,
}

impl CacheKey for MeasurementsParams {
    fn hash_into(&self, h: &mut KeyHasher) {
        h.field("files", &self.files);
        for p in &self.resolved {
            match std::fs::read(p) {
                Ok(bytes) => h.field("content", &blake3::hash(&bytes).to_hex().to_string()),
                Err(e) => h.field("content_error", &e.to_string()),
            };
        }
    }
}

fn read_all(p: &MeasurementsParams) -> Result<Vec<Measurement>, CalibrationError> {
    let mut out = Vec::new();
    for (f, path) in p.files.iter().zip(&p.resolved) {
        out.extend(measurements::read_file(path, f)?);
    }
    Ok(out)
}

pub struct MeasurementsStage;

impl Stage for MeasurementsStage {
    const KIND: &'static str = "measurements";
    const VERSION: u32 = 1;
    const MODULE: &'static str = module_path!();
    const SUMMARY: &'static str = "measured PSD (sieve, q3, d-values), porosity and moisture files -> measurements";
    type Params = MeasurementsParams;
    fn schemas() -> Vec<&'static TableSchema> {
        vec![&MEASUREMENTS]
    }
    fn validate(p: &MeasurementsParams) -> Result<(), Vec<ConfigIssue>> {
        let mut v = Validator::new();
        if p.files.is_empty() {
            v.push("files", "must list at least one CSV or Parquet file");
        }
        v.finish()
    }
    /// Resolves the files and reads them, so a bad file stops the build before any stage runs.
    fn prepare(p: &mut MeasurementsParams, file: &Path, prefix: &str) -> Result<(), PipelineError> {
        let project = crate::pipeline::paths::project_dir(file);
        p.resolved.clear();
        for (k, f) in p.files.iter().enumerate() {
            let key = format!("{prefix}.files[{k}]");
            let path = crate::pipeline::paths::resolve_in_project(file, &project, &key, f)?;
            if !path.is_file() {
                return Err(PipelineError::config(
                    file,
                    key,
                    format!("file `{f}` does not exist (or is not a file)"),
                ));
            }
            if let Err(e) = measurements::read_file(&path, f) {
                return Err(PipelineError::config(file, key, e.to_string()));
            }
            p.resolved.push(path);
        }
        Ok(())
    }
    fn check_inputs(_: &MeasurementsParams, kinds: &[&str]) -> Result<(), String> {
        crate::pipeline::stage::no_inputs(Self::KIND, kinds)
    }
    fn run(p: &MeasurementsParams, ctx: &StageCtx) -> Result<StageOutputs, StageError> {
        let ms = read_all(p)?;
        let table = ctx.write(&measurements::to_table(&ms))?;
        Ok(StageOutputs {
            tables: vec![table],
            files: vec![],
            stats: serde_json::json!({ "values": ms.len(), "files": p.files }),
            nested: vec![],
        })
    }
}

/// Kernel tables of the inputs and the table of each compartment (none when the PBM's kernels are analytic).
fn kernel_inputs(pbm: &crate::pbm::PbmConfig, ctx: &StageCtx) -> Result<(Vec<KernelTable>, Vec<usize>), StageError> {
    if !pbm.needs_kernel_table() {
        return Ok((Vec::new(), Vec::new()));
    }
    let found = super::pbm::input_tables(ctx)?;
    if found.is_empty() {
        return Err(StageError::Input {
            input: ctx.stage.to_string(),
            problem:
                "mechanistic kernels need a kernel table: add an aggregate, merge_tables or import stage to `inputs`"
                    .into(),
        });
    }
    let elements: Vec<_> = found.iter().map(|(e, _)| *e).collect();
    let of_comp = crate::pbm::compartment_tables(pbm, &elements)?;
    Ok((found.into_iter().map(|(_, t)| t).collect(), of_comp))
}

fn table_input_kinds(kinds: &[&str], allow_measurements: bool) -> Result<(), String> {
    let ok =
        |k: &str| matches!(k, "aggregate" | "import" | "merge_tables") || (allow_measurements && k == "measurements");
    match kinds.iter().find(|k| !ok(k)) {
        Some(k) => Err(format!(
            "reads kernel tables (aggregate, merge_tables, import){}, not `{k}`",
            if allow_measurements {
                " and one measurements stage"
            } else {
                ""
            }
        )),
        None => Ok(()),
    }
}

pub struct CalibrateStage;

impl Stage for CalibrateStage {
    const KIND: &'static str = "calibrate";
    const VERSION: u32 = 1;
    const MODULE: &'static str = module_path!();
    const SUMMARY: &'static str = "fit the PBM's free constants to measurements on kernel tables -> calibration, calibration_fit, calibration_points, calibration_correlation";
    type Params = CalibrateConfig;
    fn schemas() -> Vec<&'static TableSchema> {
        crate::calibration::tables::ALL.to_vec()
    }
    fn validate(p: &CalibrateConfig) -> Result<(), Vec<ConfigIssue>> {
        p.validate()
    }
    fn check_inputs(_: &CalibrateConfig, kinds: &[&str]) -> Result<(), String> {
        table_input_kinds(kinds, true)?;
        match kinds.iter().filter(|k| **k == "measurements").count() {
            1 => Ok(()),
            n => Err(format!("needs exactly one `measurements` input, got {n}")),
        }
    }
    fn needs_input(p: &CalibrateConfig, kind: &str, _: &crate::pipeline::scene::SceneSpec) -> Result<(), String> {
        if kind == "measurements" || p.pbm.needs_kernel_table() {
            Ok(())
        } else {
            Err("its PBM's kernels are analytic, so it reads no kernel table".into())
        }
    }
    fn run(p: &CalibrateConfig, ctx: &StageCtx) -> Result<StageOutputs, StageError> {
        let (tables, of_comp) = kernel_inputs(&p.pbm, ctx)?;
        let m = ctx
            .inputs_of_kind("measurements")
            .next()
            .ok_or_else(|| StageError::Input {
                input: ctx.stage.to_string(),
                problem: "has no measurements input".into(),
            })?;
        let data = crate::io::read_table(&m.table_path("measurements")?, &MEASUREMENTS)?;
        let ms = measurements::from_table(&data).ok_or_else(|| StageError::Input {
            input: m.stage.clone(),
            problem: "its measurements table has an unknown quantity".into(),
        })?;
        (ctx.progress)(0.02);
        let out = crate::calibration::run::calibrate(p, tables, of_comp, ms, &|f| (ctx.progress)(f))?;
        let tables = out.tables.iter().map(|t| ctx.write(t)).collect::<Result<Vec<_>, _>>()?;
        Ok(StageOutputs {
            tables,
            files: vec![],
            stats: out.stats,
            nested: vec![],
        })
    }
}

pub struct SyntheticStage;

impl Stage for SyntheticStage {
    const KIND: &'static str = "synthetic_measurements";
    const VERSION: u32 = 1;
    const MODULE: &'static str = module_path!();
    const SUMMARY: &'static str =
        "synthetic-truth sieve and porosity data from a PBM at known constants plus noise -> measurements, CSV files";
    type Params = SyntheticConfig;
    fn schemas() -> Vec<&'static TableSchema> {
        vec![&MEASUREMENTS]
    }
    fn validate(p: &SyntheticConfig) -> Result<(), Vec<ConfigIssue>> {
        p.validate()
    }
    fn check_inputs(_: &SyntheticConfig, kinds: &[&str]) -> Result<(), String> {
        table_input_kinds(kinds, false)
    }
    fn needs_input(p: &SyntheticConfig, _: &str, _: &crate::pipeline::scene::SceneSpec) -> Result<(), String> {
        if p.pbm.needs_kernel_table() {
            Ok(())
        } else {
            Err("its PBM's kernels are analytic, so it reads no kernel table".into())
        }
    }
    fn run(p: &SyntheticConfig, ctx: &StageCtx) -> Result<StageOutputs, StageError> {
        let (tables, of_comp) = kernel_inputs(&p.pbm, ctx)?;
        let ms = crate::calibration::run::synthesize(p, tables, of_comp)?;
        let table = ctx.write(&measurements::to_table(&ms))?;
        let stem = if p.file_stem.is_empty() {
            "synthetic"
        } else {
            &p.file_stem
        };
        let truth: Vec<String> = p
            .truth
            .iter()
            .map(|t| format!("{} = {}", t.name, t.truth.unwrap_or(f64::NAN)))
            .collect();
        let note = format!(
            "Synthetic measurements: granflow PBM at {}; noise N(0, {}) on each sieve mass fraction, N(0, {}) on porosity; sieve fractions clamped at 0 and renormalised to sum 1; seed {}.\nNot measured data.",
            truth.join(", "),
            p.data.mass_fraction_noise,
            p.data.porosity_noise,
            p.data.seed
        );
        let files = [
            (format!("{stem}_sieves.csv"), measurements::sieve_csv(&note, &ms)),
            (format!("{stem}_porosity.csv"), measurements::bulk_csv(&note, &ms)),
        ];
        let mut names = Vec::new();
        for (name, text) in &files {
            crate::core::atomic::write_atomic(&ctx.out_dir.join(name), text.as_bytes()).map_err(|e| {
                StageError::Fs {
                    path: ctx.out_dir.join(name),
                    action: "write",
                    source: e,
                }
            })?;
            names.push(name.clone());
        }
        let published = ctx.publish(&names)?;
        Ok(StageOutputs {
            tables: vec![table],
            files: names,
            stats: serde_json::json!({ "values": ms.len(), "published": published }),
            nested: vec![],
        })
    }
}
