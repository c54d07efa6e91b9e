//! Contact laws composed from small sub-models (architecture convention 3): [`normal`] elasticity, [`damping`]
//! dashpots, [`tangential`] spring history with Coulomb limit and [`rolling`] resistance. Each is an enum whose
//! serde tag is the only registry; geometry goes in immutable ([`ContactGeometry`]), forces come out as a struct
//! ([`ContactForce`]), and the per-contact state is the [`ContactHistory`] slot. The [`liquid_bridge`] sub-model
//! keeps its state (formed, volume) in the same slot: it decides when a contact starts a bridge
//! ([`ContactModel::form_bridge`]), how long the contact lives ([`ContactModel::liveness`]) and adds its capillary
//! (and viscous) force and its liquid transfer to the evaluation.
//!
//! Evaluation order (fixed here, once): normal elastic force and stiffnesses → dashpot coefficients → total
//! normal force F_n = k_n δ − η_n v_n (S2 eq. 1) → tangential force with Coulomb limit μ|F_n| (S2 eq. 2) →
//! rolling torque. On particle i the force is F_n n + F_t; the torques are τ_i = (−r_i n) × F_t + M_r and
//! τ_j = (−r_j n) × F_t − M_r; particle j receives −(F_n n + F_t). A bridged contact past touch has no elastic,
//! dashpot or friction force (its tangential spring restarts); then the bridge adds (F_visc − F_cap) n on i
//! (Mikami capillary force, S2 §2.2) and computes this step's model-C transfer (S2 eq. 7–9).
pub mod damping;
pub mod geometry;
pub mod liquid_bridge;
pub mod mixing;
pub mod normal;
pub mod rolling;
pub mod tangential;

pub use damping::DampingModel;
pub use geometry::ContactGeometry;
pub use liquid_bridge::{BridgeModel, BridgeTerms, MikamiBridge};
pub use mixing::{MaterialLaw, PairCoefficients, ParticleProps, RestitutionCorrelation};
pub use normal::NormalModel;
pub use rolling::RollingModel;
pub use tangential::TangentialModel;

use crate::dem::error::DemError;
use crate::dem::vec3::Vec3;

/// Per-contact state carried from step to step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContactHistory {
    /// Tangential spring displacement ξ (m).
    pub tangential: Vec3,
    /// A liquid bridge joins the pair (false for dry contacts and walls).
    pub bridge_formed: bool,
    /// Bridge liquid volume V_b (m³).
    pub bridge_volume: f64,
    /// The bridge's constants from the two radii and Δt, made by [`ContactModel::evaluate`] on the bridge's first
    /// step (and again if the step's Δt is not the one they were made for); unmade without a bridge. Not stored in
    /// checkpoints: a restored bridge remakes them on its next step.
    pub bridge_terms: BridgeTerms,
}

/// Whether a contact is (still) active and the gap at which its lifetime ends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Liveness {
    pub active: bool,
    /// Signed distance to the end of the contact (m): the overlap for a dry contact, overlap + rupture distance
    /// for a bridge (interpolates the end time within the step). Only computed for an inactive contact (NaN for
    /// an active bridge, whose rupture distance is not needed).
    pub end_gap: f64,
    /// The contact is held by a bridge (its end is a rupture).
    pub bridged: bool,
}

/// Result of one contact evaluation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactForce {
    /// Force on i (N); j receives the opposite.
    pub force_i: Vec3,
    pub torque_i: Vec3,
    pub torque_j: Vec3,
    /// Total normal force F_n = k_n δ − η_n v_n (N), repulsive positive.
    pub f_n: f64,
    /// Coulomb limit active.
    pub sliding: bool,
    /// Elastic energy in the normal spring (J).
    pub energy: f64,
    /// Liquid moved from [i, j] into the bridge this step (m³; negative: back to the particle; zero without a
    /// bridge). Applied by the world in pair order, which caps it by the particles' surface liquid.
    pub transfer: [f64; 2],
}

impl ContactForce {
    /// No force, torque, energy or liquid transfer.
    pub const ZERO: Self = Self {
        force_i: Vec3::ZERO,
        torque_i: Vec3::ZERO,
        torque_j: Vec3::ZERO,
        f_n: 0.0,
        sliding: false,
        energy: 0.0,
        transfer: [0.0; 2],
    };
}

/// The composed, validated contact law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactModel {
    pub normal: NormalModel,
    pub damping: DampingModel,
    pub tangential: TangentialModel,
    pub rolling: RollingModel,
    /// Liquid-bridge law (`None` for dry runs); set with [`ContactModel::with_bridge`].
    pub bridge: BridgeModel,
}

