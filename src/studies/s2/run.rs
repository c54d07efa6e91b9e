//! Running the S2 cases: every case at every seed, in parallel over (case, seed) with one thread per run (the
//! DEM is deterministic per seed, so the outputs do not depend on the thread count); finished runs are kept in
//! a [`RunStore`] so that an interrupted study resumes. With `pre_shear` each
//! (φ, shear rate, seed) state is first sheared dry to stationarity once ([`crate::dem::phase::pre_shear`]) and
//! every case of that state starts from a copy of it, wetted at t_0 ([`crate::dem::World::wet`]).
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use super::params::{Case, S2StudyParams};
use super::{S2_CASES, S2_RUNS};
use crate::core::schema::TableSchema;
use crate::dem::phase::{PreShear, pre_shear, run_phase};
use crate::dem::snapshot::{NoFrames, StartEnd};
use crate::dem::{DemError, WettingZone, World, setup};
use crate::events::NullSink;
use crate::io::{Column, IoError, TableData};

/// One case at one seed: series from t_0 (index 0 is the wetting instant) and cost.
#[derive(Debug, Clone, Default)]
pub struct SeedRun {
    pub seed: u64,
    /// Time since t_0 (s) and strain γ (t − t_0).
    pub time: Vec<f64>,
    pub strain: Vec<f64>,
    pub z: Vec<f64>,
    pub v: Vec<f64>,
    pub coordination: Vec<f64>,
    pub surface: Vec<f64>,
    pub bridge: Vec<f64>,
    pub wet: Vec<u64>,
    pub bridge_q50: Vec<f64>,
    pub particles: u64,
    pub wetted: u64,
    /// Steps after t_0.
    pub steps: u64,
    pub dt: f64,
    pub pre: PreShear,
    /// Wall time of the wet phase (s; the shared pre-shear is in `pre_wall_s`).
    pub wall_s: f64,
    pub pre_wall_s: f64,
    /// Liquid added by a source zone after t_0 (m³).
    pub liquid_added: f64,
}

/// Every seed of one case.
#[derive(Debug, Clone, Default)]
pub struct CaseResult {
    pub seeds: Vec<SeedRun>,
}

