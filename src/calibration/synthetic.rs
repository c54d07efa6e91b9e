//! Synthetic-truth measurements: the PBM run at known constants, observed through a sieve stack and a
//! porosimeter, with stated Gaussian noise. A calibration on these must recover the constants within its own
//! standard errors — the check that the fit and its uncertainty are honest before real data are used.
use super::error::CalibrationError;
use super::fit::Model;
use super::measurements::{Measurement, Quantity};
use crate::dem::rng::Rng;
use serde::{Deserialize, Serialize};

/// Noise and instruments of the synthetic data.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SyntheticSettings {
    /// Sieve apertures in µm, increasing; the stack adds a pan below the first and a top class up to 4× the
    /// last (default: a √2 series 125 … 2000 µm).
    pub sieves_um: Vec<f64>,
    /// Standard deviation of the additive noise on each sieve mass fraction before clamping at 0 and
    /// renormalising the stack to 1 (default 0.005).
    pub mass_fraction_noise: f64,
    /// Standard deviation of the additive noise on the mean porosity (default 0.005).
    pub porosity_noise: f64,
    /// Seed of the noise.
    pub seed: u64,
}

impl Default for SyntheticSettings {
    fn default() -> Self {
        Self {
            sieves_um: vec![125.0, 180.0, 250.0, 355.0, 500.0, 710.0, 1000.0, 1400.0, 2000.0],
            mass_fraction_noise: 0.005,
            porosity_noise: 0.005,
            seed: 1,
        }
    }
}

/// Sieve fractions and porosity at every operating point's outlet for parameters `truth`, with noise.
pub fn generate(model: &Model, truth: &[f64], s: &SyntheticSettings) -> Result<Vec<Measurement>, CalibrationError> {
    let outlet = model.base.compartments.len();
    let mut rng = Rng::seed(s.seed);
    let mut edges = vec![0.0];
    edges.extend(s.sieves_um.iter().map(|x| x * 1e-6));
    edges.push(4.0 * s.sieves_um.last().copied().unwrap_or(1000.0) * 1e-6);
    let mut out = Vec::new();
    for (k, op) in model.ops.iter().enumerate() {
        let run = model.run(k, truth, None);
        let obs = match run.as_ref() {
            Ok(v) => v[outlet - 1].clone(),
            Err(e) => return Err(CalibrationError::Pbm(op.name.clone(), e.clone())),
        };
        let Some(obs) = obs else {
            return Err(CalibrationError::Data(format!(
                "operating point `{}`: the outlet is empty",
                op.name
            )));
        };
        let mut row = |quantity, lower_m, upper_m, value| {
            out.push(Measurement {
                operating_point: op.name.clone(),
                position: "outlet".into(),
                quantity,
                lower_m,
                upper_m,
                value,
                std_error: f64::NAN,
                source: "synthetic".into(),
                line: 0,
            })
        };
        // Noisy fractions clamped at 0 and renormalised to sum 1, as a lab reports the recovered mass.
        let noisy: Vec<f64> = edges
            .windows(2)
            .map(|w| (obs.mass_fraction(w[0], w[1]) + s.mass_fraction_noise * rng.normal()).max(0.0))
            .collect();
        let total: f64 = noisy.iter().sum();
        for (w, f) in edges.windows(2).zip(&noisy) {
            row(Quantity::MassFraction, w[0], w[1], f / total);
        }
        let eps = obs.mean_porosity + s.porosity_noise * rng.normal();
        row(Quantity::Porosity, f64::NAN, f64::NAN, eps.clamp(1e-3, 0.999));
    }
    Ok(out)
}
