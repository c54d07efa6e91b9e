//! `coupled_pbm`: the bi-directional PBM–DEM coupling of [`crate::coupling`] as a stage. Reads the kernel tables of
//! its `aggregate` inputs (one DEM run; one table per screw element type or one over all events) and implements the
//! coupling's [`TableSource`] with nested, cached store entries: a refresh's DEM run is keyed like a planned `dem`
//! stage on the sampled configuration, its re-aggregations like planned `aggregate` stages on that run, and both are
//! listed in `refresh_log`. With `refresh.source = "library"` and a `merge_tables` input, refreshes are tables
//! built from that library instead ([`crate::coupling::library`]). Writes `pbm_state`, `pbm_summary`, `pbm_psd`,
//! `refresh_log`.
use crate::coupling::library::LibrarySource;
use crate::coupling::library::{Library, LibraryRun};
use crate::coupling::residence::axial_velocities;
pub use crate::coupling::{CoupledParams, CoupledRun, REFRESH_LOG};
use crate::coupling::{CouplingError, DemState, Rebuilt, RefreshSource, TableSource};
use crate::dem::DemConfig;
use crate::events::ElementKind;
use crate::pipeline::error::StageError;
use crate::pipeline::manifest::{Manifest, StageOutputs};
use crate::pipeline::stage::StageCtx;
use crate::tables::KernelTable;
use crate::tables::config::AggregateConfig;
use std::path::Path;

/// What a refresh needs from the input's pipeline: the DEM configuration, the aggregation parameters of every
/// table input, and the DEM run behind the tables in use.
#[derive(Debug, Clone)]
pub struct Source {
    pub dem: DemConfig,
    /// Aggregation parameters of refreshes, one per table (those of the inputs unless a study overrides them).
    pub aggregates: Vec<AggregateConfig>,
    pub state: DemState,
}

/// The tables of the inputs, the screw element each was aggregated for, and what a refresh needs.
pub type Sourced = (Vec<KernelTable>, Vec<Option<ElementKind>>, Source);

/// A coupling error as a stage error: library errors keep their layer, the rest name the stage.
pub fn stage_error(stage: &str, e: CouplingError) -> StageError {
    match e {
        CouplingError::Pbm(e) => StageError::Pbm(e),
        CouplingError::Dem(e) => StageError::Dem(e),
        CouplingError::Table(e) => StageError::Table(e),
        CouplingError::Source(e) => match e.downcast::<StageError>() {
            Ok(e) => *e,
            Err(e) => StageError::Coupling {
                stage: stage.to_string(),
                source: CouplingError::Source(e),
            },
        },
        other => StageError::Coupling {
            stage: stage.to_string(),
            source: other,
        },
    }
}

/// The DEM run's population and axial transport, from its store entry.
fn dem_state(key: &str, dir: &Path, manifest: &Manifest, edges: &[f64]) -> Result<DemState, StageError> {
    let run = super::dem::DemRunSummary::of(&format!("DEM entry {key}"), &manifest.outputs)?;
    let axial = match manifest.table("dem_elements") {
        Some(t) => axial_velocities(&crate::io::read_table(&dir.join(&t.file), &crate::dem::DEM_ELEMENTS)?),
        None => Vec::new(),
    };
    Ok(DemState {
        dem_key: key.to_string(),
        reference: crate::coupling::refresh::of_dem(&run.classes, &run.particles_per_class, edges),
        particles: run.particles_per_class.iter().sum::<f64>().round() as u64,
        axial,
    })
}

