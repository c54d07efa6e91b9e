//! [`DemConfig`]: every tunable of a DEM run with documented defaults (S2 Table 1 for the dry shear box), its
//! validation (key paths relative to the stage's params) and its cache key.
//!
//! This module only composes: each sub-configuration (contact laws, liquid, snapshots, engine, kneading-zone
//! geometry) owns its type and validates its own fields, and none imports `DemConfig` back. Checks that read
//! several sub-configurations at once live here ([`engine_compat`]).
mod engine_compat;

use crate::core::hash::{CacheKey, KeyHasher};
use crate::core::{ConfigIssue, Validator};
pub use engine_compat::engine_issues;

pub use super::contact::{
    BridgeModel, DampingModel, MikamiBridge, NormalModel, RestitutionCorrelation, RollingModel, TangentialModel,
};

/// Widest particle-to-reference diameter ratio a scene accepts. Neighbour cells are sized by the largest particle
/// and the time step by the smallest, so the cost of a mixture grows with its spread; a PBM refresh sample of a
/// granulator (feed powder agglomerates to granules) reaches ratios of 10–20.
pub const MAX_SIZE_RATIO: f64 = 30.0;

/// Top-level configuration of one DEM run.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DemConfig {
    pub scene: SceneConfig,
    pub particles: ParticlesConfig,
    pub material: MaterialConfig,
    pub contact: ContactConfig,
    /// Surface liquid, liquid bridges and the wetting zone (default: dry).
    pub liquid: super::liquid::LiquidConfig,
    /// Δt as a fraction of the Rayleigh time (S2 eq. 15). Default 0.2 (S2 §2.3.1).
    pub dt_fraction: f64,
    /// Modulus in the Rayleigh time: `"youngs"` (default; S2 feeds its Table 1 modulus, a Young's modulus,
    /// into eq. 15) or `"shear"` (G = E/(2(1 + ν)), the modulus eq. 15 names and LAMMPS/LIGGGHTS set-ups use;
    /// Δt is √(2(1 + ν)) ≈ 1.63× longer).
    pub rayleigh_modulus: RayleighModulus,
    /// Minimum number of steps per binary contact time; fewer is a validation error. Default 20.
    pub min_steps_per_contact: f64,
    /// Verlet skin as a fraction of the largest particle diameter. Default 0.2.
    pub skin_fraction: f64,
    pub run: RunLength,
    /// Interval between rows of the `dem_observables` table (s). Default 2e-6 s.
    pub output_interval_s: f64,
    /// Seed of the packing and thermal-noise generator.
    pub seed: u64,
    /// Emit collision events into the sink (false: the sink receives nothing).
    pub events: bool,
    /// Engine that runs the scene: `"embedded"` (default) or an external engine: `"lammps"` for the shear box,
    /// `"liggghts"` for the dry kneading zone (a table `{ name, mpi_procs, dump_every }` sets how it runs; see
    /// `crate::engines`).
    pub engine: super::engine::Engine,
    /// VTK snapshots for ParaView (`{ model = "none" }` default, `{ model = "every_steps", steps = N }`,
    /// `{ model = "times", times_s = [...] }`), written by the `dem` stage under `snapshots/`
    /// ([`super::snapshot`]).
    pub snapshots: super::snapshot::SnapshotSchedule,
    /// Write start/end PNG views (`renders/`; shear box: side and front views coloured by surface liquid;
    /// kneading zone: a cross-section coloured by bridge liquid). Default false.
    pub renders: bool,
}

impl Default for DemConfig {
    fn default() -> Self {
        Self {
            scene: SceneConfig::default(),
            particles: ParticlesConfig::default(),
            material: MaterialConfig::default(),
            contact: ContactConfig::default(),
            liquid: super::liquid::LiquidConfig::default(),
            dt_fraction: 0.2,
            rayleigh_modulus: RayleighModulus::Youngs,
            min_steps_per_contact: 20.0,
            skin_fraction: 0.2,
            run: RunLength::Strain { strain: 10.0 },
            output_interval_s: 2e-6,
            seed: 1,
            events: true,
            engine: super::engine::Engine::Embedded,
            snapshots: super::snapshot::SnapshotSchedule::None,
            renders: false,
        }
    }
}

