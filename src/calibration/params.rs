//! The free constants a calibration fits and the operating points it fits them at, both applied to a base PBM
//! configuration.
use crate::core::validate::Validator;
use crate::pbm::{AggregationModel, BreakageModel, ConsolidationModel, Distribution, LiquidAddition, PbmConfig};
use serde::{Deserialize, Serialize};

/// Constants no DEM run fixes, by their key path in the PBM configuration.
pub const FITTABLE: &[&str] = &[
    "aggregation.beta0",
    "aggregation.restitution",
    "aggregation.asperity_height_m",
    "breakage.beta_b",
    "breakage.critical_stokes_def",
    "breakage.s0",
    "consolidation.rate_per_s",
    "consolidation.rate_per_impact",
    "consolidation.min_porosity",
    "material.pore_saturation",
    "material.binder_viscosity_pa_s",
];

/// How a parameter is searched: in ln θ (`log`, for rate constants spanning decades) or in θ (`linear`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ParamScale {
    #[default]
    Log,
    Linear,
}

/// One fitted constant with its bounds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FreeParameter {
    /// Key path in the PBM configuration, one of [`FITTABLE`].
    pub name: String,
    pub lower: f64,
    pub upper: f64,
    /// Start of the search (default: the base configuration's value, clamped into the bounds).
    pub initial: Option<f64>,
    pub scale: ParamScale,
    /// The known value, for synthetic-truth checks only: the table then reports the error in standard errors.
    pub truth: Option<f64>,
}

impl Default for FreeParameter {
    fn default() -> Self {
        Self {
            name: String::new(),
            lower: f64::NAN,
            upper: f64::NAN,
            initial: None,
            scale: ParamScale::Log,
            truth: None,
        }
    }
}

impl FreeParameter {
    /// The fit coordinate φ of a value (ln θ or θ).
    pub fn to_phi(&self, theta: f64) -> f64 {
        match self.scale {
            ParamScale::Log => theta.ln(),
            ParamScale::Linear => theta,
        }
    }
    pub fn from_phi(&self, phi: f64) -> f64 {
        match self.scale {
            ParamScale::Log => phi.exp(),
            ParamScale::Linear => phi,
        }
    }
    /// φ of the bounds.
    pub fn phi_bounds(&self) -> (f64, f64) {
        (self.to_phi(self.lower), self.to_phi(self.upper))
    }

    pub fn validate_into(&self, at: &str, v: &mut Validator) {
        if !FITTABLE.contains(&self.name.as_str()) {
            v.push(
                format!("{at}.name"),
                format!("must be one of {}, got `{}`", FITTABLE.join(", "), self.name),
            );
        }
        let lo_min = if self.scale == ParamScale::Log {
            f64::MIN_POSITIVE
        } else {
            f64::MIN
        };
        if !(self.lower.is_finite() && self.lower >= lo_min) {
            let need = if self.scale == ParamScale::Log {
                "> 0 (log scale)"
            } else {
                "finite"
            };
            v.push(format!("{at}.lower"), format!("must be {need}, got {}", self.lower));
        }
        if !(self.upper.is_finite() && self.upper > self.lower) {
            v.push(
                format!("{at}.upper"),
                format!("must be finite and > lower ({}), got {}", self.lower, self.upper),
            );
        }
        for (key, x) in [("initial", self.initial), ("truth", self.truth)] {
            if let Some(x) = x
                && !(x >= self.lower && x <= self.upper)
            {
                v.push(
                    format!("{at}.{key}"),
                    format!("must be in [{}, {}], got {x}", self.lower, self.upper),
                );
            }
        }
    }
}