/// The inputs' kernel tables, the screw element of each, and the refresh source; `edges` are the PBM size-cell
/// edges (`crate::pbm::size_edges`).
pub fn source_of(ctx: &StageCtx, edges: &[f64]) -> Result<Sourced, StageError> {
    let bad = |p: String| StageError::Input {
        input: ctx.stage.to_string(),
        problem: p,
    };
    let aggs: Vec<_> = ctx.inputs_of_kind("aggregate").collect();
    if aggs.is_empty() {
        return Err(bad("a coupled_pbm stage needs an aggregate input".into()));
    }
    let mut tables = Vec::new();
    let mut aggregates = Vec::new();
    let mut dem_keys: Vec<String> = Vec::new();
    for agg in &aggs {
        tables.push(crate::tables::io::read_kernel_table(&agg.dir)?);
        aggregates.push(
            serde_json::from_value::<AggregateConfig>(agg.manifest.params.clone()).map_err(|source| {
                StageError::StoredParams {
                    input: agg.stage.clone(),
                    source,
                }
            })?,
        );
        let dem_ref = agg
            .manifest
            .inputs
            .first()
            .ok_or_else(|| bad(format!("the aggregate input `{}` has no DEM input", agg.stage)))?;
        dem_keys.push(dem_ref.key.clone());
    }
    if dem_keys.iter().any(|k| *k != dem_keys[0]) {
        return Err(bad(
            "all aggregate inputs of a coupled_pbm stage must reduce the same DEM run (a refresh re-runs it once)"
                .into(),
        ));
    }
    let elements = aggregates.iter().map(|a| a.element.screw_element()).collect();
    let dem_key = dem_keys[0].clone();
    let dem_manifest = ctx
        .store
        .lookup(&dem_key)
        .ok_or_else(|| bad(format!("DEM entry {dem_key} missing from the store")))?;
    let dem: DemConfig =
        serde_json::from_value(dem_manifest.params.clone()).map_err(|source| StageError::StoredParams {
            input: format!("DEM entry {dem_key}"),
            source,
        })?;
    let state = dem_state(&dem_key, &ctx.store.entry_dir(&dem_key), &dem_manifest, edges)?;
    Ok((tables, elements, Source { dem, aggregates, state }))
}

/// Runs the DEM of `dem` and re-aggregates it with every one of `aggregates`, both as cached nested entries of
/// `ctx` (their keys appended to `nested`).
pub fn rebuild_tables(
    ctx: &StageCtx,
    aggregates: &[AggregateConfig],
    dem: DemConfig,
    edges: &[f64],
    nested: &mut Vec<String>,
) -> Result<Rebuilt, StageError> {
    let progress = ctx.progress;
    let params = crate::pipeline::stage::StageWork::<super::dem::DemStage>::new(&dem);
    let entry = ctx.nested("refresh-dem", &params, &[], |dir, key| {
        super::dem::run_into(&dem, dir, key, progress)
    })?;
    let particle_steps = if entry.reused {
        0
    } else {
        let run = super::dem::DemRunSummary::of("refresh-dem", &entry.manifest.outputs)?;
        run.run.steps * run.run.particles
    };
    let wall_s = if entry.reused { 0.0 } else { entry.manifest.wall_time_s };
    let mut build_wall_s = entry.manifest.wall_time_s;
    let input = super::aggregate::dem_entry_input("refresh-dem", &entry.dir, &entry.manifest)?;
    nested.push(entry.key.clone());
    let mut tables = Vec::with_capacity(aggregates.len());
    for agg_cfg in aggregates {
        let agg_cfg = crate::coupling::sample::covering_sample(agg_cfg, &dem);
        let (agg_key, agg_entry) =
            super::aggregate::nested_aggregate(ctx, "refresh-aggregate", &entry.key, &input, &agg_cfg)?;
        nested.push(agg_key);
        build_wall_s += agg_entry.manifest.wall_time_s;
        tables.push(crate::tables::io::read_kernel_table(&agg_entry.dir)?);
    }
    let state = dem_state(&entry.key, &entry.dir, &entry.manifest, edges)?;
    Ok(Rebuilt {
        tables,
        state,
        particle_steps,
        wall_s,
        build_wall_s,
        reused: entry.reused,
    })
}

/// [`TableSource`] over the store: refreshes are nested entries of the running stage.
struct StoreTables<'a, 'c> {
    ctx: &'a StageCtx<'c>,
    aggregates: &'a [AggregateConfig],
    nested: Vec<String>,
}

