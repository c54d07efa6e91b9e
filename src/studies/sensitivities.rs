//! One-factor sensitivities of the coupled kneading-zone model against the hypotheses H1–H5 of model.md §5: the
//! factors and their expected directions, the changes a level makes to the coupled run, the observed direction
//! with a dead band, the verdict, and the `sensitivities` table built from typed rows. The `sensitivities` stage
//! runs the coupled model at each level.
use crate::core::hash::{CacheKey, KeyHasher};
use crate::core::schema::{DType::*, TableSchema, col};
use crate::core::validate::{ConfigIssue, Validator};
use crate::coupling::{CoupledParams, CoupledRun};
use crate::dem::geometry::ScrewElement;
use crate::dem::{DemConfig, SceneConfig};
use crate::io::{Column, TableData};
use crate::pbm::{CompartmentElement, LiquidAddition};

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
        col(
            "d50_low_m",
            Float64,
            "m",
            "outlet envelope d50 (pbm_summary d50_envelope_m) at the low level",
        ),
        col("d50_base_m", Float64, "m", "outlet envelope d50 of the base run"),
        col("d50_high_m", Float64, "m", "outlet envelope d50 at the high level"),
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
pub enum Change {
    Element(bool),
    Stagger(f64),
    Speed(f64),
    LiquidScale(f64),
    Viscosity(f64),
    Saturation(f64),
}

/// Outlet results of one run.
#[derive(Debug, Clone, Copy)]
pub struct Outlet {
    /// Outlet d10, d50, d90 in m.
    pub d: [f64; 3],
    pub porosity: f64,
    /// Mean liquid per granule in m³.
    pub liquid: f64,
    pub refreshes: u32,
    pub wall: f64,
}

/// Outlet results of a coupled run with `n_comp` compartments (the last compartment's last output).
pub fn outlet(r: &CoupledRun, n_comp: u32, wall: f64) -> Outlet {
    let s = &r.summary;
    let f = |name: &str| s.col(name).and_then(Column::as_f64).unwrap_or(&[]);
    let comp: &[u32] = match s.col("compartment") {
        Some(Column::U32(c)) => c,
        _ => &[],
    };
    let last = comp.iter().rposition(|c| *c == n_comp);
    let at = |name: &str| last.and_then(|i| f(name).get(i).copied()).unwrap_or(f64::NAN);
    Outlet {
        d: [at("d10_envelope_m"), at("d50_envelope_m"), at("d90_envelope_m")],
        porosity: at("mean_porosity"),
        liquid: at("mean_liquid_m3"),
        refreshes: r.refreshes,
        wall,
    }
}

/// One factor: its name, hypothesis, expected directions of d50 and porosity, and its two levels.
#[derive(Debug, Clone, Copy)]
pub struct Factor {
    pub name: &'static str,
    pub hypothesis: &'static str,
    pub expected_d50: &'static str,
    pub expected_porosity: &'static str,
    pub low: f64,
    pub high: f64,
    pub change: fn(f64) -> Change,
}

/// The factors `p` asks for (H1 element, stagger, H5 screw speed, H2 L/S, H3 viscosity, H4 pore saturation).
pub fn factors(p: &SensitivityParams) -> Vec<Factor> {
    let two = |xs: &[f64]| (xs.len() == 2).then(|| (xs[0], xs[1]));
    let f = |name, hypothesis, expected_d50, expected_porosity, (low, high): (f64, f64), change| Factor {
        name,
        hypothesis,
        expected_d50,
        expected_porosity,
        low,
        high,
        change,
    };
    let mut out = Vec::new();
    if p.element {
        out.push(f("element", "H1", "+", "−", (0.0, 1.0), |x| Change::Element(x > 0.5)));
    }
    if let Some(l) = two(&p.stagger_deg) {
        out.push(f("stagger_deg", "none", "none", "none", l, Change::Stagger));
    }
    if let Some(l) = two(&p.screw_speed_rpm) {
        out.push(f("screw_speed_rpm", "H5", "− or weak", "−", l, Change::Speed));
    }
    if let Some(l) = two(&p.liquid_to_solid_scale) {
        out.push(f("liquid_to_solid", "H2", "+", "none", l, Change::LiquidScale));
    }
    if let Some(l) = two(&p.binder_viscosity_pa_s) {
        out.push(f("binder_viscosity", "H3", "+", "none", l, Change::Viscosity));
    }
    if let Some(l) = two(&p.pore_saturation) {
        out.push(f("pore_saturation", "H4", "−", "none", l, Change::Saturation));
    }
    out
}

