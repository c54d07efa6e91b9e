//! Pair coefficients: the effective (mixed) properties of one contact, derived once at first touch from both
//! particles' properties (convention 4: parameters → derived coefficients → per-contact state).
//!
//! Mixing rules (LIGGGHTS `model hertz`/`hooke` manual pages): 1/Y* = (1−ν_i²)/E_i + (1−ν_j²)/E_j,
//! 1/G* = 2(2−ν_i)(1+ν_i)/E_i + 2(2−ν_j)(1+ν_j)/E_j, R* = r_i r_j/(r_i+r_j), m* = m_i m_j/(m_i+m_j) (a fixed
//! particle has infinite mass). The restitution coefficient may depend on the liquid films (model.md §4.2,
//! `RestitutionCorrelation`), evaluated with the approach speed at first touch.
use crate::core::Validator;

/// Liquid dependence of the restitution coefficient (model.md §4.2): e_wet = e_dry (1 − St_c/St), clipped at 0.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum RestitutionCorrelation {
    None,
    WetStokes {
        liquid_viscosity_pa_s: f64,
        asperity_height_m: f64,
    },
}

impl RestitutionCorrelation {
    /// Validates the correlation's constants (key paths under `path`).
    pub fn validate(&self, path: &str, v: &mut Validator) {
        if let RestitutionCorrelation::WetStokes {
            liquid_viscosity_pa_s,
            asperity_height_m,
        } = *self
        {
            v.positive(&format!("{path}.liquid_viscosity_pa_s"), liquid_viscosity_pa_s);
            v.positive(&format!("{path}.asperity_height_m"), asperity_height_m);
        }
    }
}

/// Properties of one particle that enter the pair coefficients.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParticleProps {
    pub radius: f64,
    /// 1/m (0 for a fixed particle).
    pub inv_mass: f64,
    /// Young's modulus after the porosity correlation (Pa).
    pub youngs: f64,
    /// Surface liquid volume (m³).
    pub liquid: f64,
}

/// Material constants shared by all particles (validated config values).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MaterialLaw {
    pub poisson: f64,
    pub restitution_dry: f64,
    pub friction: f64,
    pub characteristic_velocity: f64,
    pub restitution_correlation: RestitutionCorrelation,
}

/// Effective coefficients of one contact, fixed for its lifetime.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairCoefficients {
    /// Effective Young's modulus Y* (Pa).
    pub y_eff: f64,
    /// Effective shear modulus G* (Pa).
    pub g_eff: f64,
    /// Effective radius R* (m).
    pub r_eff: f64,
    /// Effective mass m* (kg).
    pub m_eff: f64,
    /// Coefficient of restitution used by the damping sub-model.
    pub restitution: f64,
    /// Sliding friction coefficient μ.
    pub friction: f64,
    /// Linear (Hooke) stiffness at the characteristic velocity (N/m), LIGGGHTS `model hooke`:
    /// k_n = 16/15 √R* Y* (15 m* V² / (16 √R* Y*))^{1/5}.
    pub k_linear: f64,
}

/// LIGGGHTS `model hooke` stiffness k_n = 16/15 √R* Y* (15 m* V² / (16 √R* Y*))^{1/5} (N/m).
pub fn hooke_stiffness(y_eff: f64, r_eff: f64, m_eff: f64, velocity: f64) -> f64 {
    let sr = r_eff.sqrt();
    16.0 / 15.0 * sr * y_eff * (15.0 * m_eff * velocity * velocity / (16.0 * sr * y_eff)).powf(0.2)
}

/// Effective Young's modulus Y* of two materials.
pub fn effective_youngs(e_i: f64, e_j: f64, nu: f64) -> f64 {
    1.0 / ((1.0 - nu * nu) / e_i + (1.0 - nu * nu) / e_j)
}

/// Effective shear modulus G* of two materials.
pub fn effective_shear(e_i: f64, e_j: f64, nu: f64) -> f64 {
    1.0 / (2.0 * (2.0 - nu) * (1.0 + nu) / e_i + 2.0 * (2.0 - nu) * (1.0 + nu) / e_j)
}

