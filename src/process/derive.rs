//! From a [`ProcessSpec`] to solver inputs: feed and liquid rates in SI, one PBM compartment per screw element
//! (residence time and hold-up volume from a fill-level model), and the DEM's periodic section and fill.
//!
//! Fill-level model, in the spirit of the filling ratio of 1-D twin-screw models (Eitzlmayr et al. 2014, *Int. J.
//! Pharm.* 474, 157–176: a partly filled element carries the throughput at its drag capacity, a full one is
//! pressure-driven); the per-element velocities below are this module's assumptions, to be calibrated against a
//! residence-time measurement or replaced by the DEM's axial velocities. Each element has the free cross-section
//! A_f of the barrel minus both screws (the same midpoint-grid integral the DEM uses for its solid fraction) and a
//! drag velocity v_d, the axial advance per revolution times n:
//! - conveying element of lead p: v_d = p n;
//! - forward kneading block of disc width w and stagger θ (0 < θ < 90°): a helix of lead (360°/θ) w whose
//!   interrupted flights pump the share (1 − θ/90°) of a full flight, v_d = (360°/θ) w n (1 − θ/90°);
//! - neutral (θ = 90°) and reverse (θ > 90° or < 0) blocks convey nothing by drag: they run full.
//!
//! The bed moves at v = η v_d (η = `conveying_efficiency`). An element of length L passing the feed's envelope
//! volume rate Q_e = ṁ / (ρ_s (1 − ε_feed)) is filled to f = min(1, Q_e / (φ_b A_f v)) (φ_b = `granule_packing`,
//! the envelope packing of a full element), holds φ_b f A_f L of granule envelope and so has the mean residence
//! time τ = φ_b f A_f L / Q_e (= L / v below full fill). The PBM compartment's hold-up volume is the free volume
//! A_f L; its steady content (feed × τ) is then an envelope packing of φ_b f, the solid fraction the DEM runs at.
use super::{Basis, FeedPsd, ProcessElement, ProcessSpec};
use crate::dem::geometry::{KneadingZoneConfig, ScrewElement, TsgGeometry};
use crate::pbm::config::{CompartmentConfig, CompartmentElement, ConstantLiquidAddition, Distribution};
use serde::{Deserialize, Serialize};

/// Grid spacing of the free-area integral (m), as in the DEM's kneading-zone set-up.
const AREA_GRID_M: f64 = 0.1e-3;

/// One screw element with its derived operating point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DerivedElement {
    /// Compartment label, e.g. "kneading 1".
    pub name: String,
    /// `conveying` or `kneading`.
    pub element: String,
    pub length_m: f64,
    /// Free volume A_f L (m³): the PBM compartment's hold-up volume.
    pub free_volume_m3: f64,
    /// Drag velocity v_d (m/s).
    pub drag_velocity_m_s: f64,
    /// Bed velocity η v_d (m/s).
    pub axial_velocity_m_s: f64,
    /// Fill level f in [0, 1].
    pub fill: f64,
    pub residence_time_s: f64,
    /// Solid hold-up ṁ τ (kg).
    pub holdup_kg: f64,
    pub rate_scale: f64,
}

/// Everything derived from `[process]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Derived {
    pub feed_rate_kg_h: f64,
    pub screw_speed_rpm: f64,
    pub liquid_to_solid: f64,
    pub solid_density_kg_m3: f64,
    pub liquid_density_kg_m3: f64,
    /// Solid volume rate ṁ/ρ_s (m³/s): the PBM feed's `solid_volume_m3`.
    pub solid_rate_m3_s: f64,
    /// Binder rate (L/S) ṁ/ρ_l (m³/s): the PBM liquid addition's `rate_m3_s`.
    pub liquid_rate_m3_s: f64,
    /// Feed envelope volume rate Q_e (m³/s).
    pub envelope_rate_m3_s: f64,
    /// Specific feed load ṁ/n (g per screw revolution).
    pub specific_feed_load_g_rev: f64,
    /// Dimensionless feed load ṁ / (ρ_s n D³).
    pub feed_number: f64,
    /// Free cross-section A_f (m²).
    pub free_area_m2: f64,
    pub screw_diameter_m: f64,
    pub centre_distance_m: f64,
    pub barrel_radius_m: f64,
    /// 1-based index of the liquid port's compartment.
    pub liquid_port_compartment: usize,
    pub elements: Vec<DerivedElement>,
    /// Mean residence time over the screw Σ τ (s).
    pub total_residence_time_s: f64,
    /// The DEM section (1-based screw indices) and its elements.
    pub dem_element_indices: Vec<usize>,
    pub dem_elements: Vec<ScrewElement>,
    /// DEM solid fraction of the free volume: φ_b × the length-weighted fill of the DEM's elements.
    pub dem_solid_fraction: f64,
    pub feed: Distribution,
}

