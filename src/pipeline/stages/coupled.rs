//! `coupled_pbm`: the bi-directional PBM–DEM coupling (S1). The PBM (kernel tables from its `aggregate` input)
//! integrates in segments of `refresh.check_interval_s`; after each segment the drift metrics of `refresh.rs` are
//! evaluated and, past a threshold (mode `drift`) or at every check (mode `fixed_interval`, the coupled
//! reference), the DEM of the input's pipeline is re-run with particles sampled from the current PBM population,
//! re-aggregated with the input's aggregation parameters, and the PBM resumes with the new table. Every refresh is
//! a nested, cached store entry (its key is the hash of the sampled DEM configuration), logged in `refresh_log`.
//! Mode `off` is the table-only mode: no DEM; leaving coverage stops the run with an error that names the
//! classes, unless `refresh.allow_extrapolation`.
use super::refresh::{self, RefreshConfig, RefreshMode, SizeDistribution};
pub use super::residence::ResidenceSource;
use super::residence::{axial_velocities, residence_from_dem};
use crate::core::hash::{CacheKey, KeyHasher};
use crate::core::validate::{ConfigIssue, Validator};
use crate::dem::DemConfig;
use crate::io::TableData;
use crate::pbm::PbmConfig;
use crate::pipeline::error::StageError;
use crate::pipeline::manifest::StageOutputs;
use crate::pipeline::stage::StageCtx;
use crate::tables::KernelTable;
use crate::tables::config::AggregateConfig;

pub use super::refresh_log::REFRESH_LOG;
use super::refresh_log::{Log, append_rows};

#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CoupledParams {
    pub pbm: PbmConfig,
    pub refresh: RefreshConfig,
    /// Where the compartments' residence times come from.
    pub residence: ResidenceSource,
}

impl CoupledParams {
    pub fn validate(&self) -> Result<(), Vec<ConfigIssue>> {
        let mut issues = crate::core::validate::prefixed("pbm.", self.pbm.validate());
        let r = &self.refresh;
        let mut v = Validator::new();
        v.positive("refresh.check_interval_s", r.check_interval_s);
        v.range(
            "refresh.max_outside_number_fraction",
            r.max_outside_number_fraction,
            0.0,
            1.0,
        );
        v.range(
            "refresh.max_outside_mass_fraction",
            r.max_outside_mass_fraction,
            0.0,
            1.0,
        );
        v.range("refresh.max_l1_distance", r.max_l1_distance, 0.0, 2.0);
        v.range("refresh.max_d50_shift", r.max_d50_shift, 0.0, 100.0);
        v.range("refresh.max_porosity_shift", r.max_porosity_shift, 0.0, 1.0);
        v.count("refresh.max_refreshes", u64::from(r.max_refreshes), 0, 1000);
        v.count("refresh.dem_particles", u64::from(r.dem_particles), 10, 200_000);
        if !self.pbm.needs_kernel_table() {
            v.push(
                "pbm.aggregation",
                "a coupled PBM needs mechanistic aggregation or breakage (kernel-table driven)",
            );
        }
        if let Err(e) = v.finish() {
            issues.extend(e);
        }
        if issues.is_empty() { Ok(()) } else { Err(issues) }
    }
}

impl CacheKey for CoupledParams {
    fn hash_into(&self, h: &mut KeyHasher) {
        let Self {
            pbm,
            refresh,
            residence,
        } = self;
        pbm.hash_into(h);
        h.field("refresh", refresh).field("residence", residence);
    }
}

/// Largest ratio between a sampled DEM class diameter and the reference diameter (classes beyond are left out of
/// the DEM sample; their coverage is then judged by the table's bounded extrapolation).
const MAX_SIZE_RATIO: f64 = 2.0;

/// What a refresh needs from the input's pipeline: the DEM configuration and the aggregation parameters of every
/// table input (one per screw element type, or one over all events).
#[derive(Debug, Clone)]
pub struct Source {
    pub dem: DemConfig,
    /// Aggregation parameters of refreshes, one per table (those of the inputs unless a study overrides them).
    pub aggregates: Vec<AggregateConfig>,
    pub dem_key: String,
    /// Population of the DEM run behind the tables in use, on the PBM size cells.
    pub reference: SizeDistribution,
    pub dem_particles: u64,
    /// Particle-weighted mean axial velocity per element kind of the DEM run behind the tables (`dem_elements`).
    pub axial: Vec<(String, f64)>,
}