/// The simulated scene. Only the Lees–Edwards shear box exists; a kneading-zone scene will be a new variant.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum SceneConfig {
    ShearBox(ShearBoxConfig),
    /// Twin-screw kneading zone (S2 §2.3.2; Issue 6), see [`super::geometry::KneadingZoneConfig`].
    KneadingZone(super::geometry::KneadingZoneConfig),
}

impl SceneConfig {
    /// Whether the scene has moving walls (then every snapshot gets its own wall surface).
    pub fn walls_move(&self) -> bool {
        matches!(self, SceneConfig::KneadingZone(_))
    }
}

impl Default for SceneConfig {
    fn default() -> Self {
        SceneConfig::ShearBox(ShearBoxConfig::default())
    }
}

/// Sheared periodic box (S2 §2.3.1, model.md §6.3). Axes: x = shear-gradient direction (Lees–Edwards planes
/// normal to x, as S2), y = spanwise/vorticity (as S2), z = flow direction; mean flow u_z = γ (x − L_x/2).
/// Lengths are in units of the reference diameter `particles.diameter_m`.
///
/// S2 states both "about 1500 particles" and "H/d_p = 20 (equal length and width)" at φ = 0.3–0.5; 20³ d_p³ at
/// φ = 0.4 would hold ~6100 particles, so the box must be thin in the third direction — the S2 abstract calls the
/// domain "quasi-two-dimensional". We take L_x = L_z = 20 d_p and L_y = 5 d_p: at φ = 0.4 this holds 1528
/// particles, and the particle count follows from φ as in S2 ("the exact number varied based on the fill ratio").
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ShearBoxConfig {
    pub length_x_dp: f64,
    pub length_y_dp: f64,
    pub length_z_dp: f64,
    /// Target solid volume fraction φ (≤ 0.74, the FCC limit; the lattice insertion reaches ~0.6 in practice).
    pub solid_fraction: f64,
    pub shear: ShearRate,
    /// Standard deviation of the Gaussian thermal velocity noise added to the linear shear profile (m/s).
    /// S2 Table 1 lists "initial particle velocity v_x, v_y = 1, 0.1 m/s" without a definition; we use 0.1 m/s.
    pub initial_noise_m_s: f64,
}

impl Default for ShearBoxConfig {
    fn default() -> Self {
        Self {
            length_x_dp: 20.0,
            length_y_dp: 5.0,
            length_z_dp: 20.0,
            solid_fraction: 0.4,
            shear: ShearRate::GammaStar { gamma_star: 1.0 },
            initial_noise_m_s: 0.1,
        }
    }
}

/// Shear rate, given directly or through S2 eq. 14, γ* = γ d_p^{3/2} / √(k_n/ρ_p), with k_n the LIGGGHTS Hooke
/// stiffness of two reference spheres at the characteristic velocity.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "by", rename_all = "snake_case", deny_unknown_fields)]
pub enum ShearRate {
    Rate { per_s: f64 },
    GammaStar { gamma_star: f64 },
}

/// Particle population: reference diameter, densities and the size/porosity/liquid classes.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ParticlesConfig {
    /// Reference diameter d_p (m) for box lengths and γ*. S2 Table 1: 1e-3 m.
    pub diameter_m: f64,
    /// Solid density ρ_p (kg/m³). S2 gives none; 1540 kg/m³ is α-lactose monohydrate (S2's material, after
    /// Perkins et al.), consistent with the model.md §6.1 illustration.
    pub density_kg_m3: f64,
    /// Liquid density for the mass of the surface liquid (kg/m³); water.
    pub liquid_density_kg_m3: f64,
    pub classes: Vec<ParticleClass>,
}

impl Default for ParticlesConfig {
    fn default() -> Self {
        Self {
            diameter_m: 1e-3,
            density_kg_m3: 1540.0,
            liquid_density_kg_m3: 1000.0,
            classes: vec![ParticleClass::default()],
        }
    }
}

