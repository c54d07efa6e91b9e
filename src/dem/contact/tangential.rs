//! Tangential sub-model with spring history and Coulomb limit (S2 eq. 2; LIGGGHTS `tangential history`).
//!
//! The tangential displacement ξ is first rotated into the current tangent plane (its normal component removed
//! and its length restored, as LAMMPS `pair granular`), then incremented by v_t Δt. The trial force is
//! F_t = −k_t ξ − η_t v_t; if the spring part exceeds the Coulomb limit, |k_t ξ| > μ |F_n|, ξ is rescaled so that
//! |k_t ξ| = μ |F_n| and F_t = −k_t ξ (no dashpot while sliding), as LIGGGHTS `tangential_model_history.h`.
use crate::dem::vec3::Vec3;

use super::geometry::ContactGeometry;

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum TangentialModel {
    /// Frictionless contact.
    None,
    /// Linear history spring, optional dashpot, Coulomb slider.
    History { tangential_damping: bool },
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TangentialOutput {
    /// Tangential force on particle i (N).
    pub force: Vec3,
    /// True when the Coulomb limit is active (gross sliding).
    pub sliding: bool,
}

impl TangentialModel {
    pub fn name(self) -> &'static str {
        match self {
            TangentialModel::None => "none",
            TangentialModel::History { .. } => "history",
        }
    }

    /// Updates the spring history `xi` in place and returns the tangential force on i.
    #[allow(clippy::too_many_arguments)] // scalar inputs of one pure force law
    pub fn evaluate(
        self,
        g: &ContactGeometry,
        k_t: f64,
        eta_t: f64,
        f_n: f64,
        friction: f64,
        dt: f64,
        xi: &mut Vec3,
    ) -> TangentialOutput {
        match self {
            TangentialModel::None => TangentialOutput {
                force: Vec3::ZERO,
                sliding: false,
            },
            TangentialModel::History { tangential_damping } => {
                let old = xi.norm2();
                if old > 0.0 {
                    let proj = *xi - g.normal * xi.dot(g.normal);
                    let new = proj.norm2();
                    *xi = if new > 0.0 {
                        proj * (old / new).sqrt()
                    } else {
                        Vec3::ZERO
                    };
                }
                *xi += g.v_t * dt;
                let spring = *xi * (-k_t);
                let limit = friction * f_n.abs();
                let s = spring.norm();
                if s > limit {
                    let ratio = if s > 0.0 { limit / s } else { 0.0 };
                    *xi = *xi * ratio;
                    TangentialOutput {
                        force: spring * ratio,
                        sliding: true,
                    }
                } else {
                    let damp = if tangential_damping {
                        g.v_t * (-eta_t)
                    } else {
                        Vec3::ZERO
                    };
                    TangentialOutput {
                        force: spring + damp,
                        sliding: false,
                    }
                }
            }
        }
    }
}
