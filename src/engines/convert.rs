//! Snapshot-based conversion of an external engine's dumps into `collision_events` and `dem_observables`.
//!
//! Input: a per-contact `dump local` every k = `dump_every` steps (ids, centre distance, total normal force
//! F = k_n δ − η_n v_n, normal force vector, tangential force vector and magnitude, branch vector) and a
//! per-atom dump at the observation steps. A contact is a pair (i, j) present in consecutive contact dumps; it
//! ends at the first dump where it is absent.
//!
//! What is recovered, and how well:
//! * **Onset and end.** With k = 1 both are known to one step, as in granflow; granflow's sub-step
//!   interpolation is reproduced: t_first = t₁ − min(δ₁/v_n, k Δt), t_end = t_last + min(δ_last/v_sep, k Δt).
//!   With k > 1 the onset is quantised to k Δt (the interpolation is then an extrapolation from a state up to
//!   k Δt into the contact), contacts shorter than k Δt can be missed entirely, and a separation followed by a
//!   re-contact between two dumps is merged into one contact.
//! * **v_n_first / v_n_sep.** The dumps carry no velocities. For the linear spring–dashpot the normal velocity
//!   follows exactly from the dumped total normal force: v_approach = (F − k_n δ)/η_n (η_n > 0), evaluated at
//!   the first (last) dump of the contact — identical to granflow's definition (speed at the first step in
//!   contact) when k = 1, and the speed up to k Δt into the contact (already decelerated) when k > 1. v_n_sep is
//!   taken at the last dump in contact, granflow's at the first step out of contact (one step later; the spring
//!   is then unloaded, so the difference is of order η_n v Δt/m*). Without damping (e = 1) the speed comes from
//!   the change of δ between the first two dumps (0 for a contact seen once).
//! * **v_t_first.** From the tangential history force of the first dump, |F_t| = (k_t τ + η_t)|v_t| with τ the
//!   steps in contact so far × Δt; exact while sticking, a lower bound when the first dump is already sliding
//!   (|F_t| = μ|F|), 0 without a tangential spring.
//! * **max_overlap, max_force_n.** Maxima over the dumps (exact for k = 1, otherwise lower bounds).
//! * **axial_position.** Not recovered (the local dump has no positions): written as 0 (meaningless in the
//!   shear box anyway; the screw scenes will need per-atom positions at contact onset).
//! * **Observables.** Exact at the observation steps: granular temperature ⟨|v − u(x)|²⟩/3, kinetic energy,
//!   coordination 2C/N, stress (1/V)[Σ m v′⊗v′ + Σ_c b⊗F_i] from the dumps, mapped to granflow axes; the
//!   collision rate counts contact ends between observation rows.
use crate::dem::observe::ObservableRow;
use crate::events::{CollisionEvent, ElementKind, EventSink, Flow};
use std::collections::BTreeMap;
use std::io::BufRead;
use std::path::{Path, PathBuf};

use super::ExternalError;

/// Constant per-atom data (index = LAMMPS id − 1 = granflow id).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AtomInfo {
    /// Zero-based LAMMPS type.
    pub ty: usize,
    pub radius: f64,
    pub mass: f64,
    pub size_class: u32,
    pub porosity_class: u32,
    pub porosity: f64,
    pub liquid: f64,
}

/// Contact-law coefficients of one pair of types (as written into the engine's input).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairLaw {
    pub k_n: f64,
    pub eta_n: f64,
    pub k_t: f64,
    pub eta_t: f64,
    pub friction: f64,
    /// r_i + r_j (m).
    pub contact_distance: f64,
}

/// What the converter needs to know about a run.
#[derive(Debug, Clone, PartialEq)]
pub struct ConvertPlan {
    pub dt: f64,
    pub dump_every: u64,
    /// Steps between observation rows (a multiple of `dump_every`).
    pub out_every: u64,
    pub steps: u64,
    pub shear_rate: f64,
    /// LAMMPS box lengths (l_X, l_Y, l_Z) = granflow (L_z, L_x, L_y) (m).
    pub box_lammps: [f64; 3],
    pub volume: f64,
    pub atoms: Vec<AtomInfo>,
    pub ntypes: usize,
    /// Row-major `ntypes × ntypes`.
    pub laws: Vec<PairLaw>,
    pub events: bool,
}

