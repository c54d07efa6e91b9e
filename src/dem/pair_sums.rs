//! The sums over pairs of one step: the per-particle incidence list of the wet gather, the dry scatter of the
//! active pairs' forces, the second half-kick, and the step's tally (contact count, elastic energy, virial, ended
//! contacts). Every sum runs in pair order or in fixed chunks of it, so the results do not depend on the thread
//! count (see `world.rs`).
use rayon::prelude::*;

use crate::core::team::Team;

use super::contacts::Ending;
use super::integrate::kick;
use super::neighbor::NeighborList;
use super::pair_out::{PairOut, PairOuts};
use super::particles::Particles;
use super::vec3::Vec3;

/// Quantities gathered during the last force evaluation (read by observers only).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepTally {
    /// Live contacts after the step.
    pub contacts: u64,
    /// Σ over contacts of b ⊗ F_i (b = x_i − x_j), row-major (N·m).
    pub contact_virial: [f64; 9],
    /// Elastic energy stored in the normal springs (J).
    pub elastic_energy: f64,
}

/// For every particle the indices of the pairs it belongs to, ascending (CSR), and the neighbour-list build it
/// was made for.
#[derive(Debug, Clone, Default)]
pub(super) struct Incidence {
    pub(super) start: Vec<u32>,
    pub(super) pairs: Vec<u32>,
    /// (`NeighborList::builds`, pair count) it was built for; `None` before the first build.
    built_for: Option<(u64, usize)>,
}

impl Incidence {
    pub(super) fn update(&mut self, n: usize, nl: &NeighborList) {
        let key = (nl.builds, nl.pairs.len());
        if self.built_for == Some(key) && self.start.len() == n + 1 {
            return;
        }
        self.start.clear();
        self.start.resize(n + 1, 0);
        for &[i, j] in &nl.pairs {
            self.start[i as usize + 1] += 1;
            self.start[j as usize + 1] += 1;
        }
        for p in 0..n {
            self.start[p + 1] += self.start[p];
        }
        let mut fill: Vec<u32> = self.start[..n].to_vec();
        self.pairs.clear();
        self.pairs.resize(2 * nl.pairs.len(), 0);
        for (k, &[i, j]) in nl.pairs.iter().enumerate() {
            for p in [i as usize, j as usize] {
                self.pairs[fill[p] as usize] = k as u32;
                fill[p] += 1;
            }
        }
        self.built_for = Some(key);
    }
}

/// Pairs per chunk of the tally: partial sums per fixed chunk of the pair list, added in chunk order. The tally
/// once ran these chunks in parallel; it now reads only the few non-idle pairs, serially, and keeps the chunks so
/// that the stress and energy sums stay the same bits as before.
const TALLY_CHUNK: usize = 4096;

/// The step's contact count, elastic energy and contact virial, and the ended contacts in pair order, from the
/// pairs that were not idle (`nonidle`, ascending): each chunk of [`TALLY_CHUNK`] pairs is summed in pair order and
/// the chunks' sums are added in chunk order (a chunk without active pairs adds nothing).
pub(super) fn tally_pairs(scratch: &PairOuts, nonidle: &[u32]) -> (StepTally, Vec<(usize, Ending)>) {
    let mut tally = StepTally::default();
    let mut ended = Vec::new();
    let mut part = StepTally::default();
    let mut chunk = None;
    let add = |tally: &mut StepTally, part: &StepTally| {
        tally.contacts += part.contacts;
        tally.elastic_energy += part.elastic_energy;
        for (a, b) in tally.contact_virial.iter_mut().zip(part.contact_virial) {
            *a += b;
        }
    };
    for &k in nonidle {
        let k = k as usize;
        match *scratch.get(k) {
            PairOut::Idle => {}
            PairOut::Active {
                force: f,
                branch,
                touching,
            } => {
                let c = k / TALLY_CHUNK;
                if chunk != Some(c) {
                    if chunk.is_some() {
                        add(&mut tally, &part);
                    }
                    (chunk, part) = (Some(c), StepTally::default());
                }
                part.contacts += touching as u64;
                part.elastic_energy += f.energy;
                let (b, fi) = (branch.to_array(), f.force_i.to_array());
                for (a, ba) in b.iter().enumerate() {
                    for (c, fc) in fi.iter().enumerate() {
                        part.contact_virial[3 * a + c] += ba * fc;
                    }
                }
            }
            PairOut::Ended(end) => ended.push((k, end)),
        }
    }
    if chunk.is_some() {
        add(&mut tally, &part);
    }
    (tally, ended)
}

/// Particles per part of the dry scatter at least (below this one part does the whole store).
const SCATTER_MIN: usize = 256;
/// Parts of the dry scatter per thread: more than one, so that a stalled core's part can be taken by another.
const SCATTER_PARTS_PER_THREAD: usize = 2;