impl Derived {
    /// The PBM compartments, one per screw element, feed end first.
    pub fn compartments(&self) -> Vec<CompartmentConfig> {
        self.elements
            .iter()
            .map(|e| CompartmentConfig {
                name: e.name.clone(),
                residence_time_s: e.residence_time_s,
                holdup_volume_m3: e.free_volume_m3,
                aggregation_scale: e.rate_scale,
                breakage_scale: e.rate_scale,
                consolidation_scale: e.rate_scale,
                element: if e.element == "kneading" {
                    CompartmentElement::Kneading
                } else {
                    CompartmentElement::Conveying
                },
                length_m: e.length_m,
            })
            .collect()
    }

    /// Liquid added at the port's compartment from t = 0 to `end_s`.
    pub fn liquid_addition(&self, end_s: f64) -> ConstantLiquidAddition {
        ConstantLiquidAddition {
            compartment: self.liquid_port_compartment,
            start_s: 0.0,
            end_s,
            rate_m3_s: self.liquid_rate_m3_s,
        }
    }
}

/// Drag velocity v_d of one element at n rev/s (module docs).
pub fn drag_velocity(e: &ProcessElement, rev_per_s: f64) -> f64 {
    match *e {
        ProcessElement::Conveying { pitch_m, .. } => pitch_m * rev_per_s,
        ProcessElement::Kneading {
            disc_width_m,
            stagger_deg,
            ..
        } => {
            if stagger_deg > 0.0 && stagger_deg < 90.0 {
                360.0 / stagger_deg * disc_width_m * rev_per_s * (1.0 - stagger_deg / 90.0)
            } else {
                0.0
            }
        }
    }
}

fn dem_element(e: &ProcessElement) -> ScrewElement {
    match *e {
        ProcessElement::Conveying { length_m, pitch_m, .. } => ScrewElement::Conveying { length_m, pitch_m },
        ProcessElement::Kneading {
            discs,
            disc_width_m,
            stagger_deg,
            ..
        } => ScrewElement::Kneading {
            discs,
            disc_thickness_m: disc_width_m,
            stagger_deg,
        },
    }
}

/// Free cross-section of the barrel minus both screws (m²), as the DEM computes it.
pub fn free_area(screw_diameter: f64, centre_distance: f64, barrel_radius: f64) -> Option<f64> {
    let kz = KneadingZoneConfig {
        screw_diameter_m: screw_diameter,
        centre_distance_m: centre_distance,
        barrel_radius_m: barrel_radius,
        elements: vec![ScrewElement::Kneading {
            discs: 1,
            disc_thickness_m: 1e-3,
            stagger_deg: 90.0,
        }],
        ..KneadingZoneConfig::default()
    };
    let (_, _, centre) = crate::dem::setup::kneading::box_layout(&kz);
    let g = TsgGeometry::new(&kz, centre)?;
    Some(g.free_area(0.5e-3, AREA_GRID_M))
}