/// LAMMPS axis of each granflow axis: x_g = Y_L, y_g = Z_L, z_g = X_L.
pub const AXIS_FROM_LAMMPS: [usize; 3] = [1, 2, 0];

/// A LAMMPS-frame tensor (row-major) in granflow axes.
pub fn tensor_to_granflow(t: &[f64; 9]) -> [f64; 9] {
    let m = AXIS_FROM_LAMMPS;
    let mut g = [0.0; 9];
    for p in 0..3 {
        for q in 0..3 {
            g[3 * p + q] = t[3 * m[p] + m[q]];
        }
    }
    g
}

/// Contacts at one observation step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepContacts {
    pub contacts: u64,
    /// Σ b ⊗ F_i in granflow axes (N·m), row-major.
    pub virial: [f64; 9],
    /// Contacts ended up to and including this step.
    pub ended_so_far: u64,
}

/// Result of the contact conversion.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ContactSummary {
    pub at_step: BTreeMap<u64, StepContacts>,
    pub ended: u64,
    pub open_at_end: u64,
    pub last_step: u64,
    pub stopped_by_sink: bool,
}

/// A live contact during conversion.
#[derive(Debug, Clone, Copy)]
struct Open {
    law: PairLaw,
    first_step: u64,
    t_first: f64,
    v_n_first: f64,
    v_t_first: f64,
    max_overlap: f64,
    max_force: f64,
    first_delta: f64,
    dumps: u32,
    last_step: u64,
    last_delta: f64,
    last_force: f64,
    prev_delta: f64,
}

/// Line reader that knows its file and line number (for errors).
pub(super) struct Lines {
    path: PathBuf,
    line: u64,
    inner: std::io::Lines<std::io::BufReader<std::fs::File>>,
}

impl Lines {
    pub(super) fn open(path: &Path) -> Result<Self, ExternalError> {
        let f = std::fs::File::open(path).map_err(ExternalError::fs(path, "open"))?;
        Ok(Self {
            path: path.to_path_buf(),
            line: 0,
            inner: std::io::BufReader::with_capacity(1 << 20, f).lines(),
        })
    }
    pub(super) fn err(&self, problem: impl Into<String>) -> ExternalError {
        ExternalError::Parse {
            path: self.path.clone(),
            line: self.line,
            problem: problem.into(),
        }
    }
    /// Next line, `None` at end of file.
    fn next(&mut self) -> Result<Option<String>, ExternalError> {
        match self.inner.next() {
            None => Ok(None),
            Some(r) => {
                self.line += 1;
                r.map(Some).map_err(ExternalError::fs(&self.path, "read"))
            }
        }
    }
    pub(super) fn expect(&mut self) -> Result<String, ExternalError> {
        self.next()?.ok_or_else(|| self.err("unexpected end of file"))
    }
    fn number<T: std::str::FromStr>(&mut self) -> Result<T, ExternalError> {
        let l = self.expect()?;
        l.trim()
            .parse()
            .map_err(|_| self.err(format!("expected a number, got `{l}`")))
    }
    /// Reads a block header `ITEM: TIMESTEP` … up to the `ITEM: <entries>` line; returns (step, rows).
    pub(super) fn header(&mut self, count_item: &str, rows_item: &str) -> Result<Option<(u64, usize)>, ExternalError> {
        let Some(l) = self.next()? else {
            return Ok(None);
        };
        if l.trim() != "ITEM: TIMESTEP" {
            return Err(self.err(format!("expected `ITEM: TIMESTEP`, got `{l}`")));
        }
        let step: u64 = self.number()?;
        let l = self.expect()?;
        if !l.starts_with(count_item) {
            return Err(self.err(format!("expected `{count_item}`, got `{l}`")));
        }
        let rows: usize = self.number()?;
        let l = self.expect()?;
        if !l.starts_with("ITEM: BOX BOUNDS") {
            return Err(self.err(format!("expected `ITEM: BOX BOUNDS`, got `{l}`")));
        }
        for _ in 0..3 {
            self.expect()?;
        }
        let l = self.expect()?;
        if !l.starts_with(rows_item) {
            return Err(self.err(format!("expected `{rows_item}`, got `{l}`")));
        }
        Ok(Some((step, rows)))
    }
}