/// The tables of the inputs, the screw element each was aggregated for, and what a refresh needs.
pub type Sourced = (Vec<KernelTable>, Vec<Option<String>>, Source);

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
            serde_json::from_value::<AggregateConfig>(agg.manifest.params.clone())
                .map_err(|e| bad(format!("aggregate parameters: {e}")))?,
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
    let elements = aggregates
        .iter()
        .map(|a| {
            a.element
                .tag()
                .filter(|t| *t == "kneading" || *t == "conveying")
                .map(str::to_string)
        })
        .collect();
    let dem_key = dem_keys[0].clone();
    let dem_manifest = ctx
        .store
        .lookup(&dem_key)
        .ok_or_else(|| bad(format!("DEM entry {dem_key} missing from the store")))?;
    let dem: DemConfig =
        serde_json::from_value(dem_manifest.params.clone()).map_err(|e| bad(format!("DEM parameters: {e}")))?;
    let (classes, counts) = dem_population(&dem_manifest.outputs.stats).ok_or_else(|| bad("DEM population".into()))?;
    let reference = SizeDistribution::of_dem(&classes, &counts, edges);
    let dem_particles = counts.iter().sum::<f64>().round() as u64;
    let axial = axial_velocities(&ctx.store.entry_dir(&dem_key), &dem_manifest)?;
    Ok((
        tables,
        elements,
        Source {
            dem,
            aggregates,
            dem_key,
            reference,
            dem_particles,
            axial,
        },
    ))
}

fn dem_population(stats: &serde_json::Value) -> Option<(Vec<crate::dem::ParticleClass>, Vec<f64>)> {
    Some((
        serde_json::from_value(stats["classes"].clone()).ok()?,
        serde_json::from_value(stats["particles_per_class"].clone()).ok()?,
    ))
}

/// The kneading zone packs on a lattice with wall clearances, so a sample with larger granules may not fit at the
/// configured fill: lower the solid fraction (to 3 decimals, so keys stay stable) until the packing succeeds. Only
/// the setup is built (cheap); the caller runs the DEM.
fn fit_kneading_fill(dem: &mut DemConfig) {
    for _ in 0..8 {
        let crate::dem::SceneConfig::KneadingZone(k) = &mut dem.scene else {
            return;
        };
        let phi = k.solid_fraction;
        match crate::dem::setup::build(dem, &mut crate::events::NullSink::default()) {
            Err(crate::dem::DemError::PackingInfeasible { particles, sites, .. }) if particles > 0 => {
                let shrink = 0.95 * sites as f64 / particles as f64;
                if let crate::dem::SceneConfig::KneadingZone(k) = &mut dem.scene {
                    k.solid_fraction = ((phi * shrink.min(0.95)) * 1000.0).floor() / 1000.0;
                }
            }
            _ => return,
        }
    }
}

