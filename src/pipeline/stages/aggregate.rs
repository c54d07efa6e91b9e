//! `aggregate`: collision events of one DEM run → kernel tables (`kernel_table`, `kernel_classes`) on the PBM's
//! class grid (`crate::tables::aggregate`). The DEM volume, duration and particle population come from the DEM
//! stage's manifest statistics.
use crate::pipeline::error::StageError;
use crate::pipeline::manifest::{OutputTable, StageOutputs};
use crate::pipeline::stage::{InputArtifact, StageCtx};
use crate::tables::aggregate::{AggregateInput, ElementRegion, ParticlePopulation};
use crate::tables::config::AggregateConfig;
use std::path::Path;

/// The aggregation input of a DEM store entry (events file plus what its manifest says about the run).
pub fn input_of_dem(dem: &InputArtifact) -> Result<AggregateInput, StageError> {
    dem_entry_input(&dem.stage, &dem.dir, &dem.manifest)
}

/// Same as [`input_of_dem`] for any DEM store entry (also the nested DEM refreshes of a coupled PBM).
pub fn dem_entry_input(
    label: &str,
    dir: &Path,
    manifest: &crate::pipeline::manifest::Manifest,
) -> Result<AggregateInput, StageError> {
    let bad = |what: &str| StageError::Input {
        input: label.to_string(),
        problem: format!("manifest lacks {what}"),
    };
    let run = super::dem::DemRunSummary::of(label, &manifest.outputs)?;
    let elements = run
        .element_exposure
        .iter()
        .map(|e| ElementRegion {
            kind: e.kind,
            volume_m3: e.free_volume_m3,
            radii_m: run.classes.iter().map(|c| 0.5 * c.diameter_m).collect(),
            porosities: run.classes.iter().map(|c| c.porosity).collect(),
            counts: e.particles_per_class.clone(),
        })
        .collect();
    let (volume, duration, counts, classes) = (
        run.domain_volume_m3,
        run.duration_s,
        run.particles_per_class,
        run.classes,
    );
    let (mut radii, mut porosities) = (Vec::new(), Vec::new());
    for (c, n) in classes.iter().zip(&counts) {
        let n = n.round().max(0.0) as usize;
        radii.extend(std::iter::repeat_n(0.5 * c.diameter_m, n));
        porosities.extend(std::iter::repeat_n(c.porosity, n));
    }
    let events = manifest
        .table(crate::events::COLLISION_EVENTS.name)
        .map(|t| dir.join(&t.file))
        .ok_or_else(|| bad("a collision_events table"))?;
    Ok(AggregateInput {
        events: vec![events],
        dem_volume_m3: volume,
        window: (0.0, duration),
        particles: ParticlePopulation::Particles {
            radii_m: radii,
            porosities,
        },
        elements,
        provenance: vec![
            ("dem_key".into(), manifest.key.clone()),
            ("dem_stage".into(), label.to_string()),
        ],
    })
}

/// Aggregates `input` into `dir`, returning the output table descriptions and statistics.
pub fn aggregate_into(
    cfg: &AggregateConfig,
    input: &AggregateInput,
    dir: &Path,
) -> Result<(Vec<OutputTable>, serde_json::Value), StageError> {
    let (table, report) = crate::tables::aggregate::aggregate(cfg, input)?;
    let covered = table.pairs.iter().filter(|p| p.covered).count();
    let tables = write_table_outputs(dir, &table)?;
    let stats = serde_json::json!({
        "binning": report,
        "pairs": table.pairs.len(),
        "pairs_covered": covered,
        "dem_volume_m3": input.dem_volume_m3,
        "window_s": [input.window.0, input.window.1],
    });
    Ok((tables, stats))
}

/// Writes `table` into `dir` (`kernel_table`, `kernel_classes`) and describes the written outputs.
pub fn write_table_outputs(dir: &Path, table: &crate::tables::KernelTable) -> Result<Vec<OutputTable>, StageError> {
    let written = crate::tables::io::write_kernel_table(dir, table)?;
    Ok(written
        .into_iter()
        .map(|(name, path, rows)| {
            let schema = crate::tables::schema::ALL_SCHEMAS
                .iter()
                .copied()
                .find(|s| s.name == name);
            OutputTable {
                name: name.clone(),
                file: path
                    .file_name()
                    .map(|f| f.to_string_lossy().into_owned())
                    .unwrap_or(name),
                rows,
                schema_version: schema.map_or(1, |s| s.version),
            }
        })
        .collect())
}

pub fn run(cfg: &AggregateConfig, ctx: &StageCtx) -> Result<StageOutputs, StageError> {
    let dems: Vec<&InputArtifact> = ctx.inputs_of_kind("dem").collect();
    let [dem] = dems.as_slice() else {
        return Err(StageError::Input {
            input: ctx.stage.to_string(),
            problem: format!("an aggregate stage reads exactly one dem stage, got {}", dems.len()),
        });
    };
    let input = input_of_dem(dem)?;
    (ctx.progress)(0.1);
    let (tables, stats) = aggregate_into(cfg, &input, ctx.out_dir)?;
    (ctx.progress)(1.0);
    Ok(StageOutputs {
        tables,
        files: vec![],
        stats,
        nested: vec![],
    })
}

/// Aggregation of `input` (the events of DEM entry `dem_key`) with `cfg` as a nested, cached store entry of `ctx`,
/// keyed as a planned aggregate stage on that DEM entry would be. Returns the entry key and the entry.
pub fn nested_aggregate(
    ctx: &crate::pipeline::stage::StageCtx,
    label: &str,
    dem_key: &str,
    input: &AggregateInput,
    cfg: &AggregateConfig,
) -> Result<(String, crate::pipeline::stage::Nested), StageError> {
    let params = crate::pipeline::stage::StageWork::<AggregateStage>::new(cfg);
    let entry = ctx.nested(label, &params, &[dem_key], |dir, _key| {
        let (tables, stats) = aggregate_into(cfg, input, dir)?;
        Ok(StageOutputs {
            tables,
            files: vec![],
            stats,
            nested: vec![],
        })
    })?;
    Ok((entry.key.clone(), entry))
}

/// `aggregate`: collision events -> kernel tables.
pub struct AggregateStage;

impl crate::pipeline::stage::Stage for AggregateStage {
    const KIND: &'static str = "aggregate";
    const VERSION: u32 = 1;
    const MODULE: &'static str = module_path!();
    const SUMMARY: &'static str =
        "collision events -> kernel tables over size x porosity (kernel_table, kernel_classes)";
    type Params = AggregateConfig;
    fn schemas() -> Vec<&'static crate::core::schema::TableSchema> {
        crate::tables::schema::ALL_SCHEMAS.to_vec()
    }
    fn validate(p: &AggregateConfig) -> Result<(), Vec<crate::core::validate::ConfigIssue>> {
        p.validate()
    }
    fn check_inputs(_: &AggregateConfig, kinds: &[&str]) -> Result<(), String> {
        if kinds == ["dem"] {
            Ok(())
        } else {
            Err(format!(
                "an aggregate stage reads exactly one dem stage, got [{}]",
                kinds.join(", ")
            ))
        }
    }
    fn run(p: &AggregateConfig, ctx: &StageCtx) -> Result<StageOutputs, StageError> {
        run(p, ctx)
    }
}
