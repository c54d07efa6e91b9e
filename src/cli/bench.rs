//! `pipeline bench aggregate`: events per second of the kernel-table reduction (issue #7).
//!
//! The parent process generates (or reuses) a synthetic `collision_events` file of `N` events
//! ([`crate::tables::aggregate::synthetic::write_synthetic`], cached under `--cache-dir` by `N`, seed and
//! generator version), then runs each measured phase in a child process of its own so that its peak resident set
//! (`VmHWM` of `/proc/self/status`) is that phase's alone and `--threads` can be given to polars
//! (`POLARS_MAX_THREADS`) and rayon:
//! - `baseline`: a plain arrow-rs scan of the columns the reduction projects, row groups in parallel: the I/O and
//!   decoding floor;
//! - `granflow`: [`crate::tables::aggregate::aggregate`], the function the `aggregate` stage calls, with the
//!   default configuration (R1 grid 16 sizes × 3 porosities, streaming engine, surrogate fit included).
//!
//! Output: human-readable lines and a final JSON line (`{"bench":"aggregate",…}`) for scripts. `--dump DIR` also
//! writes the granflow table as CSV plus `bench.json` (file, grid, window) for `scripts/bench-aggregate-duckdb.sh`.
use super::args::BenchPhase;
use crate::pipeline::PipelineError;
use crate::pipeline::error::StageError;
use crate::tables::aggregate::synthetic::{SyntheticSpec, write_synthetic};
use crate::tables::aggregate::{AggregateInput, ParticlePopulation, aggregate};
use crate::tables::config::AggregateConfig;
use crate::tables::{KernelTable, N_QUANTILES};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Bumped whenever [`write_synthetic`] changes what it writes (part of the cache file name).
const GENERATOR_VERSION: u32 = 1;
/// DEM volume given to the reduction (m³) and mean particles per class (any positive values do).
const V_DEM_M3: f64 = 1e-6;
const PARTICLES_PER_CLASS: f64 = 1000.0;
/// The columns the reduction reads (the projection of the polars scan).
const PROJECTED: [&str; 9] = [
    "wall",
    "radius_i_m",
    "radius_j_m",
    "porosity_i",
    "porosity_j",
    "t_first_s",
    "v_n_first_m_s",
    "bridge_formed",
    "bridge_volume_m3",
];

/// Arguments of `pipeline bench aggregate`.
#[derive(Debug, Clone)]
pub struct AggregateBench {
    pub events: u64,
    pub threads: usize,
    pub seed: u64,
    pub cache_dir: PathBuf,
    pub dump: Option<PathBuf>,
    pub phase: Option<BenchPhase>,
}

/// Result of one measured phase (printed by the child as one JSON line).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
struct PhaseResult {
    phase: String,
    wall_s: f64,
    rows: u64,
    peak_rss_mib: Option<f64>,
}

fn fail(problem: impl Into<String>) -> PipelineError {
    super::bench_error("aggregate", problem)
}

fn table_err(e: crate::tables::TableError) -> PipelineError {
    PipelineError::Stage {
        stage: "bench".into(),
        kind: "aggregate",
        source: Box::new(StageError::Table(e)),
    }
}

/// Peak resident set size of this process (MiB), from `VmHWM` in `/proc/self/status` (Linux only).
pub fn peak_rss_mib() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

fn spec(b: &AggregateBench) -> SyntheticSpec {
    SyntheticSpec {
        events: b.events,
        seed: b.seed,
        ..Default::default()
    }
}

/// Cached event file of `N` events and seed.
pub fn event_file(b: &AggregateBench) -> PathBuf {
    b.cache_dir.join(format!(
        "events-n{}-seed{}-g{GENERATOR_VERSION}.parquet",
        b.events, b.seed
    ))
}

/// Runs the benchmark (parent) or one phase (child, `--phase`).
pub fn run(b: &AggregateBench) -> Result<(), PipelineError> {
    match b.phase {
        Some(BenchPhase::Baseline) => print_phase(baseline(b)?),
        Some(BenchPhase::Granflow) => print_phase(granflow(b)?),
        None => parent(b),
    }
}

fn print_phase(r: PhaseResult) -> Result<(), PipelineError> {
    println!("{}", serde_json::to_string(&r).map_err(|e| fail(e.to_string()))?);
    Ok(())
}

