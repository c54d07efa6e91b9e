//! LIGGGHTS kneading-zone dumps → `collision_events`, `dem_elements` tallies and `dem_observables` (issue 19
//! item 5).
//!
//! Input: `compute pair/gran/local pos vel id force delta` and `compute wall/gran/local pos vel id force delta`
//! written by `dump local` every k = `dump_every` steps (19 columns each, checked on the Debian 3.8.0 build):
//! * pairs: x₁ (3), x₂ (3), v₁ (3), v₂ (3), id₁, id₂, periodic flag, F on atom 1 (3), overlap δ;
//! * walls: contact point on the wall (3), particle centre (3), wall velocity there (3), particle velocity (3),
//!   mesh index (0 barrel, 1 screw A, 2 screw B: the order of `fix wall/gran … meshes`), triangle, particle id,
//!   F on the particle (3), δ.
//!
//! A contact is a pair (i, j), or a (particle, wall) pair, present in consecutive dumps (a particle touching
//! several triangles of one wall is one contact: the deepest triangle counts). Unlike the LAMMPS shear-box dumps
//! these carry velocities, so the normal speed is read from them, not recovered from the force: with n the unit
//! normal (from atom 2 to atom 1 in the minimum image along the periodic z; from the wall point to the particle
//! centre), v_n = −(v₁ − v₂)·n (approach positive), at the first dump in contact. With k = 1 that is granflow's
//! definition (the speed at the first step in contact); with k > 1 it is the speed up to k Δt into the contact,
//! already slowed by the spring and dashpot, so impact-speed statistics need k = 1. Onset and end are
//! interpolated as in [`super::convert`]: t_first = t₁ − min(δ₁/v_n, k Δt), t_end = t_last + min(δ_last/v_sep,
//! k Δt); v_n_sep is the separation speed at the last dump in contact (granflow's: at the first step out of it).
//! Maximum overlap and force are maxima over the dumps (exact for k = 1). v_t_first is the translational
//! tangential relative speed |v_rel − (v_rel·n) n| (the dumps have no spins; granflow's includes ω × r at the
//! contact point). The axial position (z of the contact point x₁ − n (r₁ − δ/2), wrapped into [0, L); the wall
//! point for walls) and the element are taken at the first dump, as in granflow.
//!
//! Element tallies (`dem_elements`): collision counts per element at contact end, as granflow; particle counts,
//! per-class counts and mean v_z from the per-atom dump at the observation steps after t = 0 (granflow averages
//! over every force evaluation).
use super::ExternalError;
use super::convert::{AtomInfo, AtomSums, Lines, StepContacts, id_index, observable_row, pair_identity, parse_fields};
use crate::dem::geometry::TsgGeometry;
use crate::dem::observe::ObservableRow;
use crate::dem::vec3::Vec3;
use crate::dem::walls::ElementTally;
use crate::events::{CollisionEvent, EventSink, Flow};
use std::collections::BTreeMap;
use std::path::Path;

/// Columns of each local dump row.
pub const LOCAL_COLUMNS: usize = 19;

/// What the kneading-zone converter needs to know about a run.
#[derive(Debug, Clone)]
pub struct KneadingPlan {
    pub dt: f64,
    pub dump_every: u64,
    /// Steps between observation rows (a multiple of `dump_every`).
    pub out_every: u64,
    /// Periodic section length L (m).
    pub length: f64,
    /// Box volume (m³), the normalisation of the stress as in granflow.
    pub volume: f64,
    /// By granflow id (LIGGGHTS id − 1).
    pub atoms: Vec<AtomInfo>,
    /// DEM class of each particle id (for the per-class element counts).
    pub class_of_id: Vec<u32>,
    pub n_classes: usize,
    pub geometry: TsgGeometry,
}

/// A live contact.
#[derive(Debug, Clone, Copy)]
struct Open {
    t_first: f64,
    v_n_first: f64,
    v_t_first: f64,
    max_overlap: f64,
    max_force: f64,
    last_step: u64,
    last_delta: f64,
    /// Separation speed −v_n at the last dump (positive separating).
    last_sep: f64,
    axial: f64,
}

