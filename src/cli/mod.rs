//! The `pipeline` command line: parse (clap, `args`), resolve paths, call the pipeline layer, print, and map
//! errors to exit codes (0 ok, 1 stage failure, 2 usage/config). clap and anyhow live only here.
pub mod args;
pub mod bench;
pub mod bench_dem;
pub mod bench_pbm;
pub mod init;
pub mod params;

use crate::pipeline::{self, BuildRequest, PipelineError};
use args::{Cli, Command};
use clap::Parser;
use std::process::ExitCode;

/// Entry point used by `main.rs`.
pub fn main_entry() -> ExitCode {
    let cli = Cli::parse();
    init_tracing(cli.verbose);
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            let mut src = std::error::Error::source(&e);
            while let Some(s) = src {
                eprintln!("  caused by: {s}");
                src = s.source();
            }
            ExitCode::from(e.exit_code())
        }
    }
}

fn init_tracing(verbose: u8) {
    let level = match verbose {
        0 => "warn",
        1 => "info",
        _ => "debug",
    };
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(format!("granflow={level}")));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .try_init();
}

/// Runs one command.
pub fn run(cli: Cli) -> Result<(), PipelineError> {
    match cli.command {
        Command::Build {
            file,
            targets,
            explain,
            force,
            threads,
        } => {
            let req = BuildRequest {
                file,
                store: cli.store.clone(),
                targets,
                force,
                explain_only: explain,
                threads,
            };
            let out = pipeline::build(&req)?;
            if explain {
                print!("{}", out.plan.explain());
                return Ok(());
            }
            let fresh = out.plan.nodes.len() - out.runs.len();
            let total: f64 = out.runs.iter().map(|r| r.wall_time_s).sum();
            println!(
                "built {}: {} stage(s) ran in {total:.2} s, {fresh} fresh (reused)",
                req.file.display(),
                out.runs.len()
            );
            print_outputs(&out.outputs);
            for (dir, files) in pipeline::published_files(&req.file, &req.store)? {
                if files.iter().any(|f| f == "report.md") {
                    println!("report: {}", dir.join("report.md").display());
                }
                let others: Vec<&String> = files.iter().filter(|f| *f != "report.md").collect();
                if !others.is_empty() {
                    let names: Vec<&str> = others.iter().map(|s| s.as_str()).collect();
                    println!("published in {}: {}", dir.display(), names.join(", "));
                }
            }
            println!(
                "query them with: pipeline query {} \"SELECT * FROM <table> LIMIT 10\"",
                req.file.display()
            );
            println!(
                "or copy them into a plain folder: pipeline export {} <DIR>",
                req.file.display()
            );
            Ok(())
        }
        Command::Status { file } => {
            print!("{}", pipeline::status(&file, &cli.store)?.explain());
            Ok(())
        }
        Command::Outputs { file, json } => {
            let rows = pipeline::outputs(&file, &cli.store)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&rows).expect("rows serialise"));
            } else {
                print_outputs(&rows);
            }
            Ok(())
        }
        Command::Query {
            file,
            sql,
            format,
            output,
        } => {
            use crate::pipeline::query::{self, Format};
            let mut df = query::query(&file, &cli.store, &sql)?;
            let fmt = match format {
                args::QueryFormat::Table => Format::Table,
                args::QueryFormat::Csv => Format::Csv,
                args::QueryFormat::Json => Format::Json,
                args::QueryFormat::Parquet => Format::Parquet,
            };
            match (fmt, output) {
                (Format::Parquet, Some(p)) => query::write_parquet(&mut df, &p)?,
                (_, Some(p)) => {
                    let text = query::render(&df, fmt)?;
                    crate::core::atomic::write_atomic(&p, text.as_bytes())
                        .map_err(pipeline::error::store_err(&p, "write"))?;
                }
                (_, None) => print!("{}", query::render(&df, fmt)?),
            }
            Ok(())
        }
        Command::Export { file, dir } => {
            let written = pipeline::export(&file, &cli.store, &dir)?;
            for p in &written {
                println!("{}", p.display());
            }
            println!("exported {} table file(s) into {}", written.len(), dir.display());
            Ok(())
        }
        Command::Params { kinds, markdown } => {
            let known = pipeline::registry::StageParams::KINDS;
            if let Some(bad) = kinds.iter().find(|k| *k != "process" && !known.contains(&k.as_str())) {
                return Err(PipelineError::Usage(format!(
                    "unknown stage kind `{bad}` (allowed: process, {})",
                    known.join(", ")
                )));
            }
            if markdown {
                print!("{}", params::markdown());
            } else {
                let ks: Vec<&str> = kinds.iter().map(String::as_str).collect();
                print!("{}", params::text(&ks));
            }
            Ok(())
        }
        Command::Init {
            file,
            feed_kg_h,
            liquid_to_solid,
            solid_density,
            liquid_density,
            process,
            screw_speed_rpm,
            force,
        } => {
            let name = file
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            let inputs = init::ProcessInputs {
                name,
                feed_kg_h,
                liquid_to_solid,
                solid_density_kg_m3: solid_density,
                liquid_density_kg_m3: liquid_density,
                process_rpm: process.then_some(screw_speed_rpm),
            };
            init::write(&file, &inputs, force)?;
            println!(
                "wrote {} (feed {feed_kg_h} kg/h = {:e} m3/s solid, L/S {liquid_to_solid} = {:e} m3/s liquid)",
                file.display(),
                inputs.solid_rate_m3_s(),
                inputs.liquid_rate_m3_s()
            );
            println!("build it with: pipeline build {}", file.display());
            Ok(())
        }
        Command::Clean => {
            let (removed, kept) = pipeline::clean(&cli.store)?;
            println!("removed {removed} unreferenced store entr(ies), kept {kept}");
            Ok(())
        }
        Command::Bench {
            which:
                args::BenchCommand::Aggregate {
                    events,
                    threads,
                    seed,
                    cache_dir,
                    dump,
                    phase,
                },
        } => bench::run(&bench::AggregateBench {
            events,
            threads,
            seed,
            cache_dir,
            dump,
            phase,
        }),
        Command::Bench {
            which:
                args::BenchCommand::Pbm {
                    cells,
                    sweep,
                    max_order,
                    moment_control,
                    no_scipy,
                    threads,
                },
        } => bench_pbm::run(&bench_pbm::PbmBench {
            sweep,
            threads,
            max_order,
            moment_control,
            cells,
            scipy: !no_scipy,
        }),
        Command::Bench {
            which:
                args::BenchCommand::Dem {
                    particles,
                    work,
                    no_lammps,
                    skin,
                },
        } => bench_dem::run(&bench_dem::DemBench {
            particles,
            work: work as f64,
            lammps: !no_lammps,
            skin,
        }),
        Command::Schemas { write } => {
            let all = pipeline::registry::all_schemas();
            match write {
                Some(dir) => {
                    std::fs::create_dir_all(&dir).map_err(pipeline::error::store_err(&dir, "create directory"))?;
                    for s in all {
                        let p = dir.join(s.json_file_name());
                        crate::core::atomic::write_atomic(&p, s.to_json().as_bytes())
                            .map_err(pipeline::error::store_err(&p, "write"))?;
                        println!("wrote {}", p.display());
                    }
                }
                None => {
                    for s in all {
                        print!("{}", s.to_json());
                    }
                }
            }
            Ok(())
        }
    }
}

fn print_outputs(rows: &[pipeline::OutputRow]) {
    let ws = rows.iter().map(|r| r.stage.len()).max().unwrap_or(5).max(5);
    let wt = rows.iter().map(|r| r.table.len()).max().unwrap_or(5).max(5);
    println!(
        "{:ws$}  {:wt$}  {:>10}  {:>6}  path",
        "stage", "table", "rows", "schema"
    );
    for r in rows {
        println!(
            "{:ws$}  {:wt$}  {:>10}  {:>6}  {}",
            r.stage,
            r.table,
            r.rows,
            format!("v{}", r.schema_version),
            r.path.display()
        );
    }
}

/// The error of a `pipeline bench` subcommand (`kind`: which benchmark) that could not run.
pub(crate) fn bench_error(kind: &'static str, problem: impl Into<String>) -> PipelineError {
    PipelineError::Stage {
        stage: "bench".into(),
        kind,
        source: Box::new(crate::pipeline::StageError::Input {
            input: "bench".into(),
            problem: problem.into(),
        }),
    }
}