/// Runs a refresh: DEM with the sampled population, then aggregation, both as cached nested entries.
fn refresh_tables(
    ctx: &StageCtx,
    src: &mut Source,
    pop: &[crate::pbm::CellPopulation],
    n_particles: u32,
    edges: &[f64],
    nested: &mut Vec<String>,
) -> Result<(Vec<KernelTable>, u64, f64, f64, bool), StageError> {
    let (classes, d_ref) = refresh::sample_classes(pop, n_particles, MAX_SIZE_RATIO);
    if classes.is_empty() {
        return Err(StageError::Input {
            input: ctx.stage.to_string(),
            problem: "empty PBM population at a refresh".into(),
        });
    }
    let mut dem = src.dem.clone();
    dem.particles.diameter_m = d_ref;
    dem.particles.classes = classes;
    // The embedded DEM packs on a lattice sized by the largest particle, so a polydisperse sample cannot reach the
    // configured solid fraction: cap it at 90 % of what the lattice can hold (documented in the refresh log).
    let d_max = dem.particles.classes.iter().map(|c| c.diameter_m).fold(0.0, f64::max);
    let mean_d3: f64 = dem
        .particles
        .classes
        .iter()
        .map(|c| c.number_fraction * c.diameter_m.powi(3))
        .sum();
    let phi_fit = 0.9 * 0.74 * mean_d3 / d_max.powi(3);
    let cap = |phi: f64| (phi.min(phi_fit) * 1000.0).floor() / 1000.0;
    // Shear box: keep roughly the requested particle count by scaling the box (in reference diameters) to the
    // sampled sizes. Kneading zone: the geometry fixes the free volume, so the particle count follows from it.
    if let crate::dem::SceneConfig::KneadingZone(k) = &mut dem.scene {
        k.solid_fraction = cap(k.solid_fraction);
    }
    fit_kneading_fill(&mut dem);
    if let crate::dem::SceneConfig::ShearBox(b) = &mut dem.scene {
        b.solid_fraction = cap(b.solid_fraction);
        let mean_v: f64 = dem
            .particles
            .classes
            .iter()
            .map(|c| c.number_fraction * std::f64::consts::PI / 6.0 * (c.diameter_m / d_ref).powi(3))
            .sum();
        let volume = f64::from(n_particles) * mean_v / b.solid_fraction;
        let side = (volume / b.length_y_dp).sqrt();
        b.length_x_dp = (side * 100.0).round() / 100.0;
        b.length_z_dp = b.length_x_dp;
    }
    rebuild_tables(ctx, src, dem, edges, nested)
}

/// Runs the DEM of `dem` and re-aggregates every table of `src` on its events, both as cached nested entries, and
/// makes that DEM run the new reference of `src`. Returns the tables, the DEM cost in particle-steps (0 when
/// reused), its wall time this run, the recorded wall time of DEM + aggregation, and whether it was reused.
pub fn rebuild_tables(
    ctx: &StageCtx,
    src: &mut Source,
    dem: DemConfig,
    edges: &[f64],
    nested: &mut Vec<String>,
) -> Result<(Vec<KernelTable>, u64, f64, f64, bool), StageError> {
    let progress = ctx.progress;
    let params = crate::pipeline::registry::StageParams::Dem(Box::new(dem.clone()));
    let entry = ctx.nested("refresh-dem", &params, &[], |dir, key| {
        super::dem::run_into(&dem, dir, key, progress)
    })?;
    let dem_key = entry.key.clone();
    let run = &entry.manifest.outputs.stats["run"];
    let cost = if entry.reused {
        0
    } else {
        run["steps"].as_u64().unwrap_or(0) * run["particles"].as_u64().unwrap_or(0)
    };
    let wall = if entry.reused { 0.0 } else { entry.manifest.wall_time_s };
    let mut build_wall = entry.manifest.wall_time_s;
    let input = super::aggregate::dem_entry_input("refresh-dem", &entry.dir, &entry.manifest)?;
    nested.push(dem_key.clone());
    let mut tables = Vec::with_capacity(src.aggregates.len());
    for agg_cfg in &src.aggregates {
        let (agg_key, agg_entry) =
            super::aggregate::nested_aggregate(ctx, "refresh-aggregate", &dem_key, &input, agg_cfg)?;
        nested.push(agg_key);
        build_wall += agg_entry.manifest.wall_time_s;
        tables.push(crate::tables::io::read_kernel_table(&agg_entry.dir)?);
    }
    src.axial = axial_velocities(&entry.dir, &entry.manifest)?;
    let (classes, counts) = dem_population(&entry.manifest.outputs.stats).ok_or_else(|| StageError::Input {
        input: "refresh-dem".into(),
        problem: "DEM population".into(),
    })?;
    src.reference = SizeDistribution::of_dem(&classes, &counts, edges);
    src.dem_particles = counts.iter().sum::<f64>().round() as u64;
    src.dem_key = dem_key;
    Ok((tables, cost, wall, build_wall, entry.reused))
}