impl ContactModel {
    /// Checks the compatibility of the sub-models: the linear-restitution dashpot needs the constant Hooke
    /// stiffness and the LIGGGHTS Hertz dashpot needs the Hertz law.
    pub fn try_new(
        normal: NormalModel,
        damping: DampingModel,
        tangential: TangentialModel,
        rolling: RollingModel,
    ) -> Result<Self, DemError> {
        let ok = matches!(
            (normal, damping),
            (_, DampingModel::None)
                | (NormalModel::Hooke, DampingModel::LinearRestitution)
                | (NormalModel::Hertz, DampingModel::HertzRestitution)
        );
        if !ok {
            return Err(DemError::IncompatibleModels {
                normal: normal.name(),
                damping: damping.name(),
            });
        }
        Ok(Self {
            normal,
            damping,
            tangential,
            rolling,
            bridge: BridgeModel::None,
        })
    }

    /// The same law with a liquid-bridge sub-model.
    pub fn with_bridge(self, bridge: BridgeModel) -> Self {
        Self { bridge, ..self }
    }

    /// Extra centre-distance range beyond touch at which a *new* contact may begin (m). Zero also with bridges:
    /// a bridge forms only at touch (S2 §2.2, "when wet particles touch"), and the neighbour list keeps every live
    /// contact whatever its distance, so a stretched bridge never needs a larger cutoff.
    pub fn interaction_range(&self) -> f64 {
        0.0
    }

    /// Starts a bridge on a contact when at least one of the two surfaces carries liquid (S2 §2.2: a bridge
    /// forms when wet particles touch): at first touch, and on contacts already touching when a running world is
    /// wetted. Dry laws and formed bridges are left as they are.
    pub fn form_bridge(&self, history: &mut ContactHistory, liquid_i: f64, liquid_j: f64) {
        if self.bridge != BridgeModel::None && !history.bridge_formed && liquid_i + liquid_j > 0.0 {
            history.bridge_formed = true;
            history.bridge_volume = 0.0;
        }
    }

    /// Whether a contact with this geometry and history (`None`: no contact yet) is active. Dry: overlapping
    /// surfaces. Bridged: until the gap reaches the Lian rupture distance (1 + θ/2) V_b^{1/3} (S2 §2.2).
    pub fn liveness(&self, g: &ContactGeometry, history: Option<&ContactHistory>) -> Liveness {
        match (self.bridge, history) {
            (BridgeModel::Mikami(m), Some(h)) if h.bridge_formed => {
                // Touching, or surely inside the rupture distance: active without the cube root (the rupture
                // distance is ≥ 0, and see `surely_within_rupture`); otherwise decide on the distance itself.
                let gap = -g.overlap;
                if gap < 0.0 || m.surely_within_rupture(h.bridge_volume, gap) {
                    return Liveness {
                        active: true,
                        end_gap: f64::NAN,
                        bridged: true,
                    };
                }
                let rup = m.rupture_distance(h.bridge_volume);
                Liveness {
                    active: gap < rup,
                    end_gap: g.overlap + rup,
                    bridged: true,
                }
            }
            _ => Liveness {
                active: g.overlap > 0.0,
                end_gap: g.overlap,
                bridged: false,
            },
        }
    }

    /// Forces of an active contact (touching, or held by its bridge); updates the history slot. `liquid` is the
    /// surface liquid of [i, j] (m³), read by the bridge transfer only.
    #[allow(clippy::too_many_arguments)]
    pub fn evaluate(
        &self,
        c: &PairCoefficients,
        g: &ContactGeometry,
        inv_inertia_sum: f64,
        liquid: [f64; 2],
        dt: f64,
        history: &mut ContactHistory,
    ) -> ContactForce {
        let mut force = if g.overlap > 0.0 {
            self.mechanical(c, g, inv_inertia_sum, dt, history)
        } else {
            // Held by the bridge only: no elastic, dashpot or friction force; the tangential spring restarts.
            history.tangential = Vec3::ZERO;
            ContactForce::ZERO
        };
        if let (BridgeModel::Mikami(m), true) = (self.bridge, history.bridge_formed) {
            if !history.bridge_terms.made_for(dt) {
                history.bridge_terms = m.terms(g.radius_i, g.radius_j, dt);
            }
            let t = &history.bridge_terms;
            let f_cap = m.capillary_force_with(t, history.bridge_volume, -g.overlap);
            force.force_i += g.normal * (m.viscous_force(g) - f_cap);
            force.transfer = MikamiBridge::transfer_with(t, liquid[0], liquid[1], history.bridge_volume);
        }
        force
    }

