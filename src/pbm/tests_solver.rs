//! Verification of the time integrator on twin-screw-sized problems: the solver benchmark case finishes with
//! balances at round-off, and randomly generated realistic process descriptions never stall.
use super::cases::twin_screw_bench;
use super::config::*;

/// Prints the solver statistics of the twin-screw benchmark case (a diagnostic, run by hand in the release
/// build: `cargo test --release --lib twin_screw_bench_case -- --ignored --nocapture`; with
/// `RUST_LOG=granflow::pbm=trace` it also logs where every rejected step's error or Newton correction sits).
#[test]
#[ignore = "diagnostic: ~seconds in release, minutes in the dev build"]
fn twin_screw_bench_case() {
    let ns: usize = std::env::var("GF_NS").ok().and_then(|v| v.parse().ok()).unwrap_or(40);
    let np: usize = std::env::var("GF_NP").ok().and_then(|v| v.parse().ok()).unwrap_or(12);
    let ktau: f64 = std::env::var("GF_KTAU")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0.2);
    let _ = tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .with_writer(std::io::stderr)
        .try_init();
    let mut cfg = twin_screw_bench(ns, np, ktau);
    if let Some(o) = std::env::var("GF_MAXORDER").ok().and_then(|v| v.parse().ok()) {
        cfg.solver.max_order = o;
    }
    if let Ok(t) = std::env::var("GF_TEND") {
        let t: f64 = t.parse().expect("GF_TEND");
        cfg.output_times_s.retain(|x| *x < t);
        cfg.output_times_s.push(t);
    }
    if let Some(m) = std::env::var("GF_MAXIT").ok().and_then(|v| v.parse().ok()) {
        cfg.solver.max_newton_iterations = m;
    }
    if std::env::var("GF_SCHEME").as_deref() == Ok("fp") {
        cfg.scheme = Scheme::FixedPivot;
    }
    let out = super::run(&cfg, &[]);
    match out {
        Ok(o) => {
            println!("{:#?}", o.stats);
            for name in [
                "number_error",
                "solid_error",
                "liquid_error",
                "gas_error",
                "d50_envelope_m",
            ] {
                let e = o.summary.col(name).and_then(|c| c.as_f64()).expect("column");
                println!("{name}: {:?}", &e[e.len().saturating_sub(6)..]);
            }
        }
        Err(e) => panic!("{e}"),
    }
}

/// SplitMix64: a deterministic generator for the random process descriptions.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn uniform(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.next()
    }
    /// Log-uniform on [a, b].
    fn log(&mut self, a: f64, b: f64) -> f64 {
        (a.ln() + (b.ln() - a.ln()) * self.next()).exp()
    }
    fn pick(&mut self, n: usize) -> usize {
        ((self.next() * n as f64) as usize).min(n - 1)
    }
    fn chance(&mut self, p: f64) -> bool {
        self.next() < p
    }
}

