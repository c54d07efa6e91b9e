//! `error_vs_runtime` stage: runs the study's variants ([`crate::studies::error_vs_runtime`]) as coupled PBM runs
//! over this pipeline's store (the reference's refresh DEM runs and re-aggregated tables are nested cached
//! entries) and writes their errors and wall times.
use super::coupled::{self, CoupledRun};
use crate::core::validate::ConfigIssue;
use crate::pipeline::error::StageError;
use crate::pipeline::manifest::StageOutputs;
use crate::pipeline::stage::StageCtx;
use crate::psd::{Errors, SolidPsd};
use crate::tables::config::GridSpec;

pub use crate::studies::error_vs_runtime::{ERROR_VS_RUNTIME, ErrorVsRuntimeParams};
use crate::studies::error_vs_runtime::{LibraryUse, Rows, Variant, cells_covering, variants, with_screw_speed};

/// The kernel table of a run and the wall time of the DEM and aggregation behind it.
fn table_for(
    ctx: &StageCtx,
    v: &Variant,
    edges: &[f64],
    dem_wall: f64,
    agg_wall: f64,
) -> Result<(coupled::Sourced, f64, u32, f64), StageError> {
    let (tables, elements, mut src) = coupled::source_of(ctx, edges)?;
    let bad = |problem: String| StageError::Input {
        input: ctx.stage.to_string(),
        problem,
    };
    let Some(agg0) = src.aggregates.first().cloned() else {
        return Err(bad("no aggregate input".into()));
    };
    let (ratio0, n0) = match &agg0.grid {
        GridSpec::Geometric { ratio, n_size, .. } => (*ratio, *n_size),
        GridSpec::Edges { volume_edges_m3, .. } => (f64::NAN, volume_edges_m3.len().saturating_sub(1) as u32),
    };
    let Some(r) = v.table_ratio else {
        return Ok(((tables, elements, src), ratio0, n0, dem_wall + agg_wall));
    };
    let mut agg = agg0;
    let GridSpec::Geometric { ratio, n_size, .. } = &mut agg.grid else {
        return Err(bad(
            "table_grid_ratios need a geometric grid in the aggregate input".into()
        ));
    };
    *n_size = cells_covering(*n_size as usize, *ratio, r) as u32;
    *ratio = r;
    let n = *n_size;
    let dem_manifest = ctx
        .store
        .lookup(&src.state.dem_key)
        .ok_or_else(|| bad(format!("DEM entry {} missing from the store", src.state.dem_key)))?;
    let input = super::aggregate::dem_entry_input("evr-dem", &ctx.store.entry_dir(&src.state.dem_key), &dem_manifest)?;
    let (_, entry) = super::aggregate::nested_aggregate(ctx, "evr-aggregate", &src.state.dem_key, &input, &agg)?;
    let table = crate::tables::io::read_kernel_table(&entry.dir)?;
    src.aggregates = vec![agg];
    Ok((
        (vec![table], elements, src),
        r,
        n,
        dem_wall + entry.manifest.wall_time_s,
    ))
}

/// Wall time of a store entry and of everything upstream of it (from the manifests; each entry once).
fn build_wall(ctx: &StageCtx, m: &crate::pipeline::manifest::Manifest) -> f64 {
    let mut seen = std::collections::BTreeSet::new();
    let mut todo = vec![m.clone()];
    let mut wall = 0.0;
    while let Some(m) = todo.pop() {
        if !seen.insert(m.key.clone()) {
            continue;
        }
        wall += m.wall_time_s;
        todo.extend(m.inputs.iter().filter_map(|i| ctx.store.lookup(&i.key)));
    }
    wall
}

/// Wall times of the input aggregate stage and of the DEM behind it (from their manifests).
fn input_walls(ctx: &StageCtx) -> (f64, f64) {
    let Some(agg) = ctx.inputs_of_kind("aggregate").next() else {
        return (0.0, 0.0);
    };
    let dem = agg
        .manifest
        .inputs
        .first()
        .and_then(|i| ctx.store.lookup(&i.key))
        .map_or(0.0, |m| m.wall_time_s);
    (dem, agg.manifest.wall_time_s)
}

