//! Liquid-bridge sub-model (S2 §2.2, model.md §6.2): Mikami et al. (1998) capillary force with contact angle,
//! Mohan et al. "model C" finite-rate filling, Lian et al. (1993) rupture distance, optional viscous
//! (lubrication) normal force.
//!
//! * Capillary force (LIGGGHTS-PFM form of Mikami, model.md §6.2): F = π σ R [exp(A S + B) + C], attractive,
//!   with R = √(R_i R_j), V* = V_b/R³, S = s/R (s = surface gap, S ≤ 0 evaluated at S = 0),
//!   A = −1.1 V*^−0.53, B = (−0.148 ln V* − 0.96) θ² − 0.0082 ln V* + 0.48, C = 0.0018 ln V* + 0.078.
//!   No force for V_b = 0.
//! * Rupture distance (Lian 1993): s_rup = (1 + θ/2) V_b^{1/3} (θ in rad).
//! * Filling, S2 eq. 7–9 with the typos fixed (model.md §6.2): t_ref = r_eff μ_l/σ_l with
//!   r_eff = 2 r_i r_j/(r_i + r_j) (a length; the printed /(r_i + r_j)² is dimensionless);
//!   φ_tr,i = 1 − √(1 − r_j²/(r_i + r_j)²) (eq. 9; = 0.134 for equal spheres). Each particle feeds the bridge at
//!   q_i = (c_f/t_ref) (½ φ_tr,i L_i − ½ V_b), L_i its *current* surface liquid (S2's L_p,0 read as the liquid
//!   available on the surface), so dV_b/dt = q_i + q_j = (c_f/t_ref) (V_b,∞ − V_b) with
//!   V_b,∞ = ½ (φ_tr,i L_i + φ_tr,j L_j) — the steady volume of eq. 11. q_i < 0 returns liquid to a particle
//!   (model C redistributes liquid from wet to dry partners). Over one step the linear ODE is integrated exactly
//!   with frozen L: ΔV = (1 − e^{−c_f Δt/t_ref}) (V_b,∞ − V_b), split as q_i : q_j.
//! * Viscous force (optional; S2 has none): Reynolds lubrication F_v = −6π μ_l R*² v_n / max(s, s_min), R* the
//!   reduced radius, s_min = `min_gap_fraction` R*, acting while the bridge exists.
use super::geometry::ContactGeometry;

/// Liquid-bridge law of a contact (none = dry contacts).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum BridgeModel {
    None,
    /// Mikami capillary force + Mohan model C filling + Lian rupture.
    Mikami(MikamiBridge),
}

/// Parameters of the Mikami/Mohan/Lian bridge (S2 leaves σ, μ and θ out; defaults are water on lactose).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MikamiBridge {
    /// Surface tension σ_l (N/m). Default 0.072 (water).
    pub surface_tension_n_m: f64,
    /// Liquid viscosity μ_l (Pa s) for t_ref and the viscous force. Default 1e-3 (water).
    pub viscosity_pa_s: f64,
    /// Contact angle θ (rad). Default 0 (perfect wetting, as LIGGGHTS-PFM).
    pub contact_angle_rad: f64,
    /// Transfer coefficient c_f of eq. 7. S2 Table 1: 1.
    pub transfer_coefficient: f64,
    /// Add the viscous lubrication force (S2 does not). Default false.
    pub viscous: bool,
    /// s_min / R* of the lubrication force. Default 0.01.
    pub min_gap_fraction: f64,
}

impl Default for MikamiBridge {
    fn default() -> Self {
        Self {
            surface_tension_n_m: 0.072,
            viscosity_pa_s: 1e-3,
            contact_angle_rad: 0.0,
            transfer_coefficient: 1.0,
            viscous: false,
            min_gap_fraction: 0.01,
        }
    }
}

/// φ_tr of particle i (radius `ri`) against j (radius `rj`), S2 eq. 9.
pub fn transfer_fraction(ri: f64, rj: f64) -> f64 {
    let s = rj / (ri + rj);
    1.0 - (1.0 - s * s).sqrt()
}

/// t_ref = r_eff μ/σ with r_eff = 2 r_i r_j/(r_i + r_j) (S2 eq. 8, typo fixed) (s).
pub fn reference_time(ri: f64, rj: f64, mu: f64, sigma: f64) -> f64 {
    2.0 * ri * rj / (ri + rj) * mu / sigma
}

impl MikamiBridge {
    /// Lian rupture distance (1 + θ/2) V_b^{1/3} (m).
    pub fn rupture_distance(&self, volume: f64) -> f64 {
        (1.0 + 0.5 * self.contact_angle_rad) * volume.max(0.0).cbrt()
    }

