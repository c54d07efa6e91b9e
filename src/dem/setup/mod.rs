//! Turns a validated [`DemConfig`] into a ready [`World`]: shear rate (S2 eq. 14), time step (S2 eq. 15) with the
//! contact-time check, class counts, packing and initial velocities. The kneading-zone scene is built in
//! [`kneading`] from the same class counts, specs and time-step checks.
pub mod kneading;

use crate::dem::boundary::LeesEdwardsBox;
use crate::dem::config::{DampingModel, DemConfig, NormalModel, RunLength, SceneConfig, ShearRate};
use crate::dem::contact::mixing::{effective_youngs, hooke_stiffness};
use crate::dem::contact::{ContactModel, MaterialLaw, ParticleProps};
use crate::dem::error::DemError;
use crate::dem::integrate::rayleigh_time;
use crate::dem::packing::jittered_fcc;
use crate::dem::particles::{ParticleSpec, Particles};
use crate::dem::rng::Rng;
use crate::dem::vec3::Vec3;
use crate::dem::world::World;
use crate::events::EventSink;

/// A world plus the run plan derived from the configuration.
#[derive(Debug, Clone)]
pub struct Setup {
    pub world: World,
    /// Shear rate γ (1/s).
    pub shear_rate: f64,
    /// Rayleigh time dt_r (s) and the shortest binary contact time t_c (s) at the characteristic velocity.
    pub rayleigh_time: f64,
    pub contact_time: f64,
    /// Steps to run.
    pub steps: u64,
    pub particles_per_class: Vec<f64>,
    /// Particles wetted by the wetting zone (0 without one).
    pub wetted: usize,
}

/// Largest-remainder apportionment of `n` items to the fractions `f` (deterministic, sums to `n`).
pub fn apportion(n: usize, f: &[f64]) -> Vec<usize> {
    let raw: Vec<f64> = f.iter().map(|x| x * n as f64).collect();
    let mut counts: Vec<usize> = raw.iter().map(|x| x.floor() as usize).collect();
    let mut rest: Vec<usize> = (0..f.len()).collect();
    rest.sort_by(|&a, &b| {
        (raw[b] - raw[b].floor())
            .total_cmp(&(raw[a] - raw[a].floor()))
            .then(a.cmp(&b))
    });
    let missing = n.saturating_sub(counts.iter().sum());
    for &k in rest.iter().cycle().take(missing) {
        counts[k] += 1;
    }
    counts
}

/// Shear rate from the configuration: direct, or γ = γ* √(k_n/ρ_p) / d_p^{3/2} (S2 eq. 14) with k_n the LIGGGHTS
/// Hooke stiffness of two reference spheres at the characteristic velocity.
/// Particles per class filling `volume` at solid fraction φ (already multiplied in): N = φV/⟨v⟩ apportioned by the
/// classes' number fractions.
pub fn class_counts(classes: &[crate::dem::config::ParticleClass], solid_volume: f64) -> Vec<usize> {
    let vol = |d: f64| std::f64::consts::PI / 6.0 * d * d * d;
    let mean_volume: f64 = classes.iter().map(|c| c.number_fraction * vol(c.diameter_m)).sum();
    let n = (solid_volume / mean_volume).round().max(1.0) as usize;
    let fractions: Vec<f64> = classes.iter().map(|c| c.number_fraction).collect();
    apportion(n, &fractions)
}

/// Per-class particle specs: mass m = ρ_p (1 − ε) V + ρ_l L, modulus from the porosity correlation (S1 §1.2).
pub fn class_specs(
    pc: &crate::dem::config::ParticlesConfig,
    mc: &crate::dem::config::MaterialConfig,
) -> Vec<ParticleSpec> {
    let vol = |d: f64| std::f64::consts::PI / 6.0 * d * d * d;
    pc.classes
        .iter()
        .map(|c| ParticleSpec {
            id: 0,
            radius: 0.5 * c.diameter_m,
            mass: pc.density_kg_m3 * (1.0 - c.porosity) * vol(c.diameter_m) + pc.liquid_density_kg_m3 * c.liquid_m3,
            liquid: c.liquid_m3,
            porosity: c.porosity,
            youngs: mc.modulus_correlation.youngs(mc.youngs_modulus_pa, c.porosity),
            size_class: c.size_class,
            porosity_class: c.porosity_class,
        })
        .collect()
}