/// The library's table against each refresh DEM's own table among the `nested` entries of the study, then each
/// library run against the library of the other runs ([`crate::coupling::library_compare`]).
fn library_vs_dem(
    ctx: &StageCtx,
    lib: &crate::coupling::library::Library,
    nested: &[String],
) -> Result<Vec<crate::coupling::library_compare::Compared>, StageError> {
    use crate::coupling::library_compare::compare;
    let mut rows = Vec::new();
    for key in nested {
        if ctx.store.lookup(key).is_none_or(|m| m.kind != "aggregate") {
            continue;
        }
        let measured = crate::tables::io::read_kernel_table(&ctx.store.entry_dir(key))?;
        let Some((_, dem_key)) = measured.provenance.iter().find(|(k, _)| k == "dem_key") else {
            continue;
        };
        let Some(dem_manifest) = ctx.store.lookup(dem_key) else {
            continue;
        };
        let dem: crate::dem::DemConfig =
            serde_json::from_value(dem_manifest.params.clone()).map_err(|source| StageError::StoredParams {
                input: format!("DEM entry {dem_key}"),
                source,
            })?;
        let Ok((env, _)) = crate::coupling::library::population_of(&dem) else {
            continue;
        };
        let table = crate::coupling::library::table_of(lib, &dem).map_err(|e| coupled::stage_error(ctx.stage, e))?;
        rows.push(("refresh_dem", dem_key.clone(), env, compare(&table, &measured)));
    }
    for (k, run) in lib.runs().iter().enumerate() {
        let predicted = lib.leave_one_out(k).map_err(StageError::Table)?;
        rows.push((
            "library_loo",
            run.dem_key.clone(),
            run.env,
            compare(&predicted, &run.table),
        ));
    }
    Ok(rows)
}

/// Whether the stationarity detector found a stationary stretch in the DEM run behind `table`, and the z-score of
/// its window's two halves against a stationary Poisson split (`aggregate.window` in the table's provenance,
/// [`crate::tables::aggregate`]); `None` where the table does not say.
fn window_of(table: &crate::tables::KernelTable) -> (Option<bool>, Option<f64>) {
    let Some((_, note)) = table.provenance.iter().find(|(k, _)| k == "aggregate.window") else {
        return (None, None);
    };
    let after = |tag: &str| note.split_once(tag).map(|(_, rest)| rest);
    let stationary = after("stationary: ").and_then(|r| match r.split([';', ' ']).next() {
        Some("yes") => Some(true),
        Some("no") => Some(false),
        _ => None,
    });
    let z = after("(z = ").and_then(|r| r.split(')').next()?.trim().parse().ok());
    (stationary, z)
}

/// What one run of the study left: status, kernel-table grid, (refreshes, PBM steps), wall times
/// (table, PBM, refreshes, total) and its outlet distribution.
struct Done {
    status: String,
    table: (f64, u32),
    counts: (u32, u64),
    walls: [f64; 4],
    psd: Option<SolidPsd>,
}

/// A coupled reference run: the primary one of a variation or one at a further seed.
fn is_reference(v: &Variant) -> bool {
    matches!(v.factor, "reference" | "reference_seed")
}

/// The reference each run is judged against: the seed mean of the outlet distributions of the latest `reference`
/// run and the `reference_seed` runs after it, with the mean of their total wall times (one coupled run's cost).
/// Runs before the first reference have none.
fn seed_mean_references(all: &[Variant], done: &[Done]) -> Vec<Option<(SolidPsd, f64)>> {
    let mut out = Vec::with_capacity(all.len());
    let mut current: Option<(SolidPsd, f64)> = None;
    for (k, v) in all.iter().enumerate() {
        if v.factor == "reference" {
            let group: Vec<&Done> = std::iter::once(&done[k])
                .chain(
                    all[k + 1..]
                        .iter()
                        .zip(&done[k + 1..])
                        .take_while(|(w, _)| w.factor == "reference_seed")
                        .map(|(_, d)| d),
                )
                .collect();
            let psds: Vec<SolidPsd> = group.iter().filter_map(|d| d.psd.clone()).collect();
            let wall = group.iter().map(|d| d.walls[3]).sum::<f64>() / group.len() as f64;
            current = SolidPsd::seed_mean(&psds).map(|m| (m, wall));
        }
        out.push(current.clone());
    }
    out
}

