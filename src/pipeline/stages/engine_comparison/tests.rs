//! The side-by-side validation (skips with a printed reason when `lmp` is not installed) and the unit tests of
//! the comparison statistics.
use super::*;
use crate::dem::{DemConfig, RunLength, SceneConfig, ShearRate};
use crate::engines::{self as external, Engine, ExternalEngine};
use crate::events::parquet::ParquetSink;
use crate::studies::engine_comparison::statistics;

/// The small dry box of pipelines/engine_comparison.toml (382 particles, 100 1/s).
fn small_box(engine: Engine, strain: f64) -> DemConfig {
    let mut c = DemConfig {
        run: RunLength::Strain { strain },
        output_interval_s: 1e-4,
        engine,
        ..DemConfig::default()
    };
    let SceneConfig::ShearBox(b) = &mut c.scene else {
        unreachable!("the test builds a shear box")
    };
    b.length_x_dp = 10.0;
    b.length_z_dp = 10.0;
    b.shear = ShearRate::Rate { per_s: 100.0 };
    c
}

fn run_tables(cfg: &DemConfig, dir: &std::path::Path) -> (RunTables, f64) {
    std::fs::create_dir_all(dir).unwrap();
    let ev = dir.join("collision_events.parquet");
    let mut sink = ParquetSink::create(&ev, &[]).unwrap();
    let t0 = std::time::Instant::now();
    let out = if cfg.engine == Engine::Embedded {
        crate::dem::run(cfg, &mut sink, &mut |_| {}).unwrap()
    } else {
        external::run(cfg, &dir.join("engine"), &mut sink, &mut |_| {})
            .unwrap()
            .output
    };
    let wall = t0.elapsed().as_secs_f64();
    let tables = RunTables {
        events: read_table(&ev, &crate::events::COLLISION_EVENTS).unwrap(),
        observables: out.observables,
        elements: out.elements,
        duration_s: Some(out.duration_s),
    };
    (tables, wall)
}