/// A random but realistic twin-screw description: 2–5 compartments (τ 0.5–5 s), a log-normal feed (median
/// 30–300 µm, σ_g 1.2–2.0) whose tail may reach the bottom of the grid, an optional log-normal hold-up, and each
/// mechanism on or off with its rate spread over three decades around the compartment's natural time scale.
fn random_description(seed: u64) -> PbmConfig {
    let mut r = Rng(seed);
    let n_size = [16, 20, 24][r.pick(3)];
    let n_porosity = [3, 4, 6][r.pick(3)];
    let n_comp = 2 + r.pick(4);
    let mut cfg = twin_screw_bench(n_size, n_porosity, 0.2);
    let taus: Vec<f64> = (0..n_comp).map(|_| r.log(0.5, 5.0)).collect();
    cfg.compartments = (0..n_comp)
        .map(|c| CompartmentConfig {
            name: format!("c{c}"),
            residence_time_s: taus[c],
            aggregation_scale: r.log(0.1, 1.0),
            breakage_scale: r.log(0.1, 1.0),
            consolidation_scale: r.log(0.1, 1.0),
            ..CompartmentConfig::default()
        })
        .collect();
    let median = r.log(30e-6, 300e-6);
    let gsd = r.uniform(1.2, 2.0);
    let porosity = r.uniform(0.3, 0.7);
    let ls = if r.chance(0.3) { r.uniform(0.01, 0.1) } else { 0.0 };
    let feed_solid = super::cases::FEED_SOLID_M3_S * r.log(0.3, 3.0);
    let dist = |solid: f64| Distribution::Lognormal {
        solid_volume_m3: solid,
        median_diameter_m: median,
        geometric_std: gsd,
        porosity,
        liquid_to_solid: ls,
    };
    cfg.feed = dist(feed_solid);
    let tau = taus.iter().sum::<f64>() / n_comp as f64;
    cfg.initial = if r.chance(0.5) {
        dist(feed_solid * tau)
    } else {
        Distribution::None
    };
    // Hold-up of one compartment, for the natural rate scales.
    let v_particle = std::f64::consts::PI / 6.0 * median.powi(3);
    let number = feed_solid * tau / v_particle;
    let holdup_solid = feed_solid * tau;
    let rate = r.log(0.03, 30.0) / tau;
    cfg.aggregation = match r.pick(4) {
        0 => AggregationModel::None,
        1 => AggregationModel::Constant(AnalyticAggregation {
            beta0: rate / number,
            reference_volume_m3: 1e-12,
        }),
        2 => AggregationModel::Sum(AnalyticAggregation {
            beta0: rate * 1e-12 / holdup_solid,
            reference_volume_m3: 1e-12,
        }),
        _ => AggregationModel::Product(AnalyticAggregation {
            beta0: 0.1 * rate * 1e-24 * number / (holdup_solid * holdup_solid),
            reference_volume_m3: 1e-12,
        }),
    };
    cfg.breakage = if r.chance(0.4) {
        BreakageModel::Power(PowerBreakage {
            s0: r.log(0.03, 30.0) / tau,
            exponent: r.uniform(0.0, 1.5),
            reference_volume_m3: 1e-9,
        })
    } else {
        BreakageModel::None
    };
    cfg.consolidation = if r.chance(0.6) {
        ConsolidationModel::Exponential(ExponentialConsolidation {
            rate_per_s: r.log(0.01, 100.0) / tau,
            min_porosity: r.uniform(0.1, 0.25),
        })
    } else {
        ConsolidationModel::None
    };
    let t_end = r.uniform(3.0, 6.0) * tau * n_comp as f64 / 2.0;
    cfg.liquid_addition = if r.chance(0.6) {
        let start = if r.chance(0.5) {
            0.0
        } else {
            r.uniform(0.0, 0.3 * t_end)
        };
        LiquidAddition::Constant(ConstantLiquidAddition {
            compartment: 1 + r.pick(n_comp),
            start_s: start,
            end_s: if r.chance(0.5) {
                t_end
            } else {
                r.uniform(start + 0.1, t_end)
            },
            rate_m3_s: r.uniform(0.02, 0.3) * feed_solid * 1500.0 / 1000.0,
        })
    } else {
        LiquidAddition::None
    };
    cfg.scheme = if r.chance(0.8) {
        Scheme::CellAverage
    } else {
        Scheme::FixedPivot
    };
    cfg.output_times_s = (1..=4).map(|k| t_end * k as f64 / 4.0).collect();
    cfg.solver.moment_control = [MomentControl::Off, MomentControl::Local, MomentControl::PerUnitStep][r.pick(3)];
    cfg
}