impl CaseResult {
    /// Per-seed series of `f` (all seeds share the sample times).
    pub fn series<'a>(&'a self, f: impl Fn(&'a SeedRun) -> &'a [f64] + 'a) -> impl Iterator<Item = &'a [f64]> + 'a {
        self.seeds.iter().map(f)
    }
    /// Samples common to all seeds.
    pub fn len(&self) -> usize {
        self.seeds.iter().map(|s| s.z.len()).min().unwrap_or(0)
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    pub fn strain(&self) -> &[f64] {
        let n = self.len();
        self.seeds.first().map_or(&[][..], |s| &s.strain[..n])
    }
    /// Seed mean of `f` at every common sample.
    pub fn mean(&self, f: impl Fn(&SeedRun) -> &[f64]) -> Vec<f64> {
        let n = self.len();
        let k = self.seeds.len().max(1) as f64;
        (0..n)
            .map(|s| self.seeds.iter().map(|r| f(r)[s]).sum::<f64>() / k)
            .collect()
    }
}

/// Where finished runs are kept between builds (the `s2_study` stage keeps each as a nested store entry), so
/// that an interrupted study resumes with the runs it had finished.
pub trait RunStore: Sync {
    type Error: From<DemError> + Send;
    /// The stored run of `c` at `seed`, if there is one.
    fn load(&self, c: &Case, seed: u64) -> Result<Option<SeedRun>, Self::Error>;
    /// Keeps a finished run; `frames` are its start and end states when it is the captured case.
    fn save(&self, c: &Case, seed: u64, run: &SeedRun, frames: Option<&StartEnd>) -> Result<(), Self::Error>;
}

/// Keeps nothing (tests, one-off runs).
pub struct NoStore;

impl RunStore for NoStore {
    type Error = DemError;
    fn load(&self, _: &Case, _: u64) -> Result<Option<SeedRun>, DemError> {
        Ok(None)
    }
    fn save(&self, _: &Case, _: u64, _: &SeedRun, _: Option<&StartEnd>) -> Result<(), DemError> {
        Ok(())
    }
}

/// Key of a pre-sheared state: (φ, shear rate) bit patterns and the seed.
type StateKey = (u64, u64, u64);

fn state_key(c: &Case, seed: u64) -> StateKey {
    (c.solid_fraction.to_bits(), c.rate.to_bits(), seed)
}

/// Runs every case at every seed (loading the runs `store` already has, saving the others as they finish); the
/// captured case's first seed is saved with its start and end frames. Results are in case order, seeds in
/// `p.seeds` order.
pub fn run_cases<S: RunStore>(
    p: &S2StudyParams,
    cases: &[Case],
    capture: Option<usize>,
    progress: &(dyn Fn(f64) + Sync),
    store: &S,
) -> Result<Vec<CaseResult>, S::Error> {
    let jobs: Vec<(usize, u64)> = (0..cases.len())
        .flat_map(|k| p.seeds.iter().map(move |&s| (k, s)))
        .collect();
    let mut done_runs: Vec<Option<SeedRun>> = Vec::with_capacity(jobs.len());
    for &(k, s) in &jobs {
        done_runs.push(store.load(&cases[k], s)?);
    }
    let todo: Vec<usize> = (0..jobs.len()).filter(|&j| done_runs[j].is_none()).collect();
    // Cost of a job ∝ steps × particles ∝ strain/rate × φ; the pre-shear counts as its strain.
    let cost = |c: &Case, strain: f64| strain / c.rate.abs().max(1e-300) * c.solid_fraction;
    let pre_strain = if p.pre_shear {
        p.pre_shear_options.min_strain
    } else {
        0.0
    };
    let mut keys: Vec<(StateKey, usize, u64)> = Vec::new();
    if p.pre_shear {
        for &j in &todo {
            let (k, s) = jobs[j];
            let key = state_key(&cases[k], s);
            if !keys.iter().any(|(x, _, _)| *x == key) {
                keys.push((key, k, s));
            }
        }
    }
    let total = keys.iter().map(|&(_, k, _)| cost(&cases[k], pre_strain)).sum::<f64>()
        + todo
            .iter()
            .map(|&j| cost(&cases[jobs[j].0], cases[jobs[j].0].strain))
            .sum::<f64>();
    let done = AtomicU64::new(0);
    let tick = |w: f64| {
        let before = done.fetch_add((w / total.max(1e-300) * 1e9) as u64, Ordering::Relaxed) as f64 / 1e9;
        progress((before + w / total.max(1e-300)).min(1.0));
    };

    // Dry pre-sheared states, one per (φ, rate, seed) still needed.
    let states = par_map(
        keys.len(),
        |a| cost(&cases[keys[a].1], pre_strain),
        |a| {
            let (key, k, seed) = keys[a];
            let c = &cases[k];
            let t = Instant::now();
            let mut cfg = p.case_config(c, seed);
            cfg.liquid.wetting_zone = WettingZone::None;
            let mut world = setup::build(&cfg, &mut NullSink::default())?.world;
            let pre = pre_shear(&mut world, c.rate, &p.pre_shear_options)?;
            tick(cost(c, pre_strain));
            Ok::<_, S::Error>((key, world, pre, t.elapsed().as_secs_f64()))
        },
    )?;
    let runs = par_map(
        todo.len(),
        |a| {
            let c = &cases[jobs[todo[a]].0];
            cost(c, c.strain)
        },
        |a| {
            let (k, seed) = jobs[todo[a]];
            let c = &cases[k];
            let state = states.iter().find(|(key, ..)| *key == state_key(c, seed));
            let want_frames = capture == Some(k) && seed == p.seeds[0];
            let (run, frames) = run_one(p, c, seed, state.map(|(_, w, pre, t)| (w, *pre, *t)), want_frames)?;
            store.save(c, seed, &run, frames.as_ref())?;
            tick(cost(c, c.strain));
            Ok::<_, S::Error>(run)
        },
    )?;
    for (a, run) in runs.into_iter().enumerate() {
        done_runs[todo[a]] = Some(run);
    }
    let mut results = vec![CaseResult::default(); cases.len()];
    for (&(k, _), run) in jobs.iter().zip(done_runs) {
        results[k].seeds.extend(run);
    }
    Ok(results)
}

/// Maps `f` over `0..n` on as many OS threads as the current rayon pool has, each item in a fresh one-thread
/// pool (so the DEM's inner parallel loops run serially and runs never oversubscribe the cores); items are
/// taken longest-first by `cost`. Results are in index order whatever the thread count; the first error (in
/// index order) is returned.
fn par_map<T: Send, E: From<DemError> + Send>(
    n: usize,
    cost: impl Fn(usize) -> f64 + Sync,
    f: impl Fn(usize) -> Result<T, E> + Sync,
) -> Result<Vec<T>, E> {
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| cost(b).total_cmp(&cost(a)).then(a.cmp(&b)));
    let threads = rayon::current_num_threads().clamp(1, n.max(1));
    let next = std::sync::atomic::AtomicUsize::new(0);
    let slots: Vec<std::sync::Mutex<Option<Result<T, E>>>> = (0..n).map(|_| std::sync::Mutex::new(None)).collect();
    let failed = std::sync::atomic::AtomicBool::new(false);
    std::thread::scope(|scope| {
        for _ in 0..threads {
            scope.spawn(|| {
                let pool = crate::core::par::pool(1);
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= n || failed.load(Ordering::Relaxed) {
                        break;
                    }
                    let k = order[i];
                    let r = pool.install(|| f(k));
                    if r.is_err() {
                        failed.store(true, Ordering::Relaxed);
                    }
                    *slots[k].lock().unwrap_or_else(|e| e.into_inner()) = Some(r);
                }
            });
        }
    });
    // An item is skipped (None) only after another failed, so an error is always found when one is missing.
    let (mut out, mut err) = (Vec::with_capacity(n), None);
    for s in slots {
        match s.into_inner().unwrap_or_else(|e| e.into_inner()) {
            Some(Ok(t)) => out.push(t),
            Some(Err(e)) => err = err.or(Some(e)),
            None => {}
        }
    }
    match err {
        Some(e) => Err(e),
        None => Ok(out),
    }
}

