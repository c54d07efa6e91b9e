//! `report`: renders a Markdown report with SVG plots from its inputs' output tables, stores it like any stage
//! output and publishes a copy to `<project>/reports/<pipeline>/` (atomically: temp directory, then rename).
//! Sections are chosen by the tables the inputs wrote (`pbm_summary` → PBM results; any other table → a table
//! section), so one stage kind serves every study pipeline.
use crate::core::hash::{CacheKey, KeyHasher};
use crate::core::validate::{ConfigIssue, Validator};
use crate::io::read_table;
use crate::pipeline::error::StageError;
use crate::pipeline::manifest::StageOutputs;
use crate::pipeline::stage::StageCtx;
use crate::report::markdown::machine;
use crate::report::sections::{self, Section};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ReportParams {
    /// Report title (default: "<pipeline> report").
    pub title: String,
    /// Free text placed under the title (what the study shows).
    pub summary: String,
    /// Copy the report to `<project>/reports/<pipeline>/` (the store always keeps it).
    pub publish: bool,
    /// Rows shown per generic table section (1 … 10 000).
    pub max_rows: usize,
    /// Process conditions derived from the pipeline's `[process]` block (filled in by the pipeline layer; shown as
    /// the report's first section).
    pub process: Option<crate::process::Derived>,
}

impl Default for ReportParams {
    fn default() -> Self {
        Self {
            title: String::new(),
            summary: String::new(),
            publish: true,
            max_rows: 60,
            process: None,
        }
    }
}

impl ReportParams {
    pub fn validate(&self) -> Result<(), Vec<ConfigIssue>> {
        let mut v = Validator::new();
        v.count("max_rows", self.max_rows as u64, 1, 10_000);
        v.finish()
    }
}

impl CacheKey for ReportParams {
    fn hash_into(&self, h: &mut KeyHasher) {
        let Self {
            title,
            summary,
            publish,
            max_rows,
            process,
        } = self;
        h.field("title", title)
            .field("summary", summary)
            .field("publish", publish)
            .field("max_rows", max_rows);
        // Hashed only when present, so reports without a [process] block keep their keys.
        if let Some(p) = process {
            h.field("process", p);
        }
    }
}

pub const REPORT_FILE: &str = "report.md";