fn parent(b: &AggregateBench) -> Result<(), PipelineError> {
    let path = event_file(b);
    let grid = AggregateConfig::default().grid.to_grid();
    let mut gen_s = None;
    if !path.exists() {
        std::fs::create_dir_all(&b.cache_dir).map_err(crate::pipeline::error::store_err(&b.cache_dir, "create"))?;
        let tmp = path.with_extension("parquet.partial");
        println!("generating {} events into {} …", b.events, path.display());
        let t = Instant::now();
        write_synthetic(&tmp, &grid, &spec(b)).map_err(table_err)?;
        std::fs::rename(&tmp, &path).map_err(crate::pipeline::error::store_err(&path, "rename"))?;
        gen_s = Some(t.elapsed().as_secs_f64());
    }
    let bytes = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
    println!(
        "events file: {} ({:.1} MiB, {:.1} B/event){}",
        path.display(),
        bytes as f64 / 1048576.0,
        bytes as f64 / b.events.max(1) as f64,
        gen_s.map_or(" (cached)".to_string(), |s| format!(", generated in {s:.1} s"))
    );
    let base = child(b, BenchPhase::Baseline)?;
    let gf = child(b, BenchPhase::Granflow)?;
    let rate = |r: &PhaseResult| b.events as f64 / r.wall_s;
    let profile = if cfg!(debug_assertions) { "dev" } else { "release" };
    let rss = |r: &PhaseResult| r.peak_rss_mib.map_or("n/a".into(), |m| format!("{m:.0} MiB"));
    println!("profile: {profile}, threads: {}", threads_label(b.threads));
    println!(
        "baseline (arrow-rs scan of {} projected columns): {:.2} s, {:.3e} events/s, peak RSS {}",
        PROJECTED.len(),
        base.wall_s,
        rate(&base),
        rss(&base)
    );
    println!(
        "granflow reduction (tables::aggregate):           {:.2} s, {:.3e} events/s, peak RSS {}",
        gf.wall_s,
        rate(&gf),
        rss(&gf)
    );
    println!("ratio granflow / baseline wall time: {:.2}", gf.wall_s / base.wall_s);
    let json = serde_json::json!({
        "bench": "aggregate",
        "profile": profile,
        "events": b.events,
        "seed": b.seed,
        "threads": b.threads,
        "file": path,
        "file_bytes": bytes,
        "generate_s": gen_s,
        "baseline_s": base.wall_s,
        "baseline_events_per_s": rate(&base),
        "baseline_peak_rss_mib": base.peak_rss_mib,
        "granflow_s": gf.wall_s,
        "granflow_events_per_s": rate(&gf),
        "granflow_peak_rss_mib": gf.peak_rss_mib,
        "ratio_granflow_to_baseline": gf.wall_s / base.wall_s,
    });
    println!("{json}");
    Ok(())
}

fn threads_label(t: usize) -> String {
    if t == 0 { "all cores".into() } else { t.to_string() }
}

/// Runs one phase in a child process and parses its JSON line.
fn child(b: &AggregateBench, phase: BenchPhase) -> Result<PhaseResult, PipelineError> {
    let exe = std::env::current_exe().map_err(|e| fail(format!("cannot find own executable: {e}")))?;
    let mut cmd = std::process::Command::new(exe);
    cmd.args(["bench", "aggregate", "--events"])
        .arg(b.events.to_string())
        .arg("--seed")
        .arg(b.seed.to_string())
        .arg("--threads")
        .arg(b.threads.to_string())
        .arg("--cache-dir")
        .arg(&b.cache_dir)
        .arg("--phase")
        .arg(match phase {
            BenchPhase::Baseline => "baseline",
            BenchPhase::Granflow => "granflow",
        });
    if let Some(d) = &b.dump {
        cmd.arg("--dump").arg(d);
    }
    if b.threads > 0 {
        cmd.env("POLARS_MAX_THREADS", b.threads.to_string());
    }
    let out = cmd
        .stderr(std::process::Stdio::inherit())
        .output()
        .map_err(|e| fail(format!("cannot run the {phase:?} phase: {e}")))?;
    let text = String::from_utf8_lossy(&out.stdout);
    if !out.status.success() {
        return Err(fail(format!("{phase:?} phase failed ({}): {text}", out.status)));
    }
    let line = text.lines().rev().find(|l| l.starts_with('{')).unwrap_or_default();
    serde_json::from_str(line).map_err(|e| fail(format!("{phase:?} phase printed no result ({e}): {text}")))
}

