//! `pipeline bench dem`: cost of the embedded DEM on a dry sheared box against LAMMPS on the same box
//! in the same run.
//!
//! The box is the S2 Table 1 material (1 mm spheres, E = 3.45 GPa, e = 0.9, μ = 0.1) at φ = 0.4, sheared at
//! 2219 1/s in a Lees–Edwards box of 20 × 5 × 20 d_p (1528 particles), scaled in all three directions for the
//! larger sizes. For every size it measures, from the same initial state and for the same number of steps:
//! - the embedded engine on 1 and on 2 threads with events off (a null sink), and with events streamed to Parquet;
//!   the 1- and 2-thread end states are compared bit for bit;
//! - LAMMPS (`lmp`, GRANULAR `pair_style granular hooke`) on 1 process and on 2 MPI ranks, from the deck the `dem`
//!   stage writes for `engine = "lammps"` ([`crate::engines::lammps::deck`]) with its dumps removed, so both
//!   engines only integrate; its time is LAMMPS' own "Loop time".
//!
//! Both engines use the linear (Hooke) spring–dashpot law, the law the LAMMPS mapping supports, and the same Δt;
//! one more embedded row gives the Hertz–Mindlin law's cost at the first size. LAMMPS is skipped with the reason
//! printed when `lmp` (or `mpirun` for 2 ranks) is not on PATH (`scripts/install-dem-engines.sh` installs both).
//! Output: one human-readable line per measurement and a final JSON line (`{"bench":"dem",…}`).
use crate::dem::contact::{DampingModel, NormalModel};
use crate::dem::{DemConfig, RunLength, SceneConfig, ShearRate, StepExecutor, TEAM_MAX_PARTICLES, setup};
use crate::events::parquet::ParquetSink;
use crate::events::{EventSink, NullSink};
use crate::pipeline::PipelineError;
use std::path::Path;
use std::time::Instant;

/// What to measure.
#[derive(Debug, Clone)]
pub struct DemBench {
    /// Target particle counts (the box is scaled to hold about this many).
    pub particles: Vec<usize>,
    /// Particle-steps per measurement (the step count is this over the particle count, at least 100).
    pub work: f64,
    /// Run LAMMPS when `lmp` is found.
    pub lammps: bool,
    /// Verlet skin fraction for both engines (`None`: the DEM stage's default).
    pub skin: Option<f64>,
}

/// Shear rate of the benchmark box (1/s).
const SHEAR_RATE: f64 = 2219.0;
/// Strain sheared before timing, so that the box has left its contact-free start lattice (1 strain unit).
const WARM_UP_STRAIN: f64 = 1.0;
/// Each measurement is repeated this many times from the same state; the fastest counts.
const REPEATS: usize = 3;
/// Steps run untimed on each copy of the warmed box before its clock starts.
const UNTIMED: u64 = 20;

/// The benchmark box holding about `n` particles, run for `steps` steps.
pub fn config(n: usize, steps: u64, normal: NormalModel) -> DemConfig {
    let mut c = DemConfig::default();
    let SceneConfig::ShearBox(b) = &mut c.scene else {
        unreachable!("the default scene is the shear box")
    };
    let scale = (n as f64 / 1528.0).cbrt();
    let round = |x: f64| (x * scale * 100.0).round() / 100.0;
    (b.length_x_dp, b.length_y_dp, b.length_z_dp) = (round(20.0), round(5.0), round(20.0));
    b.solid_fraction = 0.4;
    b.shear = ShearRate::Rate { per_s: SHEAR_RATE };
    c.contact.normal = normal;
    if normal == NormalModel::Hertz {
        c.contact.damping = DampingModel::HertzRestitution;
    }
    c.run = RunLength::Steps { steps };
    c
}

/// One embedded measurement: wall time per step (s) and the end state's positions.
struct Embedded {
    per_step_s: f64,
    /// Of the timed window, the time spent closing the events file (last batch, writer thread, fsync, rename).
    finish_s: f64,
    /// Of the timed window, the stepping thread's time inside the sink's `record` calls.
    record_s: f64,
    steps: u64,
    particles: usize,
    events: u64,
    /// Neighbour-list builds in the timed steps, and the list's length at the end.
    builds: u64,
    pairs: usize,
    end: Vec<[f64; 3]>,
}

