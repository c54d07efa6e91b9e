//! Wet DEM configuration (S2 §2.2–2.3.1, model.md §6.2–6.3): the bridge law, the wetting-zone initial condition
//! and its optional source. The liquid on a running world (inventory, observables) is [`super::liquid_state`].
//!
//! Wetting zone: a slab of width WZ (in d_p) centred in the box, normal to `axis`; every particle whose centre
//! lies in it carries the surface liquid L = Q_lod · (π/6) d³ (S2 eq. 10 read per particle: Q_lod is the liquid
//! volume per wetted-particle volume, so Σ L = Q_lod · V_p · n_p,liq); all other particles are dry. S2 Table 1's
//! film ε = h_0/r_eff = 1e-2 with L_p,0 = π d_p² h_0 (units fixed, model.md §6.2) would give L = 0.03 V_p, 40×
//! the Q_lod = 7.5e-4 that S2 sweeps, so the two cannot both hold; we follow eq. 10 (the swept quantity) and
//! report the implied film h = L/(π d²) (1.25e-7 m, h/r = 2.5e-4 at Q_lod = 7.5e-4, d = 1 mm). The liquid mass
//! is not added to the particle mass (ρ_l L/(ρ_p V) = 5e-4).
use super::contact::BridgeModel;
use super::particles::Particles;
use crate::core::Validator;

/// Liquid on the particles and the bridge law.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LiquidConfig {
    pub bridge: BridgeModel,
    pub wetting_zone: WettingZone,
}

impl Default for LiquidConfig {
    fn default() -> Self {
        Self {
            bridge: BridgeModel::None,
            wetting_zone: WettingZone::None,
        }
    }
}

/// Initial liquid distribution.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum WettingZone {
    /// Every particle keeps its class liquid (`particles.classes[].liquid_m3`).
    None,
    /// Central slab of width `width_dp` d_p normal to `axis` (0 = x, the shear gradient; 1 = y; 2 = z) whose
    /// particles carry L = Q_lod (π/6) d³; all others dry. `supply` says whether that is a one-off initial
    /// condition (`"once"`, default) or a source that keeps every particle inside the slab at L (`"source"`).
    Slab {
        axis: usize,
        width_dp: f64,
        liquid_loading: f64,
        /// `"once"` (default) or `"source"`.
        #[serde(default, skip_serializing_if = "LiquidSupply::is_once")]
        supply: LiquidSupply,
    },
}

/// How the wetting zone supplies liquid. S2 §2.3.1 says "the liquid content of the particles in this zone was
/// fixed, while keeping other particles dry", which reads either as an initial condition or as a zone held at
/// its liquid content; both are offered.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LiquidSupply {
    /// The particles inside the slab at t_0 are wetted once.
    #[default]
    Once,
    /// After every step, each particle whose centre is inside the slab is topped up to L (never drained).
    Source,
}

impl LiquidSupply {
    pub fn is_once(&self) -> bool {
        *self == LiquidSupply::Once
    }
}

/// A wetting slab held at its liquid content ([`LiquidSupply::Source`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlabSource {
    pub axis: usize,
    pub mid: f64,
    pub half_width: f64,
    pub liquid_loading: f64,
    /// Liquid added by the source since it started (m³).
    pub added: f64,
}

impl SlabSource {
    /// Tops every particle inside the slab up to L = Q_lod (4/3) π r³, serially in store order.
    pub fn apply(&mut self, p: &mut Particles) {
        for i in 0..p.len() {
            let x = p.x[i].to_array()[self.axis];
            if (x - self.mid).abs() < self.half_width {
                let r = p.radius[i];
                let target = self.liquid_loading * 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
                if p.liquid[i] < target {
                    self.added += target - p.liquid[i];
                    p.liquid[i] = target;
                }
            }
        }
    }
}

/// The source of a zone, when its supply is [`LiquidSupply::Source`].
pub fn slab_source(zone: WettingZone, length: [f64; 3], d_p: f64) -> Option<SlabSource> {
    match zone {
        WettingZone::Slab {
            axis,
            width_dp,
            liquid_loading,
            supply: LiquidSupply::Source,
        } => Some(SlabSource {
            axis,
            mid: 0.5 * length[axis],
            half_width: 0.5 * width_dp * d_p,
            liquid_loading,
            added: 0.0,
        }),
        _ => None,
    }
}

impl LiquidConfig {
    /// Validates the `liquid` section (key paths under `liquid.`); `box_length_dp` is the shear box's edge
    /// lengths in d_p (`None` for other scenes, which have no wetting slab).
    pub fn validate(&self, box_length_dp: Option<[f64; 3]>, v: &mut Validator) {
        if let BridgeModel::Mikami(b) = self.bridge {
            v.positive("liquid.bridge.surface_tension_n_m", b.surface_tension_n_m);
            v.positive("liquid.bridge.viscosity_pa_s", b.viscosity_pa_s);
            v.range("liquid.bridge.contact_angle_rad", b.contact_angle_rad, 0.0, 1.5);
            v.range("liquid.bridge.transfer_coefficient", b.transfer_coefficient, 1e-6, 1e3);
            v.range("liquid.bridge.min_gap_fraction", b.min_gap_fraction, 1e-6, 1.0);
        }
        if let WettingZone::Slab {
            axis,
            width_dp,
            liquid_loading,
            ..
        } = self.wetting_zone
        {
            let Some(len) = box_length_dp else {
                v.push(
                    "liquid.wetting_zone",
                    "a wetting-zone slab is defined for the shear-box scene only",
                );
                return;
            };
            if axis > 2 {
                v.push("liquid.wetting_zone.axis", format!("must be 0, 1 or 2, got {axis}"));
            } else {
                v.range("liquid.wetting_zone.width_dp", width_dp, 1e-3, len[axis]);
            }
            v.range("liquid.wetting_zone.liquid_loading", liquid_loading, 0.0, 0.5);
        }
    }
}

/// Applies the wetting zone to a freshly packed store; returns the number of wetted particles.
pub fn apply_wetting_zone(zone: WettingZone, p: &mut Particles, length: [f64; 3], d_p: f64) -> usize {
    let WettingZone::Slab {
        axis,
        width_dp,
        liquid_loading,
        ..
    } = zone
    else {
        return 0;
    };
    let (mid, half) = (0.5 * length[axis], 0.5 * width_dp * d_p);
    let mut n = 0;
    for i in 0..p.len() {
        let x = p.x[i].to_array()[axis];
        let r = p.radius[i];
        p.liquid[i] = if (x - mid).abs() < half {
            n += 1;
            liquid_loading * 4.0 / 3.0 * std::f64::consts::PI * r * r * r
        } else {
            0.0
        };
    }
    n
}
