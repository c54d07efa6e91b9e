//! Rate kernels: analytic aggregation kernels (§7.1), the viscous Stokes coalescence criterion (§3.1), the
//! Stokes-deformation breakage threshold (§3.2) and the selection functions.
use super::config::{AggregationModel, MechanisticAggregation, MechanisticBreakage, PowerBreakage};
use std::f64::consts::PI;

/// Analytic aggregation kernel β(u, v) in 1/s for pivot solid volumes `u`, `v` (model.md §7.1): constant β0,
/// sum β0 (u+v)/v_ref, product β0 u v / v_ref². `None` for the mechanistic and none models.
pub fn analytic_beta(model: &AggregationModel, u: f64, v: f64) -> Option<f64> {
    match model {
        AggregationModel::Constant(a) => Some(a.beta0),
        AggregationModel::Sum(a) => Some(a.beta0 * (u + v) / a.reference_volume_m3),
        AggregationModel::Product(a) => Some(a.beta0 * u * v / (a.reference_volume_m3 * a.reference_volume_m3)),
        AggregationModel::None | AggregationModel::Mechanistic(_) => None,
    }
}

/// Critical approach speed of the viscous Stokes criterion (Ennis et al. 1991; model.md §3.1):
/// St_v = 8 m̃ u0/(3π μ d̃²) < St* = (1 + 1/e) ln(h/h_a), m̃ = 2 m_a m_b/(m_a+m_b), d̃ = 2 d_a d_b/(d_a+d_b), so
/// u_crit = St*·3π μ d̃²/(8 m̃). Zero when the liquid layer h does not exceed the asperities (no coalescence).
pub fn critical_speed(p: &MechanisticAggregation, mu: f64, d: (f64, f64), m: (f64, f64), h: f64) -> f64 {
    if !(h > p.asperity_height_m) || d.0 <= 0.0 || d.1 <= 0.0 || m.0 <= 0.0 || m.1 <= 0.0 {
        return 0.0;
    }
    let st_star = (1.0 + 1.0 / p.restitution) * (h / p.asperity_height_m).ln();
    let mt = 2.0 * m.0 * m.1 / (m.0 + m.1);
    let dt = 2.0 * d.0 * d.1 / (d.0 + d.1);
    st_star * 3.0 * PI * mu * dt * dt / (8.0 * mt)
}

/// Breakage threshold speed (model.md §3.2): St_def = ρ_g U²/(2 Y_d) with the viscous dynamic yield strength
/// Y_d = (9/8)((1−ε)²/ε²)(9π/16) μ U/d_p, so U_break = (2 St_def*/ρ_g)(9/8)((1−ε)²/ε²)(9π/16)(μ/d_p).
pub fn breakage_speed(p: &MechanisticBreakage, rho_g: f64, eps: f64, mu: f64) -> f64 {
    let e = eps.clamp(1e-6, 1.0 - 1e-9);
    2.0 * p.critical_stokes_def / rho_g * 9.0 / 8.0 * (1.0 - e).powi(2) / (e * e) * 9.0 * PI / 16.0 * mu
        / p.primary_particle_diameter_m
}

/// Power-law selection S = s0 (v/v_ref)^k in 1/s (Ziff & McGrady 1985 cases use s0 = 1, v_ref = 1).
pub fn power_selection(p: &PowerBreakage, v: f64) -> f64 {
    p.s0 * (v / p.reference_volume_m3).powf(p.exponent)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stokes_criterion_sanity_number() {
        // model.md §3.1 [D]: e = 0.2, h_a = 5 µm, μ = 0.05 Pa s, ρ = 476 kg/m³, d = 1 mm, h = 10 µm → St* = 6 ln 2,
        // u_crit ≈ 0.98 m/s.
        let p = MechanisticAggregation {
            beta0: 1.0,
            restitution: 0.2,
            asperity_height_m: 5e-6,
        };
        let d = 1e-3;
        let m = 476.0 * PI / 6.0 * d * d * d;
        let u = critical_speed(&p, 0.05, (d, d), (m, m), 10e-6);
        // Equal spheres: u_crit = St* · 9 μ /(4 ρ d).
        let expect = 6.0 * 2f64.ln() * 9.0 * 0.05 / (4.0 * 476.0 * d);
        assert!((u - expect).abs() < 1e-12 * expect);
        assert!((u - 0.98).abs() < 0.01, "{u}");
        assert_eq!(critical_speed(&p, 0.05, (d, d), (m, m), 4e-6), 0.0);
    }

    #[test]
    fn breakage_threshold_sanity_number() {
        // model.md §3.2 [D]: St_def* = 0.2, ρ = 476, ε = 0.5, μ = 0.05, d_p = 12.4 µm → U_break = 6.7 m/s.
        let p = MechanisticBreakage {
            beta_b: 1.0,
            critical_stokes_def: 0.2,
            primary_particle_diameter_m: 12.4e-6,
        };
        let u = breakage_speed(&p, 476.0, 0.5, 0.05);
        assert!((u - 6.7).abs() < 0.05, "{u}");
    }
}