pub fn run(p: &ErrorVsRuntimeParams, ctx: &StageCtx) -> Result<StageOutputs, StageError> {
    let library = ctx.inputs_of_kind("merge_tables").next();
    let library_table = library
        .map(|l| crate::tables::io::read_kernel_table(&l.dir))
        .transpose()?;
    let env_library = library.map(|l| coupled::library_of(ctx, l)).transpose()?;
    let library_wall = library.map_or(0.0, |l| build_wall(ctx, &l.manifest));
    let all = variants(p, library.is_some());
    let (dem_wall, agg_wall) = input_walls(ctx);
    let outlet = p.base.pbm.compartments.len() as u32;
    let mut done = Vec::with_capacity(all.len());
    let mut nested = Vec::new();
    for (k, v) in all.iter().enumerate() {
        let n = all.len() as f64;
        let progress = |f: f64| (ctx.progress)((k as f64 + f.clamp(0.0, 1.0)) / n);
        let sub = StageCtx {
            progress: &progress,
            ..*ctx
        };
        let edges = crate::pbm::size_edges(&v.params.pbm);
        let ((mut tables, elements, mut src), mut t_ratio, mut t_n, mut table_wall) =
            table_for(&sub, v, &edges, dem_wall, agg_wall)?;
        if v.screw_speed_factor != 1.0 {
            src.dem = with_screw_speed(&src.dem, v.screw_speed_factor);
            if v.library == LibraryUse::None {
                // The first table measured at the variation's screw speed: the input DEM re-run as a nested entry
                // (shared by the reference, its seeds and the table-only run; library runs build theirs from the
                // library for the input population at that shear rate).
                let first = coupled::rebuild_tables(&sub, &src.aggregates, src.dem.clone(), &edges, &mut nested)?;
                (tables, src.state, table_wall) = (first.tables, first.state, first.build_wall_s);
            }
        }
        if let Some(seed) = v.dem_seed {
            src.dem.seed = seed;
        }
        if let (LibraryUse::Pooled | LibraryUse::Environment, Some(lib)) = (v.library, &library_table) {
            // The library is built once for many studies: its cost is reported on its own, not per run.
            if v.library == LibraryUse::Pooled {
                tables = vec![lib.clone()];
            }
            (t_ratio, t_n, table_wall) = (f64::NAN, lib.grid.n_size() as u32, 0.0);
        }
        let clock = std::time::Instant::now();
        let result = coupled::simulate(&v.params, &sub, tables, &elements, src, env_library.as_ref());
        let elapsed = clock.elapsed().as_secs_f64();
        let (status, run): (String, Option<CoupledRun>) = match result {
            Ok((r, run_nested)) => {
                nested.extend(run_nested);
                ("ok".into(), Some(r))
            }
            Err(e) if !is_reference(v) => (e.to_string(), None),
            Err(e) => return Err(e),
        };
        let psd = run
            .as_ref()
            .and_then(|r| SolidPsd::from_pbm_state(&r.state, &edges, outlet));
        if is_reference(v) && psd.is_none() {
            return Err(StageError::Input {
                input: ctx.stage.to_string(),
                problem: format!("the coupled reference run `{}` has no outlet distribution", v.name),
            });
        }
        let (pbm_wall, refresh_wall) = run.as_ref().map_or((elapsed, 0.0), |r| {
            // `+ 0.0`: an empty f64 sum is −0.0, which the table would show for runs without refreshes.
            (
                r.pbm_wall_time_s,
                r.refresh_build_wall_times_s.iter().sum::<f64>() + 0.0,
            )
        });
        done.push(Done {
            status,
            table: (t_ratio, t_n),
            counts: run.as_ref().map_or((0, 0), |r| (r.refreshes, r.pbm_steps)),
            walls: [table_wall, pbm_wall, refresh_wall, table_wall + pbm_wall + refresh_wall],
            psd,
        });
    }
    let references = seed_mean_references(&all, &done);
    let mut rows = Rows::default();
    for ((v, d), r) in all.iter().zip(&done).zip(&references) {
        let (errors, ref_total) = match (r, &d.psd) {
            (Some((r, t)), Some(x)) => (r.errors_of(x), *t),
            (Some((_, t)), None) => (Errors::NAN, *t),
            _ => (Errors::NAN, f64::NAN),
        };
        rows.push_run(v, &d.status, d.table, d.counts, d.walls, ref_total / d.walls[3], errors);
    }
    if let Some(b) = ctx.inputs_of_kind("pbm_benchmarks").next() {
        let data = crate::io::read_table(&b.table_path("benchmark_errors")?, &crate::pbm::BENCHMARK_ERRORS)?;
        let rtol = b.manifest.params["rtol"].as_f64().unwrap_or(f64::NAN);
        rows.push_exact(&data, rtol);
    }
    let mut tables = vec![ctx.write(&rows.into_table())?];
    nested.sort();
    nested.dedup();
    let mut compared = Vec::new();
    if let Some(lib) = &env_library {
        compared = library_vs_dem(ctx, lib, &nested)?;
        tables.push(ctx.write(&crate::coupling::library_compare::table(&compared))?);
    }
    let summary = |source: &str| {
        let (runs, c, f, u) = crate::coupling::library_compare::summary(&compared, source);
        serde_json::json!({ "runs": runs, "coeff_ratio": c, "impact_freq_ratio": f, "speed_ratio": u })
    };
    Ok(StageOutputs {
        tables,
        files: vec![],
        stats: serde_json::json!({
            "runs": all.len(),
            "library_build_wall_s": library_wall,
            "library_coeff_exponents_d32_film_shear": env_library.as_ref().map(|l| l.coeff_exponents),
            "library_coeff_exponents_se": env_library.as_ref().map(|l| l.coeff_exponents_se),
            "library_speed_exponents_d32_film_shear": env_library.as_ref().map(|l| l.speed_exponents),
            "library_shear_exponents_fitted": env_library.as_ref().map(|l| l.shear_fitted),
            "library_vs_dem": env_library.as_ref().map(|_| serde_json::json!({
                "refresh_dem": summary("refresh_dem"), "library_loo": summary("library_loo") })),
            "library_runs": env_library.as_ref().map(|l| l.runs().iter().map(|r| {
                let (stationary, halves_z) = window_of(&r.table);
                serde_json::json!({
                "stage": r.name, "d32_m": r.env.d32_m, "film": r.env.film, "wet": r.env.wet,
                "shear_per_s": r.env.shear_per_s, "stationary": stationary, "halves_z": halves_z })
            }).collect::<Vec<_>>()),
        }),
        nested,
    })
}

