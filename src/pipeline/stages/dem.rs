//! `dem`: runs the embedded DEM engine (`crate::dem`) and streams one `collision_events` row per collision to
//! Parquet, plus the `dem_observables` time series. What the aggregation needs besides the events (DEM volume,
//! duration, particles per class) goes into the manifest statistics.
//!
//! With `engine` set to an external engine (`crate::engines`, e.g. `engine = "lammps"`) the same scene
//! runs in that engine inside `<entry>/engine/` and its dumps are converted into the same two tables; engine
//! failures become `StageError::Engine` naming the engine, with the command line and the output tail.
//!
//! With `snapshots` or `renders` set (embedded engine only), [`crate::report::pictures`] writes VTK snapshots under
//! `snapshots/` and start/end PNG views under `renders/`; they are listed in the manifest's `files`.
use crate::dem::{self, DemConfig};
use crate::events::parquet::ParquetSink;
use crate::pipeline::error::StageError;
use crate::pipeline::manifest::StageOutputs;
use crate::pipeline::stage::{StageCtx, output_table};

/// Metadata key carrying the DEM stage's cache key in its events file.
pub const META_DEM_KEY: &str = "granflow.dem.key";

/// Sub-directory of the store entry where an external engine runs (input deck, log).
pub const ENGINE_DIR: &str = "engine";

/// Runs a DEM configuration into `dir` (used by the `dem` stage and by DEM refreshes of a coupled PBM).
pub fn run_into(
    cfg: &DemConfig,
    dir: &std::path::Path,
    key: &str,
    progress: &(dyn Fn(f64) + Sync),
) -> Result<StageOutputs, StageError> {
    let events_file = "collision_events.parquet".to_string();
    let mut sink = ParquetSink::create(&dir.join(&events_file), &[(META_DEM_KEY.to_string(), key.to_string())])?;
    let mut prog = |f: f64| progress(f);
    let mut external = serde_json::Value::Null;
    let mut files = vec![];
    let out = if cfg.engine.external().is_some() {
        let work = dir.join(ENGINE_DIR);
        let ext = crate::engines::run(cfg, &work, &mut sink, &mut prog).map_err(|source| StageError::Engine {
            engine: cfg.engine.label().to_string(),
            source,
        })?;
        files = ext.files.iter().map(|f| format!("{ENGINE_DIR}/{f}")).collect();
        external = serde_json::json!({
            "engine": cfg.engine.label(),
            "command": ext.command,
            "engine_loop_time_s": ext.engine_loop_time_s,
            "engine_particle_steps_per_s": ext.engine_particle_steps_per_s,
            "convert_time_s": ext.convert_time_s,
        });
        ext.output
    } else if let Some(mut pictures) = crate::report::pictures::PictureWriter::new(cfg, dir)? {
        let out = dem::run_observed(cfg, &mut sink, &mut prog, &mut pictures)?;
        files.extend(pictures.finish()?);
        out
    } else {
        dem::run(cfg, &mut sink, &mut prog)?
    };
    let obs_file = format!("{}.parquet", out.observables.schema.name);
    let obs_rows = crate::io::write_table(&dir.join(&obs_file), &out.observables)?;
    let mut tables = vec![
        output_table(&crate::events::COLLISION_EVENTS, events_file, out.stats.events),
        output_table(out.observables.schema, obs_file, obs_rows),
    ];
    if out.liquid.rows() > 0 {
        let file = format!("{}.parquet", out.liquid.schema.name);
        let rows = crate::io::write_table(&dir.join(&file), &out.liquid)?;
        tables.push(output_table(out.liquid.schema, file, rows));
    }
    if let Some(el) = &out.elements {
        let file = format!("{}.parquet", el.schema.name);
        let rows = crate::io::write_table(&dir.join(&file), el)?;
        tables.push(output_table(el.schema, file, rows));
    }
    let stats = serde_json::to_value(DemRunSummary {
        domain_volume_m3: out.domain_volume_m3,
        duration_s: out.duration_s,
        particles_per_class: out.particles_per_class,
        wetted_particles: out.wetted_particles,
        classes: cfg.particles.classes.clone(),
        run: out.stats,
        external,
        element_exposure: out.element_exposure,
    })
    .expect("DEM summary serialises");
    Ok(StageOutputs {
        tables,
        files,
        stats,
        nested: vec![],
    })
}

/// What a `dem` stage (or a nested DEM refresh) records in its manifest's `stats`, read back by the stages that
/// use its events (aggregation: the domain volume and duration that turn counts into rates; the coupling: the
/// population behind the tables).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DemRunSummary {
    pub domain_volume_m3: f64,
    pub duration_s: f64,
    /// Mean number of particles per class over the run.
    pub particles_per_class: Vec<f64>,
    pub wetted_particles: u64,
    pub classes: Vec<crate::dem::ParticleClass>,
    pub run: crate::dem::DemStats,
    /// Engine, command and timings of an external engine run (null for the embedded engine).
    pub external: serde_json::Value,
    /// Per screw element of a kneading-zone run: free volume and time-averaged particles per class (the
    /// normalisation of element kernel tables).
    #[serde(default)]
    pub element_exposure: Vec<crate::dem::ElementExposure>,
}

impl DemRunSummary {
    /// The summary of a DEM entry's outputs; `Err` names what is missing or malformed.
    /// The summary of the DEM entry `input` (named in the error).
    pub fn of(input: &str, outputs: &StageOutputs) -> Result<Self, StageError> {
        serde_json::from_value(outputs.stats.clone()).map_err(|source| StageError::Summary {
            input: input.to_string(),
            source,
        })
    }
}

pub fn run(cfg: &DemConfig, ctx: &StageCtx) -> Result<StageOutputs, StageError> {
    run_into(cfg, ctx.out_dir, ctx.key, ctx.progress)
}

/// `dem`: the embedded DEM engine (or an external engine's converted dumps).
pub struct DemStage;

impl crate::pipeline::stage::Stage for DemStage {
    const KIND: &'static str = "dem";
    const VERSION: u32 = 1;
    const MODULE: &'static str = module_path!();
    const SUMMARY: &'static str = "DEM run (embedded engine or LAMMPS/LIGGGHTS) -> collision_events, dem_observables";
    type Params = DemConfig;
    fn schemas() -> Vec<&'static crate::core::schema::TableSchema> {
        let mut v = vec![&crate::events::COLLISION_EVENTS];
        v.extend(crate::dem::ALL_SCHEMAS.iter().copied());
        v
    }
    fn validate(p: &DemConfig) -> Result<(), Vec<crate::core::validate::ConfigIssue>> {
        p.validate()
    }
    fn check_inputs(_: &DemConfig, kinds: &[&str]) -> Result<(), String> {
        crate::pipeline::stage::no_inputs(Self::KIND, kinds)
    }
    fn run(p: &DemConfig, ctx: &StageCtx) -> Result<StageOutputs, StageError> {
        run(p, ctx)
    }
}