/// Forces and torques of the dry step, then (with `kick_after = Some((Δt/2, g))`) the second half-kick; the lowest
/// index of a non-finite force when kicked.
///
/// Each particle's force is zeroed, then each active pair of `nonidle` (ascending) adds its force to i and
/// subtracts it from j (Newton's third law), with its own torque on each. A particle thus receives its pairs' terms
/// in pair order, the order of the per-particle gather of the wet step, so the sums are the same bits. The store
/// is cut into two contiguous parts per thread (of rayon's pool or of `team`); each part scans the whole
/// (short) list, applies the terms of its own particles and kicks them, so the result does not depend on the cut.
pub(super) fn scatter_active(
    p: &mut Particles,
    nonidle: &[u32],
    scratch: &PairOuts,
    pairs: &[[u32; 2]],
    kick_after: Option<(f64, Vec3)>,
    team: Option<&Team>,
) -> Option<usize> {
    let n = p.len();
    let threads = team.map_or_else(rayon::current_num_threads, Team::threads);
    let parts = match threads {
        1 => 1,
        threads => (SCATTER_PARTS_PER_THREAD * threads).min(n.div_ceil(SCATTER_MIN)).max(1),
    };
    let len = n.div_ceil(parts).max(1);
    let Particles {
        force,
        torque,
        v,
        omega,
        inv_mass,
        inv_inertia,
        ..
    } = p;
    let masses: (&[f64], &[f64]) = (inv_mass, inv_inertia);
    let part = |c: usize, ((f, t), (v, w)): (Pair<'_>, Pair<'_>)| {
        scatter_part(c * len, [f, t, v, w], masses, nonidle, scratch, pairs, kick_after)
    };
    match team {
        Some(team) => {
            let parts: Vec<_> = force
                .chunks_mut(len)
                .zip(torque.chunks_mut(len))
                .zip(v.chunks_mut(len).zip(omega.chunks_mut(len)))
                .collect();
            team.each(parts, part).into_iter().flatten().min()
        }
        None => force
            .par_chunks_mut(len)
            .zip(torque.par_chunks_mut(len))
            .zip(v.par_chunks_mut(len).zip(omega.par_chunks_mut(len)))
            .enumerate()
            .filter_map(|(c, slices)| part(c, slices))
            .min(),
    }
}

/// Two mutable slices of one part of the store (force and torque, or velocity and angular velocity).
type Pair<'a> = (&'a mut [Vec3], &'a mut [Vec3]);

/// One part of [`scatter_active`]: the particles from `lo` on, with their forces, torques, velocities and angular
/// velocities `[f, t, v, w]`.
fn scatter_part(
    lo: usize,
    [f, t, v, w]: [&mut [Vec3]; 4],
    (inv_mass, inv_inertia): (&[f64], &[f64]),
    nonidle: &[u32],
    scratch: &PairOuts,
    pairs: &[[u32; 2]],
    kick_after: Option<(f64, Vec3)>,
) -> Option<usize> {
    let own = lo..lo + f.len();
    f.fill(Vec3::ZERO);
    t.fill(Vec3::ZERO);
    for &k in nonidle {
        if let PairOut::Active { force: cf, .. } = scratch.get(k as usize) {
            let [i, j] = pairs[k as usize];
            let (i, j) = (i as usize, j as usize);
            if own.contains(&i) {
                f[i - lo] += cf.force_i;
                t[i - lo] += cf.torque_i;
            }
            if own.contains(&j) {
                f[j - lo] -= cf.force_i;
                t[j - lo] += cf.torque_j;
            }
        }
    }
    let (h, g) = kick_after?;
    let mut bad = None;
    for q in 0..f.len() {
        kick(
            &mut v[q],
            &mut w[q],
            f[q],
            t[q],
            inv_mass[lo + q],
            inv_inertia[lo + q],
            g,
            h,
        );
        if bad.is_none() && !f[q].norm2().is_finite() {
            bad = Some(lo + q);
        }
    }
    bad
}

/// The second half-kick of every particle (parallel); the lowest index of a non-finite force, if any.
pub(super) fn kick_all(p: &mut Particles, h: f64, g: Vec3) -> Option<usize> {
    let Particles {
        v,
        omega,
        force,
        torque,
        inv_mass,
        inv_inertia,
        ..
    } = p;
    v.par_iter_mut()
        .zip(omega.par_iter_mut())
        .enumerate()
        .filter_map(|(i, (v, w))| {
            kick(v, w, force[i], torque[i], inv_mass[i], inv_inertia[i], g, h);
            (!force[i].norm2().is_finite()).then_some(i)
        })
        .min()
}