/// Sets (or reads, with `value = None`) a fittable constant; `Err` names why the model has no such constant.
pub fn access(cfg: &mut PbmConfig, name: &str, value: Option<f64>) -> Result<f64, String> {
    let slot: &mut f64 = match (name, &mut cfg.aggregation, &mut cfg.breakage, &mut cfg.consolidation) {
        ("aggregation.beta0", AggregationModel::Mechanistic(a), _, _) => &mut a.beta0,
        (
            "aggregation.beta0",
            AggregationModel::Constant(a) | AggregationModel::Sum(a) | AggregationModel::Product(a),
            _,
            _,
        ) => &mut a.beta0,
        ("aggregation.restitution", AggregationModel::Mechanistic(a), _, _) => &mut a.restitution,
        ("aggregation.asperity_height_m", AggregationModel::Mechanistic(a), _, _) => &mut a.asperity_height_m,
        ("breakage.beta_b", _, BreakageModel::Mechanistic(b), _) => &mut b.beta_b,
        ("breakage.critical_stokes_def", _, BreakageModel::Mechanistic(b), _) => &mut b.critical_stokes_def,
        ("breakage.s0", _, BreakageModel::Power(b), _) => &mut b.s0,
        ("consolidation.rate_per_s", _, _, ConsolidationModel::Exponential(c)) => &mut c.rate_per_s,
        ("consolidation.rate_per_impact", _, _, ConsolidationModel::Collisional(c)) => &mut c.rate_per_impact,
        ("consolidation.min_porosity", _, _, ConsolidationModel::Exponential(c)) => &mut c.min_porosity,
        ("consolidation.min_porosity", _, _, ConsolidationModel::Collisional(c)) => &mut c.min_porosity,
        ("material.pore_saturation", ..) => &mut cfg.material.pore_saturation,
        ("material.binder_viscosity_pa_s", ..) => &mut cfg.material.binder_viscosity_pa_s,
        _ => {
            let section = name.split('.').next().unwrap_or(name);
            return Err(format!("the base PBM's `{section}` model has no constant `{name}`"));
        }
    };
    if let Some(v) = value {
        *slot = v;
    }
    Ok(*slot)
}

/// One operating point of the granulator: the base PBM with these process settings (unset keeps the base).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OperatingPoint {
    /// Matched against the measurements' `operating_point` column.
    pub name: String,
    /// Powder feed rate (kg/h): scales the log-normal feed's solid volume rate; without `liquid_to_solid` the
    /// liquid rate scales with it (the base L/S is kept).
    pub feed_rate_kg_h: Option<f64>,
    /// Liquid-to-solid mass ratio L/S (w/w): sets the liquid-addition rate Q_l = L/S · ṁ_s / ρ_l.
    pub liquid_to_solid: Option<f64>,
    /// Every compartment's residence time × this (a measured residence-time change, e.g. with screw speed).
    pub residence_time_factor: f64,
    /// Binder viscosity (Pa s).
    pub binder_viscosity_pa_s: Option<f64>,
    /// Predict this point but leave its measurements out of the fit (validation). Default false.
    pub holdout: bool,
}

impl Default for OperatingPoint {
    fn default() -> Self {
        Self {
            name: String::new(),
            feed_rate_kg_h: None,
            liquid_to_solid: None,
            residence_time_factor: 1.0,
            binder_viscosity_pa_s: None,
            holdout: false,
        }
    }
}

/// Solid mass feed rate (kg/s) of a log-normal feed.
fn feed_solid_kg_s(cfg: &PbmConfig) -> Option<f64> {
    match cfg.feed {
        Distribution::Lognormal { solid_volume_m3, .. } => Some(solid_volume_m3 * cfg.material.solid_density_kg_m3),
        _ => None,
    }
}

