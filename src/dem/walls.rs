//! Particle–wall contacts of the kneading zone (Issue 6): the walls of [`TsgGeometry`] (0 barrel, 1 screw A,
//! 2 screw B) act on each particle through the same contact sub-models as particle pairs, the wall being a
//! sphere of infinite radius and mass (R* = r_i, m* = m_i, Y* from both moduli; LIGGGHTS `wall/gran`). The
//! relative contact-point velocity is v_i − (r_i ω_i) × n − v_w with the rotating-wall velocity v_w = ω ẑ × r
//! at the surface point (S2 §2.3.2: rotating screw meshes).
//!
//! Contact history lives in one slot per (particle, wall), so each particle–wall pair has at most one contact
//! (the closest surface point). Evaluation runs in parallel per particle into per-slot outputs; forces, ended
//! contacts (events, `wall = true`, `j` = wall index) and element statistics are gathered serially in (particle,
//! wall) order: bit-identical for any thread count. Also holds the per-element tallies behind `dem_elements`.
use rayon::prelude::*;

use super::contact::mixing::{effective_shear, effective_youngs, hooke_stiffness};
use super::contact::{
    ContactForce, ContactGeometry, ContactHistory, ContactModel, MaterialLaw, PairCoefficients, ParticleProps,
};
use super::contacts::{Ending, crossing_time};
use super::error::DemError;
use super::geometry::{TsgGeometry, WALLS};
use super::particles::Particles;
use super::vec3::Vec3;
use crate::events::{CollisionEvent, ElementKind, EventSink, Flow};

/// One live particle–wall contact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallContact {
    pub coeffs: PairCoefficients,
    pub history: ContactHistory,
    pub t_first: f64,
    pub v_n_first: f64,
    pub v_t_first: f64,
    pub liquid_i: f64,
    pub axial_position: f64,
    pub element: ElementKind,
    pub max_overlap: f64,
    pub max_force_n: f64,
}

/// What one particle–wall evaluation gives the wall pass.
#[derive(Debug, Clone, Copy)]
enum WallOut {
    Idle,
    Active(ContactForce),
    Ended(Ending),
}

/// Per-element running tallies (time averages over force evaluations).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ElementTally {
    /// Σ over evaluations and particles in the element of v_z (m/s).
    pub sum_vz: Vec<f64>,
    /// Σ over evaluations of the particle count in the element.
    pub particle_samples: Vec<u64>,
    /// Σ over evaluations of the count of particles of each DEM class in the element, `[element * classes + k]`
    /// (the per-class exposure that normalises element kernel tables).
    pub class_samples: Vec<u64>,
    pub pp_collisions: Vec<u64>,
    pub wall_collisions: Vec<u64>,
    pub evaluations: u64,
}

/// The walls, their contact table and the element tallies.
#[derive(Debug, Clone)]
pub struct WallSet {
    pub geometry: TsgGeometry,
    pub wall_youngs: f64,
    /// Slot `WALLS * i + w`.
    pub slots: Vec<Option<WallContact>>,
    pub tally: ElementTally,
    /// Free volume of the section (m³).
    pub free_volume: f64,
    /// Wall contacts ended since the start.
    pub ended: u64,
    /// DEM class of each particle, by particle id (empty: no per-class tally).
    pub class_of_id: Vec<u32>,
    /// Number of DEM classes.
    pub n_classes: usize,
    /// Slot `WALLS * i + w`: the last distance bound of a particle that was out of the wall's reach.
    far: Vec<FarBound>,
    /// Skip the query of a wall that [`FarBound`] proves out of reach (the default; the results are the same).
    pub skip_far: bool,
}

/// Margin (m) kept between a skipped wall's bounded distance and the contact reach, far above the round-off of
/// the exact distances it bounds.
const FAR_MARGIN_M: f64 = 1e-9;

