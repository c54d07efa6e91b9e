//! Particle-steps per second of the dry S2 shear box (Table 1, φ = 0.4, sheared at 100 1/s as in
//! `pipelines/shear_box_dry.toml`; γ* = 1 would be γ ≈ 1.9e5 1/s with overlaps of 0.4 d_p) at ~1500 and ~20 000 particles,
//! on 1 and 2 threads, with events off (NullSink) and on (ParquetSink to a temporary file). One iteration is one
//! time step of a world that keeps evolving; throughput is reported in particles (= particle-steps/s). Also a
//! ~20 000-particle kneading zone with rotating screw walls (Issue 6), 1 and 2 threads.
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use granflow::core::par::pool;
use granflow::dem::contact::{BridgeModel, MikamiBridge};
use granflow::dem::{DemConfig, SceneConfig, ShearRate, WettingZone, World, setup, shear_box_dry_s2};
use granflow::events::NullSink;
use granflow::events::parquet::ParquetSink;
use std::hint::black_box;
use std::time::Duration;

fn config(particles: usize) -> DemConfig {
    let mut c = shear_box_dry_s2();
    if let SceneConfig::ShearBox(b) = &mut c.scene {
        b.shear = ShearRate::Rate { per_s: 100.0 };
    }
    if particles > 1600 {
        // 50 × 10.5 × 50 d_p at φ = 0.4 ≈ 20 050 particles.
        let SceneConfig::ShearBox(b) = &mut c.scene else {
            unreachable!()
        };
        (b.length_x_dp, b.length_y_dp, b.length_z_dp) = (50.0, 10.5, 50.0);
    }
    c
}

fn world(c: &DemConfig) -> World {
    setup::build(c, &mut NullSink::default())
        .expect("bench config builds")
        .world
}

fn bench_shear_box(cr: &mut Criterion) {
    let dir = tempfile::tempdir().expect("temp dir");
    for particles in [1500usize, 20_000] {
        let c = config(particles);
        let mut group = cr.benchmark_group(format!("dem_shear_box_{particles}"));
        group
            .sample_size(10)
            .warm_up_time(Duration::from_secs(1))
            .measurement_time(Duration::from_secs(5));
        for threads in [1usize, 2] {
            let p = pool(threads);
            let mut w = p.install(|| world(&c));
            group.throughput(Throughput::Elements(w.particles.len() as u64));
            group.bench_function(format!("threads{threads}_events_off"), |b| {
                let mut sink = NullSink::default();
                b.iter(|| p.install(|| black_box(w.step(&mut sink, true).expect("step"))));
            });
            let path = dir.path().join(format!("events_{particles}_{threads}.parquet"));
            let mut sink = ParquetSink::create(&path, &[]).expect("parquet sink");
            group.bench_function(format!("threads{threads}_events_parquet"), |b| {
                b.iter(|| p.install(|| black_box(w.step(&mut sink, true).expect("step"))));
            });
            granflow::events::EventSink::finish(&mut sink).expect("finish parquet");
        }
        group.finish();
    }
}

/// The S2 §2.3.2 kneading zone with rotating walls: 12 discs of 6.25 mm at 60° (75 mm), 1 mm spheres at φ = 0.3
/// of the free volume ≈ 19 600 particles, 100 rpm, events off.
fn bench_kneading_zone(cr: &mut Criterion) {
    use granflow::dem::geometry::{KneadingZoneConfig, ScrewElement};
    let c = DemConfig {
        scene: SceneConfig::KneadingZone(KneadingZoneConfig {
            elements: vec![ScrewElement::Kneading {
                discs: 12,
                disc_thickness_m: 6.25e-3,
                stagger_deg: 60.0,
            }],
            ..Default::default()
        }),
        run: granflow::dem::RunLength::Steps { steps: 1 },
        ..DemConfig::default()
    };
    let mut group = cr.benchmark_group("dem_kneading_zone_20000");
    group
        .sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(5));
    for threads in [1usize, 2] {
        let p = pool(threads);
        let mut w = p.install(|| world(&c));
        group.throughput(Throughput::Elements(w.particles.len() as u64));
        group.bench_function(format!("threads{threads}_events_off"), |b| {
            let mut sink = NullSink::default();
            b.iter(|| p.install(|| black_box(w.step(&mut sink, true).expect("step"))));
        });
    }
    group.finish();
}

