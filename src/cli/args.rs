//! Command-line arguments (clap derive). Only parsing lives here; `cli::run` resolves and executes.
use clap::{Parser, Subcommand};
use std::path::PathBuf;

const EXIT_CODES: &str = "Exit codes: 0 ok, 1 a stage failed (or the store could not be written), \
2 usage or configuration error (bad pipeline file, unknown stage, refused query).";

#[derive(Debug, Parser)]
#[command(
    name = "pipeline",
    version,
    about = "granflow: DEM collision events → kernel tables → 2-D population balance model, built as a cached pipeline",
    after_help = EXIT_CODES
)]
pub struct Cli {
    /// Store directory for stage outputs (default: ./.granflow, or $GRANFLOW_STORE).
    #[arg(long, global = true, env = "GRANFLOW_STORE", default_value = ".granflow")]
    pub store: PathBuf,
    /// More log output (-v info, -vv debug).
    #[arg(short, long, global = true, action = clap::ArgAction::Count)]
    pub verbose: u8,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Build a pipeline: run the stages that are stale and needed for the target(s), reuse the rest.
    #[command(after_help = concat!(
        "Examples:\n",
        "  pipeline build pipelines/quickstart.toml\n",
        "  pipeline build pipelines/quickstart.toml --explain\n",
        "  pipeline build pipelines/quickstart.toml --target pbm --threads 2\n",
        "  pipeline build pipelines/quickstart.toml --force dem\n\n",
        "Exit codes: 0 ok, 1 a stage failed, 2 usage or configuration error."
    ))]
    Build {
        /// The pipeline file (pipelines/*.toml).
        file: PathBuf,
        /// Build only this stage and what it needs (repeatable; default: every stage no other stage reads).
        #[arg(long = "target", value_name = "STAGE")]
        targets: Vec<String>,
        /// Print the plan (fresh/stale and why) without running anything.
        #[arg(long)]
        explain: bool,
        /// Re-run this stage even if its output is fresh (repeatable).
        #[arg(long = "force", value_name = "STAGE")]
        force: Vec<String>,
        /// Worker threads (0 = all cores). Outputs are bit-identical for any thread count.
        #[arg(long, default_value_t = 0)]
        threads: usize,
    },
    /// Show fresh/stale per stage of a pipeline.
    #[command(
        after_help = "Example:\n  pipeline status pipelines/quickstart.toml\n\nExit codes: 0 ok, 2 configuration error."
    )]
    Status { file: PathBuf },
    /// List the output tables of the latest build of a pipeline: stage, table, Parquet path, rows, schema version.
    #[command(after_help = concat!(
        "Examples:\n  pipeline outputs pipelines/quickstart.toml\n  pipeline outputs pipelines/quickstart.toml --json\n\n",
        "Exit codes: 0 ok, 2 no build recorded or configuration error."
    ))]
    Outputs {
        file: PathBuf,
        /// Machine-readable JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Run a read-only SQL query (polars SQL) over every output table of the latest build of a pipeline.
    #[command(after_help = concat!(
        "Each output table is registered under its table name (pbm_summary, kernel_table, collision_events, …) and as\n<stage>__<table> (e.g. library__kernel_table); when two stages write a table of the same name, the bare name is\nthe first stage's in stage order.\n\n",
        "Examples:\n",
        "  pipeline query pipelines/quickstart.toml \"SELECT time_s, d50_envelope_m FROM pbm_summary WHERE compartment = 1\"\n",
        "  pipeline query pipelines/quickstart.toml \"SELECT count(*) AS n FROM collision_events\" --format csv\n",
        "  pipeline query pipelines/quickstart.toml \"SELECT * FROM kernel_table\" --format parquet --output kt.parquet\n\n",
        "Exit codes: 0 ok, 2 refused or failed query (only SELECT/WITH are allowed), no build recorded."
    ))]
    Query {
        file: PathBuf,
        /// The SQL query (SELECT … or WITH … SELECT …).
        sql: String,
        /// Output format.
        #[arg(long, value_enum, default_value_t = QueryFormat::Table)]
        format: QueryFormat,
        /// Write the result to this file instead of standard output (required for parquet).
        #[arg(long, value_name = "PATH")]
        output: Option<PathBuf>,
    },
    /// Copy every output table of the latest build into a plain folder, hive-style by table:
    /// DIR/<table>/stage=<stage>/part-0.parquet.
    #[command(after_help = concat!(
        "Examples:\n",
        "  pipeline export pipelines/quickstart.toml out\n",
        "  python -c \"import polars as pl; print(pl.read_parquet('out/pbm_summary/**/*.parquet', hive_partitioning=True))\"\n",
        "  duckdb -c \"SELECT * FROM read_parquet('out/kernel_table/*/*.parquet', hive_partitioning = true)\"\n\n",
        "Exit codes: 0 ok, 1 a file could not be written, 2 no build recorded or configuration error."
    ))]
    Export {
        file: PathBuf,
        /// Target directory (created; existing files of the same names are replaced).
        dir: PathBuf,
    },
    /// Remove store entries that no recorded build references (and leftovers of interrupted builds).
    #[command(after_help = "Example:\n  pipeline clean\n\nExit codes: 0 ok, 1 the store could not be changed.")]
    Clean,
    /// Print every stage parameter (and the `[process]` block's keys) with its default, unit and meaning.
    #[command(after_help = concat!(
        "Examples:\n  pipeline params pbm\n  pipeline params process\n  pipeline params calibrate measurements\n",
        "  pipeline params --markdown > docs/parameters.md\n\nExit codes: 0 ok, 2 unknown stage kind."
    ))]
    Params {
        /// Stage kinds, or `process` for the `[process]` block (default: all).
        kinds: Vec<String>,
        /// Markdown (docs/parameters.md) instead of text.
        #[arg(long)]
        markdown: bool,
    },
    /// Print the data schemas (the JSON in data-schema/), or write them into a directory.
    #[command(
        after_help = "Examples:\n  pipeline schemas\n  pipeline schemas --write data-schema\n\nExit codes: 0 ok, 1 write failed."
    )]
    Schemas {
        /// Directory to write `<table>.v<version>.json` files into.
        #[arg(long, value_name = "DIR")]
        write: Option<PathBuf>,
    },
    /// Write a starter pipeline from process inputs (feed in kg/h, L/S w/w, densities): the quickstart chain with
    /// its feed and liquid rates converted to the PBM's units, the conversion written as comments.
    #[command(after_help = concat!(
        "Example:\n  pipeline init pipelines/my_process.toml --feed-kg-h 20 --liquid-to-solid 0.3\n",
        "  pipeline build pipelines/my_process.toml\n\n",
        "Exit codes: 0 ok, 2 an input out of range, or the file exists (use --force)."
    ))]
    Init {
        /// The pipeline file to write (its stem becomes the pipeline name).
        file: PathBuf,
        /// Solid feed rate (kg/h), in (0, 1000].
        #[arg(long, default_value_t = 15.4)]
        feed_kg_h: f64,
        /// Liquid-to-solid ratio (w/w), in (0, 2].
        #[arg(long, default_value_t = 0.234)]
        liquid_to_solid: f64,
        /// Solid (true) density (kg/m³), in (100, 10000].
        #[arg(long, default_value_t = 1540.0)]
        solid_density: f64,
        /// Liquid density (kg/m³), in (100, 10000].
        #[arg(long, default_value_t = 1000.0)]
        liquid_density: f64,
        /// Write the `[process]` starter (feed rate, L/S, screw speed and screw elements stated directly;
        /// PBM with analytic kernels) instead of the quickstart chain.
        #[arg(long)]
        process: bool,
        /// Screw speed (rpm) of the `--process` starter, in (0, 3000].
        #[arg(long, default_value_t = 500.0)]
        screw_speed_rpm: f64,
        /// Replace an existing file.
        #[arg(long)]
        force: bool,
    },
    /// Benchmarks (see docs/performance.md).
    Bench {
        #[command(subcommand)]
        which: BenchCommand,
    },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum QueryFormat {
    Table,
    Csv,
    Json,
    Parquet,
}