/// One contact seen in one dump.
#[derive(Debug, Clone, Copy)]
struct Seen {
    delta: f64,
    approach: f64,
    tangential: f64,
    force_n: f64,
    axial: f64,
}

/// Result of the conversion.
#[derive(Debug, Clone, Default)]
pub struct KneadingContacts {
    /// Particle–particle contacts at each observation step (the virial is Σ b ⊗ F₁, granflow axes).
    pub at_step: BTreeMap<u64, StepContacts>,
    pub pair_ended: u64,
    pub wall_ended: u64,
    pub open_at_end: u64,
    pub last_step: u64,
    pub stopped_by_sink: bool,
}

fn wrap(z: f64, l: f64) -> f64 {
    let w = z.rem_euclid(l);
    if w >= l { 0.0 } else { w }
}

fn v3(f: &[f64], k: usize) -> Vec3 {
    Vec3::new(f[k], f[k + 1], f[k + 2])
}

/// Normal quantities of a contact with unit normal `n` (towards body 1), relative velocity v₁ − v₂ and force F₁.
fn seen(n: Vec3, vrel: Vec3, force: Vec3, delta: f64, axial: f64) -> Seen {
    let vn = vrel.dot(n);
    Seen {
        delta,
        approach: -vn,
        tangential: (vrel - n * vn).norm(),
        force_n: force.dot(n).abs(),
        axial,
    }
}

impl KneadingPlan {
    fn pair_event(&self, i: usize, j: usize, c: &Open, t_end: f64, v_sep: f64, open: bool) -> CollisionEvent {
        CollisionEvent {
            ..self.common(
                c,
                t_end,
                v_sep,
                open,
                pair_identity(i, j, &self.atoms[i], &self.atoms[j]),
            )
        }
    }

    fn wall_event(&self, i: usize, w: usize, c: &Open, t_end: f64, v_sep: f64, open: bool) -> CollisionEvent {
        let a = &self.atoms[i];
        CollisionEvent {
            i: i as u64,
            j: w as u64,
            wall: true,
            radius_i: a.radius,
            size_class_i: a.size_class,
            porosity_class_i: a.porosity_class,
            porosity_i: a.porosity,
            liquid_i: a.liquid,
            ..self.common(c, t_end, v_sep, open, CollisionEvent::default())
        }
    }

    /// The kinematic fields of contact `c` on top of `base` (its particle fields).
    fn common(&self, c: &Open, t_end: f64, v_sep: f64, open: bool, base: CollisionEvent) -> CollisionEvent {
        CollisionEvent {
            t_first: c.t_first,
            duration: (t_end - c.t_first).max(0.0),
            v_n_first: c.v_n_first,
            v_t_first: c.v_t_first,
            v_n_sep: v_sep,
            max_overlap: c.max_overlap,
            max_force_n: c.max_force,
            axial_position: c.axial,
            element: self.geometry.element_kind_at(c.axial),
            open_at_end: open,
            ..base
        }
    }
}

/// Updates the open contacts of one kind with what one dump at `step` saw; returns the contacts that ended
/// (absent from this dump), in key order.
fn update<K: Ord + Copy>(
    open: &mut BTreeMap<K, Open>,
    seen_now: &BTreeMap<K, Seen>,
    step: u64,
    dt: f64,
    kdt: f64,
) -> Vec<(K, Open, f64, f64)> {
    let t = step as f64 * dt;
    for (key, s) in seen_now {
        match open.get_mut(key) {
            Some(c) => {
                c.max_overlap = c.max_overlap.max(s.delta);
                c.max_force = c.max_force.max(s.force_n);
                c.last_step = step;
                c.last_delta = s.delta;
                c.last_sep = -s.approach;
            }
            None => {
                let back = if s.approach > 0.0 {
                    (s.delta / s.approach).min(kdt)
                } else {
                    0.0
                };
                open.insert(
                    *key,
                    Open {
                        t_first: (t - back).max(0.0),
                        v_n_first: s.approach,
                        v_t_first: s.tangential,
                        max_overlap: s.delta,
                        max_force: s.force_n,
                        last_step: step,
                        last_delta: s.delta,
                        last_sep: -s.approach,
                        axial: s.axial,
                    },
                );
            }
        }
    }
    let ended: Vec<K> = open
        .iter()
        .filter(|(_, c)| c.last_step != step)
        .map(|(k, _)| *k)
        .collect();
    ended
        .into_iter()
        .filter_map(|k| open.remove(&k).map(|c| (k, c)))
        .map(|(k, c)| {
            let v_sep = c.last_sep;
            let fwd = if v_sep > 0.0 {
                (c.last_delta / v_sep).min(kdt)
            } else {
                kdt
            };
            (k, c, c.last_step as f64 * dt + fwd, v_sep)
        })
        .collect()
}

