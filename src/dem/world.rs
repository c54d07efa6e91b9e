//! [`World`]: the particle store, the sheared box, the contact law, the neighbour list with its contact table,
//! and one velocity-Verlet step.
//!
//! Determinism: the pair list is sorted by (i, j); every pair is evaluated independently in parallel (reading
//! particles, updating only its own contact slot) into a per-pair output, and the indices of the pairs that are not
//! idle are then listed in pair order. Dry, the forces and torques of the active pairs are added in pair order
//! (i receives +F, j −F), each contiguous part of the store taking its own particles' terms; wet, they are
//! gathered in parallel per particle, each particle summing its pairs in pair order (an incidence list rebuilt with
//! the neighbour list). Both give each particle its terms in the same order, so the sums are the same bits. The
//! contact count, elastic energy and contact virial are summed per fixed chunk of pairs and the chunks added in
//! order; ended contacts are handled serially in pair order. The bridges' liquid filling is taken from each
//! particle in the wet gather (its pairs in pair order) and added to each bridge per pair. The result is
//! bit-identical for any thread count, and the event sink only reads (turning events on or off cannot change a
//! trajectory). The parallel passes run on rayon or, for small dry boxes, on a spinning thread team (`passes.rs`);
//! either gives the same bits.
use rayon::prelude::*;

mod passes;
pub use passes::{StepExecutor, TEAM_MAX_PARTICLES, set_step_executor};

use super::boundary::LeesEdwardsBox;
use super::contact::{BridgeModel, ContactGeometry, ContactModel, MaterialLaw};
use super::contacts::{Contact, Ending, crossing_time};
use super::error::DemError;
use super::integrate::kick;
use super::neighbor::NeighborList;
use super::pair_out::{PairOut, PairOuts};
pub use super::pair_sums::StepTally;
use super::pair_sums::{Incidence, kick_all, scatter_active, tally_pairs};
use super::particles::Particles;
use super::rng::Rng;
use super::vec3::Vec3;
use crate::core::team::Team;
use crate::events::{EventSink, Flow};

#[derive(Debug, Clone)]
pub struct World {
    pub particles: Particles,
    pub bx: LeesEdwardsBox,
    pub model: ContactModel,
    pub law: MaterialLaw,
    pub neighbors: NeighborList,
    pub gravity: Vec3,
    pub dt: f64,
    pub time: f64,
    pub step: u64,
    pub rng: Rng,
    /// Contacts ended since the start (events produced, whether or not a sink listens).
    pub ended_contacts: u64,
    pub tally: StepTally,
    scratch: PairOuts,
    /// Kneading-zone walls (Issue 6; `walls.rs`), `None` for the shear box.
    pub walls: Option<Box<super::walls::WallSet>>,
    /// Per-particle outflow scale of this step's bridge filling (scratch; see [`Drain`]).
    outflow: Vec<f64>,
    /// Wetting-zone source (`supply = "source"`), applied after the liquid transfers of every step.
    pub source: Option<super::liquid::SlabSource>,
    /// Pairs of each particle (as i or j) in pair order, for the per-particle force gather (scratch).
    incidence: Incidence,
    /// Indices of this step's pairs that are not idle, ascending (scratch).
    nonidle: Vec<u32>,
    /// The spinning team of the dry box's steps on two or more cores (see `passes.rs`).
    team: passes::TeamSlot,
}