/// Applies `change` to the coupled parameters; returns the DEM configuration to re-run when the change is one of
/// the DEM (stagger, screw speed), `None` when the tables stay.
pub fn apply(change: Change, params: &mut CoupledParams, dem: &DemConfig) -> Option<DemConfig> {
    match change {
        Change::Element(true) => None,
        Change::Element(false) => {
            for c in &mut params.pbm.compartments {
                if c.element == CompartmentElement::Kneading {
                    c.element = CompartmentElement::Conveying;
                }
            }
            None
        }
        Change::Stagger(deg) => {
            let mut d = dem.clone();
            if let SceneConfig::KneadingZone(k) = &mut d.scene {
                for e in &mut k.elements {
                    if let ScrewElement::Kneading { stagger_deg, .. } = e {
                        *stagger_deg = deg;
                    }
                }
            }
            Some(d)
        }
        Change::Speed(rpm) => {
            let mut d = dem.clone();
            if let SceneConfig::KneadingZone(k) = &mut d.scene {
                k.screw_speed_rpm = rpm;
            }
            Some(d)
        }
        Change::LiquidScale(x) => {
            if let LiquidAddition::Constant(l) = &mut params.pbm.liquid_addition {
                l.rate_m3_s *= x;
            }
            None
        }
        Change::Viscosity(mu) => {
            params.pbm.material.binder_viscosity_pa_s = mu;
            None
        }
        Change::Saturation(sg) => {
            params.pbm.material.pore_saturation = sg;
            None
        }
    }
}

/// Observed direction of a change, with a dead band of 1 % (relative d50) or 0.002 (porosity).
pub fn sign(x: f64, band: f64) -> &'static str {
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
pub fn agrees(expected: &str, observed: &str) -> Option<bool> {
    match expected {
        "none" => None,
        "− or weak" => Some(observed == "−" || observed == "0"),
        e => Some(e == observed),
    }
}

/// One row of `sensitivities`: a factor's two runs judged against its hypothesis.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    pub factor: Factor,
    pub low: Outlet,
    pub high: Outlet,
    pub base_d50_m: f64,
    pub d50_change: f64,
    pub porosity_change: f64,
    pub verdict: String,
}

impl PartialEq for Factor {
    fn eq(&self, o: &Self) -> bool {
        (self.name, self.low.to_bits(), self.high.to_bits()) == (o.name, o.low.to_bits(), o.high.to_bits())
    }
}

impl PartialEq for Outlet {
    fn eq(&self, o: &Self) -> bool {
        let bits = |x: &Outlet| {
            (
                x.d.map(f64::to_bits),
                x.porosity.to_bits(),
                x.liquid.to_bits(),
                x.refreshes,
            )
        };
        bits(self) == bits(o)
    }
}

impl Row {
    /// Judges the low and high runs of `factor` (`failed`: the error of a run that did not finish) against the
    /// base d50: d50 change relative to the base, porosity change absolute, directions with dead bands of 1 % and
    /// 0.002, "− or weak" accepting no change.
    pub fn judge(factor: Factor, low: Outlet, high: Outlet, base_d50_m: f64, failed: Option<String>) -> Self {
        let d50_change = (high.d[1] - low.d[1]) / base_d50_m;
        let porosity_change = high.porosity - low.porosity;
        let (sd, sp) = (sign(d50_change, 0.01), sign(porosity_change, 0.002));
        let verdict = failed.unwrap_or_else(|| {
            match (agrees(factor.expected_d50, sd), agrees(factor.expected_porosity, sp)) {
                (None, None) => "no hypothesis",
                (Some(false), _) | (_, Some(false)) => "disagree",
                _ => "agree",
            }
            .to_string()
        });
        Row {
            factor,
            low,
            high,
            base_d50_m,
            d50_change,
            porosity_change,
            verdict,
        }
    }
}

/// The `sensitivities` table.
pub fn table(rows: &[Row]) -> TableData {
    let f = |g: &dyn Fn(&Row) -> f64| Column::F64(rows.iter().map(g).collect());
    let s = |g: &dyn Fn(&Row) -> String| Column::Str(rows.iter().map(g).collect());
    TableData::named(
        &SENSITIVITIES,
        vec![
            ("factor", s(&|r| r.factor.name.to_string())),
            ("hypothesis", s(&|r| r.factor.hypothesis.to_string())),
            ("low", f(&|r| r.factor.low)),
            ("high", f(&|r| r.factor.high)),
            ("d10_low_m", f(&|r| r.low.d[0])),
            ("d10_high_m", f(&|r| r.high.d[0])),
            ("d50_low_m", f(&|r| r.low.d[1])),
            ("d50_base_m", f(&|r| r.base_d50_m)),
            ("d50_high_m", f(&|r| r.high.d[1])),
            ("d90_low_m", f(&|r| r.low.d[2])),
            ("d90_high_m", f(&|r| r.high.d[2])),
            ("porosity_low", f(&|r| r.low.porosity)),
            ("porosity_high", f(&|r| r.high.porosity)),
            ("liquid_low_m3", f(&|r| r.low.liquid)),
            ("liquid_high_m3", f(&|r| r.high.liquid)),
            ("d50_change", f(&|r| r.d50_change)),
            ("porosity_change", f(&|r| r.porosity_change)),
            ("expected_d50", s(&|r| r.factor.expected_d50.to_string())),
            ("expected_porosity", s(&|r| r.factor.expected_porosity.to_string())),
            ("verdict", s(&|r| r.verdict.clone())),
            (
                "refreshes",
                Column::U32(rows.iter().map(|r| r.low.refreshes + r.high.refreshes).collect()),
            ),
            ("wall_s", f(&|r| r.low.wall + r.high.wall)),
        ],
    )
    .expect("the sensitivities columns match the schema")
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
