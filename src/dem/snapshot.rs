//! Snapshots of a DEM run for visualisation (Issue 12; S2 figs. 2, 4 and 8 show such pictures): which steps
//! are captured ([`SnapshotSchedule`]), the captured state ([`Frame`]: particles, liquid bridges), the hook the
//! run loop calls ([`FrameObserver`], see [`super::run_observed`]) and the ParaView-readable VTK XML text of a
//! frame ([`vtk`]) and of the walls ([`surface`]).
//!
//! Observers receive `&World` only, so capturing a frame cannot change the trajectory: a run with snapshots is
//! bit-identical to the same run without (tested). The bridge force stored per bridge is the Mikami capillary
//! force F = π σ R [exp(A S + B) + C] at the current gap (model.md §6.2; the optional viscous part depends on the
//! relative velocity and is left out). This module builds text only; the `dem` pipeline stage writes the files.
pub mod surface;
pub mod vtk;

use super::contact::BridgeModel;
use super::error::DemError;
use super::world::World;
use crate::core::Validator;

/// When to capture a snapshot (`snapshots = { model = ... }` in a DEM configuration).
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum SnapshotSchedule {
    /// No snapshots (default).
    #[default]
    None,
    /// Steps 0, N, 2N, … and the last step.
    EverySteps { steps: u64 },
    /// The first step at or after each listed time (s, ascending; within half a step); times after the end of
    /// the run are not written.
    Times { times_s: Vec<f64> },
}

/// Largest number of listed snapshot times.
pub const MAX_TIMES: usize = 100_000;

impl SnapshotSchedule {
    pub fn is_none(&self) -> bool {
        matches!(self, SnapshotSchedule::None)
    }

    /// Validates the schedule (key paths under `snapshots.`).
    pub fn validate(&self, v: &mut Validator) {
        match self {
            SnapshotSchedule::None => {}
            SnapshotSchedule::EverySteps { steps } => v.count("snapshots.steps", *steps, 1, 1_000_000_000),
            SnapshotSchedule::Times { times_s } => {
                if times_s.is_empty() || times_s.len() > MAX_TIMES {
                    v.push(
                        "snapshots.times_s",
                        format!("must list 1 to {MAX_TIMES} times, got {}", times_s.len()),
                    );
                }
                for (k, &t) in times_s.iter().enumerate() {
                    v.range(&format!("snapshots.times_s[{k}]"), t, 0.0, 1e6);
                    if k > 0 && t <= times_s[k - 1] {
                        v.push(
                            format!("snapshots.times_s[{k}]"),
                            format!("times must be strictly ascending, got {} after {}", t, times_s[k - 1]),
                        );
                    }
                }
            }
        }
    }
}

/// Decides, step by step, whether a [`SnapshotSchedule`] wants the current state.
#[derive(Debug, Clone)]
pub struct Scheduler {
    schedule: SnapshotSchedule,
    next: usize,
}

impl Scheduler {
    pub fn new(schedule: &SnapshotSchedule) -> Self {
        Self {
            schedule: schedule.clone(),
            next: 0,
        }
    }

    /// Whether to capture after step `step` (0 = the initial state) at `time`; `last` marks the final step.
    pub fn due(&mut self, step: u64, time: f64, dt: f64, last: bool) -> bool {
        match &self.schedule {
            SnapshotSchedule::None => false,
            SnapshotSchedule::EverySteps { steps } => step.is_multiple_of((*steps).max(1)) || last,
            SnapshotSchedule::Times { times_s } => {
                let mut hit = false;
                while self.next < times_s.len() && times_s[self.next] <= time + 0.5 * dt {
                    hit = true;
                    self.next += 1;
                }
                hit
            }
        }
    }
}

/// Called by [`super::run_observed`] at the initial state and after every step. It only reads the world.
pub trait FrameObserver {
    type Error: From<DemError>;
    /// Whether [`observe`](Self::observe) should be called for this state (`last`: final step of the run).
    fn wants(&mut self, step: u64, time: f64, dt: f64, last: bool) -> bool;
    fn observe(&mut self, world: &World) -> Result<(), Self::Error>;
}