/// One coupled (or table-only) PBM run, before its tables are written.
#[derive(Debug, Clone)]
pub struct CoupledRun {
    pub state: TableData,
    pub summary: TableData,
    pub refresh_log: TableData,
    pub refreshes: u32,
    pub segments: usize,
    pub pbm_steps: u64,
    /// Wall time of the PBM integration alone (sum over segments).
    pub pbm_wall_time_s: f64,
    /// Wall time this run spent in DEM refreshes (0 for one reused from the store).
    pub refresh_dem_wall_times_s: Vec<f64>,
    /// Wall time of each refresh's DEM and aggregation as recorded in their store entries, also when reused (the
    /// honest cost of a refresh).
    pub refresh_build_wall_times_s: Vec<f64>,
    /// Residence times of the compartments in each table period (changes with `residence = { model = "dem" }`).
    pub residence_times_s: Vec<Vec<f64>>,
    /// Store keys of the nested refresh entries.
    pub nested: Vec<String>,
}

/// The stage: [`simulate`] from the inputs' tables, then writes `pbm_state`, `pbm_summary`, `refresh_log`.
pub fn run(p: &CoupledParams, ctx: &StageCtx) -> Result<StageOutputs, StageError> {
    let edges = crate::pbm::size_edges(&p.pbm);
    let (tables, elements, src) = source_of(ctx, &edges)?;
    let r = simulate(p, ctx, tables, &elements, src)?;
    let tables = vec![ctx.write(&r.state)?, ctx.write(&r.summary)?, ctx.write(&r.refresh_log)?];
    Ok(StageOutputs {
        tables,
        files: vec![],
        stats: serde_json::json!({ "refreshes": r.refreshes, "segments": r.segments, "pbm_steps": r.pbm_steps, "pbm_wall_time_s": r.pbm_wall_time_s, "refresh_dem_wall_times_s": r.refresh_dem_wall_times_s, "residence_times_s": r.residence_times_s }),
        nested: r.nested,
    })
}