#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Events per second of the kernel-table reduction on a synthetic `collision_events` file, against a plain
    /// arrow-rs scan of the same columns; peak RSS of each phase.
    #[command(after_help = concat!(
        "Examples:\n",
        "  pipeline bench aggregate                 # 1e7 events, all cores\n",
        "  pipeline bench aggregate --events 1e8 --threads 2\n",
        "  pipeline bench aggregate --events 1e6 --dump target/bench-out\n\n",
        "The last output line is a JSON object for scripts. Exit codes: 0 ok, 1 a phase failed."
    ))]
    Aggregate {
        /// Number of synthetic events (integer or scientific notation, e.g. 1e7).
        #[arg(long, default_value = "1e7", value_parser = parse_count)]
        events: u64,
        /// Worker threads for polars and rayon (0 = all cores).
        #[arg(long, default_value_t = 0)]
        threads: usize,
        /// Seed of the synthetic events.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Where generated event files are cached (by event count, seed and generator version).
        #[arg(long, env = "GRANFLOW_BENCH_DIR", default_value = "target/bench-data")]
        cache_dir: PathBuf,
        /// Also write the granflow table as CSV (pairs.csv, classes.csv, bench.json) into this directory.
        #[arg(long, value_name = "DIR")]
        dump: Option<PathBuf>,
        /// Internal: run one measured phase in this process.
        #[arg(long, value_enum, hide = true)]
        phase: Option<BenchPhase>,
    },
    /// Cost of the table-based PBM solver on the twin-screw-sized problem: time split, steps, setups by cause,
    /// the stiff variant and the M0 error of the constant-kernel exact solution at rtol 1e-8.
    #[command(after_help = concat!(
        "Examples:\n",
        "  cargo run --release -- bench pbm                   # 40x12 cells, its stiff variant, SciPy BDF\n",
        "  cargo run --release -- bench pbm --cells 20x6 --no-scipy\n",
        "  cargo run --release -- bench pbm --sweep           # also 20x6 and 80x24 cells\n\n",
        "The SciPy baseline (scripts/bench-pbm-scipy.sh) installs numpy and scipy into a venv on first use and is\n",
        "skipped with the reason printed when python3, venv or pip is missing.\n",
        "The last output line is a JSON object for scripts."
    ))]
    Pbm {
        /// Grid of the main case, SIZESxPOROSITIES.
        #[arg(long, default_value = "40x12", value_parser = parse_cells)]
        cells: (usize, usize),
        /// Also measure 20x6 and 80x24 cells.
        #[arg(long)]
        sweep: bool,
        /// Highest BDF order, 1-5 (default: the solver default, 5).
        #[arg(long, value_parser = clap::value_parser!(u32).range(1..=5))]
        max_order: Option<u32>,
        /// Moment error control of the granflow runs: off, local or per_unit_step (default: the solver default,
        /// per_unit_step). The M0 line always shows local and per_unit_step.
        #[arg(long, value_parser = parse_moment_control)]
        moment_control: Option<crate::pbm::MomentControl>,
        /// Skip the SciPy BDF baseline of the main case.
        #[arg(long)]
        no_scipy: bool,
        /// Worker threads (0 = all cores).
        #[arg(long, default_value_t = 0)]
        threads: usize,
    },
    /// Embedded DEM cost on a dry sheared box (S2 Table 1 material, φ = 0.4, 2219 1/s): 1 and 2
    /// threads, events off and to Parquet, against LAMMPS on 1 process and 2 MPI ranks in the same run, at
    /// 1 500, 6 000 and 20 000 particles.
    #[command(after_help = concat!(
        "Examples:\n",
        "  cargo run --release -- bench dem                        # 1500, 6000, 20000 particles, with LAMMPS\n",
        "  cargo run --release -- bench dem --particles 1500 --no-lammps\n\n",
        "LAMMPS (lmp, and mpirun for 2 ranks) is skipped with the reason printed when not on PATH;\n",
        "scripts/install-dem-engines.sh installs both. The last output line is a JSON object for scripts."
    ))]
    Dem {
        /// Particle counts (comma-separated); the box is scaled to hold about this many.
        #[arg(long, value_delimiter = ',', default_value = "1500,6000,20000")]
        particles: Vec<usize>,
        /// Particle-steps per measurement (steps = this / particles, at least 100).
        #[arg(long, default_value = "1e7", value_parser = parse_count)]
        work: u64,
        /// Skip the LAMMPS runs.
        #[arg(long)]
        no_lammps: bool,
        /// Verlet skin as a fraction of the largest diameter, for both engines (the DEM stage's
        /// `skin_fraction`; default: its default).
        #[arg(long)]
        skin: Option<f64>,
    },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum BenchPhase {
    Baseline,
    Granflow,
}

