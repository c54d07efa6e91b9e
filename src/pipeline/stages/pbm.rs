//! `pbm`: the implicit 2-D population balance model (`crate::pbm`). Reads a kernel table from an `aggregate` or
//! `import` input when its mechanisms need one (mechanistic aggregation or breakage); with analytic kernels the
//! planner leaves the DEM and aggregation stages out. Several aggregate inputs, each selecting one screw element
//! type (`element = "kneading"` / `"conveying"`), give per-compartment tables: every compartment reads the table
//! of its `element` (S1: DEM data per screw element).
use crate::events::ElementKind;
use crate::pbm::PbmConfig;
use crate::pipeline::error::StageError;
use crate::pipeline::manifest::StageOutputs;
use crate::pipeline::stage::StageCtx;
use crate::tables::KernelTable;

/// The screw element an input's table was aggregated for (`None`: all events, or an imported table).
fn input_element(i: &crate::pipeline::stage::InputArtifact) -> Option<ElementKind> {
    if i.kind != "aggregate" {
        return None;
    }
    let cfg: crate::tables::config::AggregateConfig = serde_json::from_value(i.manifest.params.clone()).ok()?;
    cfg.element.screw_element()
}

/// Kernel tables of the inputs that hold one, each with the screw element it was aggregated for.
pub fn input_tables(ctx: &StageCtx) -> Result<Vec<(Option<ElementKind>, KernelTable)>, StageError> {
    let mut out = Vec::new();
    for i in ctx.inputs {
        if i.manifest.table("kernel_table").is_some() {
            out.push((input_element(i), crate::tables::io::read_kernel_table(&i.dir)?));
        }
    }
    Ok(out)
}

pub fn run(cfg: &PbmConfig, ctx: &StageCtx) -> Result<StageOutputs, StageError> {
    let bad = |problem: String| StageError::Input {
        input: ctx.stage.to_string(),
        problem,
    };
    let (tables, of_comp) = if cfg.needs_kernel_table() {
        let found = input_tables(ctx)?;
        if found.is_empty() {
            return Err(bad(
                "mechanistic kernels need a kernel table: add an aggregate or import stage to `inputs`".into(),
            ));
        }
        let elements: Vec<Option<ElementKind>> = found.iter().map(|(e, _)| *e).collect();
        let of_comp = crate::pbm::compartment_tables(cfg, &elements)?;
        (found.into_iter().map(|(_, t)| t).collect::<Vec<_>>(), of_comp)
    } else {
        (Vec::new(), Vec::new())
    };
    (ctx.progress)(0.05);
    let out = crate::pbm::run(cfg, &crate::pbm::table_refs(&tables, &of_comp))?;
    (ctx.progress)(0.95);
    let state = ctx.write(&out.state)?;
    let summary = ctx.write(&out.summary)?;
    let mut tables = vec![state, summary];
    if let Some(psd) = crate::pbm::psd_table(&out.state) {
        tables.push(ctx.write(&psd)?);
    }
    Ok(StageOutputs {
        tables,
        files: vec![],
        stats: serde_json::to_value(&out.stats).unwrap_or_default(),
        nested: vec![],
    })
}

/// `pbm`: the table-driven (or analytic-kernel) 2-D PBM.
pub struct PbmStage;

impl crate::pipeline::stage::Stage for PbmStage {
    const KIND: &'static str = "pbm";
    const VERSION: u32 = 1;
    const MODULE: &'static str = module_path!();
    const SUMMARY: &'static str = "implicit 2-D size x porosity PBM along the screw -> pbm_state, pbm_summary, pbm_psd";
    type Params = PbmConfig;
    fn schemas() -> Vec<&'static crate::core::schema::TableSchema> {
        vec![&crate::pbm::PBM_STATE, &crate::pbm::PBM_SUMMARY, &crate::pbm::PBM_PSD]
    }
    fn validate(p: &PbmConfig) -> Result<(), Vec<crate::core::validate::ConfigIssue>> {
        p.validate()
    }
    fn check_inputs(_: &PbmConfig, kinds: &[&str]) -> Result<(), String> {
        match kinds.iter().find(|k| !matches!(**k, "aggregate" | "import")) {
            Some(k) => Err(format!(
                "a pbm stage reads kernel tables from aggregate or import stages, not `{k}`"
            )),
            None => Ok(()),
        }
    }
    fn needs_input(p: &PbmConfig, _: &str, _: &crate::pipeline::scene::SceneSpec) -> Result<(), String> {
        if p.needs_kernel_table() {
            Ok(())
        } else {
            Err("its aggregation and breakage kernels are analytic, so it reads no kernel table".into())
        }
    }
    fn run(p: &PbmConfig, ctx: &StageCtx) -> Result<StageOutputs, StageError> {
        run(p, ctx)
    }
}

#[cfg(test)]
mod tests {
    use crate::events::ElementKind;
    use crate::pbm::{CompartmentConfig, CompartmentElement, PbmConfig, compartment_tables};

    fn cfg(elements: &[CompartmentElement]) -> PbmConfig {
        PbmConfig {
            compartments: elements
                .iter()
                .map(|e| CompartmentConfig {
                    element: *e,
                    ..CompartmentConfig::default()
                })
                .collect(),
            ..PbmConfig::default()
        }
    }

    #[test]
    fn compartments_read_the_table_of_their_element() {
        use CompartmentElement::*;
        let per_element = [Some(ElementKind::Conveying), Some(ElementKind::Kneading)];
        let c = cfg(&[Conveying, Kneading, Conveying]);
        assert_eq!(compartment_tables(&c, &per_element).unwrap(), vec![0, 1, 0]);
        // An `any` compartment needs a table over all events (or a single table).
        let err = compartment_tables(&cfg(&[Any, Kneading]), &per_element)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("compartments[0]") && err.contains("conveying, kneading"),
            "{err}"
        );
        let with_all = [Some(ElementKind::Kneading), None];
        assert_eq!(
            compartment_tables(&cfg(&[Any, Kneading, Conveying]), &with_all).unwrap(),
            vec![1, 0, 1]
        );
        assert_eq!(compartment_tables(&cfg(&[Kneading, Any]), &[None]).unwrap(), vec![0, 0]);
    }
}