/// A sink that times its inner sink's `record` calls (the stepping thread's own share of the events cost, which
/// the run-to-run noise of the machine does not blur as it blurs a difference of two runs).
struct TimedSink {
    inner: ParquetSink,
    record_s: f64,
}

impl EventSink for TimedSink {
    fn record(
        &mut self,
        event: &crate::events::CollisionEvent,
    ) -> Result<crate::events::Flow, crate::events::EventsError> {
        let t = Instant::now();
        let r = self.inner.record(event);
        self.record_s += t.elapsed().as_secs_f64();
        r
    }
    fn finish(&mut self) -> Result<u64, crate::events::EventsError> {
        self.inner.finish()
    }
}

/// The stepping thread's time in the sink (records and the close) over the events-off run time.
fn in_sink(ev: &Embedded, off: &Embedded) -> f64 {
    (ev.record_s + ev.finish_s) / (off.per_step_s * off.steps as f64)
}

/// Events cost per step of `ev` over `off` without the one-off close of the events file, whose fixed cost
/// (fsync, rename) a short timed window would otherwise spread over its few steps.
fn steady(ev: &Embedded, off: &Embedded) -> f64 {
    (ev.per_step_s - ev.finish_s / ev.steps as f64) / off.per_step_s - 1.0
}

/// The box of `c` after [`WARM_UP_STRAIN`] (on 2 threads; the state does not depend on it) and the steps that took.
fn warmed(c: &DemConfig) -> Result<(crate::dem::World, u64), String> {
    crate::core::par::pool(2).install(|| {
        let s = setup::build(c, &mut NullSink::default()).map_err(|e| e.to_string())?;
        let steps = (WARM_UP_STRAIN / (s.shear_rate * s.world.dt)).ceil() as u64;
        let mut w = s.world;
        let mut null = NullSink::default();
        for _ in 0..steps {
            w.step(&mut null, true).map_err(|e| e.to_string())?;
        }
        Ok((w, steps))
    })
}

/// The executor that [`StepExecutor::Auto`] does not pick for a box of `n` particles.
fn other_executor(n: usize) -> StepExecutor {
    if n <= TEAM_MAX_PARTICLES {
        StepExecutor::ForkJoin
    } else {
        StepExecutor::Team
    }
}

fn executor_name(e: StepExecutor) -> &'static str {
    match e {
        StepExecutor::Team => "the step team",
        StepExecutor::ForkJoin => "rayon's fork–join",
        StepExecutor::Auto => "the default executor",
    }
}

/// The five embedded variants (1 and 2 threads, events off and to Parquet, on the default executor, and 2 threads
/// on the other one), each the fastest of [`REPEATS`] runs of `steps` steps from `start`; the repeats are
/// interleaved across the variants so that a slow spell of the machine does not fall on one variant only.
fn embedded_variants(start: &crate::dem::World, steps: u64, dir: &Path) -> Result<[Embedded; 5], String> {
    let auto = StepExecutor::Auto;
    let variants: [(usize, Option<std::path::PathBuf>, StepExecutor); 5] = [
        (1, None, auto),
        (2, None, auto),
        (1, Some(dir.join("ev1.parquet")), auto),
        (2, Some(dir.join("ev2.parquet")), auto),
        (2, None, other_executor(start.particles.len())),
    ];
    let mut best: [Option<Embedded>; 5] = Default::default();
    for _ in 0..REPEATS {
        for (b, (threads, events, executor)) in best.iter_mut().zip(&variants) {
            crate::dem::set_step_executor(*executor);
            let m = embedded_once(start, steps, *threads, events.as_deref());
            crate::dem::set_step_executor(StepExecutor::Auto);
            let m = m?;
            if b.as_ref().is_none_or(|b| m.per_step_s < b.per_step_s) {
                *b = Some(m);
            }
        }
    }
    let [a, b, c, d, e] = best;
    match (a, b, c, d, e) {
        (Some(a), Some(b), Some(c), Some(d), Some(e)) => Ok([a, b, c, d, e]),
        _ => Err("no measurement".into()),
    }
}

/// The fastest of [`REPEATS`] runs of one variant.
fn embedded(start: &crate::dem::World, steps: u64, threads: usize) -> Result<Embedded, String> {
    let mut best: Option<Embedded> = None;
    for _ in 0..REPEATS {
        let m = embedded_once(start, steps, threads, None)?;
        if best.as_ref().is_none_or(|b| m.per_step_s < b.per_step_s) {
            best = Some(m);
        }
    }
    best.ok_or_else(|| "no measurement".into())
}

