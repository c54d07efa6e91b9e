//! `sensitivities`: S1's sensitivity study on the kneading-zone coupled model (issue 9 §3). One factor at a time
//! around a base coupled run (`base`, the `coupled_pbm` parameters): screw element type (the kneading compartment
//! reads the conveying element's table instead of its own), stagger angle and screw speed (the DEM is re-run and
//! every table re-aggregated, nested and cached), liquid-to-solid ratio (liquid addition rate), binder viscosity
//! and pore saturation (PBM only). Each level is a full coupled run with its own refreshes; the outlet d10/d50/d90,
//! mean porosity and liquid at the final time go into `sensitivities`, next to the direction expected by
//! hypotheses H1–H5 of model.md §5 and an honest agree/disagree verdict.
use super::coupled::{self, CoupledParams, Source};
use crate::core::hash::{CacheKey, KeyHasher};
use crate::core::schema::{DType::*, TableSchema, col};
use crate::core::validate::{ConfigIssue, Validator};
use crate::dem::SceneConfig;
use crate::dem::geometry::ScrewElement;
use crate::io::{Column, TableData};
use crate::pbm::{CompartmentElement, LiquidAddition};
use crate::pipeline::error::StageError;
use crate::pipeline::manifest::StageOutputs;
use crate::pipeline::stage::StageCtx;
use crate::tables::KernelTable;

pub static SENSITIVITIES: TableSchema = TableSchema {
    name: "sensitivities",
    version: 1,
    description: "One-factor sensitivities of the coupled kneading-zone model at the outlet, against H1–H5.",
    columns: &[
        col(
            "factor",
            Utf8,
            "",
            "element | stagger_deg | screw_speed_rpm | liquid_to_solid | binder_viscosity | pore_saturation",
        ),
        col("hypothesis", Utf8, "", "H1…H5 of model.md §5, or none"),
        col(
            "low",
            Float64,
            "",
            "low level (element: 0 = kneading compartment reads the conveying table)",
        ),
        col("high", Float64, "", "high level (element: 1 = its own kneading table)"),
        col("d10_low_m", Float64, "m", "outlet d10 at the low level"),
        col("d10_high_m", Float64, "m", "outlet d10 at the high level"),
        col("d50_low_m", Float64, "m", "outlet d50 at the low level"),
        col("d50_base_m", Float64, "m", "outlet d50 of the base run"),
        col("d50_high_m", Float64, "m", "outlet d50 at the high level"),
        col("d90_low_m", Float64, "m", "outlet d90 at the low level"),
        col("d90_high_m", Float64, "m", "outlet d90 at the high level"),
        col("porosity_low", Float64, "1", "outlet mean porosity at the low level"),
        col("porosity_high", Float64, "1", "outlet mean porosity at the high level"),
        col(
            "liquid_low_m3",
            Float64,
            "m3",
            "outlet mean liquid per granule at the low level",
        ),
        col(
            "liquid_high_m3",
            Float64,
            "m3",
            "outlet mean liquid per granule at the high level",
        ),
        col("d50_change", Float64, "1", "(d50_high − d50_low)/d50_base"),
        col("porosity_change", Float64, "1", "porosity_high − porosity_low"),
        col("expected_d50", Utf8, "", "+, −, − or weak, none"),
        col("expected_porosity", Utf8, "", "+, −, none"),
        col(
            "verdict",
            Utf8,
            "",
            "agree | disagree | no hypothesis | failed: <error>",
        ),
        col(
            "refreshes",
            UInt32,
            "",
            "DEM refreshes of the low and high runs together",
        ),
        col(
            "wall_s",
            Float64,
            "s",
            "wall time of the low and high runs (DEM included)",
        ),
    ],
};

/// Parameters: the base coupled run and the two levels of each factor (an empty list leaves the factor out).
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SensitivityParams {
    pub base: CoupledParams,
    /// Kneading vs conveying (H1): the kneading compartments read the conveying table at the low level.
    pub element: bool,
    pub stagger_deg: Vec<f64>,
    pub screw_speed_rpm: Vec<f64>,
    /// Multipliers of the liquid addition rate (H2).
    pub liquid_to_solid_scale: Vec<f64>,
    pub binder_viscosity_pa_s: Vec<f64>,
    pub pore_saturation: Vec<f64>,
}