/// The observer of plain runs: never wants a frame.
#[derive(Debug, Default, Clone, Copy)]
pub struct NoFrames;

impl FrameObserver for NoFrames {
    type Error = DemError;
    fn wants(&mut self, _: u64, _: f64, _: f64, _: bool) -> bool {
        false
    }
    fn observe(&mut self, _: &World) -> Result<(), DemError> {
        Ok(())
    }
}

/// Captures the first and the last state of a run (for start/end renders).
#[derive(Debug, Default, Clone)]
pub struct StartEnd {
    pub start: Option<Frame>,
    pub end: Option<Frame>,
}

impl FrameObserver for StartEnd {
    type Error = DemError;
    fn wants(&mut self, _: u64, _: f64, _: f64, last: bool) -> bool {
        self.start.is_none() || last
    }
    fn observe(&mut self, world: &World) -> Result<(), DemError> {
        let f = Frame::capture(world);
        if self.start.is_none() {
            self.start = Some(f);
        } else {
            self.end = Some(f);
        }
        Ok(())
    }
}

/// One liquid bridge of a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bridge {
    /// Store indices of the two particles (i < j).
    pub i: usize,
    pub j: usize,
    /// End points: x_i and the minimum image of x_j next to it (m).
    pub ends: [[f64; 3]; 2],
    /// Bridge liquid V_b (m³).
    pub volume: f64,
    /// Capillary force magnitude at the current gap (N).
    pub force: f64,
}

/// The particle and bridge state at one instant (store order).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Frame {
    pub step: u64,
    pub time: f64,
    pub id: Vec<u64>,
    pub x: Vec<[f64; 3]>,
    pub v: Vec<[f64; 3]>,
    pub radius: Vec<f64>,
    /// Surface liquid L (m³).
    pub liquid: Vec<f64>,
    /// Liquid held in the particle's bridges, Σ ½ V_b (m³).
    pub bridge_liquid: Vec<f64>,
    pub bridge_count: Vec<u32>,
    pub porosity: Vec<f64>,
    pub size_class: Vec<u32>,
    pub bridges: Vec<Bridge>,
    /// Box lengths (m); the kneading zone's box holds the barrel centred in x and y.
    pub box_length: [f64; 3],
}

impl Frame {
    /// Copies the state of `w` (bridges in pair order).
    pub fn capture(w: &World) -> Self {
        let p = &w.particles;
        let n = p.len();
        let mut f = Frame {
            step: w.step,
            time: w.time,
            id: p.id.clone(),
            x: p.x.iter().map(|x| x.to_array()).collect(),
            v: p.v.iter().map(|v| v.to_array()).collect(),
            radius: p.radius.clone(),
            liquid: p.liquid.clone(),
            bridge_liquid: vec![0.0; n],
            bridge_count: vec![0; n],
            porosity: p.porosity.clone(),
            size_class: p.size_class.clone(),
            bridges: Vec::new(),
            box_length: w.bx.length.to_array(),
        };
        for (k, slot) in w.neighbors.slots.iter().enumerate() {
            let Some(c) = slot.as_ref().filter(|c| c.history.bridge_formed) else {
                continue;
            };
            let [i, j] = w.neighbors.pairs[k];
            let (i, j) = (i as usize, j as usize);
            let (branch, _) = w.bx.min_image(p.x[i], p.x[j]);
            let gap = branch.norm() - p.radius[i] - p.radius[j];
            let force = match w.model.bridge {
                BridgeModel::Mikami(m) => m.capillary_force(p.radius[i], p.radius[j], c.history.bridge_volume, gap),
                BridgeModel::None => 0.0,
            };
            f.bridges.push(Bridge {
                i,
                j,
                ends: [p.x[i].to_array(), (p.x[i] - branch).to_array()],
                volume: c.history.bridge_volume,
                force,
            });
            for q in [i, j] {
                f.bridge_count[q] += 1;
                f.bridge_liquid[q] += 0.5 * c.history.bridge_volume;
            }
        }
        f
    }

    pub fn len(&self) -> usize {
        self.x.len()
    }

    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }
}

#[cfg(test)]
mod tests;