/// The I/O floor: decode the projected columns of every row group (in parallel) and touch every value.
fn baseline(b: &AggregateBench) -> Result<PhaseResult, PipelineError> {
    use parquet::arrow::ProjectionMask;
    use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
    use rayon::prelude::*;
    let path = event_file(b);
    let open = || -> Result<ParquetRecordBatchReaderBuilder<std::fs::File>, PipelineError> {
        let f = std::fs::File::open(&path).map_err(|e| fail(format!("{}: {e}", path.display())))?;
        ParquetRecordBatchReaderBuilder::try_new(f).map_err(|e| fail(e.to_string()))
    };
    let t = Instant::now();
    let n_rg = open()?.metadata().num_row_groups();
    let threads = if b.threads == 0 {
        rayon::current_num_threads()
    } else {
        b.threads
    };
    let rows: Result<Vec<u64>, PipelineError> = crate::core::par::pool(threads).install(|| {
        (0..n_rg)
            .into_par_iter()
            .map(|k| {
                let builder = open()?;
                let schema = builder.parquet_schema();
                let idx: Vec<usize> = PROJECTED
                    .iter()
                    .filter_map(|name| schema.columns().iter().position(|c| c.name() == *name))
                    .collect();
                let mask = ProjectionMask::roots(schema, idx);
                let reader = builder
                    .with_projection(mask)
                    .with_row_groups(vec![k])
                    .with_batch_size(65_536)
                    .build()
                    .map_err(|e| fail(e.to_string()))?;
                let mut n = 0u64;
                for batch in reader {
                    let batch = batch.map_err(|e| fail(e.to_string()))?;
                    n += batch.num_rows() as u64;
                    std::hint::black_box(batch.columns().iter().map(|c| c.len()).sum::<usize>());
                }
                Ok(n)
            })
            .collect()
    });
    let rows = rows?.iter().sum();
    Ok(PhaseResult {
        phase: "baseline".into(),
        wall_s: t.elapsed().as_secs_f64(),
        rows,
        peak_rss_mib: peak_rss_mib(),
    })
}

/// The granflow reduction exactly as the `aggregate` stage runs it.
fn granflow(b: &AggregateBench) -> Result<PhaseResult, PipelineError> {
    let cfg = AggregateConfig::default();
    let n = cfg.grid.to_grid().n_classes();
    let s = spec(b);
    let input = AggregateInput {
        events: vec![event_file(b)],
        dem_volume_m3: V_DEM_M3,
        window: (0.0, s.duration_s),
        particles: ParticlePopulation::MeanPerClass(vec![PARTICLES_PER_CLASS; n]),
        elements: Vec::new(),
        provenance: vec![("bench".into(), "synthetic".into())],
    };
    let threads = if b.threads == 0 {
        rayon::current_num_threads()
    } else {
        b.threads
    };
    let t = Instant::now();
    let (table, report) = crate::core::par::pool(threads)
        .install(|| aggregate(&cfg, &input))
        .map_err(table_err)?;
    let wall_s = t.elapsed().as_secs_f64();
    let peak = peak_rss_mib();
    if let Some(dir) = &b.dump {
        dump(dir, &table, &input, &cfg).map_err(|e| fail(format!("{}: {e}", dir.display())))?;
    }
    Ok(PhaseResult {
        phase: "granflow".into(),
        wall_s,
        rows: report.total,
        peak_rss_mib: peak,
    })
}

/// `pairs.csv`, `classes.csv` and `bench.json` for the DuckDB comparison script.
fn dump(dir: &Path, t: &KernelTable, input: &AggregateInput, cfg: &AggregateConfig) -> std::io::Result<()> {
    use std::fmt::Write as _;
    std::fs::create_dir_all(dir)?;
    let qs = |q: &[f64]| q.iter().map(|x| format!("{x:e}")).collect::<Vec<_>>().join(",");
    let qh = (0..N_QUANTILES)
        .map(|k| format!("q{k:02}"))
        .collect::<Vec<_>>()
        .join(",");
    let mut s = format!("a,b,count,exposure_s_per_m3,coeff_m3_s,bridge_count,bridge_volume_mean_m3,{qh}\n");
    let n = t.grid.n_classes();
    for a in 0..n {
        for b in a..n {
            let p = t.pair(a, b);
            let _ = writeln!(
                s,
                "{a},{b},{},{:e},{:e},{},{:e},{}",
                p.count,
                p.exposure_s_per_m3,
                p.collision_coeff_m3_s,
                p.bridge_count,
                p.bridge_volume_mean_m3,
                qs(&p.speed_quantiles_m_s)
            );
        }
    }
    std::fs::write(dir.join("pairs.csv"), s)?;
    let mut s = format!("class,impacts,wall_impacts,impact_freq_per_s,{qh}\n");
    for (c, st) in t.classes.iter().enumerate() {
        let _ = writeln!(
            s,
            "{c},{},{},{:e},{}",
            st.impact_count,
            st.wall_impact_count,
            st.impact_freq_per_s,
            qs(&st.speed_quantiles_m_s)
        );
    }
    std::fs::write(dir.join("classes.csv"), s)?;
    let meta = serde_json::json!({
        "events_file": input.events[0],
        "volume_edges_m3": t.grid.volume_edges_m3,
        "porosity_edges": t.grid.porosity_edges,
        "window_s": [input.window.0 + cfg.skip_transient_s, input.window.1],
        "dem_volume_m3": input.dem_volume_m3,
        "particles_per_class": PARTICLES_PER_CLASS,
        "speed_bin_relative_width": crate::tables::aggregate::SPEED_BIN_RELATIVE_WIDTH,
    });
    std::fs::write(dir.join("bench.json"), meta.to_string())
}
