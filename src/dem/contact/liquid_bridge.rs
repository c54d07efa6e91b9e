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

/// The constants of one bridge that depend only on the two radii and Δt: R = √(R_i R_j) and R³ of the Mikami
/// force, the model-C step factor 1 − e^{−c_f Δt/t_ref} and φ_tr of both particles (S2 eq. 7–9). Made on a
/// bridge's first evaluation ([`MikamiBridge::terms`]) with the same operations the per-step formulas used, so
/// the forces and transfers are the same bits as evaluating them every step. They carry the Δt they were made
/// for, so a contact stepped with another Δt remakes them ([`BridgeTerms::made_for`]); the default (R = 0) is
/// made for no Δt.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BridgeTerms {
    dt: f64,
    r: f64,
    r3: f64,
    fill: f64,
    phi_i: f64,
    phi_j: f64,
}

impl BridgeTerms {
    /// Whether these constants were made for time step `dt` (never for the default, unmade constants).
    #[inline]
    pub fn made_for(&self, dt: f64) -> bool {
        self.r > 0.0 && self.dt == dt
    }
}

impl MikamiBridge {
    /// Lian rupture distance (1 + θ/2) V_b^{1/3} (m).
    pub fn rupture_distance(&self, volume: f64) -> f64 {
        (1.0 + 0.5 * self.contact_angle_rad) * volume.max(0.0).cbrt()
    }

    /// Whether a bridge of volume `volume` at surface gap `gap` ≥ 0 is certainly inside its rupture distance,
    /// decided without the cube root: gap³ < (1 + θ/2)³ V (1 − 1e-9). The margin exceeds the rounding of both
    /// sides (a few ulp), so `true` implies `gap < rupture_distance(volume)` as computed; `false` decides
    /// nothing (the caller then evaluates the rupture distance).
    #[inline]
    pub fn surely_within_rupture(&self, volume: f64, gap: f64) -> bool {
        let k = 1.0 + 0.5 * self.contact_angle_rad;
        gap * gap * gap < volume * (k * k * k) * (1.0 - 1e-9)
    }

    /// The per-pair constants of a bridge between radii `ri`, `rj` stepped with `dt`.
    pub fn terms(&self, ri: f64, rj: f64, dt: f64) -> BridgeTerms {
        let r = (ri * rj).sqrt();
        let phi_i = transfer_fraction(ri, rj);
        BridgeTerms {
            dt,
            r,
            r3: r * r * r,
            fill: -(-self.rate(ri, rj) * dt).exp_m1(),
            phi_i,
            phi_j: if ri == rj { phi_i } else { transfer_fraction(rj, ri) },
        }
    }

    /// Magnitude of the attractive Mikami capillary force at surface gap `gap` (m) (N, ≥ 0).
    pub fn capillary_force(&self, ri: f64, rj: f64, volume: f64, gap: f64) -> f64 {
        self.capillary_force_with(&self.terms(ri, rj, 0.0), volume, gap)
    }

    /// [`Self::capillary_force`] from a bridge's precomputed [`BridgeTerms`].
    #[inline]
    pub fn capillary_force_with(&self, t: &BridgeTerms, volume: f64, gap: f64) -> f64 {
        if volume <= 0.0 {
            return 0.0;
        }
        let r = t.r;
        let v = volume / t.r3;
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
        Self::transfer_with(&self.terms(ri, rj, dt), li, lj, vb)
    }

    /// [`Self::transfer`] from a bridge's precomputed [`BridgeTerms`].
    #[inline]
    pub fn transfer_with(t: &BridgeTerms, li: f64, lj: f64, vb: f64) -> [f64; 2] {
        let qi = 0.5 * (t.phi_i * li - vb);
        let qj = 0.5 * (t.phi_j * lj - vb);
        [t.fill * qi, t.fill * qj]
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

    /// `surely_within_rupture` may say "inside" only where the cube-root test says so too, including gaps one
    /// ulp either side of the computed rupture distance, over volumes across ten decades and two contact angles.
    #[test]
    fn the_cube_test_never_contradicts_the_rupture_distance() {
        let mut inside = 0;
        for th in [0.0, 0.7] {
            let m = MikamiBridge {
                contact_angle_rad: th,
                ..Default::default()
            };
            for e in 0..400 {
                let v = 1e-20 * 10f64.powf(e as f64 / 40.0) * (1.0 + 0.37 * ((e * 7919) % 13) as f64 / 13.0);
                let rup = m.rupture_distance(v);
                let ulp = |x: f64, k: i64| f64::from_bits((x.to_bits() as i64 + k) as u64);
                for gap in [
                    0.0,
                    0.5 * rup,
                    0.999_999 * rup,
                    ulp(rup, -2),
                    ulp(rup, -1),
                    rup,
                    ulp(rup, 1),
                    1.5 * rup,
                ] {
                    if m.surely_within_rupture(v, gap) {
                        inside += 1;
                        assert!(gap < rup, "V = {v:e}, gap = {gap:e}, rupture at {rup:e}");
                    }
                }
                assert!(!m.surely_within_rupture(0.0, 0.0) && !m.surely_within_rupture(-v, 0.0));
            }
        }
        // It decides the bulk of the cases (gap ≤ 0.999999 of the distance), not just a few.
        assert!(inside >= 2 * 400 * 3, "{inside} decided");
    }

    /// The per-bridge constants give the closed-form model-C step and Mikami force of the module docs.
    #[test]
    fn bridge_terms_give_the_closed_form_step_and_force() {
        let m = MikamiBridge::default();
        for (ri, rj) in [(5e-4, 5e-4), (5e-4, 3e-4), (2e-4, 9e-4)] {
            let dt = 3.68e-7;
            let t = m.terms(ri, rj, dt);
            let (li, lj, vb) = (4e-13, 1e-14, 2e-15);
            let a = 1.0 - (-(1.0 / (2.0 * ri * rj / (ri + rj) * 1e-3 / 0.072)) * dt).exp();
            let (pi, pj) = (transfer_fraction(ri, rj), transfer_fraction(rj, ri));
            let q = MikamiBridge::transfer_with(&t, li, lj, vb);
            assert!((q[0] - a * 0.5 * (pi * li - vb)).abs() <= 1e-12 * q[0].abs());
            assert!((q[1] - a * 0.5 * (pj * lj - vb)).abs() <= 1e-12 * q[1].abs());
            let r: f64 = (ri * rj).sqrt();
            let lv = (vb / (r * r * r)).ln();
            let f = std::f64::consts::PI * 0.072 * r * ((-0.0082 * lv + 0.48).exp() + 0.0018 * lv + 0.078);
            assert!((m.capillary_force_with(&t, vb, 0.0) - f).abs() <= 1e-15 * f);
        }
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