/// A lower bound `distance` on the distance from `x` to a wall at time `t` ([`TsgGeometry::query_bounded`]), and
/// how fast that distance can fall as the wall turns (`spin`, m/s, [`TsgGeometry::spin_speed`] at `x`).
///
/// The distance to a solid is 1-Lipschitz in the point, and a screw turning at ω moves the body-frame image of a
/// fixed point at radius r by at most r ω Δt (the barrel does not move), so at (x′, t′) the wall is at least
/// `distance` − |x′ − x| − `spin`·|t′ − t| away: while that exceeds the reach (plus [`FAR_MARGIN_M`]) the query
/// would return `None` and is skipped. The bound stays valid however old it is, so it is never invalidated.
#[derive(Debug, Clone, Copy)]
pub(crate) struct FarBound {
    x: Vec3,
    t: f64,
    distance: f64,
    spin: f64,
}

impl Default for FarBound {
    fn default() -> Self {
        Self {
            x: Vec3::ZERO,
            t: 0.0,
            distance: f64::NEG_INFINITY,
            spin: 0.0,
        }
    }
}

impl FarBound {
    /// The bound of a query of wall `w` at (`x`, `t`) that found it out of reach with lower bound `distance`.
    pub(crate) fn new(g: &TsgGeometry, w: usize, x: Vec3, t: f64, distance: f64) -> Self {
        Self {
            x,
            t,
            distance,
            spin: g.spin_speed(w, x),
        }
    }

    /// True when the wall is proven farther than `reach` from `x` at `t`.
    #[inline]
    pub(crate) fn out_of_reach(&self, x: Vec3, t: f64, reach: f64) -> bool {
        let budget = self.distance - reach - FAR_MARGIN_M - self.spin * (t - self.t).abs();
        budget > 0.0 && (x - self.x).norm2() < budget * budget
    }
}

impl WallSet {
    pub fn new(geometry: TsgGeometry, wall_youngs: f64, n: usize, free_volume: f64) -> Self {
        let ne = geometry.elements.len();
        Self {
            geometry,
            wall_youngs,
            slots: vec![None; WALLS * n],
            tally: ElementTally {
                sum_vz: vec![0.0; ne],
                particle_samples: vec![0; ne],
                class_samples: Vec::new(),
                pp_collisions: vec![0; ne],
                wall_collisions: vec![0; ne],
                evaluations: 0,
            },
            free_volume,
            ended: 0,
            class_of_id: Vec::new(),
            n_classes: 0,
            far: vec![FarBound::default(); WALLS * n],
            skip_far: true,
        }
    }

    /// Number of (particle, wall) pairs holding a positive distance bound (the ones whose queries can be skipped).
    #[cfg(test)]
    pub(crate) fn far_bounds_known(&self) -> usize {
        self.far.iter().filter(|f| f.distance > 0.0).count()
    }

    /// Tallies each element's particles per DEM class (`class_of_id[id]` for particle `id`, `n_classes` classes).
    pub fn with_classes(mut self, class_of_id: Vec<u32>, n_classes: usize) -> Self {
        self.tally.class_samples = vec![0; self.geometry.elements.len() * n_classes];
        self.class_of_id = class_of_id;
        self.n_classes = n_classes;
        self
    }

    /// Element tag of a particle–particle contact that ended (counts it in its element).
    pub fn note_pair_end(&mut self, axial_position: f64) -> ElementKind {
        let e = self.geometry.element_at(axial_position);
        self.tally.pp_collisions[e] += 1;
        self.geometry.elements[e].kind
    }

    /// Pair coefficients of particle `i` against a wall: R* = r_i, m* = m_i.
    pub fn coefficients(&self, law: &MaterialLaw, pi: &ParticleProps, approach: f64) -> PairCoefficients {
        let y_eff = effective_youngs(pi.youngs, self.wall_youngs, law.poisson);
        let g_eff = effective_shear(pi.youngs, self.wall_youngs, law.poisson);
        let (r_eff, m_eff) = (pi.radius, 1.0 / pi.inv_mass);
        let wall = ParticleProps {
            radius: 1.0,
            inv_mass: 0.0,
            youngs: self.wall_youngs,
            liquid: 0.0,
        };
        PairCoefficients {
            y_eff,
            g_eff,
            r_eff,
            m_eff,
            restitution: law.restitution(pi, &wall, m_eff, r_eff, approach),
            friction: law.friction,
            k_linear: hooke_stiffness(y_eff, r_eff, m_eff, law.characteristic_velocity),
        }
    }