/// Every randomly generated realistic description finishes (no step-size collapse, no step limit) with number,
/// solid, liquid and gas balances ≤ 1e-10 (`GF_CASES` sets the count, default 24). Before the fixed-pivot
/// porosity lever, the two-sided consolidation and the smoothed pore liquid, 12 of these cases did not finish
/// within 10 minutes in the dev build; now all 24 take 10.6 s there (58–339 steps each).
#[test]
fn random_twin_screw_descriptions_never_stall() {
    let cases: u64 = std::env::var("GF_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(24);
    let mut failures = Vec::new();
    for seed in 0..cases {
        let cfg = random_description(1000 + seed);
        match super::run(&cfg, &[]) {
            Ok(out) => {
                eprintln!(
                    "seed {seed}: {} steps, {} rejections, {:.2} s",
                    out.stats.steps, out.stats.rejections, out.stats.wall_time_s
                );
                let mut worst = 0.0f64;
                for name in ["number_error", "solid_error", "liquid_error", "gas_error"] {
                    let e = out.summary.col(name).and_then(|c| c.as_f64()).expect("column");
                    worst = e.iter().fold(worst, |m, v| m.max(v.abs()));
                }
                if !(worst <= 1e-10) {
                    failures.push(format!("seed {seed}: balance error {worst:e}"));
                }
            }
            Err(e) => failures.push(format!("seed {seed}: {e}")),
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {cases} failed:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

/// Prints the errors and solver statistics of one exact-solution case (a diagnostic for the integrator, run by
/// hand: `GF_CASE=ziff_mcgrady_2 GF_RATIO=2 GF_RTOL=1e-8 GF_MAXORDER=5 cargo test --lib reference_case_diag --
/// --ignored --nocapture`; `RUST_LOG=granflow::pbm=trace` logs the rejected steps).
#[test]
#[ignore = "diagnostic"]
fn reference_case_diag() {
    use super::reference::{ALL_CASES, run_case_with};
    let env = |k: &str| std::env::var(k).ok();
    let _ = tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .with_writer(std::io::stderr)
        .try_init();
    let name = env("GF_CASE").unwrap_or_else(|| "constant".into());
    let case = *ALL_CASES.iter().find(|c| c.name() == name).expect("GF_CASE");
    let ratio: f64 = env("GF_RATIO").map_or(2.0, |v| v.parse().expect("GF_RATIO"));
    let rtol: f64 = env("GF_RTOL").map_or(1e-8, |v| v.parse().expect("GF_RTOL"));
    let order: Option<u32> = env("GF_MAXORDER").map(|v| v.parse().expect("GF_MAXORDER"));
    let scheme = if env("GF_SCHEME").as_deref() == Some("fp") {
        Scheme::FixedPivot
    } else {
        Scheme::CellAverage
    };
    let r = run_case_with(case, scheme, ratio, rtol, |s| {
        if let Some(o) = order {
            s.max_order = o;
        }
    })
    .expect("run");
    println!(
        "{name} r={ratio} rtol={rtol}: moments {:?} density {:.3e} solid balance {:.2e}",
        r.moment_errors, r.density_error, r.solid_balance
    );
    println!("{:#?}", r.stats);
}

/// Global moment accuracy (issue 18: M0 error ≤ 1e-8 at rtol 1e-8). With the error per unit step on the moments
/// the constant-kernel M0 error of the 2-D cell average is below 1e-8 (5.6e-9 and 7.7e-9 on the univariate and
/// bivariate cases); the per-step control alone leaves the sum of the steps' local errors (5.5e-8, 4.6e-8).
#[test]
fn per_unit_step_moment_control_bounds_the_global_m0_error() {
    use super::reference::{Case, run_case_with};
    for case in [Case::Constant, Case::BivariateConstant] {
        let m0 = |control: MomentControl| {
            let r = run_case_with(case, Scheme::CellAverage, std::f64::consts::SQRT_2, 1e-8, |s| {
                s.moment_control = control
            })
            .expect("exact-solution case");
            (r.moment_errors[0].abs(), r.stats.steps)
        };
        let (local, n_local) = m0(MomentControl::Local);
        let (unit, n_unit) = m0(MomentControl::PerUnitStep);
        assert!(unit <= 1e-8, "{case:?}: M0 error {unit:e} under per_unit_step");
        assert!(
            unit < local / 3.0,
            "{case:?}: {unit:e} against {local:e} under local control"
        );
        assert!(n_unit < 2 * n_local, "{case:?}: {n_unit} steps against {n_local}");
    }
}
