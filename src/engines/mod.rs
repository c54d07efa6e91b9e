//! External, distributed DEM engines behind the `dem` stage (issue 10): granflow writes the engine's input from
//! the same scene and initial state as the embedded engine, runs it (optionally under `mpirun -np N`), and
//! converts its per-contact and per-atom dumps into the same `collision_events` and `dem_observables` tables.
//!
//! * [`Engine::Lammps`] — LAMMPS (Debian `lammps`, 29 Sep 2021, GRANULAR package): see [`lammps`] for the input
//!   deck, the axes mapping (LAMMPS X = granflow z flow, Y = x gradient, Z = y spanwise) and the contact-law
//!   mapping (granflow Hooke k_n, η_n = −2β√(m* k_n) with β = ln e/√(ln²e + π²) — the inverse of S2 eq. 6 —
//!   ↔ `pair_style granular` `hooke k_n η_n damping velocity tangential linear_history k_t 1 μ`).
//! * [`Engine::Liggghts`] — LIGGGHTS-PUBLIC 3.8 for the kneading-zone scene: STL mesh walls
//!   ([`liggghts_mesh`]), rotating screws, the same Hooke/Hertz law, per-contact pair and wall dumps converted by
//!   [`liggghts_convert`]; refused for the sheared box, see [`liggghts`] for why (LIGGGHTS 3.8 creates no ghost
//!   particles in a periodic triclinic box, anchors.md §E).
//!
//! What the snapshot-based conversion can and cannot recover is documented in [`convert`].
//!
//! This module knows nothing of the pipeline: it returns [`ExternalError`], which the `dem` stage maps to a
//! stage error carrying the command line and the tail of the engine's error output.
pub mod convert;
pub mod lammps;
pub mod liggghts;
pub mod liggghts_convert;
pub mod liggghts_mesh;
mod process;

#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_liggghts;

pub use process::find_executable;

use crate::dem::DemOutput;
pub use crate::dem::config::engine_issues;
pub use crate::dem::engine::{Engine, EngineName, ExternalEngine};
use crate::events::EventSink;
use std::path::{Path, PathBuf};

/// Everything that can go wrong when running an external engine.
#[derive(Debug, thiserror::Error)]
pub enum ExternalError {
    #[error(
        "engine executable `{program}` not found (searched PATH = {path}); install it with scripts/install-dem-engines.sh"
    )]
    NotFound { program: String, path: String },
    #[error("cannot start `{command}`: {source}")]
    Spawn { command: String, source: std::io::Error },
    #[error("`{command}` failed ({status}); last output:\n{tail}")]
    Failed {
        command: String,
        status: String,
        tail: String,
    },
    #[error("{path}: cannot {action}: {source}")]
    Fs {
        path: PathBuf,
        action: &'static str,
        source: std::io::Error,
    },
    #[error("{path}:{line}: {problem}")]
    Parse { path: PathBuf, line: u64, problem: String },
    #[error("not supported by the {engine} engine: {what}")]
    Unsupported { engine: &'static str, what: String },
    #[error(
        "per-contact dumps every {dump_interval_s:e} s cannot resolve contacts of {contact_time_s:e} s \
         (need dump interval < contact time / 4; lower engine.dump_every)"
    )]
    DumpTooSparse { dump_interval_s: f64, contact_time_s: f64 },
    #[error(transparent)]
    Setup(#[from] crate::dem::DemError),
    #[error(transparent)]
    Events(#[from] crate::events::EventsError),
}

impl ExternalError {
    pub(crate) fn fs(path: &Path, action: &'static str) -> impl FnOnce(std::io::Error) -> Self {
        let path = path.to_path_buf();
        move |source| ExternalError::Fs { path, action, source }
    }
}

/// An external run: the same outputs as the embedded engine plus the engine's own figures.
#[derive(Debug, Clone)]
pub struct ExternalOutput {
    pub output: DemOutput,
    /// The command line that ran the engine.
    pub command: String,
    /// The engine's own loop time (LAMMPS "Loop time of …") (s).
    pub engine_loop_time_s: f64,
    /// Particle-steps per second of the engine loop alone (including its dumping).
    pub engine_particle_steps_per_s: f64,
    /// Time spent converting the dumps (s).
    pub convert_time_s: f64,
    /// Files left in the work directory (relative names).
    pub files: Vec<String>,
}

/// What every external run starts with: the engine checks of `cfg`, granflow's own setup of the scene (the
/// initial state both engines start from) and the check that the per-contact dumps resolve a contact
/// (`dump_every` Δt below a quarter of the shortest contact time).
fn prepare(cfg: &crate::dem::DemConfig, e: &ExternalEngine) -> Result<crate::dem::setup::Setup, ExternalError> {
    let issues = engine_issues(cfg);
    if !issues.is_empty() {
        return Err(ExternalError::Setup(crate::dem::DemError::InvalidConfig(issues)));
    }
    let s = crate::dem::setup::build(cfg, &mut crate::events::NullSink::default())?;
    let dump_dt = e.dump_every as f64 * s.world.dt;
    if dump_dt >= 0.25 * s.contact_time {
        return Err(ExternalError::DumpTooSparse {
            dump_interval_s: dump_dt,
            contact_time_s: s.contact_time,
        });
    }
    Ok(s)
}

/// Runs `cfg` (whose `engine` must be external) in `work_dir`, pushing one event per contact into `sink` (when
/// `cfg.events` is set; `sink.finish()` is called either way) and returning the `dem_observables` table.
pub fn run(
    cfg: &crate::dem::DemConfig,
    work_dir: &Path,
    sink: &mut dyn EventSink,
    progress: &mut dyn FnMut(f64),
) -> Result<ExternalOutput, ExternalError> {
    match &cfg.engine {
        Engine::Embedded => Err(ExternalError::Unsupported {
            engine: "external",
            what: "engine = \"embedded\" runs through crate::dem::run".into(),
        }),
        Engine::Liggghts(e) => liggghts::run(cfg, e, work_dir, sink, progress),
        Engine::Lammps(e) => lammps::run(cfg, e, work_dir, sink, progress),
    }
}
