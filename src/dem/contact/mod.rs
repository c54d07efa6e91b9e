//! Contact laws composed from small sub-models (architecture convention 3): [`normal`] elasticity, [`damping`]
//! dashpots, [`tangential`] spring history with Coulomb limit and [`rolling`] resistance. Each is an enum whose
//! serde tag is the only registry; geometry goes in immutable ([`ContactGeometry`]), forces come out as a struct
//! ([`ContactForce`]), and the per-contact state is the [`ContactHistory`] slot.
//!
//! Evaluation order (fixed here, once): normal elastic force and stiffnesses → dashpot coefficients → total
//! normal force F_n = k_n δ − η_n v_n (S2 eq. 1) → tangential force with Coulomb limit μ|F_n| (S2 eq. 2) →
//! rolling torque. On particle i the force is F_n n + F_t; the torques are τ_i = (−r_i n) × F_t + M_r and
//! τ_j = (−r_j n) × F_t − M_r; particle j receives −(F_n n + F_t).
pub mod damping;
pub mod geometry;
pub mod liquid_bridge;
pub mod mixing;
pub mod normal;
pub mod rolling;
pub mod tangential;

pub use damping::DampingModel;
pub use geometry::ContactGeometry;
pub use liquid_bridge::{BridgeModel, MikamiBridge};
pub use mixing::{MaterialLaw, PairCoefficients, ParticleProps};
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

    /// Whether a contact with this geometry is (still) active. Dry: overlapping surfaces.
    pub fn is_active(&self, g: &ContactGeometry) -> bool {
        g.overlap > 0.0
    }

    /// Forces of an active contact; updates the history slot.
    pub fn evaluate(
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
        };
        let f = model.evaluate(&c, &g, 0.0, 1e-7, &mut h);
        // Total angular momentum change about the origin: τ_i + τ_j + x_i × F_i + x_j × F_j = 0 with x_j = 0.
        let total = f.torque_i + f.torque_j + b.cross(f.force_i);
        let scale = f.force_i.norm() * ri;
        // The contact point sits at the lever arms r_i, r_j (not at the overlap midpoint), so the residual is of
        // order |F_t| δ; bound it by that.
        assert!(total.norm() <= scale * (g.overlap / ri) * 2.0, "residual {total:?}");
        assert!(f.f_n > 0.0);
    }
}