pub(super) fn parse_fields<const N: usize>(lines: &Lines, l: &str) -> Result<[f64; N], ExternalError> {
    let mut out = [0.0; N];
    let mut it = l.split_ascii_whitespace();
    for o in out.iter_mut() {
        let w = it
            .next()
            .ok_or_else(|| lines.err(format!("expected {N} fields in `{l}`")))?;
        *o = w.parse().map_err(|_| lines.err(format!("bad number `{w}`")))?;
    }
    Ok(out)
}

pub(super) fn id_index(lines: &Lines, n_atoms: usize, id: f64) -> Result<usize, ExternalError> {
    let k = id.round() as i64 - 1;
    if id.fract() != 0.0 || k < 0 || k as usize >= n_atoms {
        return Err(lines.err(format!("atom id {id} outside 1..={n_atoms}")));
    }
    Ok(k as usize)
}

impl ConvertPlan {
    fn law(&self, i: usize, j: usize) -> PairLaw {
        self.laws[self.atoms[i].ty * self.ntypes + self.atoms[j].ty]
    }
}

/// Approach speed from the total normal force (positive approaching), `None` without damping.
fn approach_from_force(law: &PairLaw, delta: f64, force: f64) -> Option<f64> {
    (law.eta_n > 0.0).then(|| (force - law.k_n * delta) / law.eta_n)
}

/// The particle fields of a particle–particle event between atoms `i` and `j` (kinematics left at default).
pub(super) fn pair_identity(i: usize, j: usize, a: &AtomInfo, b: &AtomInfo) -> CollisionEvent {
    CollisionEvent {
        i: i as u64,
        j: j as u64,
        wall: false,
        radius_i: a.radius,
        radius_j: b.radius,
        size_class_i: a.size_class,
        size_class_j: b.size_class,
        porosity_class_i: a.porosity_class,
        porosity_class_j: b.porosity_class,
        porosity_i: a.porosity,
        porosity_j: b.porosity,
        liquid_i: a.liquid,
        liquid_j: b.liquid,
        ..Default::default()
    }
}

fn event(plan: &ConvertPlan, i: usize, j: usize, c: &Open, t_end: f64, v_sep: f64, open: bool) -> CollisionEvent {
    CollisionEvent {
        t_first: c.t_first,
        duration: (t_end - c.t_first).max(0.0),
        v_n_first: c.v_n_first,
        v_t_first: c.v_t_first,
        v_n_sep: v_sep,
        max_overlap: c.max_overlap,
        max_force_n: c.max_force,
        bridge_formed: false,
        bridge_ruptured: false,
        bridge_volume: 0.0,
        axial_position: 0.0,
        element: ElementKind::None,
        open_at_end: open,
        ..pair_identity(i, j, &plan.atoms[i], &plan.atoms[j])
    }
}