/// Parses an event count given as an integer or in scientific notation (`1e7`).
pub fn parse_count(s: &str) -> Result<u64, String> {
    if let Ok(n) = s.parse::<u64>() {
        return Ok(n);
    }
    let x: f64 = s.parse().map_err(|_| format!("not a count: {s}"))?;
    if x.is_finite() && x >= 0.0 && x.fract() == 0.0 && x <= 1e18 {
        Ok(x as u64)
    } else {
        Err(format!("not a whole non-negative count: {s}"))
    }
}

/// Parses `SIZESxPOROSITIES`, e.g. `40x12`.
pub fn parse_moment_control(s: &str) -> Result<crate::pbm::MomentControl, String> {
    use crate::pbm::MomentControl;
    match s {
        "off" => Ok(MomentControl::Off),
        "local" => Ok(MomentControl::Local),
        "per_unit_step" => Ok(MomentControl::PerUnitStep),
        _ => Err(format!("expected off, local or per_unit_step, got {s}")),
    }
}

pub fn parse_cells(s: &str) -> Result<(usize, usize), String> {
    let (a, b) = s
        .split_once('x')
        .ok_or_else(|| format!("expected SIZESxPOROSITIES, got {s}"))?;
    let parse = |v: &str| v.parse::<usize>().map_err(|_| format!("not a count: {v}"));
    let (ns, np) = (parse(a)?, parse(b)?);
    if !(4..=200).contains(&ns) || !(1..=100).contains(&np) {
        return Err(format!(
            "sizes must be in 4..=200 and porosity bins in 1..=100, got {s}"
        ));
    }
    Ok((ns, np))
}