/// Integrates the coupled PBM of `p` from `tables` (aggregated for `elements`), refreshing them from `src` as
/// `p.refresh` says (nested, cached DEM and aggregation entries in `ctx`'s store).
pub fn simulate(
    p: &CoupledParams,
    ctx: &StageCtx,
    mut tables: Vec<KernelTable>,
    elements: &[Option<String>],
    mut src: Source,
) -> Result<CoupledRun, StageError> {
    let edges = crate::pbm::size_edges(&p.pbm);
    let bad = |problem: String| StageError::Input {
        input: ctx.stage.to_string(),
        problem,
    };
    let of_comp = super::pbm::compartment_tables(&p.pbm, elements).map_err(bad)?;
    let mut pbm = p.pbm.clone();
    let mut residence_log: Vec<Vec<f64>> = Vec::new();
    let mut set_residence = |pbm: &mut PbmConfig, src: &Source| -> Result<(), StageError> {
        if p.residence == ResidenceSource::Dem {
            residence_from_dem(pbm, &src.axial, ctx.stage)?;
        }
        residence_log.push(pbm.compartments.iter().map(|c| c.residence_time_s).collect());
        Ok(())
    };
    set_residence(&mut pbm, &src)?;
    let t_end = p.pbm.output_times_s.last().copied().unwrap_or(0.0);
    let dt = p.refresh.check_interval_s;
    let mut checks: Vec<f64> = (1..)
        .map(|k| k as f64 * dt)
        .take_while(|t| *t < t_end - 1e-9 * dt)
        .collect();
    checks.push(t_end);
    let (mut state_tab, mut summary_tab) = (None, None);
    let (mut y, mut t0): (Option<Vec<f64>>, f64) = (None, 0.0);
    let mut log = Log::default();
    let mut nested = Vec::new();
    let mut refreshes = 0u32;
    let mut stats = Vec::new();
    let mut refresh_walls: Vec<f64> = Vec::new();
    let mut build_walls: Vec<f64> = Vec::new();
    for &t1 in &checks {
        let mut outs: Vec<f64> = p
            .pbm
            .output_times_s
            .iter()
            .copied()
            .filter(|t| *t > t0 && *t < t1)
            .collect();
        outs.push(t1);
        let refs = super::pbm::table_refs(&tables, &of_comp);
        let seg = crate::pbm::run_segment(&pbm, &refs, y.as_deref().map(|v| (v, t0)), &outs)?;
        let after = y.as_ref().map(|_| t0);
        append_rows(&mut state_tab, seg.output.state, after);
        append_rows(&mut summary_tab, seg.output.summary, after);
        stats.push(seg.output.stats);
        let pop = crate::pbm::population(&pbm, &seg.final_state);
        // Coverage is judged against every table in use; the worst one counts.
        let m = tables
            .iter()
            .map(|t| refresh::metrics(&pop, t, &src.reference, &edges))
            .max_by(|a, b| a.outside_mass.total_cmp(&b.outside_mass))
            .ok_or_else(|| bad("no kernel table".into()))?;
        let fired = match p.refresh.mode {
            RefreshMode::Drift => refresh::trigger(&m, &p.refresh),
            RefreshMode::FixedInterval => Some("interval"),
            RefreshMode::Off => {
                if !p.refresh.allow_extrapolation && refresh::trigger(&m, &p.refresh) == Some("coverage") {
                    return Err(StageError::Input {
                        input: ctx.stage.to_string(),
                        problem: format!(
                            "at t = {t1} s the population left the kernel table's coverage: {:.1} % of granules and \
                             {:.1} % of solid volume lie in classes the table does not cover (limits {:.1} % / \
                             {:.1} %), d50 = {:.3e} m; rebuild the tables (refresh.mode = \"drift\") or set \
                             refresh.allow_extrapolation = true",
                            100.0 * m.outside_number,
                            100.0 * m.outside_mass,
                            100.0 * p.refresh.max_outside_number_fraction,
                            100.0 * p.refresh.max_outside_mass_fraction,
                            m.d50_m
                        ),
                    });
                }
                None
            }
        };
        let mut row = (false, 0u64, false);
        if let Some(_why) = fired
            && refreshes < p.refresh.max_refreshes
            && t1 < t_end
        {
            let (new_tables, cost, wall, build_wall, reused) =
                refresh_tables(ctx, &mut src, &pop, p.refresh.dem_particles, &edges, &mut nested)?;
            tables = new_tables;
            set_residence(&mut pbm, &src)?;
            refreshes += 1;
            refresh_walls.push(wall);
            build_walls.push(build_wall);
            row = (true, cost, reused);
        }
        log.time.push(t1);
        log.refresh.push(refreshes);
        log.trigger.push(fired.unwrap_or("none").to_string());
        log.m.push(m);
        log.refreshed.push(row.0);
        log.dem_key.push(src.dem_key.clone());
        log.particles.push(src.dem_particles);
        log.cost.push(row.1);
        log.reused.push(row.2);
        (ctx.progress)(t1 / t_end);
        y = Some(seg.final_state);
        t0 = t1;
    }
    let state = state_tab.unwrap_or_else(|| TableData::new(&crate::pbm::PBM_STATE, vec![]));
    let summary = summary_tab.unwrap_or_else(|| TableData::new(&crate::pbm::PBM_SUMMARY, vec![]));
    Ok(CoupledRun {
        state,
        summary,
        refresh_log: log.into_table(),
        refreshes,
        segments: stats.len(),
        pbm_steps: stats.iter().map(|s| s.steps).sum(),
        pbm_wall_time_s: stats.iter().map(|s| s.wall_time_s).sum(),
        refresh_dem_wall_times_s: refresh_walls,
        refresh_build_wall_times_s: build_walls,
        residence_times_s: residence_log,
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

impl crate::pipeline::stage::Stage for CoupledStage {
    const KIND: &'static str = "coupled_pbm";
    const VERSION: u32 = 1;
    const MODULE: &'static str = module_path!();
    const SUMMARY: &'static str =
        "bi-directional PBM-DEM coupling with drift-triggered DEM refreshes -> pbm_state, pbm_summary, refresh_log";
    type Params = CoupledParams;
    fn schemas() -> Vec<&'static crate::core::schema::TableSchema> {
        vec![&crate::pbm::PBM_STATE, &crate::pbm::PBM_SUMMARY, &REFRESH_LOG]
    }
    fn validate(p: &CoupledParams) -> Result<(), Vec<crate::core::validate::ConfigIssue>> {
        p.validate()
    }
    fn check_inputs(_: &CoupledParams, kinds: &[&str]) -> Result<(), String> {
        check_coupled_inputs(kinds)
    }
    fn run(p: &CoupledParams, ctx: &StageCtx) -> Result<StageOutputs, StageError> {
        run(p, ctx)
    }
}