    /// Magnitude of the attractive Mikami capillary force at surface gap `gap` (m) (N, ≥ 0).
    pub fn capillary_force(&self, ri: f64, rj: f64, volume: f64, gap: f64) -> f64 {
        if volume <= 0.0 {
            return 0.0;
        }
        let r = (ri * rj).sqrt();
        let v = volume / (r * r * r);
        let lv = v.ln();
        let th = self.contact_angle_rad;
        let a = -1.1 * (-0.53 * lv).exp(); // V*^−0.53, sharing the logarithm
        let b = (-0.148 * lv - 0.96) * th * th - 0.0082 * lv + 0.48;
        let c = 0.0018 * lv + 0.078;
        let s = gap.max(0.0) / r;
        (std::f64::consts::PI * self.surface_tension_n_m * r * ((a * s + b).exp() + c)).max(0.0)
    }

    /// Viscous normal force on i along n (N): −6π μ R*² v_n / max(s, s_min); zero when disabled.
    pub fn viscous_force(&self, g: &ContactGeometry) -> f64 {
        if !self.viscous {
            return 0.0;
        }
        let rs = g.radius_i * g.radius_j / (g.radius_i + g.radius_j);
        let s = (-g.overlap).max(self.min_gap_fraction * rs);
        -6.0 * std::f64::consts::PI * self.viscosity_pa_s * rs * rs * g.v_n / s
    }

    /// Filling rate constant c_f/t_ref (1/s).
    pub fn rate(&self, ri: f64, rj: f64) -> f64 {
        self.transfer_coefficient / reference_time(ri, rj, self.viscosity_pa_s, self.surface_tension_n_m)
    }

    /// Liquid moved from (i, j) into the bridge in one step of length `dt`, [q_i, q_j] (m³; negative: to the
    /// particle), from the surface liquids `li`, `lj` and the bridge volume `vb` (model C, exact for frozen L).
    pub fn transfer(&self, ri: f64, rj: f64, li: f64, lj: f64, vb: f64, dt: f64) -> [f64; 2] {
        let a = -(-self.rate(ri, rj) * dt).exp_m1();
        let phi_i = transfer_fraction(ri, rj);
        let phi_j = if ri == rj { phi_i } else { transfer_fraction(rj, ri) };
        let qi = 0.5 * (phi_i * li - vb);
        let qj = 0.5 * (phi_j * lj - vb);
        [a * qi, a * qj]
    }
}

impl BridgeModel {
    pub fn name(self) -> &'static str {
        match self {
            BridgeModel::None => "none",
            BridgeModel::Mikami(_) => "mikami",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mikami_force_matches_the_closed_form_at_several_gaps() {
        let m = MikamiBridge {
            contact_angle_rad: 0.3,
            ..Default::default()
        };
        let (r, vb) = (5e-4, 5.3e-14);
        let v: f64 = vb / (r * r * r);
        let (a, b, c) = (
            -1.1 * v.powf(-0.53),
            (-0.148 * v.ln() - 0.96) * 0.09 - 0.0082 * v.ln() + 0.48,
            0.0018 * v.ln() + 0.078,
        );
        for &s in &[0.0, 0.01, 0.03, 0.06] {
            let expect = std::f64::consts::PI * 0.072 * r * ((a * s + b).exp() + c);
            let got = m.capillary_force(r, r, vb, s * r);
            assert!((got - expect).abs() <= 1e-14 * expect, "S = {s}: {got} vs {expect}");
        }
        // Overlap is evaluated at S = 0; the force decays with the gap; no liquid, no force.
        assert_eq!(m.capillary_force(r, r, vb, -1e-6), m.capillary_force(r, r, vb, 0.0));
        assert!(m.capillary_force(r, r, vb, 2e-5) < m.capillary_force(r, r, vb, 1e-5));
        assert_eq!(m.capillary_force(r, r, 0.0, 0.0), 0.0);
        // θ = 0, V* = 4.24e-4: F/(π σ R) = e^{B} + C = 1.786 (hand value), just under the V → 0 limit 2 (= 2πRσ).
        let m0 = MikamiBridge::default();
        let f0 = m0.capillary_force(r, r, vb, 0.0) / (std::f64::consts::PI * 0.072 * r);
        let lv = v.ln();
        assert!((f0 - ((-0.0082 * lv + 0.48).exp() + 0.0018 * lv + 0.078)).abs() < 1e-14);
        assert!((f0 - 1.786).abs() < 1e-3, "F/(πσR) = {f0}");
    }

    #[test]
    fn transfer_fraction_and_reference_time_after_eq_8_9() {
        assert!((transfer_fraction(1.0, 1.0) - (1.0 - 0.75f64.sqrt())).abs() < 1e-15);
        assert!((transfer_fraction(1.0, 1.0) - 0.134).abs() < 1e-3);
        // t_ref for two 0.5 mm spheres in water: 5e-4 m × 1e-3 Pa s / 0.072 N/m = 6.944e-6 s.
        assert!((reference_time(5e-4, 5e-4, 1e-3, 0.072) - 6.944_444e-6).abs() < 1e-11);
        let m = MikamiBridge::default();
        let [qi, qj] = m.transfer(5e-4, 5e-4, 1e-12, 0.0, 0.0, 1e-7);
        assert!(qi > 0.0 && qj == 0.0);
        assert!((m.rupture_distance(8e-15) - 2e-5).abs() < 1e-20);
    }
}