/// `error_vs_runtime`: table-based PBM variants against the coupled reference, with wall times.
pub struct ErrorVsRuntimeStage;

impl crate::pipeline::stage::Stage for ErrorVsRuntimeStage {
    const KIND: &'static str = "error_vs_runtime";
    const VERSION: u32 = 1;
    const MODULE: &'static str = module_path!();
    const SUMMARY: &'static str = "table-based PBM variants against the coupled reference, with wall times -> error_vs_runtime (+ library_vs_dem with a library input)";
    type Params = ErrorVsRuntimeParams;
    fn schemas() -> Vec<&'static crate::core::schema::TableSchema> {
        vec![&ERROR_VS_RUNTIME, &crate::coupling::library_compare::LIBRARY_VS_DEM]
    }
    fn validate(p: &ErrorVsRuntimeParams) -> Result<(), Vec<ConfigIssue>> {
        p.validate()
    }
    fn check_inputs(_: &ErrorVsRuntimeParams, kinds: &[&str]) -> Result<(), String> {
        let aggregates = kinds.iter().filter(|k| **k == "aggregate").count();
        let benchmarks = kinds.iter().filter(|k| **k == "pbm_benchmarks").count();
        let libraries = kinds.iter().filter(|k| **k == "merge_tables").count();
        if aggregates != 1 || benchmarks > 1 || libraries > 1 || aggregates + benchmarks + libraries != kinds.len() {
            return Err(format!(
                "an error_vs_runtime stage reads exactly one aggregate stage (whose DEM its coupled reference \
                 re-runs), at most one pbm_benchmarks stage and at most one merge_tables library, got [{}]",
                kinds.join(", ")
            ));
        }
        Ok(())
    }
    fn run(p: &ErrorVsRuntimeParams, ctx: &StageCtx) -> Result<StageOutputs, StageError> {
        run(p, ctx)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn variant(factor: &'static str) -> Variant {
        Variant {
            name: factor.into(),
            factor,
            params: crate::coupling::CoupledParams::default(),
            table_ratio: None,
            library: LibraryUse::None,
            dem_seed: None,
            screw_speed_factor: 1.0,
        }
    }

    fn done(solid: &[f64], wall: f64) -> Done {
        Done {
            status: "ok".into(),
            table: (2.0, 4),
            counts: (0, 0),
            walls: [0.0, wall, 0.0, wall],
            psd: Some(SolidPsd {
                edges: vec![0.0, 1.0, 2.0, 4.0],
                solid: solid.to_vec(),
                mean_porosity: 0.4,
            }),
        }
    }

    /// The stationarity verdict and halves z-score are read back from the window note the aggregation writes
    /// (built here by the aggregation's own `Window::describe`, so a change of its format fails this test).
    #[test]
    fn the_window_note_gives_the_stationarity_verdict_and_the_halves_z() {
        use crate::tables::aggregate::stationary::{Cut, Window};
        let mut t = crate::tables::KernelTable::uniform(crate::coupling::library::tests::grid(), 1.0, 1.0, 0.1);
        assert_eq!(window_of(&t), (None, None));
        let cut = Cut {
            batches: 10,
            inside: false,
        };
        for stationary in [false, true] {
            let w = Window {
                t0_s: 1e-2,
                t1_s: 2e-2,
                rate_cut: cut,
                temperature_cut: Some(cut),
                stationary,
                halves: (284, 131),
            };
            t.provenance = vec![("aggregate.window".into(), w.describe(0.0))];
            let (verdict, z) = window_of(&t);
            assert_eq!(verdict, Some(stationary));
            // Written to two decimals.
            assert!((z.unwrap() - w.halves_z()).abs() < 5e-3, "{z:?} vs {}", w.halves_z());
        }
    }

    #[test]
    fn each_run_is_judged_against_the_seed_mean_of_the_reference_before_it() {
        let all = [
            variant("reference"),
            variant("reference_seed"),
            variant("variation"),
            variant("reference"),
            variant("library"),
        ];
        let done = [
            done(&[1.0, 0.0, 0.0], 10.0),
            done(&[0.0, 2.0, 0.0], 30.0),
            done(&[0.5, 0.5, 0.0], 1.0),
            done(&[0.0, 0.0, 1.0], 50.0),
            done(&[0.0, 0.0, 1.0], 1.0),
        ];
        let refs = seed_mean_references(&all, &done);
        let (first, wall) = refs[0].clone().unwrap();
        // The mean of the normalised distributions, at the primary run's scale; one run's wall time.
        assert_eq!(first.solid, vec![0.5, 0.5, 0.0]);
        assert_eq!(wall, 20.0);
        for k in 1..3 {
            assert_eq!(refs[k], refs[0], "run {k}");
        }
        // The variation at the mean has no error; both seeds are equally far from it (half their distance).
        assert_eq!(first.errors_of(done[2].psd.as_ref().unwrap()).psd_l1, 0.0);
        let l1 = |k: usize| first.l1(done[k].psd.as_ref().unwrap());
        assert!((l1(0) - 1.0).abs() < 1e-12 && (l1(1) - 1.0).abs() < 1e-12);
        // A reference without seeds is its own run, unchanged.
        let (second, wall) = refs[4].clone().unwrap();
        assert_eq!(second.solid, vec![0.0, 0.0, 1.0]);
        assert_eq!(wall, 50.0);
        assert_eq!(refs[3], refs[4]);
    }
}