impl World {
    /// Assembles a world and evaluates the initial forces (contacts already overlapping at t = 0 begin at t = 0).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        particles: Particles,
        bx: LeesEdwardsBox,
        model: ContactModel,
        law: MaterialLaw,
        skin: f64,
        dt: f64,
        rng: Rng,
        sink: &mut dyn EventSink,
    ) -> Result<Self, DemError> {
        let n = particles.len();
        let mut w = Self {
            particles,
            bx,
            model,
            law,
            neighbors: NeighborList::new(skin, model.interaction_range(), n),
            gravity: Vec3::ZERO,
            dt,
            time: 0.0,
            step: 0,
            rng,
            ended_contacts: 0,
            tally: StepTally::default(),
            scratch: PairOuts::default(),
            walls: None,
            outflow: Vec::new(),
            source: None,
            incidence: Incidence::default(),
            nonidle: Vec::new(),
            team: passes::TeamSlot::default(),
        };
        let cutoff = w.neighbors.cutoff(&w.particles);
        for axis in 0..3 {
            let length = w.bx.length.axis(axis);
            if length < 2.0 * cutoff {
                return Err(DemError::BoxTooSmall { axis, length, cutoff });
            }
        }
        w.neighbors.build(&w.particles, &w.bx);
        w.compute_forces(sink, true)?;
        Ok(w)
    }

    /// Rebuilds the transient buffers after a restore.
    #[allow(clippy::too_many_arguments)] // every part of the state, as stored in a checkpoint
    pub(crate) fn from_parts(
        particles: Particles,
        bx: LeesEdwardsBox,
        model: ContactModel,
        law: MaterialLaw,
        neighbors: NeighborList,
        clock: (f64, f64, u64),
        rng: Rng,
        ended_contacts: u64,
        tally: StepTally,
    ) -> Self {
        let (dt, time, step) = clock;
        Self {
            particles,
            bx,
            model,
            law,
            neighbors,
            gravity: Vec3::ZERO,
            dt,
            time,
            step,
            rng,
            ended_contacts,
            tally,
            scratch: PairOuts::default(),
            walls: None,
            outflow: Vec::new(),
            source: None,
            incidence: Incidence::default(),
            nonidle: Vec::new(),
            team: passes::TeamSlot::default(),
        }
    }

    /// One velocity-Verlet step; events of contacts ending in it go to `sink` when `emit` is set.
    ///
    /// The first half-kick, the drift and the largest peculiar displacement (the rebuild test) run as one parallel
    /// pass; the second half-kick with the finiteness check runs in the force gather's pass when there are no
    /// walls, and as a pass of its own after the wall forces otherwise. Per particle these are the same operations
    /// in the same order as separate passes, with fewer parallel regions per step.
    pub fn step(&mut self, sink: &mut dyn EventSink, emit: bool) -> Result<Flow, DemError> {
        let dt = self.dt;
        // The image offset is advanced first: positions after the drift belong to t + Δt, so a particle that
        // re-enters through an x face takes the offset of t + Δt, the one every pair is measured with below.
        // (Wrapping with the offset of t would move it γ L_x Δt along z against all its partners.)
        self.bx.advance(dt);
        let team = self.step_team();
        let max_disp2 = self.kick_and_drift(team.as_deref());
        self.time += dt;
        self.step += 1;
        self.neighbors.since_build += dt;
        if self.neighbors.needs_rebuild_at(max_disp2, &self.particles, &self.bx) {
            self.neighbors.build_on(&self.particles, &self.bx, team.as_deref());
        }
        // Without walls nothing adds to a particle's force after the pair forces, so the second half-kick runs in
        // the force pass (the wet gather's, or the dry scatter's); wall forces come after the
        // pair forces, so with walls the kick is a pass of its own.
        let fused = self.walls.is_none().then_some((0.5 * dt, self.gravity));
        let (flow, fused_bad) = self.forces_unchecked(sink, emit, fused, team.as_deref())?;
        let bad = if fused.is_some() {
            fused_bad
        } else {
            kick_all(&mut self.particles, 0.5 * dt, self.gravity)
        };
        if let Some(bad) = bad {
            return Err(self.non_finite(bad));
        }
        Ok(flow)
    }

    fn non_finite(&self, particle: usize) -> DemError {
        DemError::NonFinite {
            step: self.step,
            particle: self.particles.id[particle],
        }
    }

    /// [`Self::forces_unchecked`], failing on a non-finite force.
    fn compute_forces(&mut self, sink: &mut dyn EventSink, emit: bool) -> Result<Flow, DemError> {
        let (flow, _) = self.forces_unchecked(sink, emit, None, None)?;
        match self
            .particles
            .force
            .par_iter()
            .position_first(|f| !(f.norm2().is_finite()))
        {
            Some(bad) => Err(self.non_finite(bad)),
            None => Ok(flow),
        }
    }

    /// Evaluates all pairs in parallel, adds their forces to the particles (dry: a serial scatter of the active
    /// pairs; wet: a parallel gather per particle), and handles ended contacts and their events serially in pair
    /// order. With `kick = Some((Δt/2, g))` each particle also takes its second half-kick once its force is
    /// complete; the lowest index of a non-finite force is then returned.
    fn forces_unchecked(
        &mut self,
        sink: &mut dyn EventSink,
        emit: bool,
        kick_after: Option<(f64, Vec3)>,
        team: Option<&Team>,
    ) -> Result<(Flow, Option<usize>), DemError> {
        self.evaluate_pairs(team);

        let wet = self.model.bridge != BridgeModel::None;
        let (bad, (tally, ended)) = if wet {
            self.incidence.update(self.particles.len(), &self.neighbors);
            self.gather_wet(kick_after)
        } else {
            // Dry: only the active pairs (~6 % of a Verlet list at φ = 0.4) carry forces, so they are added in
            // pair order (the order of the per-particle gather, hence the same sums to the bit) instead of every
            // particle reading the kinds of all its listed pairs at random (2026-12-25: −22 to −27 % of the
            // 1-thread step of the 1 500-particle bench box).
            let (tally, ended) = tally_pairs(&self.scratch, &self.nonidle);
            let bad = scatter_active(
                &mut self.particles,
                &self.nonidle,
                &self.scratch,
                &self.neighbors.pairs,
                kick_after,
                team,
            );
            (bad, (tally, ended))
        };
        if wet {
            self.fill_bridges();
        }
        if let Some(src) = self.source.as_mut() {
            src.apply(&mut self.particles);
        }
        // Ended contacts leave the table in pair order, i.e. sorted by (i, j); a ruptured bridge returns its
        // liquid 50/50 to the two particles (as LIGGGHTS `easo/capillary/viscous`).
        let mut flow = Flow::Continue;
        for (k, end) in ended {
            self.ended_contacts += 1;
            let [i, j] = self.neighbors.pairs[k];
            let (i, j) = (i as usize, j as usize);
            if let Some(c) = self.neighbors.slots[k].take() {
                if c.history.bridge_formed {
                    let half = 0.5 * c.history.bridge_volume;
                    self.particles.liquid[i] += half;
                    self.particles.liquid[j] += c.history.bridge_volume - half;
                }
                let element = self.walls.as_mut().map(|w| w.note_pair_end(c.axial_position));
                if emit && flow == Flow::Continue {
                    let mut ev = c.event(&self.particles, i, j, &end, false);
                    ev.element = element.unwrap_or(ev.element);
                    flow = sink.record(&ev)?;
                }
            }
        }
        // Kneading-zone walls (Issue 6): wall forces after the pair forces.
        if let Some(w) = self.walls.as_deref_mut() {
            let emit_walls = emit && flow == Flow::Continue;
            let f = super::walls::apply(
                w,
                &mut self.particles,
                &self.model,
                &self.law,
                self.time,
                self.dt,
                sink,
                emit_walls,
            )?;
            if f == Flow::Stop {
                flow = Flow::Stop;
            }
        }
        self.tally = tally;
        Ok((flow, bad))
    }

    /// The wet force gather: each particle sums its pairs' forces in pair order and takes its bridges' liquid
    /// filling ([`Drain`]); with `kick_after` it also takes its second half-kick. Runs beside the tally.
    #[allow(clippy::type_complexity)]
    fn gather_wet(&mut self, kick_after: Option<(f64, Vec3)>) -> (Option<usize>, (StepTally, Vec<(usize, Ending)>)) {
        self.outflow.resize(self.particles.len(), 1.0);
        let (inc, scratch, pairs) = (&self.incidence, &self.scratch, &self.neighbors.pairs);
        let Particles {
            force,
            torque,
            v,
            omega,
            liquid,
            inv_mass,
            inv_inertia,
            ..
        } = &mut self.particles;
        let (inv_mass, inv_inertia) = (&*inv_mass, &*inv_inertia);
        let (bad, (tally, ended)) = rayon::join(
            || {
                force
                    .par_iter_mut()
                    .zip(torque.par_iter_mut())
                    .zip(v.par_iter_mut())
                    .zip(omega.par_iter_mut())
                    .zip(liquid.par_iter_mut().zip(self.outflow.par_iter_mut()))
                    .enumerate()
                    .filter_map(|(p, ((((f, t), v), w), (l, scale)))| {
                        let mine = &inc.pairs[inc.start[p] as usize..inc.start[p + 1] as usize];
                        let (mut fa, mut ta) = (Vec3::ZERO, Vec3::ZERO);
                        let mut drain = Drain::default();
                        for &k in mine {
                            if let PairOut::Active { force: cf, .. } = scratch.get(k as usize) {
                                let first = pairs[k as usize][0] as usize == p;
                                if first {
                                    fa += cf.force_i;
                                    ta += cf.torque_i;
                                } else {
                                    fa -= cf.force_i;
                                    ta += cf.torque_j;
                                }
                                drain.note(cf.transfer, usize::from(!first));
                            }
                        }
                        (*f, *t) = (fa, ta);
                        *scale = drain.take(l, p, mine, scratch, pairs);
                        let (h, g) = kick_after?;
                        kick(v, w, fa, ta, inv_mass[p], inv_inertia[p], g, h);
                        (!fa.norm2().is_finite()).then_some(p)
                    })
                    .min()
            },
            || tally_pairs(scratch, &self.nonidle),
        );
        (bad, (tally, ended))
    }

    /// Moves this step's bridge filling into the bridges, after [`Drain`] has taken it from the
    /// particles and left each particle's outflow scale in `outflow`: each bridge receives the same rounded q_i
    /// and q_j that left its two particles, so Σ L + Σ V_b is conserved to round-off. Pairs touch only their own
    /// slot (parallel, the same bits for any thread count).
    fn fill_bridges(&mut self) {
        let (scratch, pairs, scale) = (&self.scratch, &self.neighbors.pairs, &self.outflow);
        self.neighbors
            .slots
            .par_iter_mut()
            .zip(pairs.par_iter())
            .enumerate()
            .for_each(|(k, (slot, &[i, j]))| {
                if let PairOut::Active { force, .. } = scratch.get(k)
                    && force.transfer != [0.0, 0.0]
                    && let Some(c) = slot.as_mut()
                {
                    let [qi, qj] = force.transfer;
                    c.history.bridge_volume += scaled_outflow(qi, scale[i as usize]);
                    c.history.bridge_volume += scaled_outflow(qj, scale[j as usize]);
                }
            });
    }

    /// Emits one event per contact still open, flagged `open_at_end`, in pair order (the contacts stay live).
    pub fn flush_open_contacts(&self, sink: &mut dyn EventSink) -> Result<u64, DemError> {
        let mut n = 0;
        for (k, slot) in self.neighbors.slots.iter().enumerate() {
            if let Some(c) = slot {
                let [i, j] = self.neighbors.pairs[k];
                let end = Ending {
                    t_end: self.time,
                    v_n_sep: 0.0,
                    bridge_ruptured: false,
                };
                let mut ev = c.event(&self.particles, i as usize, j as usize, &end, true);
                if let Some(w) = &self.walls {
                    ev.element = w.geometry.element_kind_at(ev.axial_position);
                }
                if sink.record(&ev)? == Flow::Stop {
                    return Ok(n);
                }
                n += 1;
            }
        }
        if let Some(w) = &self.walls {
            n += w.flush_open(&self.particles, self.time, sink)?;
        }
        Ok(n)
    }

    /// The forces and torques of the last force evaluation as a serial scatter over the pairs in pair order
    /// would give them (the gather before 2026-12-22; pair forces only, no walls). Test reference of the wet
    /// per-particle parallel gather and of the dry scatter in parts.
    #[cfg(test)]
    pub(crate) fn serial_pair_forces(&self) -> (Vec<Vec3>, Vec<Vec3>) {
        let n = self.particles.len();
        let (mut force, mut torque) = (vec![Vec3::ZERO; n], vec![Vec3::ZERO; n]);
        for (k, out) in self.scratch.iter().enumerate() {
            if let PairOut::Active { force: f, .. } = out {
                let [i, j] = self.neighbors.pairs[k];
                let (i, j) = (i as usize, j as usize);
                force[i] += f.force_i;
                force[j] -= f.force_i;
                torque[i] += f.torque_i;
                torque[j] += f.torque_j;
            }
        }
        (force, torque)
    }

    /// Translational + rotational kinetic energy in the lab frame (J).
    pub fn kinetic_energy(&self) -> f64 {
        let p = &self.particles;
        crate::core::par::ordered_sum(p.len(), |i| {
            let im = p.inv_mass[i];
            if im > 0.0 {
                0.5 * p.v[i].norm2() / im + 0.5 * p.omega[i].norm2() / p.inv_inertia[i]
            } else {
                0.0
            }
        })
    }
}