impl SensitivityParams {
    pub fn validate(&self) -> Result<(), Vec<ConfigIssue>> {
        let mut issues = crate::core::validate::prefixed("base.", self.base.validate());
        let mut v = Validator::new();
        let two = |v: &mut Validator, name: &str, xs: &[f64], lo: f64, hi: f64| {
            if !(xs.is_empty() || xs.len() == 2) {
                v.push(name, "give two levels [low, high] or none");
            }
            for (k, x) in xs.iter().enumerate() {
                v.range(&format!("{name}[{k}]"), *x, lo, hi);
            }
            if xs.len() == 2 && xs[0] >= xs[1] {
                v.push(name, "low must be below high");
            }
        };
        two(&mut v, "stagger_deg", &self.stagger_deg, 1.0, 179.0);
        two(&mut v, "screw_speed_rpm", &self.screw_speed_rpm, 1.0, 2000.0);
        two(&mut v, "liquid_to_solid_scale", &self.liquid_to_solid_scale, 0.0, 10.0);
        two(
            &mut v,
            "binder_viscosity_pa_s",
            &self.binder_viscosity_pa_s,
            1e-5,
            100.0,
        );
        two(&mut v, "pore_saturation", &self.pore_saturation, 0.0, 1.0);
        if let Err(e) = v.finish() {
            issues.extend(e);
        }
        if issues.is_empty() { Ok(()) } else { Err(issues) }
    }
}

impl CacheKey for SensitivityParams {
    fn hash_into(&self, h: &mut KeyHasher) {
        let Self {
            base,
            element,
            stagger_deg,
            screw_speed_rpm,
            liquid_to_solid_scale,
            binder_viscosity_pa_s,
            pore_saturation,
        } = self;
        base.hash_into(h);
        h.field("element", element)
            .field("stagger_deg", stagger_deg)
            .field("screw_speed_rpm", screw_speed_rpm)
            .field("liquid_to_solid_scale", liquid_to_solid_scale)
            .field("binder_viscosity_pa_s", binder_viscosity_pa_s)
            .field("pore_saturation", pore_saturation);
    }
}

/// A change of one level: to the PBM parameters, to the DEM, or to which table the kneading compartments read.
#[derive(Debug, Clone, Copy)]
enum Change {
    Element(bool),
    Stagger(f64),
    Speed(f64),
    LiquidScale(f64),
    Viscosity(f64),
    Saturation(f64),
}

/// Outlet results of one run.
#[derive(Debug, Clone, Copy)]
struct Outlet {
    d: [f64; 3],
    porosity: f64,
    liquid: f64,
    refreshes: u32,
    wall: f64,
}

fn outlet(r: &coupled::CoupledRun, n_comp: u32, wall: f64) -> Outlet {
    let s = &r.summary;
    let f = |name: &str| s.col(name).and_then(Column::as_f64).unwrap_or(&[]);
    let comp: &[u32] = match s.col("compartment") {
        Some(Column::U32(c)) => c,
        _ => &[],
    };
    let last = comp.iter().rposition(|c| *c == n_comp);
    let at = |name: &str| last.and_then(|i| f(name).get(i).copied()).unwrap_or(f64::NAN);
    Outlet {
        d: [at("d10_m"), at("d50_m"), at("d90_m")],
        porosity: at("mean_porosity"),
        liquid: at("mean_liquid_m3"),
        refreshes: r.refreshes,
        wall,
    }
}