/// One class of the particle population. Mass m = ρ_p (1 − ε) V + ρ_l L.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ParticleClass {
    pub diameter_m: f64,
    pub number_fraction: f64,
    /// Granule porosity ε (feeds the Young's-modulus correlation).
    pub porosity: f64,
    /// Surface liquid volume per particle (m³) (feeds the restitution correlation).
    pub liquid_m3: f64,
    /// PBM size class written into collision events.
    pub size_class: u32,
    /// PBM porosity class written into collision events.
    pub porosity_class: u32,
}

impl Default for ParticleClass {
    fn default() -> Self {
        Self {
            diameter_m: 1e-3,
            number_fraction: 1.0,
            porosity: 0.0,
            liquid_m3: 0.0,
            size_class: 0,
            porosity_class: 0,
        }
    }
}

/// Material parameters (S2 Table 1 defaults).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MaterialConfig {
    /// Young's modulus E0 of the non-porous material (Pa). S2 Table 1 "Young's modulus (G)" 3.45e9.
    pub youngs_modulus_pa: f64,
    /// Poisson ratio ν. S2 Table 1: 0.33.
    pub poisson_ratio: f64,
    /// Dry normal coefficient of restitution e_n. S2 Table 1: 0.9.
    pub restitution: f64,
    /// Sliding friction coefficient μ. S2 Table 1: 0.1.
    pub friction: f64,
    /// LIGGGHTS `characteristicVelocity` (m/s): sets the Hooke stiffness, γ* and the contact-time check.
    /// Default 1 m/s (the S2 Table 1 initial velocity scale).
    pub characteristic_velocity_m_s: f64,
    pub modulus_correlation: ModulusCorrelation,
    pub restitution_correlation: RestitutionCorrelation,
}

impl Default for MaterialConfig {
    fn default() -> Self {
        Self {
            youngs_modulus_pa: 3.45e9,
            poisson_ratio: 0.33,
            restitution: 0.9,
            friction: 0.1,
            characteristic_velocity_m_s: 1.0,
            modulus_correlation: ModulusCorrelation::None,
            restitution_correlation: RestitutionCorrelation::None,
        }
    }
}

/// Porosity dependence of the Young's modulus (S1 §1.2 "empirical correlations"; model.md §4.2).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum ModulusCorrelation {
    /// E = E0.
    None,
    /// Spriggs-type E = E0 exp(−b ε).
    Exponential { b: f64 },
}

impl ModulusCorrelation {
    pub fn youngs(self, e0: f64, porosity: f64) -> f64 {
        match self {
            ModulusCorrelation::None => e0,
            ModulusCorrelation::Exponential { b } => e0 * (-b * porosity).exp(),
        }
    }
}

/// Contact-law composition (see `contact` module docs).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ContactConfig {
    pub normal: NormalModel,
    pub damping: DampingModel,
    pub tangential: TangentialModel,
    pub rolling: RollingModel,
}

impl Default for ContactConfig {
    /// The S2 spring–dashpot–slider (eq. 1–6): Hooke + linear restitution dashpot + tangential history.
    fn default() -> Self {
        Self {
            normal: NormalModel::Hooke,
            damping: DampingModel::LinearRestitution,
            tangential: TangentialModel::History {
                tangential_damping: true,
            },
            rolling: RollingModel::None,
        }
    }
}

/// How long to run.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "by", rename_all = "snake_case", deny_unknown_fields)]
pub enum RunLength {
    Steps {
        steps: u64,
    },
    Time {
        duration_s: f64,
    },
    /// Total shear strain γ t.
    Strain {
        strain: f64,
    },
}

