//! Criterion benchmarks of the PBM (compile-checked; run with `cargo bench --bench pbm`): RHS and Jacobian
//! evaluation of the twin-screw reference problem at two grid sizes, and a full reference run.
use criterion::{Criterion, criterion_group, criterion_main};
use granflow::pbm::{PbmConfig, bench_support::Evaluator, run, twin_screw_reference_config};
use std::hint::black_box;

/// The reference problem on `n_size` size cells and `n_por` porosity bins.
fn sized(n_size: usize, n_por: usize) -> PbmConfig {
    let mut cfg = twin_screw_reference_config();
    cfg.grid.n_size = n_size;
    cfg.grid.ratio = 2f64.powf(19.0 / (n_size as f64 - 2.0));
    cfg.grid.porosity_edges = (0..=n_por).map(|k| 0.15 + 0.6 * k as f64 / n_por as f64).collect();
    cfg
}

fn rhs_and_jacobian(c: &mut Criterion) {
    let mut group = c.benchmark_group("pbm");
    for (ns, np) in [(20, 6), (40, 12)] {
        let cfg = sized(ns, np);
        let Ok(mut ev) = Evaluator::new(&cfg, &[]) else {
            continue;
        };
        group.bench_function(format!("rhs_{ns}x{np}"), |b| b.iter(|| black_box(ev.rhs())));
        group.bench_function(format!("jacobian_{ns}x{np}"), |b| b.iter(|| black_box(ev.jacobian())));
        group.bench_function(format!("newton_setup_block_{ns}x{np}"), |b| {
            b.iter(|| black_box(ev.newton_setup(0.1, false).ok()))
        });
        group.bench_function(format!("newton_setup_global_{ns}x{np}"), |b| {
            b.iter(|| black_box(ev.newton_setup(0.1, true).ok()))
        });
    }
    group.finish();
}

fn full_run(c: &mut Criterion) {
    let mut group = c.benchmark_group("pbm");
    group.sample_size(10);
    for (ns, np) in [(20, 6), (40, 12)] {
        let cfg = sized(ns, np);
        group.bench_function(format!("twin_screw_run_{ns}x{np}"), |b| {
            b.iter(|| black_box(run(&cfg, &[]).map(|o| o.stats.steps)))
        });
    }
    group.finish();
}

criterion_group!(benches, rhs_and_jacobian, full_run);
criterion_main!(benches);