/// A bridge's demand q on a particle after that particle's outflow scale (inflows, q ≤ 0, are never scaled).
#[inline]
fn scaled_outflow(q: f64, scale: f64) -> f64 {
    if q > 0.0 { q * scale } else { q }
}

/// Outflows of one particle's bridges kept on the stack during the force gather (one cache line).
const DRAIN_CAP: usize = 8;

/// This step's model-C filling of one particle's bridges, noted in pair order during the force gather's pass
/// over its pairs and then taken from its surface liquid L. A particle whose bridges together demand more than L
/// has every outflow scaled by L/demand·(1 − 1e-12), so L never goes negative. The demand is summed and the
/// outflows are taken in pair order, the order of a serial pass over the pairs, so the result is the same bits
/// for any thread count. Up to [`DRAIN_CAP`] outflows are kept; a particle with more reads its pairs again.
#[derive(Default)]
struct Drain {
    demand: f64,
    q: [f64; DRAIN_CAP],
    n: usize,
}

impl Drain {
    /// One active pair's transfer [q_i, q_j]; `side` 0 when the particle is the pair's i.
    #[inline]
    fn note(&mut self, transfer: [f64; 2], side: usize) {
        self.demand += transfer[side].max(0.0);
        if transfer != [0.0, 0.0] {
            if let Some(q) = self.q.get_mut(self.n) {
                *q = transfer[side];
            }
            self.n += 1;
        }
    }