impl MaterialLaw {
    /// Restitution for a pair with the given liquid films and normal approach speed (model.md §4.2):
    /// `None` keeps e_dry; `WetStokes` gives e = e_dry (1 − St_c/St) clipped at 0, with the viscous Stokes number
    /// St = m* v / (6π μ_l R*²) and St_c = (1 + 1/e_dry) ln(h/h_a) (Ennis et al. 1991), h the summed film
    /// thicknesses L/(4π r²) of both surfaces; films thinner than the asperity height h_a leave the contact dry.
    pub fn restitution(&self, i: &ParticleProps, j: &ParticleProps, m_eff: f64, r_eff: f64, approach: f64) -> f64 {
        let e_dry = self.restitution_dry;
        match self.restitution_correlation {
            RestitutionCorrelation::None => e_dry,
            RestitutionCorrelation::WetStokes {
                liquid_viscosity_pa_s,
                asperity_height_m,
            } => {
                let film = |p: &ParticleProps| p.liquid / (4.0 * std::f64::consts::PI * p.radius * p.radius);
                let h = film(i) + film(j);
                if h <= asperity_height_m || approach <= 0.0 || e_dry <= 0.0 {
                    return e_dry;
                }
                let st = m_eff * approach / (6.0 * std::f64::consts::PI * liquid_viscosity_pa_s * r_eff * r_eff);
                let st_c = (1.0 + 1.0 / e_dry) * (h / asperity_height_m).ln();
                (e_dry * (1.0 - st_c / st)).clamp(0.0, e_dry)
            }
        }
    }

    /// Coefficients of a new contact between `i` and `j` touching with normal approach speed `approach` (m/s).
    pub fn pair(&self, i: &ParticleProps, j: &ParticleProps, approach: f64) -> PairCoefficients {
        let y_eff = effective_youngs(i.youngs, j.youngs, self.poisson);
        let g_eff = effective_shear(i.youngs, j.youngs, self.poisson);
        let r_eff = i.radius * j.radius / (i.radius + j.radius);
        let m_eff = 1.0 / (i.inv_mass + j.inv_mass);
        PairCoefficients {
            y_eff,
            g_eff,
            r_eff,
            m_eff,
            restitution: self.restitution(i, j, m_eff, r_eff, approach),
            friction: self.friction,
            k_linear: hooke_stiffness(y_eff, r_eff, m_eff, self.characteristic_velocity),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    fn law(corr: RestitutionCorrelation) -> MaterialLaw {
        MaterialLaw {
            poisson: 0.33,
            restitution_dry: 0.9,
            friction: 0.1,
            characteristic_velocity: 1.0,
            restitution_correlation: corr,
        }
    }
    fn props(liquid: f64) -> ParticleProps {
        ParticleProps {
            radius: 5e-4,
            inv_mass: 1.0 / 8.06e-7,
            youngs: 3.45e9,
            liquid,
        }
    }

    #[test]
    fn identical_spheres_mix_to_textbook_values() {
        let c = law(RestitutionCorrelation::None).pair(&props(0.0), &props(0.0), 1.0);
        assert!((c.y_eff - 3.45e9 / (2.0 * (1.0 - 0.33 * 0.33))).abs() < 1e-3);
        assert!((c.r_eff - 2.5e-4).abs() < 1e-18);
        assert!((c.m_eff - 4.03e-7).abs() < 1e-18);
        assert_eq!(c.restitution, 0.9);
    }

    #[test]
    fn wet_restitution_follows_stokes_law_and_clips() {
        let corr = RestitutionCorrelation::WetStokes {
            liquid_viscosity_pa_s: 1e-3,
            asperity_height_m: 1e-6,
        };
        let l = law(corr);
        let wet = props(4.0 * std::f64::consts::PI * 25e-8 * 5e-6); // 5 µm film each
        let (m, r) = (4.03e-7, 2.5e-4);
        let v = 1.0;
        let st = m * v / (6.0 * std::f64::consts::PI * 1e-3 * r * r);
        let st_c = (1.0 + 1.0 / 0.9) * (10e-6f64 / 1e-6).ln();
        let e = l.restitution(&wet, &wet, m, r, v);
        assert!((e - 0.9 * (1.0 - st_c / st)).abs() < 1e-12, "e = {e}");
        assert_eq!(l.restitution(&wet, &wet, m, r, 1e-4), 0.0, "slow impacts stick");
        assert_eq!(
            l.restitution(&props(0.0), &props(0.0), m, r, v),
            0.9,
            "dry contacts keep e_dry"
        );
    }
}