/// Refuses a time step that resolves the shortest binary contact time `t_c` with fewer than `required` steps.
pub fn check_steps_per_contact(t_c: f64, dt: f64, required: f64) -> Result<(), DemError> {
    let ratio = t_c / dt;
    if ratio < required {
        return Err(DemError::TimeStepTooCoarse {
            dt,
            contact_time: t_c,
            ratio,
            required,
        });
    }
    Ok(())
}

pub fn shear_rate(config: &DemConfig) -> f64 {
    let SceneConfig::ShearBox(b) = &config.scene else {
        return 0.0;
    };
    match b.shear {
        ShearRate::Rate { per_s } => per_s,
        ShearRate::GammaStar { gamma_star } => {
            let (p, m) = (&config.particles, &config.material);
            let d = p.diameter_m;
            let mass = p.density_kg_m3 * std::f64::consts::PI / 6.0 * d * d * d;
            let y = effective_youngs(m.youngs_modulus_pa, m.youngs_modulus_pa, m.poisson_ratio);
            let k_n = hooke_stiffness(y, 0.25 * d, 0.5 * mass, m.characteristic_velocity_m_s);
            gamma_star * (k_n / p.density_kg_m3).sqrt() / d.powf(1.5)
        }
    }
}

pub fn build(config: &DemConfig, sink: &mut dyn EventSink) -> Result<Setup, DemError> {
    config.validate().map_err(DemError::InvalidConfig)?;
    let sb = match &config.scene {
        SceneConfig::ShearBox(sb) => sb,
        SceneConfig::KneadingZone(kz) => return kneading::build(config, kz, sink),
    };
    let (pc, mc) = (&config.particles, &config.material);
    let (model, law) = contact_law(config)?;
    let d_p = pc.diameter_m;
    let length = Vec3::new(sb.length_x_dp * d_p, sb.length_y_dp * d_p, sb.length_z_dp * d_p);
    let gamma = shear_rate(config);

    let classes = &pc.classes;
    let counts = class_counts(classes, sb.solid_fraction * length.x * length.y * length.z);
    let n: usize = counts.iter().sum();
    let specs = class_specs(pc, mc);

    // Time step: S2 eq. 15 on the smallest radius and softest class, then the contact-time check.
    let r_min = specs.iter().map(|s| s.radius).fold(f64::INFINITY, f64::min);
    let e_min = specs.iter().map(|s| s.youngs).fold(f64::INFINITY, f64::min);
    let dt_r = rayleigh_time(
        r_min,
        pc.density_kg_m3,
        config.rayleigh_modulus.of(e_min, mc.poisson_ratio),
        mc.poisson_ratio,
    );
    let dt = config.dt_fraction * dt_r;
    let (_, t_c) = pair_contact_time(model, &law, &specs, &counts, mc.characteristic_velocity_m_s);
    check_steps_per_contact(t_c, dt, config.min_steps_per_contact)?;

    // Packing and initial velocities: linear shear profile plus Gaussian noise.
    let mut rng = Rng::seed(config.seed);
    let d_max = 2.0 * specs.iter().map(|s| s.radius).fold(0.0, f64::max);
    // A jittered lattice where it holds the sample (sites sized by the largest diameter); otherwise (wide size
    // distributions, e.g. a PBM refresh sample) random sequential addition, largest first.
    let mut class_of: Vec<usize> = counts
        .iter()
        .enumerate()
        .flat_map(|(k, &c)| std::iter::repeat_n(k, c))
        .collect();
    let shuffle = |class_of: &mut Vec<usize>, rng: &mut Rng| {
        for k in (1..class_of.len()).rev() {
            let r = rng.below(k + 1);
            class_of.swap(k, r);
        }
    };
    let positions = match jittered_fcc(length, n, d_max, &mut rng) {
        Ok(p) => {
            shuffle(&mut class_of, &mut rng);
            p
        }
        Err(DemError::PackingInfeasible { .. }) => {
            shuffle(&mut class_of, &mut rng);
            let radii: Vec<f64> = class_of.iter().map(|&k| specs[k].radius).collect();
            crate::dem::packing::random_sequential(Vec3::ZERO, length, [true; 3], &radii, &mut rng, |_, _| true)?
        }
        Err(e) => return Err(e),
    };
    let bx = LeesEdwardsBox::new(length, gamma);
    let mut particles = Particles::default();
    for (id, (x, &k)) in positions.iter().zip(&class_of).enumerate() {
        let noise = Vec3::new(rng.normal(), rng.normal(), rng.normal()) * sb.initial_noise_m_s;
        let spec = ParticleSpec {
            id: id as u64,
            ..specs[k]
        };
        particles.push(spec, *x, bx.mean_flow(*x) + noise, Vec3::ZERO);
    }

    let wetted =
        crate::dem::liquid::apply_wetting_zone(config.liquid.wetting_zone, &mut particles, length.to_array(), d_p);
    let steps = match config.run {
        RunLength::Steps { steps } => steps,
        RunLength::Time { duration_s } => (duration_s / dt).ceil() as u64,
        RunLength::Strain { strain } => {
            if gamma == 0.0 {
                0
            } else {
                (strain / (gamma.abs() * dt)).ceil() as u64
            }
        }
    };
    let skin = config.skin_fraction * d_max;
    let mut world = World::new(particles, bx, model, law, skin, dt, rng, sink)?;
    world.source = crate::dem::liquid::slab_source(config.liquid.wetting_zone, length.to_array(), d_p);
    Ok(Setup {
        world,
        shear_rate: gamma,
        rayleigh_time: dt_r,
        contact_time: t_c,
        steps,
        particles_per_class: counts.iter().map(|&c| c as f64).collect(),
        wetted,
    })
}