/// One case at one seed, from a pre-sheared state when given.
fn run_one(
    p: &S2StudyParams,
    c: &Case,
    seed: u64,
    state: Option<(&World, PreShear, f64)>,
    want_frames: bool,
) -> Result<(SeedRun, Option<StartEnd>), DemError> {
    let cfg = p.case_config(c, seed);
    let start = Instant::now();
    let mut sink = NullSink::default();
    let (mut world, wetted, pre, pre_wall) = match state {
        Some((w, pre, t)) => {
            let mut w = w.clone();
            let n = w.wet(cfg.liquid.wetting_zone, cfg.particles.diameter_m);
            (w, n as u64, pre, t)
        }
        None => {
            let s = setup::build(&cfg, &mut sink)?;
            (s.world, s.wetted as u64, PreShear::default(), 0.0)
        }
    };
    let (t0, added0) = (world.time, world.liquid_added());
    let steps = (c.strain / (c.rate.abs() * world.dt)).ceil() as u64;
    let interval = p.sample_interval(c);
    let mut frames = StartEnd::default();
    let phase = if want_frames {
        run_phase(&mut world, steps, interval, &mut sink, &mut |_| {}, &mut frames)?
    } else {
        run_phase(&mut world, steps, interval, &mut sink, &mut |_| {}, &mut NoFrames)?
    };
    let mut r = SeedRun {
        seed,
        particles: world.particles.len() as u64,
        wetted,
        steps,
        dt: world.dt,
        pre,
        pre_wall_s: pre_wall,
        liquid_added: world.liquid_added() - added0,
        ..Default::default()
    };
    for (o, l) in phase.rows.iter().zip(&phase.liquid_rows) {
        let t = o.time - t0;
        r.time.push(t);
        r.strain.push(t * c.rate);
        r.z.push(o.bridges_per_particle);
        r.v.push(o.bridge_liquid_fraction);
        r.coordination.push(o.coordination);
        r.surface.push(l.inventory.surface);
        r.bridge.push(l.inventory.bridges);
        r.wet.push(l.wet_particles);
        r.bridge_q50.push(l.bridge_q[1]);
    }
    r.wall_s = start.elapsed().as_secs_f64();
    Ok((r, want_frames.then_some(frames)))
}

pub(super) fn run_rows(t: &mut Rows, c: &Case, s: &SeedRun) {
    for k in 0..s.z.len() {
        t.s("case", &c.name);
        t.u("seed", s.seed);
        t.f("solid_fraction", c.solid_fraction);
        t.f("liquid_loading", c.loading);
        t.f("wetting_zone_dp", c.width_dp);
        t.f("shear_rate_per_s", c.rate);
        t.f("time_s", s.time[k]);
        t.f("strain", s.strain[k]);
        t.f("bridges_per_particle", s.z[k]);
        t.f("bridge_liquid_fraction", s.v[k]);
        t.f("coordination_number", s.coordination[k]);
        t.f("surface_liquid_m3", s.surface[k]);
        t.f("bridge_liquid_m3", s.bridge[k]);
        t.u("wet_particles", s.wet[k]);
        t.f("bridge_volume_q50_m3", s.bridge_q50[k]);
    }
}

pub(super) fn case_row(t: &mut Rows, c: &Case, s: &SeedRun) {
    t.s("case", &c.name);
    t.u("seed", s.seed);
    t.u("particles", s.particles);
    t.u("wetted", s.wetted);
    t.u("steps", s.steps);
    t.f("dt_s", s.dt);
    t.f("pre_shear_strain", s.pre.strain);
    t.b("pre_shear_stationary", s.pre.stationary);
    t.f("pre_shear_rate_change", s.pre.rate_change);
    t.f("pre_shear_temperature_change", s.pre.temperature_change);
    t.f("wall_time_s", s.wall_s);
    t.f("pre_shear_wall_time_s", s.pre_wall_s);
    t.f("liquid_added_m3", s.liquid_added);
}

