//! The parallel passes of a step that run either on rayon or on a spinning [`Team`]: the first half-kick with the
//! drift, and the pair evaluation with the listing of the non-idle pairs. The dry shear box (no walls, no bridges)
//! of up to [`TEAM_MAX_PARTICLES`] on two or more cores runs its step on a team (a spinning hand-out of each pass
//! instead of rayon's fork–join; see `core/team.rs`); larger boxes and the other scenes stay on rayon. Per particle and per pair the operations are the
//! same on both, so trajectories are the same bits for any thread count and either executor.
use std::sync::atomic::{AtomicU8, Ordering};
use std::sync::{Arc, OnceLock};

use super::{World, evaluate_pair};
use crate::core::team::{PARTS_PER_THREAD, Team};
use crate::dem::contact::BridgeModel;
use crate::dem::integrate::kick;
use crate::dem::pair_out::{PairSlot, push_nonidle};
use crate::dem::particles::Particles;
use crate::dem::vec3::Vec3;
use rayon::prelude::*;

/// Particles per part of the drift on a team: `PARTS_PER_THREAD` parts per thread, within these bounds (large boxes
/// get more, smaller parts, so that the two threads end a pass close together).
const DRIFT_PART: (usize, usize) = (128, 512);
/// Pairs per part of the evaluation on a team, as [`DRIFT_PART`].
const EVALUATE_PART: (usize, usize) = (256, 2048);

/// How the dry box's steps on two or more threads are run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepExecutor {
    /// On a team up to [`TEAM_MAX_PARTICLES`] particles, on rayon's fork–join above (the default).
    Auto,
    /// Always on a team.
    Team,
    /// Always on rayon's fork–join.
    ForkJoin,
}

/// Particles up to which [`StepExecutor::Auto`] runs a dry box on a team. Alternating the two executors at every
/// neighbour-list build (`pipeline bench dem`, 2 threads, release, this 2-core VM, 2026-12-25), rayon's step over the
/// team's was 1.06–1.23 (median 1.14, eleven runs) at 1 500 particles, 0.93–1.04 (median 0.96, nine) at 6 000 and
/// 0.93–1.12 (median 0.96, eleven) at 20 000: handing out a pass costs less on the team, which matters only while
/// a pass is short.
pub const TEAM_MAX_PARTICLES: usize = 4000;

static EXECUTOR: AtomicU8 = AtomicU8::new(0);

/// Sets how dry box steps on two or more threads run, process-wide (`pipeline bench dem` measures both executors
/// in the same run). Trajectories are the same bits with any of them.
pub fn set_step_executor(e: StepExecutor) {
    let code = match e {
        StepExecutor::Auto => 0,
        StepExecutor::Team => 1,
        StepExecutor::ForkJoin => 2,
    };
    EXECUTOR.store(code, Ordering::Relaxed);
}

/// The world's team, if it has one; cloning a world gives the clone none (it makes its own on its first step).
#[derive(Default)]
pub(super) struct TeamSlot(Option<Arc<Team>>);

impl Clone for TeamSlot {
    fn clone(&self) -> Self {
        Self(None)
    }
}

impl std::fmt::Debug for TeamSlot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_tuple("TeamSlot")
            .field(&self.0.as_ref().map(|t| t.threads()))
            .finish()
    }
}

impl World {
    /// The team this step runs on: `Some` for a dry step without walls when the current rayon pool has two or more
    /// threads and the [`StepExecutor`] asks for one, with as many threads as the pool but no more than the cores
    /// (spinning threads must not share one).
    pub(super) fn step_team(&mut self) -> Option<Arc<Team>> {
        if self.walls.is_some() || self.model.bridge != BridgeModel::None {
            return None;
        }
        let use_team = match EXECUTOR.load(Ordering::Relaxed) {
            0 => self.particles.len() <= TEAM_MAX_PARTICLES,
            1 => true,
            _ => false,
        };
        if !use_team {
            return None;
        }
        let threads = rayon::current_num_threads();
        if threads < 2 {
            return None;
        }
        // `available_parallelism` reads the cgroup files on every call (~30 µs): once per process.
        static CORES: OnceLock<usize> = OnceLock::new();
        let threads = threads.min(*CORES.get_or_init(|| std::thread::available_parallelism().map_or(1, usize::from)));
        if threads < 2 {
            return None;
        }
        if self.team.0.as_ref().map(|t| t.threads()) != Some(threads) {
            self.team.0 = Some(Arc::new(Team::new(threads)));
        }
        self.team.0.clone()
    }

