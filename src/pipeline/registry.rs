//! The single list of stage kinds: parameter parsing, validation, cache-key contribution, input contracts and
//! dispatch to the stage implementations in `stages/`. Adding a stage kind means adding one variant here.
use super::error::{PipelineError, StageError};
use super::manifest::StageOutputs;
use super::spec::{PipelineSpec, SceneSpec, StageSpec, de};
use super::stage::StageCtx;
use super::stages::aggregate as aggregate_stage;
use super::stages::coupled::{self, CoupledParams};
use super::stages::dem as dem_stage;
use super::stages::engine_comparison::{self, EngineComparisonParams};
use super::stages::error_vs_runtime::{self, ErrorVsRuntimeParams};
use super::stages::import::{self, ImportParams};
use super::stages::pbm as pbm_stage;
use super::stages::pbm_studies;
use super::stages::report::{self, ReportParams};
use super::stages::s2_study::{self, S2StudyParams};
use super::stages::sensitivities::{self, SensitivityParams};
use super::stages::test_values::{self, TestValuesParams};
use crate::core::hash::{CacheKey, KeyHasher};
use crate::core::validate::ConfigIssue;
use std::path::Path;

/// Parameters of one stage, by kind.
#[derive(Debug, Clone, PartialEq)]
pub enum StageParams {
    /// Diagnostic stage for runner tests.
    TestValues(TestValuesParams),
    /// Markdown + SVG report from the inputs' tables.
    Report(ReportParams),
    /// Existing Parquet tables brought into the pipeline.
    Import(ImportParams),
    /// The embedded DEM engine → `collision_events`, `dem_observables`.
    Dem(Box<crate::dem::DemConfig>),
    /// Collision events → kernel tables (`kernel_table`, `kernel_classes`).
    Aggregate(Box<crate::tables::config::AggregateConfig>),
    /// Embedded vs external DEM on the same scene → `engine_comparison`.
    EngineComparison(EngineComparisonParams),
    /// The implicit 2-D population balance model → `pbm_state`, `pbm_summary`.
    Pbm(Box<crate::pbm::PbmConfig>),
    /// Exact-solution errors of the PBM schemes → `benchmark_errors`.
    PbmBenchmarks(crate::pbm::BenchmarkConfig),
    /// Stiff and extreme PBM cases, implicit vs explicit → `stiff_cases`.
    StiffCases(crate::pbm::StiffConfig),
    /// Bi-directional PBM–DEM coupling with drift-triggered DEM refreshes → `pbm_state`, `pbm_summary`,
    /// `refresh_log`.
    CoupledPbm(Box<CoupledParams>),
    /// The S2 wet shear-box sweeps → `s2_runs`, `s2_trends`, plots and `s2_study.md`.
    S2Study(Box<S2StudyParams>),
    /// Errors of table-based PBM variants against the coupled reference, with wall times → `error_vs_runtime`.
    ErrorVsRuntime(Box<ErrorVsRuntimeParams>),
    /// One-factor sensitivities of the coupled kneading-zone model against H1–H5 → `sensitivities`.
    Sensitivities(Box<SensitivityParams>),
}