fn bench_wet_vs_dry(cr: &mut Criterion) {
    let mut dry = shear_box_dry_s2();
    let SceneConfig::ShearBox(b) = &mut dry.scene else {
        unreachable!("the S2 preset is a shear box")
    };
    b.shear = ShearRate::Rate { per_s: 100.0 };
    let mut wet = dry.clone();
    wet.liquid.bridge = BridgeModel::Mikami(MikamiBridge::default());
    wet.liquid.wetting_zone = WettingZone::Slab {
        axis: 0,
        width_dp: 8.0,
        liquid_loading: 7.5e-4,
        supply: Default::default(),
    };
    let mut group = cr.benchmark_group("dem_wet_vs_dry_1500");
    group
        .sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(5));
    let p = pool(2);
    for (name, c) in [("dry", &dry), ("wet", &wet)] {
        let mut w = p.install(|| world(c));
        let mut sink = NullSink::default();
        p.install(|| {
            for _ in 0..3000 {
                w.step(&mut sink, true).expect("step");
            }
        });
        group.throughput(Throughput::Elements(w.particles.len() as u64));
        group.bench_function(format!("{name}_threads2"), |b| {
            b.iter(|| p.install(|| black_box(w.step(&mut sink, true).expect("step"))));
        });
    }
    group.finish();
}

/// One neighbour-list rebuild of the dry shear box after 200 steps of shear (the list is rebuilt in place; the
/// live contacts are carried over each time), 1 and 2 threads.
fn bench_neighbor_build(cr: &mut Criterion) {
    for particles in [1500usize, 20_000] {
        let c = config(particles);
        let mut group = cr.benchmark_group(format!("dem_neighbor_build_{particles}"));
        group
            .sample_size(20)
            .warm_up_time(Duration::from_secs(1))
            .measurement_time(Duration::from_secs(3));
        for threads in [1usize, 2] {
            let p = pool(threads);
            let mut w = p.install(|| world(&c));
            let mut sink = NullSink::default();
            for _ in 0..200 {
                p.install(|| w.step(&mut sink, true).expect("step"));
            }
            group.throughput(Throughput::Elements(w.particles.len() as u64));
            group.bench_function(format!("threads{threads}"), |b| {
                b.iter(|| p.install(|| w.neighbors.build(black_box(&w.particles), &w.bx)));
            });
        }
        group.finish();
    }
}

/// Writing the collision events of 6 667 steps of the 1 500-particle box at 2219 1/s (as `bench dem`) to Parquet:
/// the serial cost that `bench dem` books as the events' share of the step.
fn bench_events_parquet(cr: &mut Criterion) {
    let mut c = config(1500);
    if let SceneConfig::ShearBox(b) = &mut c.scene {
        b.shear = ShearRate::Rate { per_s: 2219.0 };
    }
    let mut w = world(&c);
    let mut null = NullSink::default();
    for _ in 0..2000 {
        w.step(&mut null, true).expect("step");
    }
    let mut events = granflow::events::VecSink::default();
    for _ in 0..6667 {
        w.step(&mut events, true).expect("step");
    }
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("events.parquet");
    let mut group = cr.benchmark_group("events_parquet");
    group
        .sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(5));
    group.throughput(Throughput::Elements(events.events.len() as u64));
    group.bench_function(format!("write_{}", events.events.len()), |b| {
        b.iter(|| {
            let mut sink = ParquetSink::create(&path, &[]).expect("parquet sink");
            for e in &events.events {
                granflow::events::EventSink::record(&mut sink, e).expect("record");
            }
            black_box(granflow::events::EventSink::finish(&mut sink).expect("finish"))
        });
    });
    group.finish();
}

criterion_group!(
    benches,
    bench_events_parquet,
    bench_shear_box,
    bench_kneading_zone,
    bench_wet_vs_dry,
    bench_neighbor_build
);
criterion_main!(benches);