/// Converts the pair and wall dumps (read in lockstep) into events pushed into `sink` (pairs, then walls, in key
/// order within a dump) and counts the ended contacts per element into `tally`.
pub fn contacts(
    plan: &KneadingPlan,
    pairs: &Path,
    walls: &Path,
    sink: &mut dyn EventSink,
    tally: &mut ElementTally,
) -> Result<KneadingContacts, ExternalError> {
    let mut lp = Lines::open(pairs)?;
    let mut lw = Lines::open(walls)?;
    let n = plan.atoms.len();
    let l = plan.length;
    let kdt = plan.dump_every as f64 * plan.dt;
    let mut open_p: BTreeMap<(usize, usize), Open> = BTreeMap::new();
    let mut open_w: BTreeMap<(usize, usize), Open> = BTreeMap::new();
    let mut out = KneadingContacts::default();
    let mut record = |out: &mut KneadingContacts, e: &CollisionEvent| -> Result<(), ExternalError> {
        if !out.stopped_by_sink && sink.record(e)? == Flow::Stop {
            out.stopped_by_sink = true;
        }
        Ok(())
    };
    while let Some((step, rows)) = lp.header("ITEM: NUMBER OF ENTRIES", "ITEM: ENTRIES")? {
        let observe = step % plan.out_every == 0;
        let mut virial = [0.0; 9];
        let mut pairs_now: BTreeMap<(usize, usize), Seen> = BTreeMap::new();
        for _ in 0..rows {
            let line = lp.expect()?;
            let f: [f64; LOCAL_COLUMNS] = parse_fields(&lp, &line)?;
            let (a, b) = (id_index(&lp, n, f[12])?, id_index(&lp, n, f[13])?);
            let delta = f[18];
            if delta <= 0.0 || a == b {
                continue;
            }
            let mut d = v3(&f, 0) - v3(&f, 3);
            d.z -= l * (d.z / l).round();
            let r = d.norm();
            if r <= 0.0 {
                return Err(lp.err("coincident particle centres"));
            }
            let nrm = d * (1.0 / r);
            let force = v3(&f, 15);
            let key = (a.min(b), a.max(b));
            if pairs_now.contains_key(&key) {
                continue; // the same pair reported by two processes
            }
            if observe {
                let fa = force.to_array();
                let da = d.to_array();
                for p in 0..3 {
                    for q in 0..3 {
                        virial[3 * p + q] += da[p] * fa[q];
                    }
                }
            }
            let axial = wrap(f[2] - nrm.z * (plan.atoms[a].radius - 0.5 * delta), l);
            // Orient the normal from the lower id to the higher so both report orders agree.
            let (nrm, vrel, force) = if a < b {
                (nrm, v3(&f, 6) - v3(&f, 9), force)
            } else {
                (nrm * -1.0, v3(&f, 9) - v3(&f, 6), force * -1.0)
            };
            pairs_now.insert(key, seen(nrm, vrel, force, delta, axial));
        }
        let (wstep, wrows) = lw
            .header("ITEM: NUMBER OF ENTRIES", "ITEM: ENTRIES")?
            .ok_or_else(|| lw.err(format!("wall dump ends before step {step}")))?;
        if wstep != step {
            return Err(lw.err(format!("wall dump at step {wstep}, pair dump at step {step}")));
        }
        let mut walls_now: BTreeMap<(usize, usize), Seen> = BTreeMap::new();
        for _ in 0..wrows {
            let line = lw.expect()?;
            let f: [f64; LOCAL_COLUMNS] = parse_fields(&lw, &line)?;
            let w = f[12];
            if w.fract() != 0.0 || !(0.0..3.0).contains(&w) {
                return Err(lw.err(format!("mesh index {w} outside 0..=2")));
            }
            let i = id_index(&lw, n, f[14])?;
            let delta = f[18];
            if delta <= 0.0 {
                continue;
            }
            let (xc, xp) = (v3(&f, 0), v3(&f, 3));
            let d = xp - xc;
            let r = d.norm();
            if r <= 0.0 {
                return Err(lw.err("particle centre on the wall"));
            }
            let s = seen(d * (1.0 / r), v3(&f, 9) - v3(&f, 6), v3(&f, 15), delta, wrap(xc.z, l));
            let key = (i, w as usize);
            if walls_now.get(&key).is_none_or(|o| s.delta > o.delta) {
                walls_now.insert(key, s);
            }
        }
        for ((i, j), c, t_end, v_sep) in update(&mut open_p, &pairs_now, step, plan.dt, kdt) {
            out.pair_ended += 1;
            tally.pp_collisions[plan.geometry.element_at(c.axial)] += 1;
            record(&mut out, &plan.pair_event(i, j, &c, t_end, v_sep, false))?;
        }
        for ((i, w), c, t_end, v_sep) in update(&mut open_w, &walls_now, step, plan.dt, kdt) {
            out.wall_ended += 1;
            tally.wall_collisions[plan.geometry.element_at(c.axial)] += 1;
            record(&mut out, &plan.wall_event(i, w, &c, t_end, v_sep, false))?;
        }
        if observe {
            out.at_step.insert(
                step,
                StepContacts {
                    contacts: pairs_now.len() as u64,
                    virial,
                    ended_so_far: out.pair_ended,
                },
            );
        }
        out.last_step = step;
    }
    let t_end = out.last_step as f64 * plan.dt;
    for ((i, j), c) in &open_p {
        out.open_at_end += 1;
        record(&mut out, &plan.pair_event(*i, *j, c, t_end, 0.0, true))?;
    }
    for ((i, w), c) in &open_w {
        out.open_at_end += 1;
        record(&mut out, &plan.wall_event(*i, *w, c, t_end, 0.0, true))?;
    }
    Ok(out)
}