/// Neighbour-list cycles run on each executor in [`team_against_fork_join`].
const AB_CYCLES: usize = 12;

/// Median wall time per step (s) of 2-thread steps on the step team and on rayon's fork–join, alternating the two
/// at every neighbour-list build on one copy of `start` (the trajectory is the same bits either way): each block
/// is one build and the steps up to the next, so both executors see the same share of builds and the same spells
/// of a noisy machine. (Blocks of a fixed step count phase-locked with the build period and put most builds into
/// one executor's blocks.)
fn team_against_fork_join(start: &crate::dem::World) -> Result<(f64, f64), String> {
    crate::core::par::pool(2).install(|| {
        let mut w = start.clone();
        let mut null = NullSink::default();
        let mut step = |w: &mut crate::dem::World| w.step(&mut null, true).map(|_| ()).map_err(|e| e.to_string());
        // Up to the first build, so that every timed block starts with one.
        let b0 = w.neighbors.builds;
        while w.neighbors.builds == b0 {
            step(&mut w)?;
        }
        let (mut team, mut fork) = (Vec::new(), Vec::new());
        for cycle in 0..2 * AB_CYCLES {
            let on = cycle % 2 == 0;
            crate::dem::set_step_executor(if on { StepExecutor::Team } else { StepExecutor::ForkJoin });
            let (b, t0) = (w.neighbors.builds, Instant::now());
            let mut n = 0u32;
            let r = loop {
                if let Err(e) = step(&mut w) {
                    break Err(e);
                }
                n += 1;
                if w.neighbors.builds != b {
                    break Ok(());
                }
            };
            let dt = t0.elapsed().as_secs_f64() / f64::from(n);
            crate::dem::set_step_executor(StepExecutor::Auto);
            r?;
            if on { team.push(dt) } else { fork.push(dt) }
        }
        Ok((median(&mut team), median(&mut fork)))
    })
}