impl DemConfig {
    pub fn validate(&self) -> Result<(), Vec<ConfigIssue>> {
        let mut v = Validator::new();
        match &self.scene {
            SceneConfig::ShearBox(b) => {
                v.range("scene.length_x_dp", b.length_x_dp, 2.0, 1e4);
                v.range("scene.length_y_dp", b.length_y_dp, 2.0, 1e4);
                v.range("scene.length_z_dp", b.length_z_dp, 2.0, 1e4);
                v.range("scene.solid_fraction", b.solid_fraction, 1e-6, 0.74);
                match b.shear {
                    ShearRate::Rate { per_s } => v.range("scene.shear.per_s", per_s, -1e9, 1e9),
                    ShearRate::GammaStar { gamma_star } => v.range("scene.shear.gamma_star", gamma_star, -100.0, 100.0),
                }
                v.non_negative("scene.initial_noise_m_s", b.initial_noise_m_s);
            }
            SceneConfig::KneadingZone(k) => {
                k.validate_into(&mut v);
                if let RunLength::Strain { .. } = self.run {
                    v.push("run.by", "a kneading zone has no shear strain; use steps or time");
                }
            }
        }

        let p = &self.particles;
        v.positive("particles.diameter_m", p.diameter_m);
        v.positive("particles.density_kg_m3", p.density_kg_m3);
        v.non_negative("particles.liquid_density_kg_m3", p.liquid_density_kg_m3);
        if p.classes.is_empty() {
            v.push("particles.classes", "must list at least one class");
        }
        let mut sum = 0.0;
        for (k, c) in p.classes.iter().enumerate() {
            let path = |f: &str| format!("particles.classes[{k}].{f}");
            v.positive(&path("diameter_m"), c.diameter_m);
            v.range(&path("number_fraction"), c.number_fraction, 0.0, 1.0);
            v.range(&path("porosity"), c.porosity, 0.0, 0.95);
            v.non_negative(&path("liquid_m3"), c.liquid_m3);
            if c.diameter_m.is_finite() && p.diameter_m.is_finite() && c.diameter_m > MAX_SIZE_RATIO * p.diameter_m {
                v.push(
                    path("diameter_m"),
                    format!(
                        "must be <= {MAX_SIZE_RATIO} reference diameters ({:e} m), got {}",
                        MAX_SIZE_RATIO * p.diameter_m,
                        c.diameter_m
                    ),
                );
            }
            sum += c.number_fraction;
        }
        if !p.classes.is_empty() && (sum - 1.0).abs() > 1e-9 {
            v.push(
                "particles.classes",
                format!("number fractions must sum to 1, got {sum}"),
            );
        }

        let m = &self.material;
        v.range("material.youngs_modulus_pa", m.youngs_modulus_pa, 1e3, 1e13);
        v.range("material.poisson_ratio", m.poisson_ratio, 0.0, 0.5);
        v.range("material.restitution", m.restitution, 0.0, 1.0);
        v.range("material.friction", m.friction, 0.0, 10.0);
        v.positive("material.characteristic_velocity_m_s", m.characteristic_velocity_m_s);
        if let ModulusCorrelation::Exponential { b } = m.modulus_correlation {
            v.range("material.modulus_correlation.b", b, 0.0, 50.0);
        }
        m.restitution_correlation
            .validate("material.restitution_correlation", &mut v);
        if let Err(e) = super::contact::ContactModel::try_new(
            self.contact.normal,
            self.contact.damping,
            self.contact.tangential,
            self.contact.rolling,
        ) {
            v.push(
                "contact.damping",
                format!("{e}; use linear_restitution with hooke, hertz_restitution with hertz"),
            );
        }
        if let RollingModel::ConstantTorque { rolling_friction } = self.contact.rolling {
            v.range("contact.rolling.rolling_friction", rolling_friction, 0.0, 1.0);
        }

        v.open_range("dt_fraction", self.dt_fraction, 0.0, 1.0 + 1e-12);
        v.range("min_steps_per_contact", self.min_steps_per_contact, 1.0, 1e6);
        v.range("skin_fraction", self.skin_fraction, 0.01, 2.0);
        match self.run {
            RunLength::Steps { steps } => v.count("run.steps", steps, 1, 1_000_000_000),
            RunLength::Time { duration_s } => v.positive("run.duration_s", duration_s),
            RunLength::Strain { strain } => v.positive("run.strain", strain),
        }
        v.positive("output_interval_s", self.output_interval_s);
        engine_compat::validate_engine(self, &mut v);
        let box_length_dp = match &self.scene {
            SceneConfig::ShearBox(b) => Some([b.length_x_dp, b.length_y_dp, b.length_z_dp]),
            SceneConfig::KneadingZone(_) => None,
        };
        self.liquid.validate(box_length_dp, &mut v);
        self.snapshots.validate(&mut v);
        engine_compat::validate_external_outputs(self, &mut v);
        v.finish()
    }
}