/// Builds the `dem_observables` rows from the per-atom dump (id radius mass x y z vx vy vz ωx ωy ωz) and adds the
/// element occupancy of every observation after t = 0 into `tally`.
pub fn observables(
    plan: &KneadingPlan,
    path: &Path,
    contacts: &KneadingContacts,
    tally: &mut ElementTally,
) -> Result<Vec<ObservableRow>, ExternalError> {
    let mut lines = Lines::open(path)?;
    let mut rows = Vec::new();
    let mut prev: Option<(u64, u64)> = None;
    let nc = plan.n_classes;
    while let Some((step, n)) = lines.header("ITEM: NUMBER OF ATOMS", "ITEM: ATOMS")? {
        let mut sums = AtomSums::empty(n);
        let sample = step > 0;
        for _ in 0..n {
            let l = lines.expect()?;
            let f: [f64; 12] = parse_fields(&lines, &l)?;
            let id = id_index(&lines, plan.atoms.len(), f[0])?;
            sums.add(&f, [f[6], f[7], f[8]]);
            if sample {
                let e = plan.geometry.element_at(f[5]);
                tally.sum_vz[e] += f[8];
                tally.particle_samples[e] += 1;
                if let Some(&k) = plan.class_of_id.get(id)
                    && let Some(c) = tally.class_samples.get_mut(e * nc + k as usize)
                {
                    *c += 1;
                }
            }
        }
        if sample {
            tally.evaluations += 1;
        }
        let c = contacts
            .at_step
            .get(&step)
            .ok_or_else(|| lines.err(format!("no contact dump at observation step {step}")))?;
        rows.push(observable_row(step, plan.dt, plan.volume, &sums, c, &mut prev));
    }
    Ok(rows)
}
