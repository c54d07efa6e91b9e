//! The single list of stage kinds. Each kind implements [`Stage`] in its own module under `stages/`; the
//! `stages!` list below is the only place that names them all, and parsing, validation, cache-key contribution,
//! input contracts, schemas and dispatch derive from it. Adding a stage kind means one new module and one line
//! here.
use super::error::{PipelineError, StageError};
use super::key::Work;
use super::manifest::StageOutputs;
use super::params::de;
use super::scene::SceneSpec;
use super::stage::{Stage, StageCtx};
use super::stages;
use crate::core::hash::{CacheKey, KeyHasher};
use crate::core::schema::TableSchema;
use crate::core::validate::ConfigIssue;
use std::path::Path;

macro_rules! stages {
    ($( $(#[$doc:meta])* $variant:ident => $ty:ty, )*) => {
        /// Parameters of one stage, by kind.
        #[derive(Debug, Clone, PartialEq)]
        pub enum StageParams {
            $( $(#[$doc])* $variant(Box<<$ty as Stage>::Params>), )*
        }

        impl StageParams {
            /// Stage kinds accepted in pipeline files, in declaration order.
            pub const KINDS: &'static [&'static str] = &[$(<$ty as Stage>::KIND),*];
            /// (kind, one-line summary) of every stage kind.
            pub const SUMMARIES: &'static [(&'static str, &'static str)] =
                &[$((<$ty as Stage>::KIND, <$ty as Stage>::SUMMARY)),*];

            pub fn parse(file: &Path, kind: &str, prefix: &str, v: toml::Value) -> Result<Self, PipelineError> {
                $(
                    if kind == <$ty as Stage>::KIND {
                        let mut p: <$ty as Stage>::Params = de(file, prefix, v)?;
                        if <$ty as Stage>::validate(&p).is_ok() {
                            <$ty as Stage>::prepare(&mut p, file, prefix)?;
                        }
                        return Ok(StageParams::$variant(Box::new(p)));
                    }
                )*
                let at = prefix.strip_suffix(".params").unwrap_or(prefix);
                let mut kinds = Self::KINDS.to_vec();
                kinds.sort_unstable();
                Err(PipelineError::config(
                    file,
                    format!("{at}.kind"),
                    format!("unknown stage kind `{kind}` (allowed: {})", kinds.join(", ")),
                ))
            }

            /// (kind, Rust type name of its parameters) of every stage kind, for the parameter reference.
            pub fn param_types() -> Vec<(&'static str, &'static str)> {
                vec![$((<$ty as Stage>::KIND, std::any::type_name::<<$ty as Stage>::Params>())),*]
            }

            /// The parameters a stage kind gets from an empty `[params]` table (its defaults), as JSON; `None` when
            /// the kind has required parameters.
            pub fn default_params_json(kind: &str) -> Option<serde_json::Value> {
                $(
                    if kind == <$ty as Stage>::KIND {
                        let p: <$ty as Stage>::Params =
                            de(Path::new(""), "", toml::Value::Table(Default::default())).ok()?;
                        return serde_json::to_value(p).ok();
                    }
                )*
                None
            }

            pub fn kind(&self) -> &'static str {
                match self { $(StageParams::$variant(_) => <$ty as Stage>::KIND,)* }
            }

            /// Bumped whenever a stage's outputs change for the same parameters and code.
            pub fn version(&self) -> u32 {
                match self { $(StageParams::$variant(_) => <$ty as Stage>::VERSION,)* }
            }

            /// Fingerprint of the code that computes this stage's outputs (`core::code`).
            pub fn code_fingerprint(&self) -> String {
                match self {
                    $(StageParams::$variant(_) => crate::core::code::fingerprint_of_module(<$ty as Stage>::MODULE),)*
                }
            }

            /// Module path of the stage implementation.
            pub fn module(&self) -> &'static str {
                match self { $(StageParams::$variant(_) => <$ty as Stage>::MODULE,)* }
            }

            pub fn validate(&self) -> Result<(), Vec<ConfigIssue>> {
                match self { $(StageParams::$variant(p) => <$ty as Stage>::validate(p),)* }
            }

            pub fn params_json(&self) -> serde_json::Value {
                match self { $(StageParams::$variant(p) => serde_json::to_value(p),)* }
                    .expect("parameters serialise")
            }

            /// Schemas of the tables this stage writes (their names and versions are part of the cache key).
            pub fn output_schemas(&self) -> Vec<&'static TableSchema> {
                match self { $(StageParams::$variant(_) => <$ty as Stage>::schemas(),)* }
            }

            /// Checks the kinds of the declared inputs, in declared order; `Err` is the message for
            /// `stages.<name>.inputs`.
            pub fn check_kinds(&self, kinds: &[&str]) -> Result<(), String> {
                match self { $(StageParams::$variant(p) => <$ty as Stage>::check_inputs(p, kinds),)* }
            }

            /// Whether the stage needs an input of `input_kind` in this scene; `Err(reason)` when it does not, so
            /// the planner leaves that branch out.
            pub fn needs_input(&self, input_kind: &str, scene: &SceneSpec) -> Result<(), String> {
                match self { $(StageParams::$variant(p) => <$ty as Stage>::needs_input(p, input_kind, scene),)* }
            }

            pub fn run(&self, ctx: &StageCtx) -> Result<StageOutputs, StageError> {
                match self { $(StageParams::$variant(p) => <$ty as Stage>::run(p, ctx),)* }
            }
        }

        impl CacheKey for StageParams {
            fn hash_into(&self, h: &mut KeyHasher) {
                match self { $(StageParams::$variant(p) => p.hash_into(h),)* }
            }
        }

        impl Work for StageParams {
            fn kind(&self) -> &'static str {
                StageParams::kind(self)
            }
            fn version(&self) -> u32 {
                StageParams::version(self)
            }
            fn code_fingerprint(&self) -> String {
                StageParams::code_fingerprint(self)
            }
            fn output_schemas(&self) -> Vec<&'static TableSchema> {
                StageParams::output_schemas(self)
            }
            fn params_json(&self) -> serde_json::Value {
                StageParams::params_json(self)
            }
            fn hash_params(&self, h: &mut KeyHasher) {
                self.hash_into(h)
            }
        }

        /// Every table schema granflow writes (the source of `data-schema/*.json`), each once.
        pub fn all_schemas() -> Vec<&'static TableSchema> {
            let mut v: Vec<&'static TableSchema> = Vec::new();
            $(
                for s in <$ty as Stage>::schemas() {
                    if !v.iter().any(|x| x.name == s.name) {
                        v.push(s);
                    }
                }
            )*
            v
        }
    };
}

