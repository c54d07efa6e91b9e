//! [`KneadingZoneConfig`]: the twin-screw kneading-zone scene (S2 §2.3.2, model.md §4.4/§6; Issue 6) — barrel
//! and screw dimensions, screw elements, speed, fill and wall source — with its validation.
//!
//! ConsiGma-25-like defaults (GEA ConsiGma-25: 25 mm co-rotating screws; assumptions stated, not from S1/S2):
//! screw diameter D = 25 mm, centre distance a = 20 mm (a/D = 0.8, usual for 25 mm pharmaceutical TSGs),
//! barrel bore radius 12.75 mm (0.25 mm tip clearance), kneading discs of thickness D/4 = 6.25 mm, one block of
//! six discs at 60° stagger, 100 rpm (S2), solid fraction 0.3 of the free volume.
use crate::core::Validator;

/// One screw element. Convention: both screws turn counter-clockwise about +z (ω > 0); a positive
/// `stagger_deg` (and every conveying pitch) conveys toward +z; 90° is the neutral kneading block.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum ScrewElement {
    /// A block of bilobal kneading discs, each rotated by `stagger_deg` from the previous one.
    Kneading {
        discs: u32,
        disc_thickness_m: f64,
        stagger_deg: f64,
    },
    /// A helical bilobal conveying element: the profile turns by 2π per `pitch_m` (lead) of axial length.
    Conveying { length_m: f64, pitch_m: f64 },
}

impl ScrewElement {
    pub fn length(&self) -> f64 {
        match *self {
            ScrewElement::Kneading {
                discs,
                disc_thickness_m,
                ..
            } => discs as f64 * disc_thickness_m,
            ScrewElement::Conveying { length_m, .. } => length_m,
        }
    }
}

/// Where the wall surfaces come from.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "source", rename_all = "snake_case", deny_unknown_fields)]
pub enum WallSource {
    /// Exact signed distances of the figure-eight barrel and the Erdmenger screws built from the parameters.
    Analytic,
    /// Triangulated surfaces (binary or ASCII STL, metres, lab frame at t = 0, z ∈ [0, L)); facet winding must
    /// make the right-hand normal point into the free (particle) space. The screws rotate about the analytic
    /// axes; the analytic element layout still tags events.
    Stl {
        barrel: String,
        screw_a: String,
        screw_b: String,
    },
}

#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct KneadingZoneConfig {
    /// Screw (tip) diameter D (m). Default 25 mm.
    pub screw_diameter_m: f64,
    /// Centre distance a of the screw axes (m). Default 20 mm.
    pub centre_distance_m: f64,
    /// Barrel bore radius R_b (m), > D/2. Default 12.75 mm. The Erdmenger profile is built for R_o = R_b and
    /// offset inward by the clearance R_b − D/2 (screw–screw gap twice that).
    pub barrel_radius_m: f64,
    /// Elements from z = 0 upward; their total length is the periodic section length.
    pub elements: Vec<ScrewElement>,
    pub screw_speed_rpm: f64,
    /// Particle volume / free volume (barrel minus screws) at the start.
    pub solid_fraction: f64,
    /// Standard deviation of the Gaussian initial velocity (m/s).
    pub initial_noise_m_s: f64,
    /// Gravity (m/s²); default −9.81 along y (screw axes horizontal, side by side along x).
    pub gravity_m_s2: [f64; 3],
    /// Young's modulus of the walls (Pa); default that of the particles in S2 Table 1 (one material type).
    pub wall_youngs_modulus_pa: f64,
    pub walls: WallSource,
}

impl Default for KneadingZoneConfig {
    fn default() -> Self {
        Self {
            screw_diameter_m: 25e-3,
            centre_distance_m: 20e-3,
            barrel_radius_m: 12.75e-3,
            elements: vec![ScrewElement::Kneading {
                discs: 6,
                disc_thickness_m: 6.25e-3,
                stagger_deg: 60.0,
            }],
            screw_speed_rpm: 100.0,
            solid_fraction: 0.3,
            initial_noise_m_s: 0.05,
            gravity_m_s2: [0.0, -9.81, 0.0],
            wall_youngs_modulus_pa: 3.45e9,
            walls: WallSource::Analytic,
        }
    }
}

impl KneadingZoneConfig {
    /// Adds issues under `scene.*`.
    pub fn validate_into(&self, v: &mut Validator) {
        v.range("scene.screw_diameter_m", self.screw_diameter_m, 1e-3, 1.0);
        let rb = self.barrel_radius_m;
        if !(rb > 0.5 * self.screw_diameter_m && rb < 0.6 * self.screw_diameter_m) {
            v.push(
                "scene.barrel_radius_m",
                format!(
                    "must lie in (D/2, 0.6 D) = ({}, {}), got {rb}",
                    0.5 * self.screw_diameter_m,
                    0.6 * self.screw_diameter_m
                ),
            );
        }
        let a = self.centre_distance_m;
        if !(a > std::f64::consts::SQRT_2 * rb && a < 2.0 * rb) {
            v.push(
                "scene.centre_distance_m",
                format!(
                    "must lie in (√2 R_b, 2 R_b) = ({}, {}) for a bilobal self-wiping profile, got {a}",
                    std::f64::consts::SQRT_2 * rb,
                    2.0 * rb
                ),
            );
        }
        if self.elements.is_empty() {
            v.push("scene.elements", "must list at least one screw element");
        }
        for (k, e) in self.elements.iter().enumerate() {
            match *e {
                ScrewElement::Kneading {
                    discs,
                    disc_thickness_m,
                    stagger_deg,
                } => {
                    v.count(&format!("scene.elements[{k}].discs"), discs as u64, 1, 1000);
                    v.range(
                        &format!("scene.elements[{k}].disc_thickness_m"),
                        disc_thickness_m,
                        1e-4,
                        1.0,
                    );
                    v.range(&format!("scene.elements[{k}].stagger_deg"), stagger_deg, -180.0, 180.0);
                }
                ScrewElement::Conveying { length_m, pitch_m } => {
                    v.range(&format!("scene.elements[{k}].length_m"), length_m, 1e-4, 10.0);
                    v.range(&format!("scene.elements[{k}].pitch_m"), pitch_m, 1e-3, 10.0);
                }
            }
        }
        v.range("scene.screw_speed_rpm", self.screw_speed_rpm, -1e5, 1e5);
        v.range("scene.solid_fraction", self.solid_fraction, 1e-6, 0.6);
        v.non_negative("scene.initial_noise_m_s", self.initial_noise_m_s);
        for (k, g) in self.gravity_m_s2.iter().enumerate() {
            v.range(&format!("scene.gravity_m_s2[{k}]"), *g, -1e4, 1e4);
        }
        v.range("scene.wall_youngs_modulus_pa", self.wall_youngs_modulus_pa, 1e3, 1e13);
        if let WallSource::Stl {
            barrel,
            screw_a,
            screw_b,
        } = &self.walls
        {
            for (name, path) in [("barrel", barrel), ("screw_a", screw_a), ("screw_b", screw_b)] {
                if path.is_empty() {
                    v.push(format!("scene.walls.{name}"), "must name an STL file");
                }
            }
        }
    }

    /// Total (periodic) section length (m).
    pub fn length(&self) -> f64 {
        self.elements.iter().map(ScrewElement::length).sum()
    }

    /// Angular speed ω = 2π rpm / 60 (rad/s).
    pub fn omega(&self) -> f64 {
        self.screw_speed_rpm * std::f64::consts::TAU / 60.0
    }
}