impl TableSource for StoreTables<'_, '_> {
    fn rebuild(&mut self, dem: DemConfig, edges: &[f64]) -> Result<Rebuilt, CouplingError> {
        rebuild_tables(self.ctx, self.aggregates, dem, edges, &mut self.nested)
            .map_err(|e| CouplingError::Source(Box::new(e)))
    }
}

/// The kernel-table library behind a `merge_tables` input: its aggregate inputs' tables, each with the population
/// of the DEM run behind it ([`crate::coupling::library`]), fitted with the merge's `min_count`, confidence and
/// surrogate.
pub fn library_of(ctx: &StageCtx, library: &crate::pipeline::stage::InputArtifact) -> Result<Library, StageError> {
    let bad = |problem: String| StageError::Input {
        input: library.stage.clone(),
        problem,
    };
    let params: super::merge_tables::MergeParams =
        serde_json::from_value(library.manifest.params.clone()).map_err(|source| StageError::StoredParams {
            input: library.stage.clone(),
            source,
        })?;
    let mut runs = Vec::new();
    for input in &library.manifest.inputs {
        let agg = ctx
            .store
            .lookup(&input.key)
            .ok_or_else(|| bad(format!("aggregate entry {} missing from the store", input.key)))?;
        let table = crate::tables::io::read_kernel_table(&ctx.store.entry_dir(&input.key))?;
        let dem_ref = agg
            .inputs
            .first()
            .ok_or_else(|| bad(format!("the library input `{}` has no DEM input", input.stage)))?;
        let dem_manifest = ctx
            .store
            .lookup(&dem_ref.key)
            .ok_or_else(|| bad(format!("DEM entry {} missing from the store", dem_ref.key)))?;
        let dem: DemConfig =
            serde_json::from_value(dem_manifest.params.clone()).map_err(|source| StageError::StoredParams {
                input: format!("DEM entry {}", dem_ref.key),
                source,
            })?;
        let (env, densities) = crate::coupling::library::population_of(&dem)
            .map_err(|e| bad(format!("library run `{}`: {e}", input.stage)))?;
        runs.push(LibraryRun {
            name: input.stage.clone(),
            table,
            env,
            densities,
            dem_key: dem_ref.key.clone(),
        });
    }
    Ok(Library::new(
        runs,
        params.min_count,
        params.confidence,
        params.surrogate,
    )?)
}

/// [`crate::coupling::simulate`] with refreshes from the store, or with `refresh.source = "library"` from
/// `library` (the first table too, for the input DEM's population; then no DEM runs); returns the run and the keys
/// of its nested entries.
pub fn simulate(
    p: &CoupledParams,
    ctx: &StageCtx,
    tables: Vec<KernelTable>,
    elements: &[Option<ElementKind>],
    src: Source,
    library: Option<&Library>,
) -> Result<(CoupledRun, Vec<String>), StageError> {
    let progress = |f: f64| (ctx.progress)(f);
    if p.refresh.source == RefreshSource::Library {
        let lib = library.ok_or_else(|| StageError::Input {
            input: ctx.stage.to_string(),
            problem: "refresh.source = \"library\" needs a merge_tables input (the library)".into(),
        })?;
        let first = crate::coupling::library::table_of(lib, &src.dem).map_err(|e| stage_error(ctx.stage, e))?;
        let mut source = LibrarySource { library: lib, built: 0 };
        let run = crate::coupling::simulate(p, vec![first], &[None], &src.dem, src.state, &mut source, &progress)
            .map_err(|e| stage_error(ctx.stage, e))?;
        return Ok((run, Vec::new()));
    }
    let mut store = StoreTables {
        ctx,
        aggregates: &src.aggregates,
        nested: Vec::new(),
    };
    let run = crate::coupling::simulate(p, tables, elements, &src.dem, src.state.clone(), &mut store, &progress)
        .map_err(|e| stage_error(ctx.stage, e))?;
    Ok((run, store.nested))
}

