//! Normal and tangential dashpots parametrised by the coefficient of restitution e (S2 eq. 1–2, 6).
//!
//! * `LinearRestitution` — constant η from the inverse of S2 eq. 6 (model.md §6.1):
//!   η_n = −2 ln e √(m* k_n) / √(π² + ln² e), exact for the linear spring; η_t = η_n (LIGGGHTS `model hooke`,
//!   γ_t = γ_n). Requires the Hooke normal model.
//! * `HertzRestitution` — the LIGGGHTS `model hertz` form γ_n = −2 √(5/6) β √(S_n m*), γ_t = −2 √(5/6) β
//!   √(S_t m*) with β = ln e / √(ln² e + π²), S_n = 2 Y* √(R* δ), S_t = 8 G* √(R* δ) (Tsuji-type, giving an
//!   approximately velocity-independent restitution). Requires the Hertz normal model.
//! * `None` — no dissipation (e = 1).
use super::mixing::PairCoefficients;
use super::normal::NormalOutput;

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum DampingModel {
    None,
    LinearRestitution,
    HertzRestitution,
}

/// Dashpot coefficients at the current overlap (N·s/m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DampingOutput {
    pub eta_n: f64,
    pub eta_t: f64,
}

/// β = ln e / √(ln² e + π²) (−1 for e = 0, 0 for e = 1).
pub fn beta(e: f64) -> f64 {
    if e <= 0.0 {
        return -1.0;
    }
    let l = e.ln();
    l / (l * l + std::f64::consts::PI * std::f64::consts::PI).sqrt()
}

impl DampingModel {
    pub fn name(self) -> &'static str {
        match self {
            DampingModel::None => "none",
            DampingModel::LinearRestitution => "linear_restitution",
            DampingModel::HertzRestitution => "hertz_restitution",
        }
    }

    pub fn evaluate(self, c: &PairCoefficients, normal: &NormalOutput, delta: f64) -> DampingOutput {
        match self {
            DampingModel::None => DampingOutput { eta_n: 0.0, eta_t: 0.0 },
            DampingModel::LinearRestitution => {
                // −2 ln e √(m k)/√(π² + ln² e) = −2 β √(m k).
                let eta = -2.0 * beta(c.restitution) * (c.m_eff * normal.k_n).sqrt();
                DampingOutput { eta_n: eta, eta_t: eta }
            }
            DampingModel::HertzRestitution => {
                let srd = (c.r_eff * delta.max(0.0)).sqrt();
                let b = -2.0 * (5.0f64 / 6.0).sqrt() * beta(c.restitution);
                let s_n = 2.0 * c.y_eff * srd;
                let s_t = 8.0 * c.g_eff * srd;
                DampingOutput {
                    eta_n: b * (s_n * c.m_eff).sqrt(),
                    eta_t: b * (s_t * c.m_eff).sqrt(),
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn linear_damping_inverts_s2_eq6() {
        // e from eq. 6 with the η of the inverse must return the set e.
        let (m, k): (f64, f64) = (4.03e-7, 6.6e4);
        for &e in &[0.1, 0.5, 0.9, 0.99] {
            let eta = -2.0 * beta(e) * (m * k).sqrt();
            let e_back = (-std::f64::consts::PI * eta / (m * (4.0 * k / m - eta * eta / (m * m)).sqrt())).exp();
            assert!((e_back - e).abs() < 1e-12, "e = {e}, back {e_back}");
        }
        assert_eq!(beta(1.0), 0.0);
        assert_eq!(beta(0.0), -1.0);
    }
}