    /// Spring–dashpot–slider forces of a touching contact (see the module docs for the order).
    fn mechanical(
        &self,
        c: &PairCoefficients,
        g: &ContactGeometry,
        inv_inertia_sum: f64,
        dt: f64,
        history: &mut ContactHistory,
    ) -> ContactForce {
        let delta = g.overlap.max(0.0);
        let el = self.normal.evaluate(c, delta);
        let dmp = self.damping.evaluate(c, &el, delta);
        let f_n = el.force - dmp.eta_n * g.v_n;
        let t = self
            .tangential
            .evaluate(g, el.k_t, dmp.eta_t, f_n, c.friction, dt, &mut history.tangential);
        let m_r = self.rolling.torque(g.omega_rel, el.force, c.r_eff, inv_inertia_sum, dt);
        let arm_i = g.normal * (-g.radius_i);
        let arm_j = g.normal * (-g.radius_j);
        ContactForce {
            force_i: g.normal * f_n + t.force,
            torque_i: arm_i.cross(t.force) + m_r,
            torque_j: arm_j.cross(t.force) - m_r,
            f_n,
            sliding: t.sliding,
            energy: el.energy,
            transfer: [0.0; 2],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn incompatible_damping_is_a_typed_error() {
        let r = ContactModel::try_new(
            NormalModel::Hertz,
            DampingModel::LinearRestitution,
            TangentialModel::None,
            RollingModel::None,
        );
        assert!(matches!(
            r,
            Err(DemError::IncompatibleModels {
                normal: "hertz",
                damping: "linear_restitution"
            })
        ));
        assert!(
            ContactModel::try_new(
                NormalModel::Hooke,
                DampingModel::LinearRestitution,
                TangentialModel::History {
                    tangential_damping: true
                },
                RollingModel::ConstantTorque { rolling_friction: 0.01 },
            )
            .is_ok()
        );
    }

    /// A bridge whose constants were made for another Δt (a changed time step) takes this step's: its transfer
    /// is the per-call formula's at the new Δt, to the bit.
    #[test]
    fn bridge_constants_follow_the_time_step() {
        let m = MikamiBridge::default();
        let model = ContactModel::try_new(
            NormalModel::Hooke,
            DampingModel::LinearRestitution,
            TangentialModel::None,
            RollingModel::None,
        )
        .unwrap()
        .with_bridge(BridgeModel::Mikami(m));
        let c = PairCoefficients {
            y_eff: 1e9,
            g_eff: 4e8,
            r_eff: 2.5e-4,
            m_eff: 1e-6,
            restitution: 0.8,
            friction: 0.3,
            k_linear: 1e5,
        };
        let (ri, rj, li, lj) = (5e-4, 4e-4, 3e-13, 0.0);
        let g = ContactGeometry::new(Vec3::new(0.0, 9.05e-4, 0.0), Vec3::ZERO, Vec3::ZERO, Vec3::ZERO, ri, rj).unwrap();
        let mut h = ContactHistory::default();
        model.form_bridge(&mut h, li, lj);
        h.bridge_volume = 1e-15;
        assert!(!h.bridge_terms.made_for(1e-7), "unmade before the first step");
        model.evaluate(&c, &g, 0.0, [li, lj], 1e-7, &mut h);
        assert!(h.bridge_terms.made_for(1e-7));
        h.bridge_volume = 1e-15;
        let f = model.evaluate(&c, &g, 0.0, [li, lj], 4e-7, &mut h);
        assert_eq!(f.transfer, m.transfer(ri, rj, li, lj, 1e-15, 4e-7));
        assert!(h.bridge_terms.made_for(4e-7) && !h.bridge_terms.made_for(1e-7));
        assert!(
            f.force_i.y < 0.0,
            "the capillary force pulls i (above j) down: {:?}",
            f.force_i
        );
    }

    #[test]
    fn torques_conserve_angular_momentum_about_the_contact() {
        let model = ContactModel::try_new(
            NormalModel::Hooke,
            DampingModel::LinearRestitution,
            TangentialModel::History {
                tangential_damping: true,
            },
            RollingModel::None,
        )
        .unwrap();
        let c = PairCoefficients {
            y_eff: 1e9,
            g_eff: 4e8,
            r_eff: 2e-4,
            m_eff: 1e-6,
            restitution: 0.8,
            friction: 0.3,
            k_linear: 1e5,
        };
        let (ri, rj) = (5e-4, 3e-4);
        let b = Vec3::new(0.0, 7.9e-4, 0.0);
        let g = ContactGeometry::new(
            b,
            Vec3::new(0.3, -0.1, 0.2),
            Vec3::new(1.0, 2.0, 3.0),
            Vec3::ZERO,
            ri,
            rj,
        )
        .unwrap();
        let mut h = ContactHistory {
            tangential: Vec3::new(1e-7, 0.0, -2e-7),
            ..Default::default()
        };
        let f = model.evaluate(&c, &g, 0.0, [0.0; 2], 1e-7, &mut h);
        // Total angular momentum change about the origin: τ_i + τ_j + x_i × F_i + x_j × F_j = 0 with x_j = 0.
        let total = f.torque_i + f.torque_j + b.cross(f.force_i);
        let scale = f.force_i.norm() * ri;
        // The contact point sits at the lever arms r_i, r_j (not at the overlap midpoint), so the residual is of
        // order |F_t| δ; bound it by that.
        assert!(total.norm() <= scale * (g.overlap / ri) * 2.0, "residual {total:?}");
        assert!(f.f_n > 0.0);
    }
}