/// One coupled run at `change` (None: the base run).
fn run_level(
    p: &SensitivityParams,
    ctx: &StageCtx,
    base: &(Vec<KernelTable>, Vec<Option<String>>, Source),
    change: Option<Change>,
    nested: &mut Vec<String>,
) -> Result<Outlet, StageError> {
    let clock = std::time::Instant::now();
    let mut params = p.base.clone();
    let (mut tables, elements, mut src) = base.clone();
    let edges = crate::pbm::size_edges(&params.pbm);
    let mut dem = None;
    match change {
        None => {}
        Some(Change::Element(true)) => {}
        Some(Change::Element(false)) => {
            for c in &mut params.pbm.compartments {
                if c.element == CompartmentElement::Kneading {
                    c.element = CompartmentElement::Conveying;
                }
            }
        }
        Some(Change::Stagger(deg)) => {
            let mut d = src.dem.clone();
            if let SceneConfig::KneadingZone(k) = &mut d.scene {
                for e in &mut k.elements {
                    if let ScrewElement::Kneading { stagger_deg, .. } = e {
                        *stagger_deg = deg;
                    }
                }
            }
            dem = Some(d);
        }
        Some(Change::Speed(rpm)) => {
            let mut d = src.dem.clone();
            if let SceneConfig::KneadingZone(k) = &mut d.scene {
                k.screw_speed_rpm = rpm;
            }
            dem = Some(d);
        }
        Some(Change::LiquidScale(x)) => {
            if let LiquidAddition::Constant(l) = &mut params.pbm.liquid_addition {
                l.rate_m3_s *= x;
            }
        }
        Some(Change::Viscosity(mu)) => params.pbm.material.binder_viscosity_pa_s = mu,
        Some(Change::Saturation(sg)) => params.pbm.material.pore_saturation = sg,
    }
    if let Some(d) = dem {
        src.dem = d.clone();
        let rebuilt = coupled::rebuild_tables(ctx, &src.aggregates, d, &edges, nested)?;
        tables = rebuilt.tables;
        src.state = rebuilt.state;
    }
    let (r, run_nested) = coupled::simulate(&params, ctx, tables, &elements, src)?;
    nested.extend(run_nested);
    let n_comp = params.pbm.compartments.len() as u32;
    Ok(outlet(&r, n_comp, clock.elapsed().as_secs_f64()))
}

/// Observed direction of a change, with a dead band of 1 % (relative d50) or 0.002 (porosity).
fn sign(x: f64, band: f64) -> &'static str {
    if !x.is_finite() {
        "?"
    } else if x > band {
        "+"
    } else if x < -band {
        "−"
    } else {
        "0"
    }
}

/// Whether an observed direction agrees with an expected one ("− or weak" accepts − and 0).
fn agrees(expected: &str, observed: &str) -> Option<bool> {
    match expected {
        "none" => None,
        "− or weak" => Some(observed == "−" || observed == "0"),
        e => Some(e == observed),
    }
}