impl StageParams {
    /// Stage kinds accepted in pipeline files.
    pub const KINDS: &'static [&'static str] = &[
        "aggregate",
        "coupled_pbm",
        "dem",
        "engine_comparison",
        "error_vs_runtime",
        "import",
        "pbm",
        "pbm_benchmarks",
        "report",
        "s2_study",
        "sensitivities",
        "stiff_cases",
        "test_values",
    ];

    pub fn parse(file: &Path, kind: &str, prefix: &str, v: toml::Value) -> Result<Self, PipelineError> {
        Ok(match kind {
            "test_values" => StageParams::TestValues(de(file, prefix, v)?),
            "report" => StageParams::Report(de(file, prefix, v)?),
            "dem" => StageParams::Dem(Box::new(de(file, prefix, v)?)),
            "aggregate" => StageParams::Aggregate(Box::new(de(file, prefix, v)?)),
            "pbm" => StageParams::Pbm(Box::new(de(file, prefix, v)?)),
            "pbm_benchmarks" => StageParams::PbmBenchmarks(de(file, prefix, v)?),
            "stiff_cases" => StageParams::StiffCases(de(file, prefix, v)?),
            "coupled_pbm" => StageParams::CoupledPbm(Box::new(de(file, prefix, v)?)),
            "engine_comparison" => StageParams::EngineComparison(de(file, prefix, v)?),
            "s2_study" => StageParams::S2Study(Box::new(de(file, prefix, v)?)),
            "error_vs_runtime" => StageParams::ErrorVsRuntime(Box::new(de(file, prefix, v)?)),
            "sensitivities" => StageParams::Sensitivities(Box::new(de(file, prefix, v)?)),
            "import" => {
                let mut p: ImportParams = de(file, prefix, v)?;
                if p.validate().is_ok() {
                    p.resolve(file, &super::exec::project_dir(file), prefix)?;
                }
                StageParams::Import(p)
            }
            other => {
                let at = prefix.strip_suffix(".params").unwrap_or(prefix);
                return Err(PipelineError::config(
                    file,
                    format!("{at}.kind"),
                    format!("unknown stage kind `{other}` (allowed: {})", Self::KINDS.join(", ")),
                ));
            }
        })
    }

    pub fn kind(&self) -> &'static str {
        match self {
            StageParams::TestValues(_) => "test_values",
            StageParams::Report(_) => "report",
            StageParams::Import(_) => "import",
            StageParams::Dem(_) => "dem",
            StageParams::Aggregate(_) => "aggregate",
            StageParams::Pbm(_) => "pbm",
            StageParams::PbmBenchmarks(_) => "pbm_benchmarks",
            StageParams::StiffCases(_) => "stiff_cases",
            StageParams::CoupledPbm(_) => "coupled_pbm",
            StageParams::EngineComparison(_) => "engine_comparison",
            StageParams::S2Study(_) => "s2_study",
            StageParams::ErrorVsRuntime(_) => "error_vs_runtime",
            StageParams::Sensitivities(_) => "sensitivities",
        }
    }

    /// Bumped whenever a stage's implementation changes its outputs for the same parameters.
    pub fn version(&self) -> u32 {
        match self {
            StageParams::TestValues(_) => 1,
            StageParams::Report(_) => 1,
            StageParams::Import(_) => 1,
            StageParams::Dem(_) => 1,
            StageParams::Aggregate(_) => 1,
            StageParams::Pbm(_) | StageParams::PbmBenchmarks(_) | StageParams::StiffCases(_) => 1,
            StageParams::CoupledPbm(_) => 1,
            StageParams::EngineComparison(_) => 1,
            StageParams::S2Study(_) => 1,
            StageParams::ErrorVsRuntime(_) => 1,
            StageParams::Sensitivities(_) => 1,
        }
    }

    pub fn validate(&self) -> Result<(), Vec<ConfigIssue>> {
        match self {
            StageParams::TestValues(p) => p.validate(),
            StageParams::Report(p) => p.validate(),
            StageParams::Import(p) => p.validate(),
            StageParams::Dem(p) => p.validate(),
            StageParams::Aggregate(p) => p.validate(),
            StageParams::Pbm(p) => p.validate(),
            StageParams::PbmBenchmarks(p) => p.validate(),
            StageParams::StiffCases(p) => pbm_studies::validate_stiff(p),
            StageParams::CoupledPbm(p) => p.validate(),
            StageParams::EngineComparison(p) => p.validate(),
            StageParams::S2Study(p) => p.validate(),
            StageParams::ErrorVsRuntime(p) => p.validate(),
            StageParams::Sensitivities(p) => p.validate(),
        }
    }

    pub fn params_json(&self) -> serde_json::Value {
        match self {
            StageParams::TestValues(p) => serde_json::to_value(p),
            StageParams::Report(p) => serde_json::to_value(p),
            StageParams::Import(p) => serde_json::to_value(p),
            StageParams::Dem(p) => serde_json::to_value(p),
            StageParams::Aggregate(p) => serde_json::to_value(p),
            StageParams::Pbm(p) => serde_json::to_value(p),
            StageParams::PbmBenchmarks(p) => serde_json::to_value(p),
            StageParams::StiffCases(p) => serde_json::to_value(p),
            StageParams::CoupledPbm(p) => serde_json::to_value(p),
            StageParams::EngineComparison(p) => serde_json::to_value(p),
            StageParams::S2Study(p) => serde_json::to_value(p),
            StageParams::ErrorVsRuntime(p) => serde_json::to_value(p),
            StageParams::Sensitivities(p) => serde_json::to_value(p),
        }
        .expect("parameters serialise")
    }

    /// Schema versions of the tables this stage writes (part of the cache key).
    pub fn output_schemas(&self) -> Vec<&'static crate::core::schema::TableSchema> {
        match self {
            StageParams::TestValues(_) => vec![&test_values::TEST_VALUES],
            StageParams::Report(_) | StageParams::Import(_) => vec![],
            StageParams::Dem(_) => {
                let mut v = vec![&crate::events::COLLISION_EVENTS];
                v.extend(crate::dem::ALL_SCHEMAS.iter().copied());
                v
            }
            StageParams::Aggregate(_) => crate::tables::schema::ALL_SCHEMAS.to_vec(),
            StageParams::Pbm(_) => vec![&crate::pbm::PBM_STATE, &crate::pbm::PBM_SUMMARY],
            StageParams::PbmBenchmarks(_) => vec![&crate::pbm::BENCHMARK_ERRORS],
            StageParams::StiffCases(_) => vec![&crate::pbm::STIFF_CASES],
            StageParams::CoupledPbm(_) => vec![&crate::pbm::PBM_STATE, &crate::pbm::PBM_SUMMARY, &coupled::REFRESH_LOG],
            StageParams::EngineComparison(_) => vec![&engine_comparison::ENGINE_COMPARISON],
            StageParams::S2Study(_) => s2_study::ALL_SCHEMAS.to_vec(),
            StageParams::ErrorVsRuntime(_) => vec![&error_vs_runtime::ERROR_VS_RUNTIME],
            StageParams::Sensitivities(_) => vec![&sensitivities::SENSITIVITIES],
        }
    }

    /// Checks the number and kinds of a stage's declared inputs.
    pub fn check_inputs(&self, spec: &PipelineSpec, stage: &StageSpec) -> Result<(), PipelineError> {
        let kinds: Vec<&str> = stage
            .inputs
            .iter()
            .filter_map(|i| spec.stage(i))
            .map(|s| s.params.kind())
            .collect();
        let bad = |msg: String| {
            Err(PipelineError::config(
                &spec.file,
                format!("stages.{}.inputs", stage.name),
                msg,
            ))
        };
        match self {
            StageParams::TestValues(_) => {
                if let Some(k) = kinds.iter().find(|k| **k != "test_values") {
                    return bad(format!("test_values stages read only test_values stages, not `{k}`"));
                }
            }
            StageParams::Import(_)
            | StageParams::Dem(_)
            | StageParams::PbmBenchmarks(_)
            | StageParams::StiffCases(_)
            | StageParams::S2Study(_) => {
                if !kinds.is_empty() {
                    return bad(format!("a {} stage takes no inputs", self.kind()));
                }
            }
            StageParams::Aggregate(_) => {
                if kinds != ["dem"] {
                    return bad(format!(
                        "an aggregate stage reads exactly one dem stage, got [{}]",
                        kinds.join(", ")
                    ));
                }
            }
            StageParams::EngineComparison(_) => {
                if kinds.len() != 2 || stage.inputs.len() != 2 || kinds.iter().any(|k| *k != "dem") {
                    return bad(format!(
                        "an engine_comparison stage takes exactly two dem inputs (embedded first, external \
                         second), got [{}]",
                        kinds.join(", ")
                    ));
                }
            }
            StageParams::Pbm(_) => {
                if let Some(k) = kinds.iter().find(|k| !matches!(**k, "aggregate" | "import")) {
                    return bad(format!(
                        "a pbm stage reads kernel tables from aggregate or import stages, not `{k}`"
                    ));
                }
            }
            StageParams::CoupledPbm(_) | StageParams::Sensitivities(_) => {
                if kinds.is_empty() || kinds.iter().any(|k| *k != "aggregate") {
                    return bad(format!(
                        "a coupled_pbm stage reads aggregate stages of one DEM run (one over all events, or one per \
                         screw element type), got [{}]",
                        kinds.join(", ")
                    ));
                }
            }
            StageParams::ErrorVsRuntime(_) => {
                let aggregates = kinds.iter().filter(|k| **k == "aggregate").count();
                let benchmarks = kinds.iter().filter(|k| **k == "pbm_benchmarks").count();
                if aggregates != 1 || benchmarks > 1 || aggregates + benchmarks != kinds.len() {
                    return bad(format!(
                        "an error_vs_runtime stage reads exactly one aggregate stage (whose DEM its coupled \
                         reference re-runs) and at most one pbm_benchmarks stage, got [{}]",
                        kinds.join(", ")
                    ));
                }
            }
            StageParams::Report(_) => {
                if kinds.is_empty() {
                    return bad("a report needs at least one input stage".into());
                }
            }
        }
        Ok(())
    }

    /// Whether the stage needs an input of `input_kind` in this scene; `Err(reason)` when it does not, so the
    /// planner leaves that branch out.
    pub fn needs_input(&self, _input_kind: &str, _scene: &SceneSpec) -> Result<(), String> {
        match self {
            StageParams::Pbm(p) if !p.needs_kernel_table() => {
                Err("its aggregation and breakage kernels are analytic, so it reads no kernel table".into())
            }
            _ => Ok(()),
        }
    }

    pub fn run(&self, ctx: &StageCtx) -> Result<StageOutputs, StageError> {
        match self {
            StageParams::TestValues(p) => test_values::run(p, ctx),
            StageParams::Report(p) => report::run(p, ctx),
            StageParams::Import(p) => import::run(p, ctx),
            StageParams::Dem(p) => dem_stage::run(p, ctx),
            StageParams::Aggregate(p) => aggregate_stage::run(p, ctx),
            StageParams::Pbm(p) => pbm_stage::run(p, ctx),
            StageParams::PbmBenchmarks(p) => pbm_studies::run_benchmarks(p, ctx),
            StageParams::StiffCases(p) => pbm_studies::run_stiff(p, ctx),
            StageParams::CoupledPbm(p) => coupled::run(p, ctx),
            StageParams::EngineComparison(p) => engine_comparison::run(p, ctx),
            StageParams::S2Study(p) => s2_study::run(p, ctx),
            StageParams::ErrorVsRuntime(p) => error_vs_runtime::run(p, ctx),
            StageParams::Sensitivities(p) => sensitivities::run(p, ctx),
        }
    }
}