/// Converts the per-contact dump into events (pushed into `sink` in end order, pairs sorted within a step) and
/// per-observation-step contact counts and virials.
pub fn contacts(plan: &ConvertPlan, path: &Path, sink: &mut dyn EventSink) -> Result<ContactSummary, ExternalError> {
    let mut lines = Lines::open(path)?;
    let mut open: BTreeMap<(usize, usize), Open> = BTreeMap::new();
    let mut sum = ContactSummary::default();
    let kdt = plan.dump_every as f64 * plan.dt;
    let mut record = |sum: &mut ContactSummary, e: &CollisionEvent| -> Result<(), ExternalError> {
        if !sum.stopped_by_sink && sink.record(e)? == Flow::Stop {
            sum.stopped_by_sink = true;
        }
        Ok(())
    };
    while let Some((step, rows)) = lines.header("ITEM: NUMBER OF ENTRIES", "ITEM: ENTRIES")? {
        let t = step as f64 * plan.dt;
        let observe = step % plan.out_every == 0;
        let mut virial = [0.0; 9];
        let mut count = 0u64;
        for _ in 0..rows {
            let l = lines.expect()?;
            let f: [f64; 14] = parse_fields(&lines, &l)?;
            let (a, b) = (
                id_index(&lines, plan.atoms.len(), f[0])?,
                id_index(&lines, plan.atoms.len(), f[1])?,
            );
            let key = (a.min(b), a.max(b));
            let law = plan.law(a, b);
            let delta = law.contact_distance - f[2];
            if delta <= 0.0 {
                continue;
            }
            let force = f[3];
            if let Some(c) = open.get(&key)
                && c.last_step == step
            {
                continue; // the same pair reported by two processes
            }
            count += 1;
            if observe {
                let fi = [f[4] + f[7], f[5] + f[8], f[6] + f[9]];
                // Branch vector x_1 − x_2 is reported for patom1 = a; F is the force on a.
                let br = [f[11], f[12], f[13]];
                for p in 0..3 {
                    for q in 0..3 {
                        virial[3 * p + q] += br[p] * fi[q];
                    }
                }
            }
            match open.get_mut(&key) {
                Some(c) => {
                    if c.dumps == 1 && law.eta_n <= 0.0 {
                        c.v_n_first = (delta - c.first_delta) / kdt;
                    }
                    c.max_overlap = c.max_overlap.max(delta);
                    c.max_force = c.max_force.max(force.abs());
                    c.prev_delta = c.last_delta;
                    c.last_delta = delta;
                    c.last_force = force;
                    c.last_step = step;
                    c.dumps += 1;
                }
                None => {
                    let approach = approach_from_force(&law, delta, force).unwrap_or(0.0);
                    let back = if approach > 0.0 {
                        (delta / approach).min(kdt)
                    } else {
                        0.0
                    };
                    let t_first = (t - back).max(0.0);
                    let ft = f[10].abs();
                    let v_t = if law.k_t > 0.0 || law.eta_t > 0.0 {
                        let tau = ((t - t_first) / plan.dt).ceil().max(1.0) * plan.dt;
                        ft / (law.k_t * tau + law.eta_t)
                    } else {
                        0.0
                    };
                    open.insert(
                        key,
                        Open {
                            law,
                            first_step: step,
                            t_first,
                            v_n_first: approach,
                            v_t_first: v_t,
                            max_overlap: delta,
                            max_force: force.abs(),
                            first_delta: delta,
                            dumps: 1,
                            last_step: step,
                            last_delta: delta,
                            last_force: force,
                            prev_delta: f64::NAN,
                        },
                    );
                }
            }
        }
        // Contacts absent from this dump have ended.
        let ended: Vec<(usize, usize)> = open
            .iter()
            .filter(|(_, c)| c.last_step != step)
            .map(|(k, _)| *k)
            .collect();
        for key in ended {
            let Some(c) = open.remove(&key) else { continue };
            let v_sep = match approach_from_force(&c.law, c.last_delta, c.last_force) {
                Some(a) => -a,
                None if c.prev_delta.is_finite() => (c.prev_delta - c.last_delta) / kdt,
                None => 0.0,
            };
            let fwd = if v_sep > 0.0 {
                (c.last_delta / v_sep).min(kdt)
            } else {
                kdt
            };
            let t_end = c.last_step as f64 * plan.dt + fwd;
            debug_assert!(c.first_step <= c.last_step);
            sum.ended += 1;
            record(&mut sum, &event(plan, key.0, key.1, &c, t_end, v_sep, false))?;
        }
        if observe {
            sum.at_step.insert(
                step,
                StepContacts {
                    contacts: count,
                    virial: tensor_to_granflow(&virial),
                    ended_so_far: sum.ended,
                },
            );
        }
        sum.last_step = step;
    }
    let t_end = sum.last_step as f64 * plan.dt;
    for (key, c) in &open {
        sum.open_at_end += 1;
        record(&mut sum, &event(plan, key.0, key.1, c, t_end, 0.0, true))?;
    }
    Ok(sum)
}

