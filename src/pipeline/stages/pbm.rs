//! `pbm`: the implicit 2-D population balance model (`crate::pbm`). Reads a kernel table from an `aggregate` or
//! `import` input when its mechanisms need one (mechanistic aggregation or breakage); with analytic kernels the
//! planner leaves the DEM and aggregation stages out.
use crate::pbm::PbmConfig;
use crate::pipeline::error::StageError;
use crate::pipeline::manifest::StageOutputs;
use crate::pipeline::stage::StageCtx;
use crate::tables::KernelTable;

/// The kernel table of the first input that holds one.
pub fn input_table(ctx: &StageCtx) -> Result<Option<KernelTable>, StageError> {
    for i in ctx.inputs {
        if i.manifest.table("kernel_table").is_some() {
            return Ok(Some(crate::tables::io::read_kernel_table(&i.dir)?));
        }
    }
    Ok(None)
}

pub fn run(cfg: &PbmConfig, ctx: &StageCtx) -> Result<StageOutputs, StageError> {
    let table = if cfg.needs_kernel_table() {
        let t = input_table(ctx)?;
        if t.is_none() {
            return Err(StageError::Input {
                input: ctx.stage.to_string(),
                problem: "mechanistic kernels need a kernel table: add an aggregate or import stage to `inputs`".into(),
            });
        }
        t
    } else {
        None
    };
    (ctx.progress)(0.05);
    let out = crate::pbm::run(cfg, table.as_ref())?;
    (ctx.progress)(0.95);
    let state = ctx.write(&out.state)?;
    let summary = ctx.write(&out.summary)?;
    Ok(StageOutputs {
        tables: vec![state, summary],
        files: vec![],
        stats: serde_json::to_value(&out.stats).unwrap_or_default(),
        nested: vec![],
    })
}
