//! Running a prepared [`World`] for a number of steps while sampling the `dem_observables` and `dem_liquid`
//! rows ([`run_phase`], the loop of [`super::run`]), and a dry pre-shear to a stationary state
//! ([`pre_shear`]) for studies that wet a box only once its shear flow is developed (S2 §2.3.1: "a homogeneous
//! shear flow … was applied", before the wetting zone acts).
use super::error::DemError;
use super::liquid_state::{self, LiquidRow};
use super::observe::{self, ObservableRow};
use super::snapshot::FrameObserver;
use super::world::World;
use crate::events::{EventSink, Flow, NullSink};

/// The rows sampled during one phase (the first row is the state at the phase start).
#[derive(Debug, Clone, Default)]
pub struct Phase {
    pub rows: Vec<ObservableRow>,
    pub liquid_rows: Vec<LiquidRow>,
    /// The sink asked to stop before the planned end.
    pub stopped: bool,
}

/// Runs `steps` steps of `world`, sampling a row at the start, every `output_interval_s` after the phase start
/// and at the last step. The collision rate of a row is the number of contacts ended since the previous row
/// over the time between them. `observer` is asked after the initial state and after every step.
pub fn run_phase<O: FrameObserver + ?Sized>(
    world: &mut World,
    steps: u64,
    output_interval_s: f64,
    sink: &mut dyn EventSink,
    progress: &mut dyn FnMut(f64),
    observer: &mut O,
) -> Result<Phase, O::Error> {
    let dt = world.dt;
    let mut out = Phase {
        rows: vec![observe::sample(world, 0.0)],
        liquid_rows: vec![liquid_state::sample(world)],
        stopped: false,
    };
    let (mut last_t, mut last_ended) = (world.time, world.ended_contacts);
    let mut next_out = world.time + output_interval_s;
    let report_every = (steps / 100).max(1);
    if observer.wants(world.step, world.time, dt, steps == 0) {
        observer.observe(world)?;
    }
    for s in 1..=steps {
        let flow = world.step(sink, true)?;
        out.stopped = flow == Flow::Stop;
        if observer.wants(world.step, world.time, dt, s == steps || out.stopped) {
            observer.observe(world)?;
        }
        if world.time >= next_out - 0.5 * dt || s == steps || out.stopped {
            let span = world.time - last_t;
            let rate = if span > 0.0 {
                (world.ended_contacts - last_ended) as f64 / span
            } else {
                0.0
            };
            out.rows.push(observe::sample(world, rate));
            out.liquid_rows.push(liquid_state::sample(world));
            (last_t, last_ended) = (world.time, world.ended_contacts);
            while next_out <= world.time + 0.5 * dt {
                next_out += output_interval_s;
            }
        }
        if s % report_every == 0 {
            progress(s as f64 / steps as f64);
        }
        if out.stopped {
            break;
        }
    }
    Ok(out)
}

/// Options of [`pre_shear`]: shear in chunks of `chunk_strain` until two consecutive chunks agree within
/// `tolerance` (relative) on the mean collision rate and the mean granular temperature, after at least
/// `min_strain` and at most `max_strain`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PreShearOptions {
    /// Strain of one chunk; the collision rate and granular temperature are averaged per chunk. Default 1.
    pub chunk_strain: f64,
    /// Strain sheared at least. Default 3.
    pub min_strain: f64,
    /// Strain sheared at most (the run is then flagged not stationary). Default 12.
    pub max_strain: f64,
    /// Largest relative change of both chunk means between consecutive chunks. Default 0.05.
    pub tolerance: f64,
}

impl Default for PreShearOptions {
    fn default() -> Self {
        Self {
            chunk_strain: 1.0,
            min_strain: 3.0,
            max_strain: 12.0,
            tolerance: 0.05,
        }
    }
}

/// What a pre-shear did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PreShear {
    /// Strain sheared (γ t).
    pub strain: f64,
    pub steps: u64,
    /// Mean collision rate (1/s) and granular temperature (m²/s²) of the last chunk.
    pub collision_rate: f64,
    pub granular_temperature: f64,
    /// Relative change of the two against the chunk before.
    pub rate_change: f64,
    pub temperature_change: f64,
    /// Both changes were within the tolerance when it stopped (false: stopped at `max_strain`).
    pub stationary: bool,
}

/// Shears `world` (at shear rate `rate`, 1/s) in chunks until its collision rate and granular temperature are
/// stationary ([`PreShearOptions`]). No events are emitted; each chunk is sampled ten times.
pub fn pre_shear(world: &mut World, rate: f64, o: &PreShearOptions) -> Result<PreShear, DemError> {
    if rate == 0.0 {
        return Ok(PreShear::default());
    }
    let chunk_steps = ((o.chunk_strain / (rate.abs() * world.dt)).ceil() as u64).max(10);
    let interval = chunk_steps as f64 * world.dt / 10.0;
    let mut sink = NullSink::default();
    let mut out = PreShear::default();
    let mut prev: Option<(f64, f64)> = None;
    loop {
        let (t0, e0) = (world.time, world.ended_contacts);
        let ph = run_phase(
            world,
            chunk_steps,
            interval,
            &mut sink,
            &mut |_| {},
            &mut super::snapshot::NoFrames,
        )?;
        out.steps += chunk_steps;
        out.strain = out.steps as f64 * world.dt * rate.abs();
        let span = (world.time - t0).max(f64::MIN_POSITIVE);
        let c = (world.ended_contacts - e0) as f64 / span;
        let temps = &ph.rows[1..];
        let t = temps.iter().map(|r| r.granular_temperature).sum::<f64>() / temps.len().max(1) as f64;
        (out.collision_rate, out.granular_temperature) = (c, t);
        if let Some((pc, pt)) = prev {
            out.rate_change = (c - pc) / c.abs().max(f64::MIN_POSITIVE);
            out.temperature_change = (t - pt) / t.abs().max(f64::MIN_POSITIVE);
            out.stationary = out.rate_change.abs() <= o.tolerance && out.temperature_change.abs() <= o.tolerance;
        }
        prev = Some((c, t));
        let done = out.strain >= o.min_strain - 1e-9 && out.stationary;
        if done || out.strain >= o.max_strain - 1e-9 {
            return Ok(out);
        }
    }
}