    /// Whether a step has run on a team (tests).
    #[cfg(test)]
    pub(crate) fn has_team(&self) -> bool {
        self.team.0.is_some()
    }

    /// First half-kick, drift and wrap of every particle, accumulating the peculiar displacement since the last
    /// neighbour-list build; returns the largest squared displacement (the rebuild test). The image offset must
    /// already be advanced (see [`World::step`]).
    pub(super) fn kick_and_drift(&mut self, team: Option<&Team>) -> f64 {
        let (bx, dt, g) = (self.bx, self.dt, self.gravity);
        let h = 0.5 * dt;
        let Particles {
            x,
            v,
            omega,
            force,
            torque,
            inv_mass,
            inv_inertia,
            ..
        } = &mut self.particles;
        let (force, torque, inv_mass, inv_inertia) = (&*force, &*torque, &*inv_mass, &*inv_inertia);
        let one = |i: usize, x: &mut Vec3, v: &mut Vec3, w: &mut Vec3, d: &mut Vec3| {
            kick(v, w, force[i], torque[i], inv_mass[i], inv_inertia[i], g, h);
            if inv_mass[i] > 0.0 {
                *d += (*v - bx.mean_flow(*x)) * dt;
                *x += *v * dt;
                bx.wrap_particle(x, v);
            }
            d.norm2()
        };
        let disp = &mut self.neighbors.disp;
        match team {
            Some(team) => {
                let len = x
                    .len()
                    .div_ceil(PARTS_PER_THREAD * team.threads())
                    .clamp(DRIFT_PART.0, DRIFT_PART.1);
                let parts: Vec<_> = x
                    .chunks_mut(len)
                    .zip(v.chunks_mut(len))
                    .zip(omega.chunks_mut(len).zip(disp.chunks_mut(len)))
                    .collect();
                team.each(parts, |k, ((x, v), (w, d))| {
                    let mut max = 0.0f64;
                    for q in 0..x.len() {
                        max = max.max(one(k * len + q, &mut x[q], &mut v[q], &mut w[q], &mut d[q]));
                    }
                    max
                })
                .into_iter()
                .fold(0.0, f64::max)
            }
            None => x
                .par_iter_mut()
                .zip(v.par_iter_mut())
                .zip(omega.par_iter_mut())
                .zip(disp.par_iter_mut())
                .enumerate()
                .map(|(i, (((x, v), w), d))| one(i, x, v, w, d))
                .reduce(|| 0.0, f64::max),
        }
    }

    /// Evaluates every pair of the neighbour list into the per-pair outputs and lists the non-idle ones in
    /// `nonidle`, ascending. On a team the pairs are cut into contiguous parts, each evaluated and listed by
    /// one thread; the parts' lists are joined in order.
    pub(super) fn evaluate_pairs(&mut self, team: Option<&Team>) {
        let npairs = self.neighbors.pairs.len();
        // Every slot is overwritten below; only the length has to follow the pair list.
        self.scratch.resize(npairs);
        let (p, bx, model, law, dt, t) = (&self.particles, self.bx, self.model, self.law, self.dt, self.time);
        let pairs = &self.neighbors.pairs;
        match team {
            Some(team) => {
                let len = npairs
                    .div_ceil(PARTS_PER_THREAD * team.threads())
                    .clamp(EVALUATE_PART.0, EVALUATE_PART.1);
                let parts: Vec<_> = self
                    .neighbors
                    .slots
                    .chunks_mut(len)
                    .zip(self.scratch.parts_mut(len))
                    .collect();
                let lists = team.each(parts, |part, (slots, (kinds, outs))| {
                    let base = part * len;
                    for (q, slot) in slots.iter_mut().enumerate() {
                        let [i, j] = pairs[base + q];
                        let out = evaluate_pair(p, &bx, &model, &law, dt, t, i as usize, j as usize, slot);
                        PairSlot::new(&mut kinds[q], &mut outs[q]).set(out);
                    }
                    let mut list = Vec::new();
                    push_nonidle(kinds, base, &mut list);
                    list
                });
                self.nonidle.clear();
                for list in lists {
                    self.nonidle.extend_from_slice(&list);
                }
            }
            None => {
                self.neighbors
                    .slots
                    .par_iter_mut()
                    .zip(pairs.par_iter())
                    .zip(self.scratch.slots())
                    .for_each(|((slot, &[i, j]), out)| {
                        out.set(evaluate_pair(p, &bx, &model, &law, dt, t, i as usize, j as usize, slot));
                    });
                self.scratch.nonidle_into(&mut self.nonidle);
            }
        }
    }
}
