//! Normal elastic sub-models (LIGGGHTS `gran model hooke` / `gran model hertz` manual pages; S2 eq. 1).
//!
//! * Hooke: F = k_n δ with the constant k_n = 16/15 √R* Y* (15 m* V²/(16 √R* Y*))^{1/5} (V the characteristic
//!   velocity), and k_t = k_n (LIGGGHTS default, `ktToKnUser off`).
//! * Hertz: F = k_n δ with k_n = 4/3 Y* √(R* δ), i.e. F = 4/3 Y* √R* δ^{3/2}, and the Mindlin-type
//!   k_t = 8 G* √(R* δ).
use super::mixing::PairCoefficients;

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum NormalModel {
    /// Linear spring (LIGGGHTS `model hooke`).
    Hooke,
    /// Hertzian spring (LIGGGHTS `model hertz`).
    Hertz,
}

/// Elastic response of one contact at the current overlap.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NormalOutput {
    /// Elastic normal force k_n δ (N), repulsive positive.
    pub force: f64,
    /// Normal stiffness k_n as used in F = k_n δ (N/m).
    pub k_n: f64,
    /// Tangential stiffness k_t (N/m).
    pub k_t: f64,
    /// Elastic energy stored in the normal spring (J): ½ k δ² (Hooke), (8/15) Y* √R* δ^{5/2} (Hertz).
    pub energy: f64,
}

impl NormalModel {
    pub fn name(self) -> &'static str {
        match self {
            NormalModel::Hooke => "hooke",
            NormalModel::Hertz => "hertz",
        }
    }

    /// Elastic force and stiffnesses at overlap `delta > 0`.
    pub fn evaluate(self, c: &PairCoefficients, delta: f64) -> NormalOutput {
        match self {
            NormalModel::Hooke => {
                let k = c.k_linear;
                NormalOutput {
                    force: k * delta,
                    k_n: k,
                    k_t: k,
                    energy: 0.5 * k * delta * delta,
                }
            }
            NormalModel::Hertz => {
                let srd = (c.r_eff * delta).sqrt();
                let k_n = 4.0 / 3.0 * c.y_eff * srd;
                NormalOutput {
                    force: k_n * delta,
                    k_n,
                    k_t: 8.0 * c.g_eff * srd,
                    energy: 0.4 * k_n * delta * delta,
                }
            }
        }
    }

    /// Analytic duration of an elastic (e = 1) binary collision at normal approach speed `v` (s): π √(m*/k_n)
    /// for Hooke (S2 eq. 4–5 with η = 0) and 2.8682 (m*²/(R* Y*² v))^{1/5} for Hertz (Johnson 1985, §11.4).
    pub fn elastic_contact_time(self, c: &PairCoefficients, v: f64) -> f64 {
        match self {
            NormalModel::Hooke => std::f64::consts::PI * (c.m_eff / c.k_linear).sqrt(),
            NormalModel::Hertz => {
                HERTZ_TIME_CONSTANT * (c.m_eff * c.m_eff / (c.r_eff * c.y_eff * c.y_eff * v)).powf(0.2)
            }
        }
    }
}

/// t_c v^{1/5} (m*²/(R* Y*²))^{−1/5} for the Hertz law: 2 (15/16)^{2/5} ∫₀¹ (1 − x^{5/2})^{−1/2} dx = 2.8682.
pub const HERTZ_TIME_CONSTANT: f64 = 2.868_24;
