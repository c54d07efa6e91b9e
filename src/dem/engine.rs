//! Which engine runs a DEM stage and how an external one is run and sampled: the `engine` key of a DEM
//! configuration and its validation. The runners of external engines live in [`crate::engines`], beside (not
//! inside) the embedded engine, which never touches files or processes.
use crate::core::validate::Validator;

/// Why LIGGGHTS is refused for the sheared periodic box (anchors.md §E).
pub const SHEAR_BOX_REFUSAL: &str = "LIGGGHTS 3.8 cannot run the sheared periodic box: with a periodic triclinic \
     box it creates no ghost particles, loses atoms and hangs under MPI (anchors.md §E); use engine = \"lammps\" \
     (LIGGGHTS runs the mesh-wall kneading zone)";

/// Why LAMMPS is refused for the kneading zone.
pub const KNEADING_LAMMPS_REFUSAL: &str = "the kneading-zone scene needs STL mesh walls, which LAMMPS (Debian \
     2021) lacks; use engine = \"liggghts\"";

/// Which engine runs a DEM stage. TOML: `engine = "embedded"` (default), `engine = "lammps"`, or a table
/// `engine = { name = "lammps", mpi_procs = 2, dump_every = 1 }` with the fields of [`ExternalEngine`].
#[derive(Debug, Clone, PartialEq, Default)]
pub enum Engine {
    /// granflow's own engine ([`crate::dem::run`]).
    #[default]
    Embedded,
    /// LAMMPS with the GRANULAR package.
    Lammps(ExternalEngine),
    /// LIGGGHTS-PUBLIC 3.8 for the kneading zone (refused for the sheared periodic box; see
    /// `crate::engines::liggghts`).
    Liggghts(ExternalEngine),
}

/// How an external engine is run and sampled.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ExternalEngine {
    /// MPI processes; 1 runs the executable directly, > 1 under `mpirun -np N`. Default 1.
    pub mpi_procs: u32,
    /// Steps between per-contact dumps. 1 (default) recovers contact onset and end to one time step; k > 1
    /// quantises them to k Δt and can miss contacts shorter than k Δt (see [`convert`]).
    pub dump_every: u64,
    /// Engine executable; empty = `lmp` (LAMMPS) or `liggghts` searched on PATH.
    pub executable: String,
    /// MPI launcher (used when `mpi_procs > 1`). Default `mpirun`.
    pub mpirun: String,
    /// Extra launcher arguments. Default `["--oversubscribe"]` (Open MPI); `--allow-run-as-root` is added
    /// automatically when running as root.
    pub mpirun_args: Vec<String>,
    /// Keep the (large) dump files in the stage directory instead of deleting them after conversion.
    pub keep_dumps: bool,
}

impl Default for ExternalEngine {
    fn default() -> Self {
        Self {
            mpi_procs: 1,
            dump_every: 1,
            executable: String::new(),
            mpirun: "mpirun".into(),
            mpirun_args: vec!["--oversubscribe".into()],
            keep_dumps: false,
        }
    }
}

/// Engine names as written in TOML.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EngineName {
    Embedded,
    Lammps,
    Liggghts,
}

/// Table form of [`Engine`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct EngineTable {
    name: EngineName,
    #[serde(default = "d_procs")]
    mpi_procs: u32,
    #[serde(default = "d_every")]
    dump_every: u64,
    #[serde(default)]
    executable: String,
    #[serde(default = "d_mpirun")]
    mpirun: String,
    #[serde(default = "d_args")]
    mpirun_args: Vec<String>,
    #[serde(default)]
    keep_dumps: bool,
}
fn d_procs() -> u32 {
    1
}
fn d_every() -> u64 {
    1
}
fn d_mpirun() -> String {
    ExternalEngine::default().mpirun
}
fn d_args() -> Vec<String> {
    ExternalEngine::default().mpirun_args
}

impl Engine {
    pub fn name(&self) -> EngineName {
        match self {
            Engine::Embedded => EngineName::Embedded,
            Engine::Lammps(_) => EngineName::Lammps,
            Engine::Liggghts(_) => EngineName::Liggghts,
        }
    }
    pub fn label(&self) -> &'static str {
        match self {
            Engine::Embedded => "embedded",
            Engine::Lammps(_) => "lammps",
            Engine::Liggghts(_) => "liggghts",
        }
    }
    /// Run settings of an external engine (`None` for the embedded one).
    pub fn external(&self) -> Option<&ExternalEngine> {
        match self {
            Engine::Embedded => None,
            Engine::Lammps(e) | Engine::Liggghts(e) => Some(e),
        }
    }
    fn from_table(t: EngineTable) -> Self {
        let e = ExternalEngine {
            mpi_procs: t.mpi_procs,
            dump_every: t.dump_every,
            executable: t.executable,
            mpirun: t.mpirun,
            mpirun_args: t.mpirun_args,
            keep_dumps: t.keep_dumps,
        };
        match t.name {
            EngineName::Embedded => Engine::Embedded,
            EngineName::Lammps => Engine::Lammps(e),
            EngineName::Liggghts => Engine::Liggghts(e),
        }
    }
}

impl serde::Serialize for Engine {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self.external() {
            Some(e) if *e != ExternalEngine::default() => EngineTable {
                name: self.name(),
                mpi_procs: e.mpi_procs,
                dump_every: e.dump_every,
                executable: e.executable.clone(),
                mpirun: e.mpirun.clone(),
                mpirun_args: e.mpirun_args.clone(),
                keep_dumps: e.keep_dumps,
            }
            .serialize(s),
            _ => self.name().serialize(s),
        }
    }
}

impl<'de> serde::Deserialize<'de> for Engine {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Engine;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("an engine name (\"embedded\", \"lammps\", \"liggghts\") or a table with `name`")
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Engine, E> {
                let name =
                    <EngineName as serde::Deserialize>::deserialize(serde::de::value::StrDeserializer::<E>::new(v))?;
                Ok(Engine::from_table(EngineTable {
                    name,
                    mpi_procs: d_procs(),
                    dump_every: d_every(),
                    executable: String::new(),
                    mpirun: d_mpirun(),
                    mpirun_args: d_args(),
                    keep_dumps: false,
                }))
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(self, map: A) -> Result<Engine, A::Error> {
                let t = <EngineTable as serde::Deserialize>::deserialize(
                    serde::de::value::MapAccessDeserializer::new(map),
                )?;
                Ok(Engine::from_table(t))
            }
        }
        d.deserialize_any(V)
    }
}

impl ExternalEngine {
    /// Validates the runner's own fields (key paths under `engine.`); the engine's compatibility with the scene
    /// and the contact law is checked where the configuration is composed (`dem::config::engine_compat`).
    pub fn validate(&self, v: &mut Validator) {
        v.count("engine.mpi_procs", u64::from(self.mpi_procs), 1, 256);
        v.count("engine.dump_every", self.dump_every, 1, 1_000_000);
        if self.mpi_procs > 1 && self.mpirun.trim().is_empty() {
            v.push("engine.mpirun", "must name the MPI launcher when mpi_procs > 1");
        }
    }
}