/// A two-core reference for the 2-thread speed-up of this step: wall time of one 1-thread copy of `start`
/// running `steps` steps alone, and of two independent copies running at once on two threads (each with a 1-thread
/// pool, sharing no data); the fastest of [`REPEATS`] interleaved runs of each. `2 · alone / together` is the
/// throughput two cores give this loop here (host contention, shared caches and memory bandwidth included): a
/// reference for the 2-thread speed-up, itself as noisy as the machine (a split step touches half the memory per
/// core, so it may also beat it).
fn two_copies(start: &crate::dem::World, steps: u64) -> Result<(f64, f64), String> {
    let run = |w: &mut crate::dem::World| -> Result<(), String> {
        crate::core::par::pool(1).install(|| {
            let mut null = NullSink::default();
            (0..steps).try_for_each(|_| w.step(&mut null, true).map(|_| ()).map_err(|e| e.to_string()))
        })
    };
    let (mut alone, mut together) = (f64::INFINITY, f64::INFINITY);
    for _ in 0..REPEATS {
        let mut a = start.clone();
        let t0 = Instant::now();
        run(&mut a)?;
        alone = alone.min(t0.elapsed().as_secs_f64());
        let (mut a, mut b) = (start.clone(), start.clone());
        let t0 = Instant::now();
        let (ra, rb) = std::thread::scope(|s| {
            let h = s.spawn(|| run(&mut b));
            let ra = run(&mut a);
            (ra, h.join().unwrap_or_else(|_| Err("a copy panicked".into())))
        });
        together = together.min(t0.elapsed().as_secs_f64());
        ra?;
        rb?;
    }
    Ok((alone, together))
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn embedded_once(
    start: &crate::dem::World,
    steps: u64,
    threads: usize,
    events: Option<&Path>,
) -> Result<Embedded, String> {
    let pool = crate::core::par::pool(threads);
    pool.install(|| {
        let mut w = start.clone();
        let mut null = NullSink::default();
        // Untimed steps on the fresh copy (first touch of its buffers), the same for every variant.
        for _ in 0..UNTIMED {
            w.step(&mut null, true).map_err(|e| e.to_string())?;
        }
        let mut parquet = match events {
            Some(p) => Some(TimedSink {
                inner: ParquetSink::create(p, &[]).map_err(|e| e.to_string())?,
                record_s: 0.0,
            }),
            None => None,
        };
        let builds0 = w.neighbors.builds;
        let t0 = Instant::now();
        for _ in 0..steps {
            let sink: &mut dyn EventSink = match parquet.as_mut() {
                Some(s) => s,
                None => &mut null,
            };
            w.step(sink, true).map_err(|e| e.to_string())?;
        }
        let t_finish = Instant::now();
        let events = match parquet.as_mut() {
            Some(s) => s.finish().map_err(|e| e.to_string())?,
            None => 0,
        };
        let wall = t0.elapsed().as_secs_f64();
        Ok(Embedded {
            per_step_s: wall / steps as f64,
            finish_s: t_finish.elapsed().as_secs_f64(),
            record_s: parquet.map_or(0.0, |s| s.record_s),
            steps,
            particles: w.particles.len(),
            events,
            builds: w.neighbors.builds - builds0,
            pairs: w.neighbors.pairs.len(),
            end: w.particles.x.iter().map(|x| x.to_array()).collect(),
        })
    })
}

/// LAMMPS on the same box and initial state for `steps` steps (after `warm_up` untimed ones, the embedded
/// engine's warm-up) on `procs` processes: its loop time per step (s), the fastest of [`REPEATS`] timed runs.
fn lammps(c: &DemConfig, warm_up: u64, steps: u64, procs: u32, dir: &Path) -> Result<f64, String> {
    use crate::engines::lammps::{DATA_FILE, INPUT_FILE, LOG_FILE, deck, parse_log};
    let exe = crate::engines::find_executable("lmp").map_err(|e| e.to_string())?;
    let e = crate::engines::ExternalEngine {
        mpi_procs: procs,
        ..Default::default()
    };
    let s = setup::build(c, &mut NullSink::default()).map_err(|e| e.to_string())?;
    let d = deck(c, &s, &e).map_err(|e| e.to_string())?;
    // Integration only: no dumps. One untimed warm-up run, then REPEATS timed runs; LAMMPS reports one
    // "Loop time" per run command, and the fastest timed one counts.
    let mut input = String::new();
    for line in d.input.lines() {
        if line.starts_with("dump") {
            continue;
        }
        if line.starts_with("run ") {
            input.push_str(&format!("run {warm_up}\n"));
            for _ in 0..REPEATS {
                input.push_str(&format!("run {steps}\n"));
            }
        } else {
            input.push_str(line);
            input.push('\n');
        }
    }
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    std::fs::write(dir.join(DATA_FILE), &d.data).map_err(|e| e.to_string())?;
    std::fs::write(dir.join(INPUT_FILE), input).map_err(|e| e.to_string())?;
    let mut cmd = if procs > 1 {
        let mpirun = crate::engines::find_executable("mpirun").map_err(|e| e.to_string())?;
        let mut cmd = std::process::Command::new(mpirun);
        if nix_root() {
            cmd.arg("--allow-run-as-root");
        }
        cmd.args(["--oversubscribe", "-np", &procs.to_string()]).arg(&exe);
        cmd
    } else {
        std::process::Command::new(&exe)
    };
    let out = cmd
        .args(["-in", INPUT_FILE, "-log", LOG_FILE, "-nocite", "-screen", "none"])
        .current_dir(dir)
        .output()
        .map_err(|e| format!("cannot start {}: {e}", exe.display()))?;
    if !out.status.success() {
        return Err(format!(
            "lmp failed ({}): {}",
            out.status,
            String::from_utf8_lossy(&out.stderr).lines().last().unwrap_or("")
        ));
    }
    let log = std::fs::read_to_string(dir.join(LOG_FILE)).map_err(|e| e.to_string())?;
    // One "Loop time" line per run command: the warm-up, then the timed runs.
    let times: Vec<f64> = log
        .match_indices("Loop time of ")
        .skip(1)
        .filter_map(|(k, _)| parse_log(log[k..].lines().next()?))
        .map(|s| s.loop_time_s / s.steps.max(1) as f64)
        .collect();
    times
        .into_iter()
        .reduce(f64::min)
        .ok_or_else(|| "no timed \"Loop time\" line in log.lammps".into())
}

/// A scratch directory under the system temp directory, removed on drop.
struct ScratchDir(std::path::PathBuf);

impl ScratchDir {
    fn new() -> std::io::Result<Self> {
        let p = std::env::temp_dir().join(format!("granflow-bench-dem-{}", std::process::id()));
        std::fs::create_dir_all(&p)?;
        Ok(Self(p))
    }
    fn path(&self) -> &Path {
        &self.0
    }
}

impl Drop for ScratchDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn nix_root() -> bool {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("Uid:"))
                .and_then(|l| l.split_whitespace().nth(1).map(|u| u == "0"))
        })
        .unwrap_or(false)
}

