//! `sensitivities`: S1's sensitivity study on the kneading-zone coupled model (issue 9 §3). One factor at a time
//! around a base coupled run (`base`, the `coupled_pbm` parameters): screw element type (the kneading compartment
//! reads the conveying element's table instead of its own), stagger angle and screw speed (the DEM is re-run and
//! every table re-aggregated, nested and cached), liquid-to-solid ratio (liquid addition rate), binder viscosity
//! and pore saturation (PBM only). Each level is a full coupled run with its own refreshes; the outlet d10/d50/d90,
//! mean porosity and liquid at the final time go into `sensitivities`, next to the direction expected by
//! hypotheses H1–H5 of model.md §5 and an honest agree/disagree verdict.
use super::coupled::{self, Source};
use crate::events::ElementKind;
use crate::pipeline::error::StageError;
use crate::pipeline::manifest::StageOutputs;
use crate::pipeline::stage::StageCtx;
use crate::studies::sensitivities::{Change, Outlet, Row, apply, factors, outlet, table};
pub use crate::studies::sensitivities::{SENSITIVITIES, SensitivityParams};
use crate::tables::KernelTable;

/// One coupled run at `change` (None: the base run).
fn run_level(
    p: &SensitivityParams,
    ctx: &StageCtx,
    base: &(Vec<KernelTable>, Vec<Option<ElementKind>>, Source),
    change: Option<Change>,
    nested: &mut Vec<String>,
) -> Result<Outlet, StageError> {
    let clock = std::time::Instant::now();
    let mut params = p.base.clone();
    let (mut tables, elements, mut src) = base.clone();
    let edges = crate::pbm::size_edges(&params.pbm);
    if let Some(d) = change.and_then(|c| apply(c, &mut params, &src.dem)) {
        src.dem = d.clone();
        let rebuilt = coupled::rebuild_tables(ctx, &src.aggregates, d, &edges, nested)?;
        tables = rebuilt.tables;
        src.state = rebuilt.state;
    }
    let (r, run_nested) = coupled::simulate(&params, ctx, tables, &elements, src, None)?;
    nested.extend(run_nested);
    let n_comp = params.pbm.compartments.len() as u32;
    Ok(outlet(&r, n_comp, clock.elapsed().as_secs_f64()))
}

pub fn run(p: &SensitivityParams, ctx: &StageCtx) -> Result<StageOutputs, StageError> {
    let edges = crate::pbm::size_edges(&p.base.pbm);
    let base = coupled::source_of(ctx, &edges)?;
    let mut nested = Vec::new();
    let factors = factors(p);
    let total = (2 * factors.len() + 1) as f64;
    let base_out = run_level(p, ctx, &base, None, &mut nested)?;
    (ctx.progress)(1.0 / total);
    let mut rows = Vec::with_capacity(factors.len());
    for (k, f) in factors.into_iter().enumerate() {
        let low = run_level(p, ctx, &base, Some((f.change)(f.low)), &mut nested);
        (ctx.progress)((2 * k + 2) as f64 / total);
        let high = run_level(p, ctx, &base, Some((f.change)(f.high)), &mut nested);
        (ctx.progress)((2 * k + 3) as f64 / total);
        let nan = Outlet {
            d: [f64::NAN; 3],
            porosity: f64::NAN,
            liquid: f64::NAN,
            refreshes: 0,
            wall: 0.0,
        };
        let failed = low
            .as_ref()
            .err()
            .or(high.as_ref().err())
            .map(|e| format!("failed: {e}"));
        rows.push(Row::judge(
            f,
            low.unwrap_or(nan),
            high.unwrap_or(nan),
            base_out.d[1],
            failed,
        ));
    }
    Ok(StageOutputs {
        tables: vec![ctx.write(&table(&rows))?],
        files: vec![],
        stats: serde_json::json!({ "base_d50_m": base_out.d[1], "base_wall_s": base_out.wall }),
        nested,
    })
}

/// `sensitivities`: one-factor sensitivities of the coupled model against H1-H5.
pub struct SensitivitiesStage;

impl crate::pipeline::stage::Stage for SensitivitiesStage {
    const KIND: &'static str = "sensitivities";
    const VERSION: u32 = 1;
    const MODULE: &'static str = module_path!();
    const SUMMARY: &'static str = "one-factor sensitivities of the coupled model against H1-H5 -> sensitivities";
    type Params = SensitivityParams;
    fn schemas() -> Vec<&'static crate::core::schema::TableSchema> {
        vec![&SENSITIVITIES]
    }
    fn validate(p: &SensitivityParams) -> Result<(), Vec<crate::core::validate::ConfigIssue>> {
        p.validate()
    }
    fn check_inputs(_: &SensitivityParams, kinds: &[&str]) -> Result<(), String> {
        coupled::check_coupled_inputs(kinds)
    }
    fn run(p: &SensitivityParams, ctx: &StageCtx) -> Result<StageOutputs, StageError> {
        run(p, ctx)
    }
}