pub fn run(p: &SensitivityParams, ctx: &StageCtx) -> Result<StageOutputs, StageError> {
    let edges = crate::pbm::size_edges(&p.base.pbm);
    let base = coupled::source_of(ctx, &edges)?;
    let mut nested = Vec::new();
    let two = |xs: &[f64]| (xs.len() == 2).then(|| (xs[0], xs[1]));
    // (factor, hypothesis, expected d50, expected porosity, low, high, change constructor)
    type Factor = (
        &'static str,
        &'static str,
        &'static str,
        &'static str,
        f64,
        f64,
        fn(f64) -> Change,
    );
    let mut factors: Vec<Factor> = Vec::new();
    if p.element {
        factors.push(("element", "H1", "+", "−", 0.0, 1.0, |x| Change::Element(x > 0.5)));
    }
    if let Some((a, b)) = two(&p.stagger_deg) {
        factors.push(("stagger_deg", "none", "none", "none", a, b, Change::Stagger));
    }
    if let Some((a, b)) = two(&p.screw_speed_rpm) {
        factors.push(("screw_speed_rpm", "H5", "− or weak", "−", a, b, Change::Speed));
    }
    if let Some((a, b)) = two(&p.liquid_to_solid_scale) {
        factors.push(("liquid_to_solid", "H2", "+", "none", a, b, Change::LiquidScale));
    }
    if let Some((a, b)) = two(&p.binder_viscosity_pa_s) {
        factors.push(("binder_viscosity", "H3", "+", "none", a, b, Change::Viscosity));
    }
    if let Some((a, b)) = two(&p.pore_saturation) {
        factors.push(("pore_saturation", "H4", "−", "none", a, b, Change::Saturation));
    }
    let total = (2 * factors.len() + 1) as f64;
    let base_out = run_level(p, ctx, &base, None, &mut nested)?;
    (ctx.progress)(1.0 / total);
    let mut cols: Vec<Vec<f64>> = vec![Vec::new(); 15];
    let (mut names, mut hyp, mut exp_d, mut exp_p, mut verdicts) = (vec![], vec![], vec![], vec![], vec![]);
    let (mut refreshes, mut walls) = (vec![], vec![]);
    for (k, (name, h, ed, ep, lo, hi, make)) in factors.iter().enumerate() {
        let low = run_level(p, ctx, &base, Some(make(*lo)), &mut nested);
        (ctx.progress)((2 * k + 2) as f64 / total);
        let high = run_level(p, ctx, &base, Some(make(*hi)), &mut nested);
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
        let (l, u) = (low.unwrap_or(nan), high.unwrap_or(nan));
        let d50_change = (u.d[1] - l.d[1]) / base_out.d[1];
        let por_change = u.porosity - l.porosity;
        let (sd, sp) = (sign(d50_change, 0.01), sign(por_change, 0.002));
        let verdict = failed.unwrap_or_else(|| {
            match (agrees(ed, sd), agrees(ep, sp)) {
                (None, None) => "no hypothesis",
                (Some(false), _) | (_, Some(false)) => "disagree",
                _ => "agree",
            }
            .to_string()
        });
        for (c, v) in cols.iter_mut().zip([
            *lo,
            *hi,
            l.d[0],
            u.d[0],
            l.d[1],
            base_out.d[1],
            u.d[1],
            l.d[2],
            u.d[2],
            l.porosity,
            u.porosity,
            l.liquid,
            u.liquid,
            d50_change,
            por_change,
        ]) {
            c.push(v);
        }
        names.push(name.to_string());
        hyp.push(h.to_string());
        exp_d.push(ed.to_string());
        exp_p.push(ep.to_string());
        verdicts.push(verdict);
        refreshes.push(l.refreshes + u.refreshes);
        walls.push(l.wall + u.wall);
    }
    let mut columns = vec![Column::Str(names), Column::Str(hyp)];
    columns.extend(cols.into_iter().map(Column::F64));
    columns.extend([
        Column::Str(exp_d),
        Column::Str(exp_p),
        Column::Str(verdicts),
        Column::U32(refreshes),
        Column::F64(walls),
    ]);
    let table = TableData::new(&SENSITIVITIES, columns);
    table.validate()?;
    Ok(StageOutputs {
        tables: vec![ctx.write(&table)?],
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn directions_and_verdicts() {
        assert_eq!(sign(0.05, 0.01), "+");
        assert_eq!(sign(-0.05, 0.01), "−");
        assert_eq!(sign(0.005, 0.01), "0");
        assert_eq!(agrees("+", "+"), Some(true));
        assert_eq!(agrees("−", "+"), Some(false));
        assert_eq!(agrees("− or weak", "0"), Some(true));
        assert_eq!(agrees("− or weak", "+"), Some(false));
        assert_eq!(agrees("none", "+"), None);
    }

    #[test]
    fn levels_are_validated() {
        let p = SensitivityParams {
            screw_speed_rpm: vec![300.0, 100.0],
            pore_saturation: vec![0.2, 1.5],
            stagger_deg: vec![30.0],
            ..Default::default()
        };
        let issues = p.validate().unwrap_err();
        let paths: Vec<&str> = issues.iter().map(|i| i.path.as_str()).collect();
        assert!(paths.contains(&"screw_speed_rpm"), "{paths:?}");
        assert!(paths.contains(&"pore_saturation[1]"), "{paths:?}");
        assert!(paths.contains(&"stagger_deg"), "{paths:?}");
    }
}
