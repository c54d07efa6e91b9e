//! Time-step selection and the velocity-Verlet half-kicks (LAMMPS `fix nve/sphere` order: kick ½Δt, drift Δt,
//! forces at the new positions with the half-step velocities, kick ½Δt).
//!
//! Rayleigh time (S2 eq. 15): dt_r = π r √(ρ_p/G) / (0.1631 ν + 0.8766), r the smallest radius. S2 feeds its
//! Table 1 modulus 3.45e9 Pa, labelled "G", into this formula; by default we do the same with the configured
//! Young's modulus (the most porous class's, i.e. the softest), which is more conservative than E/(2(1+ν)) by
//! √(2(1+ν)) ≈ 1.63 and reproduces the model.md §6.1 illustration (dt_r ≈ 1.13e-6 s, Δt ≈ 2.3e-7 s for d = 1 mm
//! lactose). `rayleigh_modulus = "shear"` uses G = E/(2(1+ν)) instead, as eq. 15 is written and as LAMMPS and
//! LIGGGHTS set-ups do ([`super::config::RayleighModulus`]).
use super::vec3::Vec3;

/// Rayleigh time of S2 eq. 15 (s).
pub fn rayleigh_time(radius: f64, density: f64, modulus: f64, poisson: f64) -> f64 {
    std::f64::consts::PI * radius * (density / modulus).sqrt() / (0.1631 * poisson + 0.8766)
}

/// One particle's half-kick: v += (F/m + g) Δt/2, ω += (τ/I) Δt/2 with `h` = Δt/2 (a fixed particle, 1/m = 0, is
/// untouched). `World::step` applies it inside its fused parallel passes.
#[inline]
#[allow(clippy::too_many_arguments)]
pub fn kick(v: &mut Vec3, w: &mut Vec3, force: Vec3, torque: Vec3, inv_mass: f64, inv_inertia: f64, g: Vec3, h: f64) {
    if inv_mass > 0.0 {
        *v += (force * inv_mass + g) * h;
        *w += torque * (inv_inertia * h);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn rayleigh_time_matches_the_model_md_illustration() {
        let dt_r = rayleigh_time(5e-4, 1540.0, 3.45e9, 0.33);
        assert!((dt_r - 1.128e-6).abs() < 0.005e-6, "dt_r = {dt_r:e}");
    }
}