stages! {
    /// The embedded DEM engine → `collision_events`, `dem_observables`.
    Dem => stages::dem::DemStage,
    /// Collision events → kernel tables (`kernel_table`, `kernel_classes`).
    Aggregate => stages::aggregate::AggregateStage,
    /// Kernel tables of several DEM runs pooled into a library table (`kernel_table`, `kernel_classes`).
    MergeTables => stages::merge_tables::MergeTablesStage,
    /// The implicit 2-D population balance model → `pbm_state`, `pbm_summary`.
    Pbm => stages::pbm::PbmStage,
    /// Bi-directional PBM–DEM coupling with drift-triggered DEM refreshes → `pbm_state`, `pbm_summary`,
    /// `refresh_log`.
    CoupledPbm => stages::coupled::CoupledStage,
    /// Embedded vs external DEM on the same scene → `engine_comparison`.
    EngineComparison => stages::engine_comparison::EngineComparisonStage,
    /// Exact-solution errors of the PBM schemes → `benchmark_errors`.
    PbmBenchmarks => stages::pbm_studies::BenchmarksStage,
    /// Stiff and extreme PBM cases, implicit vs explicit → `stiff_cases`.
    StiffCases => stages::pbm_studies::StiffStage,
    /// Errors of table-based PBM variants against the coupled reference, with wall times → `error_vs_runtime`.
    ErrorVsRuntime => stages::error_vs_runtime::ErrorVsRuntimeStage,
    /// One-factor sensitivities of the coupled kneading-zone model against H1–H5 → `sensitivities`.
    Sensitivities => stages::sensitivities::SensitivitiesStage,
    /// The S2 wet shear-box sweeps → `s2_runs`, `s2_trends`, plots and `s2_study.md`.
    S2Study => stages::s2_study::S2StudyStage,
    /// Existing Parquet tables brought into the pipeline.
    Import => stages::import::ImportStage,
    /// Measured PSD, porosity and moisture files → `measurements`.
    Measurements => stages::calibrate::MeasurementsStage,
    /// Free PBM constants fitted to measurements on kernel tables → `calibration`, `calibration_fit`,
    /// `calibration_points`, `calibration_correlation`.
    Calibrate => stages::calibrate::CalibrateStage,
    /// Synthetic-truth measurements from a PBM at known constants → `measurements` and CSV files.
    SyntheticMeasurements => stages::calibrate::SyntheticStage,
    /// Markdown + SVG report from the inputs' tables.
    Report => stages::report::ReportStage,
    /// Diagnostic stage for runner tests.
    TestValues => stages::test_values::TestValuesStage,
}

/// The schema of a table by name (readers of generic inputs, e.g. reports).
pub fn schema_by_name(name: &str) -> Option<&'static TableSchema> {
    all_schemas().into_iter().find(|s| s.name == name)
}
