//! Configuration of the PBM stage, written for a pharmaceutical engineer: SI units throughout, every default
//! documented, validation naming the key path (relative to `[stages.pbm.params]`) and the allowed range.
//!
//! The default is a ConsiGma-25-like twin-screw granulator: six compartments in series (feed conveying, liquid
//! addition, kneading, conveying, kneading, discharge; 2 s each), a 15 kg/h lactose-like feed, liquid added in
//! compartment 2 at L/S = 0.1, analytic kernels (so it runs without a DEM kernel table), 40 size × 12 porosity bins.
use crate::core::hash::{CacheKey, KeyHasher};
use serde::{Deserialize, Serialize};

/// Top-level PBM parameters (`[stages.pbm.params]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PbmConfig {
    /// Size × porosity grid.
    pub grid: GridConfig,
    /// Compartments along the screw, feed end first.
    pub compartments: Vec<CompartmentConfig>,
    /// `"series"`: first-order transport F_c/τ_c between consecutive compartments, feed into the first;
    /// `"closed"`: batch compartments (no feed, no outflow).
    pub transport: Transport,
    /// Feed into compartment 1 (amounts are per second). Ignored when `transport = "closed"`.
    pub feed: Distribution,
    /// Initial content of every compartment (amounts per compartment).
    pub initial: Distribution,
    /// Material properties.
    pub material: MaterialConfig,
    pub aggregation: AggregationModel,
    pub breakage: BreakageModel,
    pub consolidation: ConsolidationModel,
    pub liquid_addition: LiquidAddition,
    /// Discretisation of aggregation and breakage births (model.md §7.4).
    pub scheme: Scheme,
    pub solver: SolverConfig,
    /// Output times in s (strictly increasing, > 0); the initial state (t = 0) is always written too.
    pub output_times_s: Vec<f64>,
}

/// Geometric grid in granule solid volume × bins in porosity.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GridConfig {
    /// Upper edge of the first size cell [0, v_min] in m³ (default 1e-14 m³, a 27 µm sphere).
    pub min_volume_m3: f64,
    /// Ratio of consecutive cell edges r > 1 (default √2).
    pub ratio: f64,
    /// Number of size cells (default 40; edges 0, v_min, v_min·r, …, v_min·r^(n−2)).
    pub n_size: usize,
    /// Porosity bin edges, strictly increasing in (0, 1) (default 13 edges 0.15, 0.20, …, 0.75).
    pub porosity_edges: Vec<f64>,
}

/// One well-mixed compartment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CompartmentConfig {
    /// Label used in reports (e.g. "kneading 1").
    pub name: String,
    /// Mean residence time τ_c in s (outflow rate F_c/τ_c, model.md §2.2).
    pub residence_time_s: f64,
    /// Granular hold-up volume V_c in m³; mechanistic aggregation uses β = β0·C_ab·Ψ_ab / V_c (§3.1).
    pub holdup_volume_m3: f64,
    /// Multipliers of the aggregation, breakage and consolidation rates in this compartment (≥ 0; 0 switches the
    /// mechanism off here), e.g. kneading zones aggregate and break more than conveying zones.
    pub aggregation_scale: f64,
    pub breakage_scale: f64,
    pub consolidation_scale: f64,
    /// Screw element type whose kernel table drives this compartment (S1: per-element DEM data; default `any`:
    /// the single table). With tables per element (`aggregate` stages selecting `element = "kneading"` /
    /// `"conveying"`), each compartment reads the table of its element type.
    pub element: CompartmentElement,
    /// Axial length of the compartment in m (0 = not given). With `residence = { model = "dem" }` in a coupled
    /// run the residence time becomes length / mean axial velocity of the DEM's elements of this type.
    pub length_m: f64,
}

/// Screw element type of a compartment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CompartmentElement {
    #[default]
    Any,
    Kneading,
    Conveying,
}