#[test]
fn lammps_and_granflow_agree_on_the_dry_shear_box() {
    if external::find_executable("lmp").is_err() {
        println!("skipped: lammps not installed (scripts/install-dem-engines.sh)");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (a, _) = run_tables(&small_box(Engine::Embedded, 0.5), &dir.path().join("a"));
    let lmp = Engine::Lammps(ExternalEngine::default());
    let (b, _) = run_tables(&small_box(lmp, 0.5), &dir.path().join("b"));
    let q = compare(&a, &b).unwrap();
    for x in &q {
        println!(
            "{:34} {:>14.6e} {:>14.6e} {:.4}",
            x.name,
            x.granflow,
            x.external,
            x.ratio()
        );
    }
    let n_a = q.iter().find(|x| x.name == "contacts_ended").unwrap().granflow;
    assert!(n_a > 1000.0, "too few collisions for a 5 % comparison: {n_a}");
    for x in q.iter().filter(|x| x.validated) {
        assert!(
            (x.ratio() - 1.0).abs() <= 0.05,
            "{}: granflow {} vs lammps {}",
            x.name,
            x.granflow,
            x.external
        );
    }
}

#[test]
fn a_failing_engine_reports_command_and_output() {
    // `false` stands in for an engine that exits non-zero.
    let exe = match external::find_executable("false") {
        Ok(p) => p,
        Err(_) => {
            println!("skipped: no `false` executable");
            return;
        }
    };
    let e = ExternalEngine {
        executable: exe.display().to_string(),
        ..Default::default()
    };
    let cfg = small_box(Engine::Lammps(e), 0.01);
    let dir = tempfile::tempdir().unwrap();
    let mut sink = crate::events::VecSink::default();
    let err = external::run(&cfg, dir.path(), &mut sink, &mut |_| {})
        .unwrap_err()
        .to_string();
    assert!(err.contains("in.granflow") && err.contains("failed"), "{err}");
}

#[test]
fn statistics_of_a_hand_made_run() {
    let events = {
        let mut sink = crate::events::VecSink::default();
        use crate::events::{CollisionEvent, EventSink};
        for (k, v) in [0.1, 0.2, 0.3, 0.4, 9.0].iter().enumerate() {
            let e = CollisionEvent {
                v_n_first: *v,
                duration: 1e-5,
                open_at_end: k == 4,
                ..Default::default()
            };
            sink.record(&e).unwrap();
        }
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("e.parquet");
        let mut ps = ParquetSink::create(&path, &[]).unwrap();
        for e in &sink.events {
            crate::events::EventSink::record(&mut ps, e).unwrap();
        }
        crate::events::EventSink::finish(&mut ps).unwrap();
        read_table(&path, &crate::events::COLLISION_EVENTS).unwrap()
    };
    let rows = [0.0, 1.0, 2.0].map(|t| crate::dem::observe::ObservableRow {
        time: t,
        particles: 10,
        coordination: if t > 0.0 { 0.5 } else { 9.0 },
        granular_temperature: t,
        ..Default::default()
    });
    let r = RunTables {
        events,
        observables: crate::dem::observe::to_table(&rows),
        elements: None,
        duration_s: None,
    };
    let s = statistics(&r).unwrap();
    let get = |n: &str| s.iter().find(|x| x.0 == n).unwrap().2;
    // 4 ended contacts (the open one is excluded), 10 particles, 2 s: f = 2·4/(10·2) = 0.4.
    assert!((get("collision_frequency_per_particle") - 0.4).abs() < 1e-15);
    assert!(
        (get("mean_coordination_number") - 0.5).abs() < 1e-15,
        "t = 0 row excluded"
    );
    assert!((get("mean_granular_temperature") - 1.5).abs() < 1e-15);
    assert!((get("v_n_first_mean") - 0.25).abs() < 1e-15);
    assert!((get("v_n_first_p50") - 0.25).abs() < 1e-15);
    assert!((get("v_n_first_p10") - 0.13).abs() < 1e-12);
    let q = compare(&r, &r).unwrap();
    let t = to_table(&q, 0.05);
    assert!(t.col("within_tolerance").unwrap().as_bool().unwrap().iter().all(|b| *b));
}

/// Throughput of both engines on the same box (run once by hand: `cargo test --lib engine_throughput --
/// --ignored --nocapture`). The embedded figure is only representative in an optimised build.
#[test]
#[ignore]
fn engine_throughput() {
    let cfg = |e: Engine| {
        let mut c = DemConfig {
            run: RunLength::Strain { strain: 0.1 },
            output_interval_s: 1e-3,
            events: false,
            engine: e,
            ..DemConfig::default()
        };
        let SceneConfig::ShearBox(b) = &mut c.scene else {
            unreachable!("the test builds a shear box")
        };
        b.shear = ShearRate::Rate { per_s: 100.0 };
        c
    };
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let out = pool.install(|| {
            crate::dem::run(
                &cfg(Engine::Embedded),
                &mut crate::events::NullSink::default(),
                &mut |_| {},
            )
            .unwrap()
        });
        println!(
            "embedded threads={threads}: {:.3e} particle-steps/s ({} particles, {} steps)",
            out.stats.particle_steps_per_s, out.stats.particles, out.stats.steps
        );
    }
    if external::find_executable("lmp").is_err() {
        println!("skipped: lammps not installed");
        return;
    }
    for procs in [1, 2] {
        let e = ExternalEngine {
            mpi_procs: procs,
            ..Default::default()
        };
        let dir = tempfile::tempdir().unwrap();
        let out = external::run(
            &cfg(Engine::Lammps(e)),
            dir.path(),
            &mut crate::events::NullSink::default(),
            &mut |_| {},
        )
        .unwrap();
        println!(
            "lammps np={procs} (dump every step): engine loop {:.3e} particle-steps/s, with conversion {:.3e}",
            out.engine_particle_steps_per_s, out.output.stats.particle_steps_per_s
        );
    }
}