pub fn run(b: &DemBench) -> Result<(), PipelineError> {
    let fail = |what: String| super::bench_error("dem", what);
    let dir = ScratchDir::new().map_err(|e| fail(format!("temporary directory: {e}")))?;
    let lmp = if !b.lammps {
        Err("--no-lammps".to_string())
    } else {
        crate::engines::find_executable("lmp").map_err(|e| e.to_string())
    };
    if let Err(why) = &lmp {
        println!("LAMMPS skipped: {why}");
    }
    let mpirun = crate::engines::find_executable("mpirun").map_err(|e| e.to_string());
    let mut json = Vec::new();
    if let Some(&n) = b.particles.iter().find(|&&n| !(200..=500_000).contains(&n)) {
        return Err(fail(format!("--particles: {n} is outside 200..=500000")));
    }
    let default_skin = DemConfig::default().skin_fraction;
    let skin = b.skin.unwrap_or(default_skin);
    if !(0.01..=2.0).contains(&skin) {
        return Err(fail(format!("--skin: {skin} is outside 0.01..=2.0")));
    }
    if b.skin.is_some() {
        println!("Verlet skin {skin} d_max for both engines (default {default_skin})");
    }
    let config = |n: usize, steps: u64, normal: NormalModel| {
        let mut c = config(n, steps, normal);
        c.skin_fraction = skin;
        c
    };
    for (k, &n) in b.particles.iter().enumerate() {
        let steps = ((b.work / n as f64).round() as u64).max(100);
        let c = config(n, steps, NormalModel::Hooke);
        let (start, warm) = warmed(&c).map_err(fail)?;
        let [one, two, ev, ev2, other] = embedded_variants(&start, steps, dir.path()).map_err(fail)?;
        let (team_ab, fork_ab) = team_against_fork_join(&start).map_err(fail)?;
        println!(
            "{n} particles, 2 threads alternating at each neighbour-list build: step team {:.3} ms/step, rayon \
             fork–join {:.3} ms/step (medians of {AB_CYCLES} build cycles each): fork–join / team = {:.2}",
            1e3 * team_ab,
            1e3 * fork_ab,
            fork_ab / team_ab
        );
        let (alone, together) = two_copies(&start, steps).map_err(fail)?;
        println!(
            "{n} particles, two-core reference: two independent 1-thread copies at once take {:.3} ms/step against \
             {:.3} ms/step for one alone, a throughput of {:.2}× one core (the reference for a 2-thread speed-up)",
            1e3 * together / steps as f64,
            1e3 * alone / steps as f64,
            2.0 * alone / together
        );
        let np = one.particles as f64;
        let pss = |t: f64| np / t;
        let identical = one.end == two.end && one.end == ev.end && two.end == ev2.end && two.end == other.end;
        println!(
            "{} particles, {steps} steps after {warm} warm-up steps (Hooke): granflow 1 thread {:.3} ms/step ({:.3e} particle-steps/s); \
             2 threads {:.3} ms/step, speed-up {:.2} (on {}; on {} {:.3} ms/step, speed-up {:.2}); events to Parquet ({} events) cost {:+.1} % on 1 thread, \
             {:+.1} % on 2, {:+.1} % / {:+.1} % without the one-off file close ({:.1} / {:.1} ms: the batches still queued, fsync, rename); the stepping thread's time in the sink \
             {:.1} % / {:.1} % of the events-off run (records {:.1} / {:.1} ms); end states of all variants \
             bit-identical: {}; {} neighbour-list builds in the timed steps, {} listed pairs",
            one.particles,
            1e3 * one.per_step_s,
            pss(one.per_step_s),
            1e3 * two.per_step_s,
            one.per_step_s / two.per_step_s,
            executor_name(if one.particles <= TEAM_MAX_PARTICLES {
                StepExecutor::Team
            } else {
                StepExecutor::ForkJoin
            }),
            executor_name(other_executor(one.particles)),
            1e3 * other.per_step_s,
            one.per_step_s / other.per_step_s,
            ev.events,
            100.0 * (ev.per_step_s / one.per_step_s - 1.0),
            100.0 * (ev2.per_step_s / two.per_step_s - 1.0),
            100.0 * steady(&ev, &one),
            100.0 * steady(&ev2, &two),
            1e3 * ev.finish_s,
            1e3 * ev2.finish_s,
            100.0 * in_sink(&ev, &one),
            100.0 * in_sink(&ev2, &two),
            1e3 * ev.record_s,
            1e3 * ev2.record_s,
            if identical { "yes" } else { "NO" },
            one.builds,
            one.pairs,
        );
        let mut row = serde_json::json!({
            "particles": one.particles,
            "steps": steps,
            "warm_up_steps": warm,
            "granflow_1t_ms_per_step": 1e3 * one.per_step_s,
            "granflow_2t_ms_per_step": 1e3 * two.per_step_s,
            "granflow_2t_speedup": one.per_step_s / two.per_step_s,
            "granflow_2t_other_executor_ms_per_step": 1e3 * other.per_step_s,
            "alternating_2t_team_ms_per_step": 1e3 * team_ab,
            "two_copies_throughput": 2.0 * alone / together,
            "alternating_2t_fork_join_ms_per_step": 1e3 * fork_ab,
            "events_cost_1t": ev.per_step_s / one.per_step_s - 1.0,
            "events_cost_2t": ev2.per_step_s / two.per_step_s - 1.0,
            "events": ev.events,
            "events_cost_1t_without_close": steady(&ev, &one),
            "events_cost_2t_without_close": steady(&ev2, &two),
            "events_finish_1t_ms": 1e3 * ev.finish_s,
            "events_finish_2t_ms": 1e3 * ev2.finish_s,
            "events_in_sink_1t": in_sink(&ev, &one),
            "events_in_sink_2t": in_sink(&ev2, &two),
            "bit_identical": identical,
            "neighbor_builds": one.builds,
            "listed_pairs": one.pairs,
        });
        if k == 0 {
            let h = config(n, steps, NormalModel::Hertz);
            let (hstart, _) = warmed(&h).map_err(fail)?;
            let hz = embedded(&hstart, steps, 1).map_err(fail)?;
            println!(
                "{} particles (Hertz–Mindlin): granflow 1 thread {:.3} ms/step, {:.2}× the Hooke step",
                hz.particles,
                1e3 * hz.per_step_s,
                hz.per_step_s / one.per_step_s
            );
            row["granflow_hertz_1t_ms_per_step"] = (1e3 * hz.per_step_s).into();
        }
        if lmp.is_ok() {
            let l1 = lammps(&c, warm, steps, 1, &dir.path().join(format!("lmp{n}_1"))).map_err(fail)?;
            row["lammps_1p_ms_per_step"] = (1e3 * l1).into();
            row["granflow_vs_lammps_1core"] = (l1 / one.per_step_s).into();
            let mut line = format!(
                "{} particles: LAMMPS 1 process {:.3} ms/step; granflow 1 thread is {:.2}× LAMMPS per step",
                one.particles,
                1e3 * l1,
                l1 / one.per_step_s
            );
            match &mpirun {
                Ok(_) => {
                    let l2 = lammps(&c, warm, steps, 2, &dir.path().join(format!("lmp{n}_2"))).map_err(fail)?;
                    line += &format!(
                        "; LAMMPS 2 ranks {:.3} ms/step (speed-up {:.2}); granflow 2 threads is {:.2}× LAMMPS 2 ranks",
                        1e3 * l2,
                        l1 / l2,
                        l2 / two.per_step_s
                    );
                    row["lammps_2p_ms_per_step"] = (1e3 * l2).into();
                    row["lammps_2p_speedup"] = (l1 / l2).into();
                }
                Err(why) => line += &format!("; LAMMPS 2 ranks skipped: {why}"),
            }
            println!("{line}");
        }
        json.push(row);
    }
    println!(
        "{}",
        serde_json::json!({"bench": "dem", "shear_rate_per_s": SHEAR_RATE, "skin_fraction": skin, "sizes": json})
    );
    Ok(())
}