/// Derives the solver inputs; `spec` must have passed [`ProcessSpec::validate`].
pub fn derive(spec: &ProcessSpec) -> Option<Derived> {
    let (d, a, rb) = (
        spec.screw_diameter(),
        spec.centre_distance(),
        0.5 * spec.barrel_diameter_m,
    );
    let area = free_area(d, a, rb)?;
    let mdot = spec.feed_rate_kg_h / 3600.0;
    let rev_per_s = spec.screw_speed_rpm / 60.0;
    let solid_rate = mdot / spec.solid_density_kg_m3;
    let (feed_porosity, feed) = feed_distribution(&spec.feed, solid_rate);
    let q_env = solid_rate / (1.0 - feed_porosity);
    let phi = spec.granule_packing;
    let mut counts: Vec<(&str, usize)> = Vec::new();
    let elements: Vec<DerivedElement> = spec
        .screw
        .iter()
        .map(|e| {
            let t = e.type_name();
            let k = match counts.iter_mut().find(|c| c.0 == t) {
                Some(c) => {
                    c.1 += 1;
                    c.1
                }
                None => {
                    counts.push((t, 1));
                    1
                }
            };
            let vd = drag_velocity(e, rev_per_s);
            let v = spec.conveying_efficiency * vd;
            let fill = if v > 0.0 {
                (q_env / (phi * area * v)).min(1.0)
            } else {
                1.0
            };
            let tau = phi * fill * area * e.length() / q_env;
            DerivedElement {
                name: format!("{t} {k}"),
                element: t.to_string(),
                length_m: e.length(),
                free_volume_m3: area * e.length(),
                drag_velocity_m_s: vd,
                axial_velocity_m_s: v,
                fill,
                residence_time_s: tau,
                holdup_kg: mdot * tau,
                rate_scale: e.rate_scale(),
            }
        })
        .collect();
    let dem_idx = spec.dem_element_indices();
    let dem_len: f64 = dem_idx.iter().map(|&i| elements[i - 1].length_m).sum();
    let dem_fill = dem_idx
        .iter()
        .map(|&i| elements[i - 1].fill * elements[i - 1].length_m)
        .sum::<f64>()
        / dem_len;
    Some(Derived {
        feed_rate_kg_h: spec.feed_rate_kg_h,
        screw_speed_rpm: spec.screw_speed_rpm,
        liquid_to_solid: spec.liquid_to_solid,
        solid_density_kg_m3: spec.solid_density_kg_m3,
        liquid_density_kg_m3: spec.liquid_density_kg_m3,
        solid_rate_m3_s: solid_rate,
        liquid_rate_m3_s: spec.liquid_to_solid * mdot / spec.liquid_density_kg_m3,
        envelope_rate_m3_s: q_env,
        specific_feed_load_g_rev: 1e3 * mdot / rev_per_s,
        feed_number: mdot / (spec.solid_density_kg_m3 * rev_per_s * d.powi(3)),
        free_area_m2: area,
        screw_diameter_m: d,
        centre_distance_m: a,
        barrel_radius_m: rb,
        liquid_port_compartment: spec.liquid_port_element,
        total_residence_time_s: elements.iter().map(|e| e.residence_time_s).sum(),
        elements,
        dem_elements: dem_idx.iter().map(|&i| dem_element(&spec.screw[i - 1])).collect(),
        dem_element_indices: dem_idx,
        dem_solid_fraction: phi * dem_fill,
        feed,
    })
}

/// The PBM feed (amounts per second) and its porosity.
fn feed_distribution(psd: &FeedPsd, solid_rate: f64) -> (f64, Distribution) {
    match psd {
        FeedPsd::Lognormal {
            basis,
            median_diameter_m,
            geometric_std,
            porosity,
            liquid_to_solid,
        } => {
            // Hatch–Choate: the volume median exceeds the number median by exp(3 ln² σ_g).
            let d_n50 = match basis {
                Basis::Number => *median_diameter_m,
                Basis::Volume => median_diameter_m * (-3.0 * geometric_std.ln().powi(2)).exp(),
            };
            (
                *porosity,
                Distribution::Lognormal {
                    solid_volume_m3: solid_rate,
                    median_diameter_m: d_n50,
                    geometric_std: *geometric_std,
                    porosity: *porosity,
                    liquid_to_solid: *liquid_to_solid,
                },
            )
        }
        FeedPsd::Table {
            diameter_edges_m,
            mass_fractions,
            porosity,
            liquid_to_solid,
        } => (
            *porosity,
            Distribution::Table {
                solid_volume_m3: solid_rate,
                diameter_edges_m: diameter_edges_m.clone(),
                mass_fractions: mass_fractions.clone(),
                porosity: *porosity,
                liquid_to_solid: *liquid_to_solid,
            },
        ),
    }
}

#[cfg(test)]
mod tests;
