//! Structure-of-arrays particle store: per-particle constants (id, radius, inverse mass and moment of inertia,
//! liquid volume, porosity, modulus, PBM classes) and the dynamic state (position, velocity, angular velocity,
//! force, torque), one `Vec` per field so the integrator streams through memory.
use super::contact::ParticleProps;
use super::vec3::Vec3;

/// Constant properties of one particle, used to add it to the store.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParticleSpec {
    pub id: u64,
    pub radius: f64,
    /// Mass (kg); `f64::INFINITY` makes the particle fixed (it neither moves nor rotates).
    pub mass: f64,
    pub liquid: f64,
    pub porosity: f64,
    /// Young's modulus after the porosity correlation (Pa).
    pub youngs: f64,
    pub size_class: u32,
    pub porosity_class: u32,
}

#[derive(Debug, Clone, PartialEq, Default)]
pub struct Particles {
    pub id: Vec<u64>,
    pub radius: Vec<f64>,
    pub inv_mass: Vec<f64>,
    /// 1/I with I = 2/5 m r² (solid sphere).
    pub inv_inertia: Vec<f64>,
    pub liquid: Vec<f64>,
    pub porosity: Vec<f64>,
    pub youngs: Vec<f64>,
    pub size_class: Vec<u32>,
    pub porosity_class: Vec<u32>,
    pub x: Vec<Vec3>,
    pub v: Vec<Vec3>,
    pub omega: Vec<Vec3>,
    pub force: Vec<Vec3>,
    pub torque: Vec<Vec3>,
}

impl Particles {
    pub fn len(&self) -> usize {
        self.id.len()
    }
    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }

    pub fn push(&mut self, s: ParticleSpec, x: Vec3, v: Vec3, omega: Vec3) {
        let inv_mass = if s.mass.is_finite() { 1.0 / s.mass } else { 0.0 };
        self.id.push(s.id);
        self.radius.push(s.radius);
        self.inv_mass.push(inv_mass);
        self.inv_inertia.push(inv_mass / (0.4 * s.radius * s.radius));
        self.liquid.push(s.liquid);
        self.porosity.push(s.porosity);
        self.youngs.push(s.youngs);
        self.size_class.push(s.size_class);
        self.porosity_class.push(s.porosity_class);
        self.x.push(x);
        self.v.push(v);
        self.omega.push(omega);
        self.force.push(Vec3::ZERO);
        self.torque.push(Vec3::ZERO);
    }

    pub fn props(&self, i: usize) -> ParticleProps {
        ParticleProps {
            radius: self.radius[i],
            inv_mass: self.inv_mass[i],
            youngs: self.youngs[i],
            liquid: self.liquid[i],
        }
    }

    pub fn mass(&self, i: usize) -> f64 {
        if self.inv_mass[i] > 0.0 {
            1.0 / self.inv_mass[i]
        } else {
            0.0
        }
    }

    pub fn max_radius(&self) -> f64 {
        self.radius.iter().copied().fold(0.0, f64::max)
    }

    /// Total solid (envelope) volume Σ 4/3 π r³ (m³).
    pub fn volume(&self) -> f64 {
        self.radius
            .iter()
            .map(|r| 4.0 / 3.0 * std::f64::consts::PI * r * r * r)
            .sum()
    }
}