impl CompartmentElement {
    /// The screw element this compartment stands for (`None`: any), as tagged on events and DEM elements.
    pub fn kind(self) -> Option<crate::events::ElementKind> {
        match self {
            CompartmentElement::Any => None,
            CompartmentElement::Kneading => Some(crate::events::ElementKind::Kneading),
            CompartmentElement::Conveying => Some(crate::events::ElementKind::Conveying),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Transport {
    Closed,
    Series,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Scheme {
    /// Cell average technique (Kumar et al. 2006), 2-D: size lever on the cell's newborn average.
    CellAverage,
    /// Fixed pivot technique (Kumar & Ramkrishna 1996): size lever per newborn pair.
    FixedPivot,
}

/// A granule population (initial content or feed).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum Distribution {
    None,
    /// n(v) = (N/v̄) e^{−v/v̄} (model.md §7 benchmarks), lumped with the lever rule so M0 and M1 are exact.
    Exponential {
        number: f64,
        mean_volume_m3: f64,
        porosity: f64,
        liquid_to_solid: f64,
    },
    /// All granules at one solid volume (lever rule between the two neighbouring pivots).
    Monodisperse {
        number: f64,
        volume_m3: f64,
        porosity: f64,
        liquid_to_solid: f64,
    },
    /// Log-normal in solid-equivalent diameter by number, given by its total solid volume.
    Lognormal {
        solid_volume_m3: f64,
        median_diameter_m: f64,
        geometric_std: f64,
        porosity: f64,
        liquid_to_solid: f64,
    },
    /// A measured sieve table: mass (= solid volume) fractions between solid-equivalent diameter edges, the mass
    /// taken uniform in ln d within each class (so the lumping is exact, no quadrature), given by its total solid
    /// volume. Fractions need not sum to 1 (they are normalised); mass beyond the grid is put back on the grid in
    /// proportion, as for the log-normal.
    Table {
        solid_volume_m3: f64,
        /// Class edges d_0 < d_1 < … < d_n in m (n + 1 values, > 0).
        diameter_edges_m: Vec<f64>,
        /// Mass fraction of each class [d_k, d_k+1] (n values, ≥ 0, sum > 0).
        mass_fractions: Vec<f64>,
        porosity: f64,
        liquid_to_solid: f64,
    },
    /// Bivariate exponential in solid volume x and pore gas volume y (model.md §7.1, Gelbard–Seinfeld form):
    /// n(x, y) = N/(x̄ȳ) e^{−x/x̄ − y/ȳ}, no liquid. The gas distribution of each size cell is lumped into the
    /// porosity bins (gas y ↔ porosity y/(x+y)).
    BivariateExponential {
        number: f64,
        mean_volume_m3: f64,
        mean_gas_m3: f64,
    },
}

/// Material properties (SI). `liquid_to_solid` in the distributions is a mass ratio converted with these.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MaterialConfig {
    /// True solid density (default 1500 kg/m³, lactose/MCC-like).
    pub solid_density_kg_m3: f64,
    /// Binder liquid density (default 1000 kg/m³).
    pub liquid_density_kg_m3: f64,
    /// Binder viscosity μ (default 0.05 Pa s, a dilute HPMC/PVP solution; R1/R2).
    pub binder_viscosity_pa_s: f64,
    /// Pore-saturation factor S_g: pore liquid l_int = min(S_g·g, l), rest surface liquid (§2.1; default 0.5, R2).
    pub pore_saturation: f64,
}

/// Analytic aggregation kernel constants: β = beta0 · f(u/v_ref, v/v_ref) in 1/s per granule pair.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AnalyticAggregation {
    /// β0 in 1/s (aggregation events per second per pair of granules).
    pub beta0: f64,
    /// Reference volume v_ref in m³ for the sum (u+v)/v_ref and product uv/v_ref² kernels.
    pub reference_volume_m3: f64,
}

/// Mechanistic aggregation β_ab = β0·C_ab·Ψ_ab/V_c (model.md §3.1): C_ab from the kernel table, Ψ_ab = P(u < u_crit)
/// from the table's impact-speed distribution with the viscous Stokes criterion.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MechanisticAggregation {
    /// Dimensionless calibration constant β0 (default 1).
    pub beta0: f64,
    /// Coefficient of restitution e in St* = (1 + 1/e) ln(h/h_a) (default 0.2, R2).
    pub restitution: f64,
    /// Asperity height h_a in m (default 5e-6 m, R2).
    pub asperity_height_m: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum AggregationModel {
    None,
    Constant(AnalyticAggregation),
    Sum(AnalyticAggregation),
    Product(AnalyticAggregation),
    Mechanistic(MechanisticAggregation),
}

/// Selection S = s0·(v/v_ref)^k with uniform binary daughters b(v|v′) = 2/v′ (Ziff & McGrady 1985, §7.2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PowerBreakage {
    /// s0 in 1/s.
    pub s0: f64,
    /// Exponent k (0…3).
    pub exponent: f64,
    /// v_ref in m³.
    pub reference_volume_m3: f64,
}