    /// Takes the outflows of particle `p` (its pairs `mine`, ascending) from `l` and returns the outflow scale.
    #[inline]
    fn take(&self, l: &mut f64, p: usize, mine: &[u32], scratch: &PairOuts, pairs: &[[u32; 2]]) -> f64 {
        let scale = if self.demand > *l {
            *l / self.demand * (1.0 - 1e-12)
        } else {
            1.0
        };
        if self.n <= DRAIN_CAP {
            for &q in &self.q[..self.n] {
                *l -= scaled_outflow(q, scale);
            }
            return scale;
        }
        for &k in mine {
            if let PairOut::Active { force, .. } = scratch.get(k as usize)
                && force.transfer != [0.0, 0.0]
            {
                let side = usize::from(pairs[k as usize][0] as usize != p);
                *l -= scaled_outflow(force.transfer[side], scale);
            }
        }
        scale
    }
}

/// One pair: geometry, lifecycle transitions and forces. Touches only its own slot.
#[allow(clippy::too_many_arguments)]
fn evaluate_pair(
    p: &Particles,
    bx: &LeesEdwardsBox,
    model: &ContactModel,
    law: &MaterialLaw,
    dt: f64,
    t: f64,
    i: usize,
    j: usize,
    slot: &mut Option<Contact>,
) -> PairOut {
    let (branch, dv_image) = bx.min_image(p.x[i], p.x[j]);
    let reach = p.radius[i] + p.radius[j] + model.interaction_range();
    if slot.is_none() && branch.norm2() >= reach * reach {
        return PairOut::Idle;
    }
    let dv = p.v[i] - p.v[j] + dv_image;
    let Some(g) = ContactGeometry::new(branch, dv, p.omega[i], p.omega[j], p.radius[i], p.radius[j]) else {
        return PairOut::Idle;
    };
    let live = model.liveness(&g, slot.as_ref().map(|c| &c.history));
    if !live.active {
        return match slot {
            Some(_) => PairOut::Ended(Ending {
                t_end: crossing_time(t, dt, live.end_gap, g.v_n),
                v_n_sep: g.v_n,
                bridge_ruptured: live.bridged,
            }),
            None => PairOut::Idle,
        };
    }
    let c = slot.get_or_insert_with(|| {
        let coeffs = law.pair(&p.props(i), &p.props(j), -g.v_n);
        let mut c = Contact::begin(coeffs, &g, t, dt, p, i, j, bx.length.z);
        model.form_bridge(&mut c.history, p.liquid[i], p.liquid[j]);
        c
    });
    let touching = g.overlap > 0.0;
    let liquid = [p.liquid[i], p.liquid[j]];
    let force = model.evaluate(
        &c.coeffs,
        &g,
        p.inv_inertia[i] + p.inv_inertia[j],
        liquid,
        dt,
        &mut c.history,
    );
    c.observe(g.overlap, force.f_n);
    PairOut::Active {
        force,
        branch,
        touching,
    }
}