/// Builds the `dem_observables` rows from the per-atom dump and the contact summary.
pub fn observables(
    plan: &ConvertPlan,
    path: &Path,
    contacts: &ContactSummary,
) -> Result<Vec<ObservableRow>, ExternalError> {
    let mut lines = Lines::open(path)?;
    let mut rows = Vec::new();
    let ly = plan.box_lammps[1];
    let mut prev: Option<(u64, u64)> = None;
    while let Some((step, n)) = lines.header("ITEM: NUMBER OF ATOMS", "ITEM: ATOMS")? {
        let mut sums = AtomSums::empty(n);
        for _ in 0..n {
            let l = lines.expect()?;
            let f: [f64; 12] = parse_fields(&lines, &l)?;
            sums.add(&f, [f[6] - plan.shear_rate * (f[4] - 0.5 * ly), f[7], f[8]]);
        }
        let c = contacts
            .at_step
            .get(&step)
            .ok_or_else(|| lines.err(format!("no contact dump at observation step {step}")))?;
        sums.kin = tensor_to_granflow(&sums.kin);
        rows.push(observable_row(step, plan.dt, plan.volume, &sums, c, &mut prev));
    }
    Ok(rows)
}

/// Sums over the atoms of one observation dump: Σ m v′⊗v′ (granflow axes), Σ |v′|², kinetic energy, solid volume.
#[derive(Debug, Clone, Copy)]
pub(super) struct AtomSums {
    pub kin: [f64; 9],
    pub t_sum: f64,
    pub ke: f64,
    pub vol: f64,
    pub n: usize,
}

impl AtomSums {
    pub(super) fn empty(n: usize) -> Self {
        Self {
            kin: [0.0; 9],
            t_sum: 0.0,
            ke: 0.0,
            vol: 0.0,
            n,
        }
    }

    /// Adds one atom of a dump row `id radius mass x y z vx vy vz ωx ωy ωz` (the dump's axes), `vp` its velocity
    /// relative to the imposed flow. Kinetic energy includes rotation of a solid sphere, I = 0.4 m r².
    pub(super) fn add(&mut self, f: &[f64; 12], vp: [f64; 3]) {
        let (r, m) = (f[1], f[2]);
        let v = [f[6], f[7], f[8]];
        self.t_sum += vp.iter().map(|c| c * c).sum::<f64>();
        for p in 0..3 {
            for q in 0..3 {
                self.kin[3 * p + q] += m * vp[p] * vp[q];
            }
        }
        let w2 = f[9] * f[9] + f[10] * f[10] + f[11] * f[11];
        self.ke += 0.5 * m * v.iter().map(|c| c * c).sum::<f64>() + 0.5 * 0.4 * m * r * r * w2;
        self.vol += 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
    }
}

/// One `dem_observables` row from an observation step's atom sums and contacts in a volume `volume`: stress
/// (1/V)[Σ m v′⊗v′ + Σ b⊗F], coordination 2C/N, granular temperature Σ|v′|²/3N, and the collision rate as the
/// contacts ended since `prev` (the previous row's step and ended count, updated here) per unit time.
pub(super) fn observable_row(
    step: u64,
    dt: f64,
    volume: f64,
    s: &AtomSums,
    c: &StepContacts,
    prev: &mut Option<(u64, u64)>,
) -> ObservableRow {
    let stress: [f64; 9] = std::array::from_fn(|k| (s.kin[k] + c.virial[k]) / volume);
    let rate = match *prev {
        Some((s0, e0)) if step > s0 => (c.ended_so_far - e0) as f64 / ((step - s0) as f64 * dt),
        _ => 0.0,
    };
    *prev = Some((step, c.ended_so_far));
    let nn = s.n.max(1) as f64;
    ObservableRow {
        time: step as f64 * dt,
        step,
        particles: s.n as u64,
        coordination: 2.0 * c.contacts as f64 / nn,
        granular_temperature: s.t_sum / (3.0 * nn),
        stress,
        collision_rate: rate,
        kinetic_energy: s.ke,
        solid_fraction: s.vol / volume,
        bridges_per_particle: 0.0,
        bridge_liquid_fraction: 0.0,
    }
}