/// Mechanistic breakage S_a = β_b·f_imp,a·P(U > U_break) (§3.2) with
/// U_break = (2 St_def*/ρ_g)(9/8)((1−ε)²/ε²)(9π/16)(μ/d_p); uniform binary daughters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MechanisticBreakage {
    /// Calibration constant β_b (dimensionless, default 1).
    pub beta_b: f64,
    /// Critical Stokes deformation number St_def* (default 0.2, R1).
    pub critical_stokes_def: f64,
    /// Primary particle diameter d_p in m (default 12.4e-6 m).
    pub primary_particle_diameter_m: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum BreakageModel {
    None,
    Power(PowerBreakage),
    Mechanistic(MechanisticBreakage),
}

/// dε/dt = −c(ε − ε_min) (Verkoeijen et al. 2002, §3.3) at fixed solid and liquid: pore gas decreases.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ExponentialConsolidation {
    /// c in 1/s.
    pub rate_per_s: f64,
    /// ε_min in (0, 1).
    pub min_porosity: f64,
}

/// Consolidation driven by the DEM's impacts (S1 §1.2 "evaluates consolidation using DEM data"; exact form not
/// in S1's first pages [I]): dε/dt = −k_imp · f̄_imp,c · (ε − ε_min), with f̄_imp,c the particle-weighted mean
/// impact frequency per granule (particle and wall impacts) of compartment c's kernel table — kneading zones,
/// where granules are hit more often, consolidate faster, and a refreshed table changes the rate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CollisionalConsolidation {
    /// k_imp: porosity relaxation per impact (dimensionless, ≥ 0).
    pub rate_per_impact: f64,
    /// ε_min in (0, 1).
    pub min_porosity: f64,
}