/// The stage: [`simulate`] from the inputs' tables, then writes `pbm_state`, `pbm_summary`, `refresh_log`.
pub fn run(p: &CoupledParams, ctx: &StageCtx) -> Result<StageOutputs, StageError> {
    let edges = crate::pbm::size_edges(&p.pbm);
    let (tables, elements, src) = source_of(ctx, &edges)?;
    let library = ctx
        .inputs_of_kind("merge_tables")
        .next()
        .map(|l| library_of(ctx, l))
        .transpose()?;
    let (r, nested) = simulate(p, ctx, tables, &elements, src, library.as_ref())?;
    let mut tables = vec![ctx.write(&r.state)?, ctx.write(&r.summary)?, ctx.write(&r.refresh_log)?];
    if let Some(psd) = crate::pbm::psd_table(&r.state) {
        tables.push(ctx.write(&psd)?);
    }
    Ok(StageOutputs {
        tables,
        files: vec![],
        stats: serde_json::json!({ "refreshes": r.refreshes, "segments": r.segments, "pbm_steps": r.pbm_steps, "pbm_wall_time_s": r.pbm_wall_time_s, "refresh_dem_wall_times_s": r.refresh_dem_wall_times_s, "residence_times_s": r.residence_times_s }),
        nested,
    })
}
/// `coupled_pbm`: the PBM with drift-triggered DEM refreshes.
pub struct CoupledStage;

/// The input contract of the stages that drive the coupled model.
pub fn check_coupled_inputs(kinds: &[&str]) -> Result<(), String> {
    if kinds.is_empty() || kinds.iter().any(|k| *k != "aggregate") {
        return Err(format!(
            "a coupled_pbm stage reads aggregate stages of one DEM run (one over all events, or one per screw \
             element type), got [{}]",
            kinds.join(", ")
        ));
    }
    Ok(())
}

/// The input contract of `coupled_pbm`: aggregate stages of one DEM run, and with `refresh.source = "library"`
/// exactly one `merge_tables` library besides.
fn check_inputs_with_library(p: &CoupledParams, kinds: &[&str]) -> Result<(), String> {
    let libraries = kinds.iter().filter(|k| **k == "merge_tables").count();
    let rest: Vec<&str> = kinds.iter().copied().filter(|k| *k != "merge_tables").collect();
    check_coupled_inputs(&rest)?;
    match (p.refresh.source, libraries) {
        (RefreshSource::Library, 1) | (RefreshSource::Dem, 0) => Ok(()),
        (RefreshSource::Library, n) => Err(format!(
            "refresh.source = \"library\" needs exactly one merge_tables input (the library), got {n}"
        )),
        (RefreshSource::Dem, _) => {
            Err("a merge_tables input is read only with refresh.source = \"library\"; set it or drop the input".into())
        }
    }
}

impl crate::pipeline::stage::Stage for CoupledStage {
    const KIND: &'static str = "coupled_pbm";
    const VERSION: u32 = 1;
    const MODULE: &'static str = module_path!();
    const SUMMARY: &'static str =
        "bi-directional PBM-DEM coupling with drift-triggered DEM refreshes -> pbm_state, pbm_summary, refresh_log";
    type Params = CoupledParams;
    fn schemas() -> Vec<&'static crate::core::schema::TableSchema> {
        vec![
            &crate::pbm::PBM_STATE,
            &crate::pbm::PBM_SUMMARY,
            &crate::pbm::PBM_PSD,
            &REFRESH_LOG,
        ]
    }
    fn validate(p: &CoupledParams) -> Result<(), Vec<crate::core::validate::ConfigIssue>> {
        p.validate()
    }
    fn check_inputs(p: &CoupledParams, kinds: &[&str]) -> Result<(), String> {
        check_inputs_with_library(p, kinds)
    }
    fn run(p: &CoupledParams, ctx: &StageCtx) -> Result<StageOutputs, StageError> {
        run(p, ctx)
    }
}