impl CacheKey for StageParams {
    fn hash_into(&self, h: &mut KeyHasher) {
        match self {
            StageParams::TestValues(p) => p.hash_into(h),
            StageParams::Report(p) => p.hash_into(h),
            StageParams::Import(p) => p.hash_into(h),
            StageParams::Dem(p) => p.hash_into(h),
            StageParams::Aggregate(p) => p.hash_into(h),
            StageParams::Pbm(p) => p.hash_into(h),
            StageParams::PbmBenchmarks(p) => p.hash_into(h),
            StageParams::StiffCases(p) => p.hash_into(h),
            StageParams::CoupledPbm(p) => p.hash_into(h),
            StageParams::EngineComparison(p) => p.hash_into(h),
            StageParams::S2Study(p) => p.hash_into(h),
            StageParams::ErrorVsRuntime(p) => p.hash_into(h),
            StageParams::Sensitivities(p) => p.hash_into(h),
        }
    }
}

/// Every table schema granflow writes (the source of `data-schema/*.json`).
pub fn all_schemas() -> Vec<&'static crate::core::schema::TableSchema> {
    let mut v: Vec<&'static crate::core::schema::TableSchema> = vec![&crate::events::COLLISION_EVENTS];
    v.extend(crate::dem::ALL_SCHEMAS.iter().copied());
    v.extend(crate::tables::schema::ALL_SCHEMAS.iter().copied());
    v.extend(crate::pbm::ALL_SCHEMAS.iter().copied());
    v.push(&coupled::REFRESH_LOG);
    v.push(&engine_comparison::ENGINE_COMPARISON);
    v.push(&error_vs_runtime::ERROR_VS_RUNTIME);
    v.push(&sensitivities::SENSITIVITIES);
    v.extend(s2_study::ALL_SCHEMAS.iter().copied());
    v.push(&test_values::TEST_VALUES);
    v
}

/// The schema of a table by name (readers of generic inputs, e.g. reports).
pub fn schema_by_name(name: &str) -> Option<&'static crate::core::schema::TableSchema> {
    all_schemas().into_iter().find(|s| s.name == name)
}