pub fn run(p: &ReportParams, ctx: &StageCtx) -> Result<StageOutputs, StageError> {
    let title = if p.title.is_empty() {
        format!("{} report", ctx.pipeline)
    } else {
        p.title.clone()
    };
    let mut md = String::new();
    let _ = writeln!(md, "# {title}\n");
    if !p.summary.is_empty() {
        let _ = writeln!(md, "{}\n", p.summary.trim());
    }
    let _ = writeln!(
        md,
        "- pipeline: `{}`, report stage `{}`, key `{}`",
        ctx.pipeline, ctx.stage, ctx.key
    );
    for i in ctx.inputs {
        let _ = writeln!(
            md,
            "- input `{}` ({}): key `{}`, wall time {:.2} s",
            i.stage, i.kind, i.manifest.key, i.manifest.wall_time_s
        );
    }
    let _ = writeln!(md, "- machine: {}\n", machine());
    if let Some(process) = &p.process {
        md.push_str(&crate::report::process::section(process));
    }
    let mut files: Vec<(String, Vec<u8>)> = Vec::new();
    for input in ctx.inputs {
        for t in &input.manifest.outputs.tables {
            let Some(schema) = (ctx.schema_by_name)(&t.name) else {
                continue;
            };
            let data = read_table(&input.dir.join(&t.file), schema)?;
            let generic = |data: &crate::io::TableData| {
                sections::generic_table(&format!("`{}` from stage `{}`", t.name, input.stage), data, p.max_rows)
            };
            let section: Section = match t.name.as_str() {
                "pbm_summary" => sections::pbm_summary(&input.stage, &data)?,
                "pbm_psd" => crate::report::psd::section(&input.stage, &data)?,
                "pbm_state" => crate::report::maps::state_section(&input.stage, &data)?,
                "refresh_log" => generic(&data).then(crate::report::maps::refresh_section(&input.stage, &data)?),
                "kernel_table" => {
                    // The counted window (stationarity detection) from the table's provenance.
                    let window = crate::tables::io::read_kernel_table(&input.dir)
                        .ok()
                        .and_then(|k| k.provenance.into_iter().find(|(key, _)| key == "aggregate.window"))
                        .map(|(_, w)| Section {
                            markdown: format!("Counted window of `{}`: {w}.\n\n", input.stage),
                            files: Vec::new(),
                        })
                        .unwrap_or_default();
                    window
                        .then(generic(&data))
                        .then(crate::report::maps::kernel_section(&input.stage, &data)?)
                }
                "error_vs_runtime" => crate::report::studies::error_vs_runtime(&input.stage, &data)?.then(
                    crate::report::library::section(&input.stage, &input.manifest.outputs.stats),
                ),
                "stiff_cases" => crate::report::studies::stiff_cases(&input.stage, &data)?,
                "sensitivities" => crate::report::studies::sensitivities(&input.stage, &data, p.max_rows)?,
                "calibration" => {
                    let other = |name: &str| -> Result<crate::io::TableData, StageError> {
                        let schema = (ctx.schema_by_name)(name).expect("calibration schema");
                        Ok(read_table(&input.table_path(name)?, schema)?)
                    };
                    let (fit, points, correlation) = (
                        other("calibration_fit")?,
                        other("calibration_points")?,
                        other("calibration_correlation")?,
                    );
                    let tables = crate::report::calibration::CalibrationTables {
                        calibration: &data,
                        fit: &fit,
                        points: &points,
                        correlation: &correlation,
                        stats: &input.manifest.outputs.stats,
                    };
                    crate::report::calibration::section(&input.stage, &tables)?
                }
                "collision_events"
                | "test_values"
                | "calibration_fit"
                | "calibration_points"
                | "calibration_correlation" => continue,
                _ => generic(&data),
            };
            md.push_str(&section.markdown);
            files.extend(section.files);
        }
    }
    let write = |name: &str, bytes: &[u8]| -> Result<(), StageError> {
        let path = ctx.out_dir.join(name);
        std::fs::write(&path, bytes).map_err(|e| StageError::Fs {
            path,
            action: "write",
            source: e,
        })
    };
    write(REPORT_FILE, md.as_bytes())?;
    for (name, bytes) in &files {
        write(name, bytes)?;
    }
    let mut names: Vec<String> = vec![REPORT_FILE.to_string()];
    names.extend(files.iter().map(|(n, _)| n.clone()));
    let published = if p.publish { Some(ctx.publish(&names)?) } else { None };
    Ok(StageOutputs {
        tables: vec![],
        files: names,
        stats: serde_json::json!({ "published": published.map(|p| p.display().to_string()) }),
        nested: vec![],
    })
}

/// `report`: markdown + SVG report from the inputs' tables.
pub struct ReportStage;

impl crate::pipeline::stage::Stage for ReportStage {
    const KIND: &'static str = "report";
    const VERSION: u32 = 1;
    const MODULE: &'static str = module_path!();
    const SUMMARY: &'static str = "markdown + SVG report from the inputs' tables, published under reports/";
    type Params = ReportParams;
    fn schemas() -> Vec<&'static crate::core::schema::TableSchema> {
        vec![]
    }
    fn validate(p: &ReportParams) -> Result<(), Vec<crate::core::validate::ConfigIssue>> {
        p.validate()
    }
    fn check_inputs(_: &ReportParams, kinds: &[&str]) -> Result<(), String> {
        if kinds.is_empty() {
            Err("a report needs at least one input stage".into())
        } else {
            Ok(())
        }
    }
    fn run(p: &ReportParams, ctx: &StageCtx) -> Result<StageOutputs, StageError> {
        run(p, ctx)
    }
}
