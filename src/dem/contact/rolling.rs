//! Rolling resistance sub-models.
//!
//! * `None`.
//! * `ConstantTorque` — LIGGGHTS `rolling_friction cdt`: a torque M_r = −μ_r |F_n| R* ω̂_rel on i (and +M_r on
//!   j), opposing the relative angular velocity ω_rel = ω_i − ω_j. To avoid the well-known cdt chatter, the
//!   torque is capped so that it cannot reverse ω_rel within one time step (|M_r| ≤ |ω_rel| I*/Δt, with
//!   I* the reduced moment of inertia of the pair).
use crate::dem::vec3::Vec3;

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum RollingModel {
    None,
    ConstantTorque { rolling_friction: f64 },
}

impl RollingModel {
    pub fn name(self) -> &'static str {
        match self {
            RollingModel::None => "none",
            RollingModel::ConstantTorque { .. } => "constant_torque",
        }
    }

    /// Rolling torque on particle i (j receives the opposite).
    pub fn torque(self, omega_rel: Vec3, f_n: f64, r_eff: f64, inv_inertia_sum: f64, dt: f64) -> Vec3 {
        match self {
            RollingModel::None => Vec3::ZERO,
            RollingModel::ConstantTorque { rolling_friction } => {
                let w = omega_rel.norm();
                if w == 0.0 || inv_inertia_sum == 0.0 {
                    return Vec3::ZERO;
                }
                let cap = w / (inv_inertia_sum * dt);
                let m = (rolling_friction * f_n.abs() * r_eff).min(cap);
                omega_rel * (-m / w)
            }
        }
    }
}