impl CacheKey for DemConfig {
    fn hash_into(&self, h: &mut KeyHasher) {
        let Self {
            scene,
            particles,
            material,
            contact,
            liquid,
            dt_fraction,
            rayleigh_modulus,
            min_steps_per_contact,
            skin_fraction,
            run,
            output_interval_s,
            seed,
            events,
            engine,
            snapshots,
            renders,
        } = self;
        h.field("scene", scene)
            .field("particles", particles)
            .field("material", material)
            .field("contact", contact)
            .field("liquid", liquid)
            .field("dt_fraction", dt_fraction)
            .field("min_steps_per_contact", min_steps_per_contact)
            .field("skin_fraction", skin_fraction)
            .field("run", run)
            .field("output_interval_s", output_interval_s)
            .field("seed", seed)
            .field("events", events)
            .field("engine", engine)
            .field("snapshots", snapshots)
            .field("renders", renders);
        // Hashed only when not the default, so keys of runs made before the option existed stay valid.
        if *rayleigh_modulus != RayleighModulus::Youngs {
            h.field("rayleigh_modulus", rayleigh_modulus);
        }
    }
}

/// Which elastic modulus the Rayleigh time of S2 eq. 15 uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RayleighModulus {
    /// The configured Young's modulus E (conservative by √(2(1 + ν))).
    #[default]
    Youngs,
    /// The shear modulus G = E/(2(1 + ν)).
    Shear,
}

impl RayleighModulus {
    /// The modulus fed into eq. 15 for Young's modulus `e` and Poisson ratio `nu` (Pa).
    pub fn of(self, e: f64, nu: f64) -> f64 {
        match self {
            RayleighModulus::Youngs => e,
            RayleighModulus::Shear => e / (2.0 * (1.0 + nu)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_round_trip_through_toml() {
        let c = DemConfig::default();
        c.validate().unwrap();
        let s = toml::to_string(&c).unwrap();
        let back: DemConfig = toml::from_str(&s).unwrap();
        assert_eq!(back, c);
    }

    #[test]
    fn bad_values_name_their_key() {
        let mut c = DemConfig {
            dt_fraction: 0.0,
            ..Default::default()
        };
        c.particles.classes[0].number_fraction = 0.5;
        c.contact.normal = NormalModel::Hertz;
        let SceneConfig::ShearBox(b) = &mut c.scene else {
            unreachable!()
        };
        b.solid_fraction = 0.8;
        let issues = c.validate().unwrap_err();
        let paths: Vec<&str> = issues.iter().map(|i| i.path.as_str()).collect();
        for p in [
            "dt_fraction",
            "particles.classes",
            "contact.damping",
            "scene.solid_fraction",
        ] {
            assert!(paths.contains(&p), "{p} missing from {paths:?}");
        }
    }

    #[test]
    fn cache_key_sees_every_field() {
        let key = |c: &DemConfig| {
            let mut h = KeyHasher::new();
            c.hash_into(&mut h);
            h.finish()
        };
        let a = DemConfig::default();
        let mut b = a.clone();
        b.seed = 2;
        let mut c = a.clone();
        c.material.friction = 0.2;
        assert_ne!(key(&a), key(&b));
        assert_ne!(key(&a), key(&c));
        let mut d = a.clone();
        d.snapshots = crate::dem::snapshot::SnapshotSchedule::EverySteps { steps: 10 };
        let mut e = a.clone();
        e.renders = true;
        assert_ne!(key(&a), key(&d));
        assert_ne!(key(&a), key(&e));
        assert_eq!(key(&a), key(&a.clone()));
    }
}
