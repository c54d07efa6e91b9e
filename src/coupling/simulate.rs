//! The coupling loop: PBM segments between drift checks, refreshes from a [`TableSource`].
use super::refresh::{self, RefreshMode};
use super::refresh_log::{Log, append_rows};
use super::residence::residence_from_dem;
use super::{CoupledParams, CouplingError, DemState, ResidenceSource, TableSource};
use crate::dem::DemConfig;
use crate::io::TableData;
use crate::pbm::PbmConfig;
use crate::tables::KernelTable;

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
    /// Wall time of each refresh's DEM and aggregation as first computed, also when reused (the honest cost of a
    /// refresh).
    pub refresh_build_wall_times_s: Vec<f64>,
    /// Residence times of the compartments in each table period (changes with `residence = { model = "dem" }`).
    pub residence_times_s: Vec<Vec<f64>>,
}

/// Integrates the coupled PBM of `p` from `tables` (aggregated for the screw `elements`, `None` = all events) built
/// on the DEM run `state` of configuration `base_dem`, refreshing them from `source` as `p.refresh` says.
/// `progress` receives the fraction of process time done.
pub fn simulate(
    p: &CoupledParams,
    mut tables: Vec<KernelTable>,
    elements: &[Option<crate::events::ElementKind>],
    base_dem: &DemConfig,
    mut state: DemState,
    source: &mut dyn TableSource,
    progress: &dyn Fn(f64),
) -> Result<CoupledRun, CouplingError> {
    let edges = crate::pbm::size_edges(&p.pbm);
    let of_comp = crate::pbm::compartment_tables(&p.pbm, elements)?;
    let mut pbm = p.pbm.clone();
    let mut residence_log: Vec<Vec<f64>> = Vec::new();
    let mut set_residence = |pbm: &mut PbmConfig, state: &DemState| -> Result<(), CouplingError> {
        if p.residence == ResidenceSource::Dem {
            residence_from_dem(pbm, &state.axial)?;
            // The DEM's residence times change the steady hold-up: it must still fit its compartment.
            for (k, c) in pbm.compartments.iter().enumerate() {
                if let Some(phi) = pbm.holdup_packing(c.residence_time_s, c.holdup_volume_m3)
                    && phi > crate::pbm::CLOSE_PACKING
                {
                    return Err(CouplingError::HoldupOverfull {
                        compartment: k,
                        message: crate::pbm::holdup_message(pbm, c, phi),
                    });
                }
            }
        }
        residence_log.push(pbm.compartments.iter().map(|c| c.residence_time_s).collect());
        Ok(())
    };
    set_residence(&mut pbm, &state)?;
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
        let refs = crate::pbm::table_refs(&tables, &of_comp);
        let seg = crate::pbm::run_segment(&pbm, &refs, y.as_deref().map(|v| (v, t0)), &outs)?;
        let after = y.as_ref().map(|_| t0);
        append_rows(&mut state_tab, seg.output.state, after);
        append_rows(&mut summary_tab, seg.output.summary, after);
        stats.push(seg.output.stats);
        let pop = crate::pbm::population(&pbm, &seg.final_state);
        // Coverage is judged against every table in use; the worst one counts.
        let m = tables
            .iter()
            .map(|t| refresh::metrics(&pop, t, &state.reference, &edges))
            .max_by(|a, b| a.outside_mass.total_cmp(&b.outside_mass))
            .ok_or(CouplingError::NoTable)?;
        let fired = match p.refresh.mode {
            RefreshMode::Drift => refresh::trigger(&m, &p.refresh),
            RefreshMode::FixedInterval => Some("interval"),
            RefreshMode::Off => {
                if !p.refresh.allow_extrapolation && refresh::trigger(&m, &p.refresh) == Some("coverage") {
                    return Err(CouplingError::LeftCoverage {
                        t_s: t1,
                        outside_number: m.outside_number,
                        outside_mass: m.outside_mass,
                        max_number: p.refresh.max_outside_number_fraction,
                        max_mass: p.refresh.max_outside_mass_fraction,
                        d50_m: m.d50_m,
                    });
                }
                None
            }
        };
        let mut row = (false, 0u64, false);
        if fired.is_some() && refreshes < p.refresh.max_refreshes && t1 < t_end {
            let dem = super::sample::refresh_dem(base_dem, &pop, p.refresh.dem_particles, p.refresh.min_per_class)?;
            let rebuilt = source.rebuild(dem, &edges)?;
            tables = rebuilt.tables;
            state = rebuilt.state;
            // The drift reference is the PBM population the sample was drawn from, not the DEM sample itself: the
            // mass-aware sample over-represents large classes by design (its weights keep the rates unbiased), so
            // comparing later populations with it would report a drift the PBM never made.
            state.reference = refresh::of_population(&pop, &edges);
            set_residence(&mut pbm, &state)?;
            refreshes += 1;
            refresh_walls.push(rebuilt.wall_s);
            build_walls.push(rebuilt.build_wall_s);
            row = (true, rebuilt.particle_steps, rebuilt.reused);
        }
        log.time.push(t1);
        log.refresh.push(refreshes);
        log.trigger.push(fired.unwrap_or("none").to_string());
        log.m.push(m);
        log.refreshed.push(row.0);
        log.dem_key.push(state.dem_key.clone());
        log.particles.push(state.particles);
        log.cost.push(row.1);
        log.reused.push(row.2);
        progress(t1 / t_end);
        y = Some(seg.final_state);
        t0 = t1;
    }
    let state = state_tab.unwrap_or_else(|| TableData::empty(&crate::pbm::PBM_STATE));
    let summary = summary_tab.unwrap_or_else(|| TableData::empty(&crate::pbm::PBM_SUMMARY));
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
    })
}