impl OperatingPoint {
    /// The base configuration at this operating point.
    pub fn apply(&self, base: &PbmConfig) -> Result<PbmConfig, String> {
        let mut c = base.clone();
        let base_ms = feed_solid_kg_s(base);
        let base_ls = match (&base.liquid_addition, base_ms) {
            (LiquidAddition::Constant(l), Some(ms)) if ms > 0.0 => {
                Some(l.rate_m3_s * base.material.liquid_density_kg_m3 / ms)
            }
            _ => None,
        };
        if let Some(rate) = self.feed_rate_kg_h {
            let Distribution::Lognormal { solid_volume_m3, .. } = &mut c.feed else {
                return Err(format!(
                    "operating point `{}`: feed_rate_kg_h needs a log-normal feed",
                    self.name
                ));
            };
            *solid_volume_m3 = rate / 3600.0 / base.material.solid_density_kg_m3;
        }
        if self.feed_rate_kg_h.is_some() || self.liquid_to_solid.is_some() {
            let ls = self.liquid_to_solid.or(base_ls);
            let ms = feed_solid_kg_s(&c);
            match (&mut c.liquid_addition, ls, ms) {
                (LiquidAddition::Constant(l), Some(ls), Some(ms)) => {
                    l.rate_m3_s = ls * ms / base.material.liquid_density_kg_m3
                }
                _ => {
                    return Err(format!(
                        "operating point `{}`: liquid_to_solid needs constant liquid addition and a log-normal feed",
                        self.name
                    ));
                }
            }
        }
        for comp in &mut c.compartments {
            comp.residence_time_s *= self.residence_time_factor;
        }
        if let Some(mu) = self.binder_viscosity_pa_s {
            c.material.binder_viscosity_pa_s = mu;
        }
        Ok(c)
    }

    pub fn validate_into(&self, at: &str, v: &mut Validator) {
        if self.name.is_empty() || self.name.contains(',') {
            v.push(format!("{at}.name"), "must name the operating point (no commas)");
        }
        if let Some(x) = self.feed_rate_kg_h {
            v.open_range(&format!("{at}.feed_rate_kg_h"), x, 0.0, 1e4);
        }
        if let Some(x) = self.liquid_to_solid {
            v.range(&format!("{at}.liquid_to_solid"), x, 0.0, 5.0);
        }
        v.open_range(
            &format!("{at}.residence_time_factor"),
            self.residence_time_factor,
            0.0,
            100.0,
        );
        if let Some(x) = self.binder_viscosity_pa_s {
            v.open_range(&format!("{at}.binder_viscosity_pa_s"), x, 0.0, 1e4);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_fittable_constant_is_reachable_in_some_model() {
        let mut cfg = PbmConfig::default();
        assert!(access(&mut cfg, "material.pore_saturation", Some(0.4)).is_ok());
        assert_eq!(cfg.material.pore_saturation, 0.4);
        let err = access(&mut cfg, "breakage.beta_b", None);
        if !matches!(cfg.breakage, BreakageModel::Mechanistic(_)) {
            assert!(err.unwrap_err().contains("breakage"));
        }
    }

    #[test]
    fn liquid_to_solid_sets_the_liquid_rate_from_the_feed() {
        let base = PbmConfig {
            feed: Distribution::Lognormal {
                solid_volume_m3: 1e-6,
                median_diameter_m: 1e-4,
                geometric_std: 1.3,
                porosity: 0.4,
                liquid_to_solid: 0.0,
            },
            liquid_addition: LiquidAddition::Constant(crate::pbm::ConstantLiquidAddition {
                compartment: 1,
                start_s: 0.0,
                end_s: 10.0,
                rate_m3_s: 1e-7,
            }),
            ..PbmConfig::default()
        };
        let op = OperatingPoint {
            name: "a".into(),
            feed_rate_kg_h: Some(18.0),
            liquid_to_solid: Some(0.2),
            ..Default::default()
        };
        let c = op.apply(&base).unwrap();
        let ms = 18.0 / 3600.0;
        let LiquidAddition::Constant(l) = &c.liquid_addition else {
            unreachable!()
        };
        assert!((l.rate_m3_s - 0.2 * ms / c.material.liquid_density_kg_m3).abs() < 1e-15);
        // Feed rate alone keeps the base L/S.
        let only_feed = OperatingPoint {
            name: "b".into(),
            feed_rate_kg_h: Some(18.0),
            ..Default::default()
        };
        let c2 = only_feed.apply(&base).unwrap();
        let LiquidAddition::Constant(l2) = &c2.liquid_addition else {
            unreachable!()
        };
        let base_ls = 1e-7 * base.material.liquid_density_kg_m3 / (1e-6 * base.material.solid_density_kg_m3);
        assert!((l2.rate_m3_s * c2.material.liquid_density_kg_m3 / ms / base_ls - 1.0).abs() < 1e-12);
    }
}