impl Default for CollisionalConsolidation {
    fn default() -> Self {
        Self {
            rate_per_impact: 1e-3,
            min_porosity: 0.2,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum ConsolidationModel {
    None,
    Exponential(ExponentialConsolidation),
    Collisional(CollisionalConsolidation),
}

/// Liquid sprayed into one compartment during a window, distributed in proportion to solid volume (§3.4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ConstantLiquidAddition {
    /// 1-based compartment index.
    pub compartment: usize,
    pub start_s: f64,
    pub end_s: f64,
    /// Q_l in m³/s (= L/S · ṁ_s / ρ_l).
    pub rate_m3_s: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum LiquidAddition {
    None,
    Constant(ConstantLiquidAddition),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Variable-order (1–5), variable-step BDF (Shampine–Reichelt backward differences) with simplified Newton on
    /// the analytic Jacobian, reused across steps as in CVODE (block-triangular dense/sparse faer LU).
    Bdf,
    /// Adaptive explicit Bogacki–Shampine RK2(3), for contrast on stiff problems.
    ExplicitRk23,
}

/// Error control of the compartment moments (number, solid, liquid and gas held in each compartment), on top of
/// the per-unknown error test. The two norms are combined by their maximum, as CVODES combines the state and
/// quadrature norms (Hindmarsh et al. 2005, ACM TOMS 31:363, `errconQ`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MomentControl {
    /// The weighted RMS norm over the unknowns only.
    Off,
    /// Each moment's local error ≤ rtol per step. The global error then sums over the steps: the
    /// constant-kernel M0 error at rtol 1e-8 is 5.5e-8 after 169 steps.
    Local,
    /// Error per unit step (Shampine 1994, Numerical Solution of Ordinary Differential Equations): each moment's local error ≤
    /// rtol · h / T over the span T, so the local errors sum to about rtol; the tightening T/h is bounded at
    /// 30×. Unbounded, it drives h to zero where the local error is only O(h), at the liquid front of the stiff
    /// twin-screw case. Constant-kernel M0 error at rtol 1e-8: 5.6e-9 in 234 steps (local: 5.5e-8 in 169). The
    /// default: the twin-screw solver benchmark (40×12 cells, release) takes 213 steps and 9.1 s against 185
    /// and 8.2 s under `local`, its stiff variant 27.4 s against 25.6 s.
    PerUnitStep,
}

/// Time integration settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SolverConfig {
    pub method: Method,
    /// Relative tolerance of the local error test, in (0, 0.1] (default 1e-6).
    pub rtol: f64,
    /// Absolute tolerance relative to each quantity's total content scale (number, liquid, gas), in (0, 1]
    /// (default 1e-10).
    pub atol: f64,
    /// Step limit; reaching it is an error, never a hang (default 200 000).
    pub max_steps: u64,
    /// Largest step in s; 0 = unlimited (default 0).
    pub max_step_s: f64,
    /// Newton iterations per step before the step is rejected (default 4).
    pub max_newton_iterations: u32,
    /// Highest BDF order, 1–5 (default 5). The twin-screw solver benchmark (20×6 cells, 60 s, rtol 1e-6) takes
    /// 180 steps at order ≤ 5 against 502 at order ≤ 2. Conservation balances stay ≤ 1e-12 except on the
    /// S = v² Ziff–McGrady breakage cases (solid 2.0e-11 at order 5, ≤ 1e-12 at order 2).
    pub max_order: u32,
    /// Error control of the compartment moments: `off`, `local` or `per_unit_step` (default).
    pub moment_control: MomentControl,
}

impl Default for PbmConfig {
    fn default() -> Self {
        let names = [
            "feed conveying",
            "liquid addition",
            "kneading 1",
            "conveying",
            "kneading 2",
            "discharge",
        ];
        let knead = [0.1, 0.3, 1.0, 0.1, 1.0, 0.1];
        let compartments = names
            .iter()
            .zip(knead)
            .map(|(n, k)| CompartmentConfig {
                name: (*n).to_string(),
                aggregation_scale: k,
                breakage_scale: k,
                consolidation_scale: k,
                ..CompartmentConfig::default()
            })
            .collect();
        Self {
            grid: GridConfig::default(),
            compartments,
            transport: Transport::Series,
            // 15 kg/h of 1500 kg/m³ powder: 2.78e-6 m³/s of solid, primary particles ~60 µm.
            feed: Distribution::Lognormal {
                solid_volume_m3: 15.0 / 3600.0 / 1500.0,
                median_diameter_m: 60e-6,
                geometric_std: 1.5,
                porosity: 0.6,
                liquid_to_solid: 0.0,
            },
            initial: Distribution::None,
            material: MaterialConfig::default(),
            aggregation: AggregationModel::Constant(AnalyticAggregation {
                beta0: 2e-8,
                reference_volume_m3: 1e-12,
            }),
            breakage: BreakageModel::Power(PowerBreakage {
                s0: 0.5,
                exponent: 1.0,
                reference_volume_m3: 1e-9,
            }),
            consolidation: ConsolidationModel::Exponential(ExponentialConsolidation::default()),
            // L/S = 0.1 (mass) of the 15 kg/h feed: 0.1 · 4.17e-3 kg/s / 1000 kg/m³.
            liquid_addition: LiquidAddition::Constant(ConstantLiquidAddition {
                compartment: 2,
                start_s: 0.0,
                end_s: 60.0,
                rate_m3_s: 0.1 * 15.0 / 3600.0 / 1000.0,
            }),
            scheme: Scheme::CellAverage,
            solver: SolverConfig::default(),
            output_times_s: (1..=12).map(|k| 5.0 * k as f64).collect(),
        }
    }
}

impl Default for GridConfig {
    fn default() -> Self {
        Self {
            min_volume_m3: 1e-14,
            ratio: std::f64::consts::SQRT_2,
            n_size: 40,
            porosity_edges: (0..13).map(|k| 0.15 + 0.05 * k as f64).collect(),
        }
    }
}

impl Default for CompartmentConfig {
    fn default() -> Self {
        Self {
            name: "compartment".into(),
            residence_time_s: 2.0,
            holdup_volume_m3: 2e-5,
            aggregation_scale: 1.0,
            breakage_scale: 1.0,
            consolidation_scale: 1.0,
            element: CompartmentElement::Any,
            length_m: 0.0,
        }
    }
}

impl Default for MaterialConfig {
    fn default() -> Self {
        Self {
            solid_density_kg_m3: 1500.0,
            liquid_density_kg_m3: 1000.0,
            binder_viscosity_pa_s: 0.05,
            pore_saturation: 0.5,
        }
    }
}

impl Default for AnalyticAggregation {
    fn default() -> Self {
        Self {
            beta0: 1e-3,
            reference_volume_m3: 1e-12,
        }
    }
}

impl Default for MechanisticAggregation {
    fn default() -> Self {
        Self {
            beta0: 1.0,
            restitution: 0.2,
            asperity_height_m: 5e-6,
        }
    }
}

impl Default for PowerBreakage {
    fn default() -> Self {
        Self {
            s0: 1.0,
            exponent: 1.0,
            reference_volume_m3: 1e-9,
        }
    }
}

impl Default for MechanisticBreakage {
    fn default() -> Self {
        Self {
            beta_b: 1.0,
            critical_stokes_def: 0.2,
            primary_particle_diameter_m: 12.4e-6,
        }
    }
}

impl Default for ExponentialConsolidation {
    fn default() -> Self {
        Self {
            rate_per_s: 0.1,
            min_porosity: 0.2,
        }
    }
}

impl Default for ConstantLiquidAddition {
    fn default() -> Self {
        Self {
            compartment: 1,
            start_s: 0.0,
            end_s: 60.0,
            rate_m3_s: 0.0,
        }
    }
}

impl Default for SolverConfig {
    fn default() -> Self {
        Self {
            method: Method::Bdf,
            rtol: 1e-6,
            atol: 1e-10,
            max_steps: 200_000,
            max_step_s: 0.0,
            max_newton_iterations: 4,
            max_order: 5,
            moment_control: MomentControl::PerUnitStep,
        }
    }
}

impl CacheKey for PbmConfig {
    fn hash_into(&self, h: &mut KeyHasher) {
        let Self {
            grid,
            compartments,
            transport,
            feed,
            initial,
            material,
            aggregation,
            breakage,
            consolidation,
            liquid_addition,
            scheme,
            solver,
            output_times_s,
        } = self;
        h.field("grid", grid)
            .field("compartments", compartments)
            .field("transport", transport)
            .field("feed", feed)
            .field("initial", initial)
            .field("material", material)
            .field("aggregation", aggregation)
            .field("breakage", breakage)
            .field("consolidation", consolidation)
            .field("liquid_addition", liquid_addition)
            .field("scheme", scheme)
            .field("solver", solver)
            .field("output_times_s", output_times_s);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_valid_and_toml_round_trips() {
        let c = PbmConfig::default();
        assert_eq!(c.validate(), Ok(()));
        let s = toml::to_string(&c).expect("serialises");
        let back: PbmConfig = toml::from_str(&s).expect("parses");
        assert_eq!(back, c);
    }

    #[test]
    fn pipeline_style_toml_parses() {
        let src = r#"
            grid.ratio = 1.5
            aggregation.model = "constant"
            aggregation.beta0 = 1e-3
            breakage = { model = "none" }
            transport = "closed"
            scheme = "fixed_pivot"
            output_times_s = [1.0, 2.0]
            [[compartments]]
            residence_time_s = 3.0
        "#;
        let c: PbmConfig = toml::from_str(src).expect("parses");
        assert_eq!(c.grid.ratio, 1.5);
        assert_eq!(
            c.aggregation,
            AggregationModel::Constant(AnalyticAggregation {
                beta0: 1e-3,
                ..Default::default()
            })
        );
        assert_eq!(c.compartments.len(), 1);
        assert!(
            toml::from_str::<PbmConfig>("grid.rato = 2.0").is_err(),
            "unknown keys are refused"
        );
    }

    #[test]
    fn validation_names_paths_and_ranges() {
        let mut c = PbmConfig::default();
        c.grid.ratio = 1.0;
        c.grid.porosity_edges = vec![0.3, 0.2, 1.2];
        c.solver.rtol = 0.5;
        let issues = c.validate().expect_err("invalid");
        let paths: Vec<&str> = issues.iter().map(|i| i.path.as_str()).collect();
        assert!(paths.contains(&"grid.ratio"));
        assert!(paths.contains(&"grid.porosity_edges[2]"));
        assert!(paths.contains(&"grid.porosity_edges"));
        assert!(paths.contains(&"solver.rtol"));
        assert!(issues.iter().any(|i| i.message.contains("(0, 0.1]")));
    }

    #[test]
    fn cache_key_changes_with_a_parameter() {
        let a = PbmConfig::default();
        let mut b = a.clone();
        b.material.pore_saturation = 0.6;
        let ka = {
            let mut h = KeyHasher::new();
            a.hash_into(&mut h);
            h.finish()
        };
        let kb = {
            let mut h = KeyHasher::new();
            b.hash_into(&mut h);
            h.finish()
        };
        assert_ne!(ka, kb);
    }
}