/// The pair properties of the classes present (count > 0) and the shortest binary contact time among all their
/// pairs at the characteristic velocity `v_c` (the time-step check of S2 §2.3.1: enough steps per contact).
pub fn pair_contact_time(
    model: ContactModel,
    law: &MaterialLaw,
    specs: &[ParticleSpec],
    counts: &[usize],
    v_c: f64,
) -> (Vec<ParticleProps>, f64) {
    let present: Vec<ParticleProps> = specs
        .iter()
        .zip(counts)
        .filter(|&(_, &c)| c > 0)
        .map(|(s, _)| ParticleProps {
            radius: s.radius,
            inv_mass: 1.0 / s.mass,
            youngs: s.youngs,
            liquid: 0.0,
        })
        .collect();
    let mut t_c = f64::INFINITY;
    for a in &present {
        for b in &present {
            t_c = t_c.min(binary_contact_time(model, &law.pair(a, b, v_c), v_c));
        }
    }
    (present, t_c)
}

/// The contact law of a configuration (its sub-models, with the liquid-bridge law for particle–particle contacts;
/// walls carry no liquid) and the material constants the pair coefficients mix, for both scenes.
pub fn contact_law(config: &DemConfig) -> Result<(ContactModel, MaterialLaw), DemError> {
    let mc = &config.material;
    let model = ContactModel::try_new(
        config.contact.normal,
        config.contact.damping,
        config.contact.tangential,
        config.contact.rolling,
    )?
    .with_bridge(config.liquid.bridge);
    let law = MaterialLaw {
        poisson: mc.poisson_ratio,
        restitution_dry: mc.restitution,
        friction: mc.friction,
        characteristic_velocity: mc.characteristic_velocity_m_s,
        restitution_correlation: mc.restitution_correlation,
    };
    Ok((model, law))
}

/// Binary contact time at approach speed `v`: S2 eq. 4–5, t_c = π/ω, ω = √(k_n/m* − η_n²/(4 m*²)), for the
/// linear law; the elastic Hertz time otherwise (the LIGGGHTS Hertz dashpot lengthens it slightly).
pub fn binary_contact_time(model: ContactModel, c: &crate::dem::contact::PairCoefficients, v: f64) -> f64 {
    match (model.normal, model.damping) {
        (NormalModel::Hooke, DampingModel::LinearRestitution) => {
            let eta = -2.0 * crate::dem::contact::damping::beta(c.restitution) * (c.m_eff * c.k_linear).sqrt();
            let w2 = c.k_linear / c.m_eff - eta * eta / (4.0 * c.m_eff * c.m_eff);
            if w2 > 0.0 {
                std::f64::consts::PI / w2.sqrt()
            } else {
                f64::INFINITY
            }
        }
        _ => model.normal.elastic_contact_time(c, v),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn apportion_is_exact_and_fair() {
        assert_eq!(apportion(10, &[0.5, 0.25, 0.25]), vec![5, 3, 2]);
        assert_eq!(apportion(7, &[1.0 / 3.0; 3]).iter().sum::<usize>(), 7);
        assert_eq!(apportion(1528, &[1.0]), vec![1528]);
    }
}