/// One run as its `s2_runs` rows and its `s2_cases` row (how a [`RunStore`] keeps it).
pub fn run_tables(c: &Case, s: &SeedRun) -> [TableData; 2] {
    let (mut a, mut b) = (Rows::default(), Rows::default());
    run_rows(&mut a, c, s);
    case_row(&mut b, c, s);
    [a.table(&S2_RUNS), b.table(&S2_CASES)]
}

/// The run kept by [`run_tables`] (`runs`: its `s2_runs` rows in time order; `cases`: its one `s2_cases` row).
/// A missing column or a wrong row count is an [`IoError::InvalidData`] naming the table and column.
pub fn run_from_tables(runs: &TableData, cases: &TableData) -> Result<SeedRun, IoError> {
    let missing = |t: &TableData, n: &str, dtype: &str| IoError::InvalidData {
        table: t.schema.name,
        column: n.to_string(),
        problem: format!("is missing or not {dtype}"),
    };
    let f = |t: &TableData, n: &str| -> Result<Vec<f64>, IoError> {
        t.col(n)
            .and_then(Column::as_f64)
            .map(<[f64]>::to_vec)
            .ok_or_else(|| missing(t, n, "Float64"))
    };
    let u = |t: &TableData, n: &str| -> Result<Vec<u64>, IoError> {
        t.col(n)
            .and_then(Column::as_u64)
            .map(<[u64]>::to_vec)
            .ok_or_else(|| missing(t, n, "UInt64"))
    };
    if cases.rows() != 1 {
        return Err(IoError::InvalidData {
            table: cases.schema.name,
            column: "seed".to_string(),
            problem: format!("holds {} rows, expected 1 (one run)", cases.rows()),
        });
    }
    let one = |n: &str| f(cases, n).map(|v| v[0]);
    let stationary = cases
        .col("pre_shear_stationary")
        .and_then(Column::as_bool)
        .map(|v| v[0])
        .ok_or_else(|| missing(cases, "pre_shear_stationary", "Boolean"))?;
    Ok(SeedRun {
        seed: u(cases, "seed")?[0],
        time: f(runs, "time_s")?,
        strain: f(runs, "strain")?,
        z: f(runs, "bridges_per_particle")?,
        v: f(runs, "bridge_liquid_fraction")?,
        coordination: f(runs, "coordination_number")?,
        surface: f(runs, "surface_liquid_m3")?,
        bridge: f(runs, "bridge_liquid_m3")?,
        wet: u(runs, "wet_particles")?,
        bridge_q50: f(runs, "bridge_volume_q50_m3")?,
        particles: u(cases, "particles")?[0],
        wetted: u(cases, "wetted")?[0],
        steps: u(cases, "steps")?[0],
        dt: one("dt_s")?,
        pre: crate::dem::phase::PreShear {
            strain: one("pre_shear_strain")?,
            rate_change: one("pre_shear_rate_change")?,
            temperature_change: one("pre_shear_temperature_change")?,
            stationary,
            ..Default::default()
        },
        wall_s: one("wall_time_s")?,
        pre_wall_s: one("pre_shear_wall_time_s")?,
        liquid_added: one("liquid_added_m3")?,
    })
}

/// Column builder by name (every row sets every column once).
#[derive(Default)]
pub(super) struct Rows {
    cols: Vec<(&'static str, Column)>,
}

impl Rows {
    fn slot(&mut self, name: &'static str, empty: fn() -> Column) -> &mut Column {
        let k = match self.cols.iter().position(|(n, _)| *n == name) {
            Some(k) => k,
            None => {
                self.cols.push((name, empty()));
                self.cols.len() - 1
            }
        };
        &mut self.cols[k].1
    }
    pub(super) fn f(&mut self, name: &'static str, x: f64) {
        if let Column::F64(v) = self.slot(name, || Column::F64(vec![])) {
            v.push(x);
        }
    }
    pub(super) fn u(&mut self, name: &'static str, x: u64) {
        if let Column::U64(v) = self.slot(name, || Column::U64(vec![])) {
            v.push(x);
        }
    }
    pub(super) fn s(&mut self, name: &'static str, x: &str) {
        if let Column::Str(v) = self.slot(name, || Column::Str(vec![])) {
            v.push(x.to_string());
        }
    }
    pub(super) fn b(&mut self, name: &'static str, x: bool) {
        if let Column::Bool(v) = self.slot(name, || Column::Bool(vec![])) {
            v.push(x);
        }
    }
    pub(super) fn table(self, schema: &'static TableSchema) -> TableData {
        if self.cols.is_empty() {
            return TableData::empty(schema);
        }
        TableData::named(schema, self.cols).expect("the S2 builders set every schema column once per row")
    }
}