    fn event(&self, c: &WallContact, p: &Particles, i: usize, w: usize, end: &Ending, open: bool) -> CollisionEvent {
        CollisionEvent {
            i: p.id[i],
            j: w as u64,
            wall: true,
            radius_i: p.radius[i],
            size_class_i: p.size_class[i],
            porosity_class_i: p.porosity_class[i],
            porosity_i: p.porosity[i],
            liquid_i: c.liquid_i,
            t_first: c.t_first,
            duration: end.t_end - c.t_first,
            v_n_first: c.v_n_first,
            v_t_first: c.v_t_first,
            v_n_sep: end.v_n_sep,
            max_overlap: c.max_overlap,
            max_force_n: c.max_force_n,
            bridge_ruptured: end.bridge_ruptured,
            axial_position: c.axial_position,
            element: c.element,
            open_at_end: open,
            ..Default::default()
        }
    }

    /// Emits one `open_at_end` event per live wall contact, in slot order.
    pub fn flush_open(&self, p: &Particles, t: f64, sink: &mut dyn EventSink) -> Result<u64, DemError> {
        let mut n = 0;
        let end = Ending {
            t_end: t,
            v_n_sep: 0.0,
            bridge_ruptured: false,
        };
        for (s, slot) in self.slots.iter().enumerate() {
            if let Some(c) = slot {
                if sink.record(&self.event(c, p, s / WALLS, s % WALLS, &end, true))? == Flow::Stop {
                    break;
                }
                n += 1;
            }
        }
        Ok(n)
    }
}

/// One particle against one wall. Touches only its own slot.
#[allow(clippy::too_many_arguments)]
fn evaluate_wall(
    ws: &WallSet,
    p: &Particles,
    model: &ContactModel,
    law: &MaterialLaw,
    t: f64,
    dt: f64,
    i: usize,
    w: usize,
    slot: &mut Option<WallContact>,
    far: &mut FarBound,
) -> WallOut {
    let (r, x) = (p.radius[i], p.x[i]);
    let reach = r + model.interaction_range();
    if slot.is_none() && ws.skip_far && far.out_of_reach(x, t, reach) {
        return WallOut::Idle;
    }
    let s = match ws.geometry.query_bounded(w, x, t, reach) {
        Ok(s) => s,
        Err(distance) => {
            *far = FarBound::new(&ws.geometry, w, x, t, distance);
            return match slot {
                Some(_) => WallOut::Ended(Ending {
                    t_end: t,
                    v_n_sep: 0.0,
                    bridge_ruptured: false,
                }),
                None => WallOut::Idle,
            };
        }
    };
    let n = s.normal;
    let v_rel = p.v[i] - s.velocity - (p.omega[i] * r).cross(n);
    let v_n = v_rel.dot(n);
    let wall_omega = if w == 0 {
        Vec3::ZERO
    } else {
        Vec3::new(0.0, 0.0, ws.geometry.omega)
    };
    let g = ContactGeometry {
        normal: n,
        distance: s.distance,
        overlap: r - s.distance,
        radius_i: r,
        radius_j: 0.0,
        v_n,
        v_t: v_rel - n * v_n,
        omega_rel: p.omega[i] - wall_omega,
    };
    let live = model.liveness(&g, slot.as_ref().map(|c| &c.history));
    if !live.active {
        return match slot {
            Some(_) => WallOut::Ended(Ending {
                t_end: crossing_time(t, dt, live.end_gap, g.v_n),
                v_n_sep: g.v_n,
                bridge_ruptured: live.bridged,
            }),
            None => WallOut::Idle,
        };
    }
    let c = slot.get_or_insert_with(|| {
        let z = s.point.z.rem_euclid(ws.geometry.length);
        WallContact {
            coeffs: ws.coefficients(law, &p.props(i), -g.v_n),
            history: ContactHistory::default(),
            t_first: crossing_time(t, dt, g.overlap, -g.v_n),
            v_n_first: -g.v_n,
            v_t_first: g.v_t.norm(),
            liquid_i: p.liquid[i],
            axial_position: z,
            element: ws.geometry.element_kind_at(z),
            max_overlap: 0.0,
            max_force_n: 0.0,
        }
    });
    // Walls never form bridges (`form_bridge` is not called), so the wall's liquid is irrelevant.
    let f = model.evaluate(&c.coeffs, &g, p.inv_inertia[i], [p.liquid[i], 0.0], dt, &mut c.history);
    c.max_overlap = c.max_overlap.max(g.overlap);
    c.max_force_n = c.max_force_n.max(f.f_n.abs());
    WallOut::Active(f)
}

/// Adds the wall forces and torques to `p` (after the pair forces), updates the element tallies and emits the
/// events of ended wall contacts (when `emit`). Called from `World::compute_forces`.
#[allow(clippy::too_many_arguments)]
pub fn apply(
    ws: &mut WallSet,
    p: &mut Particles,
    model: &ContactModel,
    law: &MaterialLaw,
    t: f64,
    dt: f64,
    sink: &mut dyn EventSink,
    emit: bool,
) -> Result<Flow, DemError> {
    let n = p.len();
    if ws.slots.len() != WALLS * n {
        ws.slots.resize(WALLS * n, None);
    }
    let mut slots = std::mem::take(&mut ws.slots);
    let mut far = std::mem::take(&mut ws.far);
    if far.len() != WALLS * n {
        far.clear();
        far.resize(WALLS * n, FarBound::default());
    }
    // Each particle adds its wall forces to its own pair force in wall order (the same sums as a serial pass)
    // and hands back its ended contacts, in slot order. Forces and torques are out of `p` during the pass:
    // `evaluate_wall` reads positions, velocities and properties only.
    let (mut force, mut torque) = (std::mem::take(&mut p.force), std::mem::take(&mut p.torque));
    let ended: Vec<(usize, Ending)> = {
        let (pr, wsr) = (&*p, &*ws);
        slots
            .par_chunks_mut(WALLS)
            .zip(far.par_chunks_mut(WALLS))
            .zip(force.par_iter_mut().zip(torque.par_iter_mut()))
            .enumerate()
            .flat_map_iter(|(i, ((sl, fb), (f, tq)))| {
                let mut ends = [None; WALLS];
                if pr.inv_mass[i] > 0.0 {
                    for w in 0..WALLS {
                        match evaluate_wall(wsr, pr, model, law, t, dt, i, w, &mut sl[w], &mut fb[w]) {
                            WallOut::Idle => {}
                            WallOut::Active(c) => {
                                *f += c.force_i;
                                *tq += c.torque_i;
                            }
                            WallOut::Ended(end) => ends[w] = Some((WALLS * i + w, end)),
                        }
                    }
                }
                ends.into_iter().flatten()
            })
            .collect()
    };
    (p.force, p.torque) = (force, torque);
    ws.slots = slots;
    ws.far = far;
    let mut flow = Flow::Continue;
    for (s, end) in ended {
        ws.ended += 1;
        if let Some(c) = ws.slots[s].take() {
            let e = ws.geometry.element_at(c.axial_position);
            ws.tally.wall_collisions[e] += 1;
            if emit && flow == Flow::Continue {
                flow = sink.record(&ws.event(&c, p, s / WALLS, s % WALLS, &end, false))?;
            }
        }
    }
    ws.tally.evaluations += 1;
    let nc = ws.n_classes;
    for i in 0..n {
        let e = ws.geometry.element_at(p.x[i].z);
        ws.tally.sum_vz[e] += p.v[i].z;
        ws.tally.particle_samples[e] += 1;
        if let Some(&k) = ws.class_of_id.get(p.id[i] as usize) {
            ws.tally.class_samples[e * nc + k as usize] += 1;
        }
    }
    Ok(flow)
}
