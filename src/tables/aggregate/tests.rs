//! Verification of the aggregation on synthetic event sets with known rates (Poisson collisions between classes
//! with chosen `C_ab`, known `N_a`, `V`, `T`), known speed distributions, edge cases and determinism.
use super::synthetic::{Rng, granule, poisson_times, pp_event, wall_event};
use super::*;
use crate::events::parquet::ParquetSink;
use crate::events::{CollisionEvent, ElementKind, EventSink};
use crate::tables::config::{AxialSelect, ElementSelect, EngineChoice, GridSpec};
use crate::tables::{FOUR_THIRDS_PI, N_QUANTILES};
use std::collections::BTreeMap;
use std::path::Path;

const V_DEM: f64 = 1e-6;
const RUN: (f64, f64) = (0.0, 2.5);
const SKIP: f64 = 0.5;
const T: f64 = 2.0;

fn edges() -> (Vec<f64>, Vec<f64>) {
    (vec![1e-12, 2e-12, 4e-12, 8e-12], vec![0.2, 0.35, 0.5])
}

fn config() -> AggregateConfig {
    let (volume_edges_m3, porosity_edges) = edges();
    AggregateConfig {
        grid: GridSpec::Edges {
            volume_edges_m3,
            porosity_edges,
        },
        skip_transient_s: SKIP,
        // These tests check the fixed window exactly; the detected one is tested in `stationary`.
        stationarity: crate::tables::config::Stationarity::Off,
        ..Default::default()
    }
}

fn grid() -> ClassGrid {
    config().grid.to_grid()
}

fn write_events(path: &Path, events: &[CollisionEvent]) {
    let mut sink = ParquetSink::create(path, &[]).unwrap();
    for e in events {
        sink.record(e).unwrap();
    }
    sink.finish().unwrap();
}

fn input(paths: Vec<PathBuf>, particles: Vec<f64>) -> AggregateInput {
    AggregateInput {
        events: paths,
        dem_volume_m3: V_DEM,
        window: RUN,
        particles: ParticlePopulation::MeanPerClass(particles),
        elements: Vec::new(),
        provenance: vec![("dem.cache_key".into(), "test".into())],
    }
}

/// What the synthetic generator produced inside the window, to compare with the table exactly.
#[derive(Default)]
struct Truth {
    coeff: BTreeMap<(usize, usize), f64>,
    pair_speeds: BTreeMap<(usize, usize), Vec<f64>>,
    pair_bridges: BTreeMap<(usize, usize), Vec<f64>>,
    class_impacts: BTreeMap<usize, u64>,
    wall_speeds: BTreeMap<usize, Vec<f64>>,
}

const PARTICLES: [f64; 6] = [50.0, 40.0, 30.0, 20.0, 10.0, 60.0];

/// Poisson collisions with expected window counts `μ_ab = 40 + 30 (a+1)(b+1)` (so `C_ab = μ_ab / E_ab`), speeds
/// uniform on [0, 2] m/s, 30 % bridge-forming with volumes uniform on [1e-14, 3e-14] m³, wall impacts
/// `μ_c = 50 (c+1)` at speeds uniform on [1, 3] m/s, and a start-up transient at 5× the rates (must be skipped).
fn synthetic(rng: &mut Rng) -> (Vec<CollisionEvent>, Truth) {
    let g = grid();
    let n = g.n_classes();
    let mut events = Vec::new();
    let mut truth = Truth::default();
    assert_eq!(n, PARTICLES.len());
    for (a, &na) in PARTICLES.iter().enumerate() {
        for (b, &nb) in PARTICLES.iter().enumerate().skip(a) {
            let mu = 40.0 + 30.0 * ((a + 1) * (b + 1)) as f64;
            let e = collision_rate::exposure(T, V_DEM, na, nb, a == b);
            truth.coeff.insert((a, b), mu / e);
            for t in poisson_times(rng, 5.0 * mu / T, RUN.0, RUN.0 + SKIP) {
                let u = rng.range(0.0, 2.0);
                events.push(pp_event(rng, &g, a, b, t, u));
            }
            for t in poisson_times(rng, mu / T, RUN.0 + SKIP, RUN.1) {
                let u = rng.range(0.0, 2.0);
                let mut ev = pp_event(rng, &g, a, b, t, u);
                if rng.uniform() < 0.3 {
                    ev.bridge_formed = true;
                    ev.bridge_volume = rng.range(1e-14, 3e-14);
                    truth.pair_bridges.entry((a, b)).or_default().push(ev.bridge_volume);
                }
                truth.pair_speeds.entry((a, b)).or_default().push(ev.v_n_first);
                *truth.class_impacts.entry(a).or_default() += 1;
                *truth.class_impacts.entry(b).or_default() += 1;
                events.push(ev);
            }
        }
    }
    for c in 0..n {
        let mu = 50.0 * (c + 1) as f64;
        for t in poisson_times(rng, mu / T, RUN.0 + SKIP, RUN.1) {
            let u = rng.range(1.0, 3.0);
            let ev = wall_event(rng, &g, c, t, u);
            truth.wall_speeds.entry(c).or_default().push(ev.v_n_first);
            *truth.class_impacts.entry(c).or_default() += 1;
            events.push(ev);
        }
    }
    (events, truth)
}

#[test]
fn recovers_known_rates_within_confidence_intervals() {
    let dir = tempfile::tempdir().unwrap();
    let mut rng = Rng(7);
    let (events, truth) = synthetic(&mut rng);
    let path = dir.path().join("ev.parquet");
    write_events(&path, &events);
    let (t, report) = aggregate(&config(), &input(vec![path], PARTICLES.to_vec())).unwrap();

    assert_eq!(t.dem_duration_s, T);
    assert_eq!(t.provenance[0], ("dem.cache_key".to_string(), "test".to_string()));
    assert_eq!(t.provenance[1].0, "aggregate.window");
    let cfg: AggregateConfig = serde_json::from_str(&t.provenance[2].1).unwrap();
    assert_eq!((t.provenance[2].0.as_str(), cfg.min_count), ("aggregate.config", 30));
    let in_window: u64 = truth
        .pair_speeds
        .values()
        .chain(truth.wall_speeds.values())
        .map(|v| v.len() as u64)
        .sum();
    assert_eq!(report.total, in_window);
    assert_eq!(
        (
            report.outside_low,
            report.outside_high,
            report.porosity_outside,
            report.non_finite
        ),
        (0, 0, 0, 0)
    );

    let mut misses = 0;
    let mut worst_sigma = 0.0_f64;
    for (&(a, b), &c_true) in &truth.coeff {
        let p = t.pair(a, b);
        let speeds = &truth.pair_speeds[&(a, b)];
        // Exact: the count is the number of generated in-window events, C = count / exposure.
        assert_eq!(p.count, speeds.len() as u64, "pair ({a}, {b})");
        assert_eq!(p.collision_coeff_m3_s, p.count as f64 / p.exposure_s_per_m3);
        assert!(p.covered);
        if !(p.coeff_lo_m3_s <= c_true && c_true <= p.coeff_hi_m3_s) {
            misses += 1;
        }
        let sigma = c_true / (p.count as f64).sqrt();
        worst_sigma = worst_sigma.max((p.collision_coeff_m3_s - c_true).abs() / sigma);
        // Speeds: the type-7 quantiles of the generated speeds within the histogram resolution (0.5 % relative;
        // exact at p = 0 and 1); close to the uniform law's 2p.
        let mut sorted = speeds.clone();
        sorted.sort_by(f64::total_cmp);
        let exact = histogram::exact_quantiles(&sorted);
        assert!(
            histogram::within_resolution(&p.speed_quantiles_m_s, &exact),
            "pair ({a},{b})"
        );
        assert_eq!(
            (p.speed_quantiles_m_s[0], p.speed_quantiles_m_s[20]),
            (exact[0], exact[20])
        );
        // Sampling error of a quantile of U(0, 2): 2 √(p(1−p)/n); allow 4 of it, plus 10 spacings 2/n for the
        // extremes (P(min > 20/n) ≈ e^{-10}).
        let n = speeds.len() as f64;
        for (k, q) in p.speed_quantiles_m_s.iter().enumerate() {
            let pk = k as f64 / (N_QUANTILES - 1) as f64;
            let tol = 8.0 * (pk * (1.0 - pk) / n).sqrt() + 20.0 / n;
            assert!(
                (q - 2.0 * pk).abs() <= tol,
                "pair ({a},{b}) q{k} = {q}, want {} ± {tol}",
                2.0 * pk
            );
        }
        // Bridges.
        let bridges = truth.pair_bridges.get(&(a, b)).cloned().unwrap_or_default();
        assert_eq!(p.bridge_count, bridges.len() as u64);
        let mean = bridges.iter().sum::<f64>() / bridges.len() as f64;
        // Integer mantissa sums: 2^-33 relative rounding per volume.
        assert!((p.bridge_volume_mean_m3 / mean - 1.0).abs() < 1e-9);
        assert!((p.bridge_fraction() - 0.3).abs() < 0.15);
    }
    eprintln!("95 % intervals missing the truth: {misses} of 21; worst deviation {worst_sigma:.2} sigma");
    // 21 pairs at 95 %: about one miss expected; none beyond 4 standard deviations.
    assert!(misses <= 3, "{misses} of 21 intervals miss the truth");
    assert!(worst_sigma < 4.0, "worst deviation {worst_sigma:.2} sigma");

    for (c, s) in t.classes.iter().enumerate() {
        assert_eq!(s.impact_count, truth.class_impacts[&c]);
        assert_eq!(s.impact_freq_per_s, s.impact_count as f64 / (T * s.particles_mean));
        assert_eq!(s.particles_mean, PARTICLES[c]);
        let wall = &truth.wall_speeds[&c];
        assert_eq!(s.wall_impact_count, wall.len() as u64);
        let mut sorted = wall.clone();
        sorted.sort_by(f64::total_cmp);
        let exact = histogram::exact_quantiles(&sorted);
        assert!(
            histogram::within_resolution(&s.wall_speed_quantiles_m_s, &exact),
            "class {c}"
        );
        assert!((s.wall_speed_quantiles_m_s[10] - 2.0).abs() < 0.25);
        assert!(s.covered);
    }
    assert!(t.surrogate.model().is_some(), "{:?}", t.surrogate);
}

#[test]
fn interval_covers_truth_at_high_confidence() {
    let dir = tempfile::tempdir().unwrap();
    let mut rng = Rng(11);
    let (events, truth) = synthetic(&mut rng);
    let path = dir.path().join("ev.parquet");
    write_events(&path, &events);
    let cfg = AggregateConfig {
        confidence: 0.999,
        ..config()
    };
    let (t, _) = aggregate(&cfg, &input(vec![path], PARTICLES.to_vec())).unwrap();
    for (&(a, b), &c_true) in &truth.coeff {
        let p = t.pair(a, b);
        assert!(
            p.coeff_lo_m3_s <= c_true && c_true <= p.coeff_hi_m3_s,
            "({a},{b}): {c_true} not in 99.9 % CI"
        );
        assert!(p.coeff_lo_m3_s < p.collision_coeff_m3_s && p.collision_coeff_m3_s < p.coeff_hi_m3_s);
    }
}

#[test]
fn empty_and_single_event_inputs() {
    let dir = tempfile::tempdir().unwrap();
    let empty = dir.path().join("empty.parquet");
    write_events(&empty, &[]);
    let (t, r) = aggregate(&config(), &input(vec![empty.clone()], PARTICLES.to_vec())).unwrap();
    assert_eq!(r, BinningReport::default());
    assert!(
        t.pairs
            .iter()
            .all(|p| p.count == 0 && !p.covered && p.collision_coeff_m3_s == 0.0)
    );
    assert!(t.pairs.iter().all(|p| p.coeff_lo_m3_s == 0.0 && p.coeff_hi_m3_s > 0.0));
    assert!(t.classes.iter().all(|c| c.impact_count == 0 && !c.covered));
    assert!(matches!(t.surrogate, SurrogateState::TooFewPairs { covered: 0, .. }));
    // Upper bound with no events: -ln(0.025) / E.
    let p = t.pair(0, 1);
    assert!((p.coeff_hi_m3_s * p.exposure_s_per_m3 - 3.688_879_454_113_936).abs() < 1e-9);

    let one = dir.path().join("one.parquet");
    let mut rng = Rng(3);
    let g = grid();
    write_events(&one, &[pp_event(&mut rng, &g, 1, 4, 1.0, 0.75)]);
    let (t, r) = aggregate(&config(), &input(vec![one, empty], PARTICLES.to_vec())).unwrap();
    assert_eq!((r.total, r.particle_events), (1, 1));
    let p = t.pair(4, 1);
    assert_eq!(p.count, 1);
    assert!(!p.covered);
    assert_eq!(p.speed_quantiles_m_s, vec![0.75; N_QUANTILES]);
    assert_eq!(t.classes[1].impact_count, 1);
    assert_eq!(t.classes[4].impact_count, 1);
    assert_eq!(t.pairs.iter().map(|p| p.count).sum::<u64>(), 1);
}

#[test]
fn events_outside_the_grid_are_counted_not_dropped_silently() {
    let dir = tempfile::tempdir().unwrap();
    let mut rng = Rng(5);
    let g = grid();
    let r_of = |v: f64, eps: f64| (v / (FOUR_THIRDS_PI * (1.0 - eps))).cbrt();
    let mut ev = vec![pp_event(&mut rng, &g, 0, 0, 1.0, 1.0)];
    // One partner too small, the other inside → pair dropped, inside partner still has an impact.
    let mut low = pp_event(&mut rng, &g, 2, 2, 1.0, 1.0);
    low.radius_i = r_of(5e-13, 0.3);
    low.porosity_i = 0.3;
    ev.push(low);
    // Both too large.
    let mut high = pp_event(&mut rng, &g, 2, 2, 1.0, 1.0);
    high.radius_i = r_of(1e-11, 0.3);
    high.radius_j = r_of(2e-11, 0.3);
    high.porosity_i = 0.3;
    high.porosity_j = 0.3;
    ev.push(high);
    // Porosity outside on a wall impact.
    let mut wall = wall_event(&mut rng, &g, 1, 1.0, 1.0);
    wall.radius_i = r_of(1.5e-12, 0.7);
    wall.porosity_i = 0.7;
    ev.push(wall);
    // Non-finite radius.
    let mut nan = pp_event(&mut rng, &g, 0, 1, 1.0, 1.0);
    nan.radius_j = f64::NAN;
    ev.push(nan);
    // Before the window: ignored entirely.
    ev.push(pp_event(&mut rng, &g, 0, 0, 0.1, 1.0));
    let path = dir.path().join("ev.parquet");
    write_events(&path, &ev);
    let (t, r) = aggregate(&config(), &input(vec![path], PARTICLES.to_vec())).unwrap();
    let want = BinningReport {
        total: 5,
        particle_events: 3,
        wall_events: 1,
        non_finite: 1,
        outside_low: 1,
        outside_high: 2,
        porosity_outside: 1,
        pairs_dropped: 2,
        particles_outside: 0,
    };
    assert_eq!(r, want);
    assert_eq!(t.pairs.iter().map(|p| p.count).sum::<u64>(), 1);
    assert_eq!(t.classes.iter().map(|c| c.impact_count).sum::<u64>(), 3);

    // Particles given as a list: binned here, those outside the grid counted.
    let list = |with_class_2: bool| {
        let mut radii = vec![
            r_of(1.5e-12, 0.3),
            r_of(1.5e-12, 0.3),
            r_of(3e-12, 0.4),
            r_of(1e-10, 0.3),
        ];
        let mut porosities = vec![0.3, 0.3, 0.4, 0.3];
        if with_class_2 {
            radii.push(r_of(3e-12, 0.3));
            porosities.push(0.3);
        }
        let mut inp = input(vec![dir.path().join("ev.parquet")], vec![]);
        inp.particles = ParticlePopulation::Particles {
            radii_m: radii,
            porosities,
        };
        inp
    };
    let (t, r) = aggregate(&config(), &list(true)).unwrap();
    assert_eq!(r.particles_outside, 1);
    let means: Vec<f64> = t.classes.iter().map(|c| c.particles_mean).collect();
    assert_eq!(means, vec![2.0, 0.0, 1.0, 1.0, 0.0, 0.0]);
    // Without a particle in class 2 (size 1, porosity 0), which has an impact, the input is inconsistent.
    let err = aggregate(&config(), &list(false)).unwrap_err();
    assert!(
        matches!(err, TableError::ImpactsWithoutParticles { class: 2, impacts: 1 }),
        "{err}"
    );
}

#[test]
fn element_and_axial_selection() {
    let dir = tempfile::tempdir().unwrap();
    let mut rng = Rng(9);
    let g = grid();
    let mut ev = Vec::new();
    for k in 0..40 {
        let mut e = pp_event(&mut rng, &g, 0, 1, 1.0 + 0.01 * k as f64, 1.0);
        e.element = if k % 4 == 0 {
            ElementKind::Kneading
        } else {
            ElementKind::Conveying
        };
        e.axial_position = 0.01 * k as f64;
        ev.push(e);
    }
    let path = dir.path().join("ev.parquet");
    write_events(&path, &ev);
    let kneading = AggregateConfig {
        element: ElementSelect::Kneading,
        ..config()
    };
    let (t, _) = aggregate(&kneading, &input(vec![path.clone()], PARTICLES.to_vec())).unwrap();
    assert_eq!(t.pair(0, 1).count, 10);
    let slice = AggregateConfig {
        axial: AxialSelect::Range { lo_m: 0.1, hi_m: 0.2 },
        ..config()
    };
    let (t, _) = aggregate(&slice, &input(vec![path], PARTICLES.to_vec())).unwrap();
    assert_eq!(t.pair(0, 1).count, 10);
}

/// Issue 17 §4: a kneading element holding 20 % of the volume and 60 % of the particles, a conveying element the
/// rest, one true C_01 everywhere (well mixed in each element). Normalised by each element's own volume and
/// particles the two element tables recover C_01 within their Poisson intervals; normalised by the whole domain
/// (the old rule) they are off by (particle share)² / (volume share) = 1.8 and 0.2, outside the intervals.
#[test]
fn element_tables_are_normalised_by_the_elements_volume_and_particles() {
    let dir = tempfile::tempdir().unwrap();
    let mut rng = Rng(21);
    let g = grid();
    let c_true = 2e-9;
    let totals = [400.0, 300.0];
    let shares = [(ElementKind::Kneading, 0.2, 0.6), (ElementKind::Conveying, 0.8, 0.4)];
    let (r0, e0) = granule(&mut rng, &g, 0);
    let (r1, e1) = granule(&mut rng, &g, 1);
    let classes = |counts: Vec<f64>| ParticlePopulation::Classes {
        radii_m: vec![r0, r1],
        porosities: vec![e0, e1],
        counts,
    };
    let mut events = Vec::new();
    let mut regions = Vec::new();
    for &(kind, f_v, f_n) in &shares {
        let (v, na, nb) = (f_v * V_DEM, f_n * totals[0], f_n * totals[1]);
        let mu = c_true * collision_rate::exposure(T, v, na, nb, false);
        for t in poisson_times(&mut rng, mu / T, RUN.0 + SKIP, RUN.1) {
            let mut e = pp_event(&mut rng, &g, 0, 1, t, 1.0);
            e.element = kind;
            events.push(e);
        }
        regions.push(ElementRegion {
            kind,
            volume_m3: v,
            radii_m: vec![r0, r1],
            porosities: vec![e0, e1],
            counts: vec![na, nb],
        });
    }
    let path = dir.path().join("ev.parquet");
    write_events(&path, &events);
    let whole = AggregateInput {
        particles: classes(totals.to_vec()),
        ..input(vec![path], PARTICLES.to_vec())
    };
    let with_regions = AggregateInput {
        elements: regions,
        ..whole.clone()
    };
    for (select, kind, bias) in [
        (ElementSelect::Kneading, ElementKind::Kneading, 0.6f64.powi(2) / 0.2),
        (ElementSelect::Conveying, ElementKind::Conveying, 0.4f64.powi(2) / 0.8),
    ] {
        let cfg = AggregateConfig {
            element: select,
            ..config()
        };
        let (t, _) = aggregate(&cfg, &with_regions).unwrap();
        let pr = t.pair(0, 1);
        assert!(
            pr.coeff_lo_m3_s <= c_true && c_true <= pr.coeff_hi_m3_s,
            "{kind:?}: C = {:.4e} [{:.4e}, {:.4e}], true {c_true:e} ({} events)",
            pr.collision_coeff_m3_s,
            pr.coeff_lo_m3_s,
            pr.coeff_hi_m3_s,
            pr.count
        );
        let share: f64 = shares.iter().find(|s| s.0 == kind).map(|s| s.1).unwrap();
        assert!(
            (t.dem_volume_m3 - share * V_DEM).abs() < 1e-18,
            "the element's volume is recorded"
        );
        assert!(t.provenance.iter().any(|(k, _)| k == "aggregate.normalisation"));
        // The whole-domain normalisation misses by the predicted factor and is outside the interval.
        let (old, _) = aggregate(&cfg, &whole).unwrap();
        let po = old.pair(0, 1);
        assert!(
            !(po.coeff_lo_m3_s <= c_true && c_true <= po.coeff_hi_m3_s),
            "{kind:?}: old rule inside"
        );
        let ratio = po.collision_coeff_m3_s / pr.collision_coeff_m3_s;
        assert!(
            (ratio / bias - 1.0).abs() < 1e-9,
            "{kind:?}: old/new = {ratio}, expected {bias}"
        );
    }
    // An element kind the run does not have is an error, not a zero table.
    let none_of_kind = AggregateInput {
        elements: with_regions.elements[..1].to_vec(),
        ..whole
    };
    let cfg = AggregateConfig {
        element: ElementSelect::Conveying,
        ..config()
    };
    assert!(matches!(
        aggregate(&cfg, &none_of_kind),
        Err(TableError::NoElementRegion { element: "conveying" })
    ));
}

#[test]
fn deterministic_across_runs_and_engines() {
    let dir = tempfile::tempdir().unwrap();
    let mut rng = Rng(13);
    let (events, _) = synthetic(&mut rng);
    let half = events.len() / 2;
    let (p1, p2) = (dir.path().join("a.parquet"), dir.path().join("b.parquet"));
    write_events(&p1, &events[..half]);
    write_events(&p2, &events[half..]);
    let inp = input(vec![p1, p2], PARTICLES.to_vec());
    let run = |engine| aggregate(&AggregateConfig { engine, ..config() }, &inp).unwrap();
    let first = crate::core::par::pool(1).install(|| run(EngineChoice::Streaming));
    let second = crate::core::par::pool(2).install(|| run(EngineChoice::Streaming));
    let in_memory = run(EngineChoice::InMemory);
    assert_eq!(first, second);
    // Everything but the provenance (which records the engine) is identical across engines.
    assert_eq!(first.1, in_memory.1);
    assert_eq!(first.0.pairs, in_memory.0.pairs);
    assert_eq!(first.0.classes, in_memory.0.classes);
    assert_eq!(first.0.surrogate, in_memory.0.surrogate);

    // Splitting the events differently over files changes nothing either.
    let p3 = dir.path().join("all.parquet");
    write_events(&p3, &events);
    let (single, _) = aggregate(&config(), &input(vec![p3], PARTICLES.to_vec())).unwrap();
    assert_eq!(single.pairs, first.0.pairs);
    assert_eq!(single.classes, first.0.classes);
}

#[test]
fn invalid_inputs_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("e.parquet");
    write_events(&path, &[]);
    let ok = input(vec![path.clone()], PARTICLES.to_vec());
    type Check = fn(&TableError) -> bool;
    let cases: Vec<(AggregateInput, Check)> = vec![
        (
            AggregateInput {
                events: vec![],
                ..ok.clone()
            },
            |e| matches!(e, TableError::NoEventFiles),
        ),
        (
            AggregateInput {
                dem_volume_m3: 0.0,
                ..ok.clone()
            },
            |e| matches!(e, TableError::NonPositive { .. }),
        ),
        (
            AggregateInput {
                window: (0.0, 0.4),
                ..ok.clone()
            },
            |e| matches!(e, TableError::EmptyWindow { .. }),
        ),
        (input(vec![path.clone()], vec![1.0; 5]), |e| {
            matches!(e, TableError::ParticleCountLength { .. })
        }),
        (
            input(vec![dir.path().join("missing.parquet")], PARTICLES.to_vec()),
            |e| matches!(e, TableError::Polars { .. }),
        ),
    ];
    for (inp, check) in cases {
        let err = aggregate(&config(), &inp).unwrap_err();
        assert!(check(&err), "unexpected error: {err}");
    }
}

#[test]
fn scan_pushes_projection_and_predicate_into_parquet() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("e.parquet");
    write_events(&path, &[]);
    let cfg = AggregateConfig {
        element: ElementSelect::Kneading,
        ..config()
    };
    let sel = scan::Selection {
        config: &cfg,
        t0_s: 0.5,
        t1_s: 2.5,
    };
    let plan = scan::binned_events(&[path], &sel, &grid(), None)
        .unwrap()
        .explain(true)
        .unwrap();
    eprintln!("{plan}");
    let scan_line = plan
        .lines()
        .find(|l| l.contains("PROJECT"))
        .unwrap_or_default()
        .to_string();
    // 10 of the 26 event columns are read; the window and element filter run inside the scan.
    assert!(scan_line.contains("10/26"), "{plan}");
    assert!(plan.contains("SELECTION"), "{plan}");
}

#[test]
fn surrogate_recovers_a_power_law_from_poisson_events() {
    // C_ab = c0 (v_a + v_b)^γ at the classes' representative volumes, γ = 2/3; counts between ~300 and ~3000.
    let gamma = 2.0 / 3.0;
    let g = grid();
    let n = g.n_classes();
    let particles = vec![40.0; n];
    let c_of = |a: usize, b: usize| {
        let (sa, _) = g.class_parts(a);
        let (sb, _) = g.class_parts(b);
        12.0 * (g.volume_center(sa) + g.volume_center(sb)).powf(gamma)
    };
    let mut rng = Rng(17);
    let mut events = Vec::new();
    for a in 0..n {
        for b in a..n {
            let e = collision_rate::exposure(T, V_DEM, particles[a], particles[b], a == b);
            for t in poisson_times(&mut rng, c_of(a, b) * e / T, RUN.0 + SKIP, RUN.1) {
                let u = rng.range(0.1, 1.0);
                events.push(pp_event(&mut rng, &g, a, b, t, u));
            }
        }
    }
    let path = dir_file(&events);
    let (t, _) = aggregate(&config(), &input(vec![path.1.clone()], particles)).unwrap();
    let min_count = t.pairs.iter().map(|p| p.count).min().unwrap();
    let m = t.surrogate.model().cloned().expect("fitted");
    eprintln!("min count {min_count}, cv rmse ln C {:.4}, model {m:?}", m.cv_rmse_ln);
    // Poisson noise of ln C is 1/√count ≤ 1/√min_count; the CV error must be of that order.
    assert!(
        m.cv_rmse_ln < 2.0 / (min_count as f64).sqrt(),
        "cv rmse {}",
        m.cv_rmse_ln
    );
    for a in 0..n {
        for b in a..n {
            let p = t.pair(a, b);
            let rel = (p.surrogate_coeff_m3_s / c_of(a, b)).ln().abs();
            assert!(
                rel < 4.0 / (min_count as f64).sqrt(),
                "({a},{b}) surrogate off by {rel}"
            );
        }
    }
    // Bounded extrapolation: 1.5× beyond the largest edge, within 10 % of the law.
    let v_big = 1.5 * g.volume_edges_m3[g.n_size()];
    let want = 12.0 * (v_big + 1.5e-12_f64).powf(gamma);
    let got = m.predict(v_big, 0.3, 1.5e-12, 0.3);
    assert!((got / want - 1.0).abs() < 0.1, "extrapolated {got} vs {want}");
    drop(path);
}

/// Writes events into a fresh temporary directory (kept alive by the returned guard).
fn dir_file(events: &[CollisionEvent]) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ev.parquet");
    write_events(&path, events);
    (dir, path)
}

#[test]
fn aggregated_table_round_trips_through_parquet() {
    let mut rng = Rng(19);
    let (events, _) = synthetic(&mut rng);
    let (dir, path) = dir_file(&events);
    let (t, _) = aggregate(&config(), &input(vec![path], PARTICLES.to_vec())).unwrap();
    let out = dir.path().join("table");
    let written = crate::tables::write_kernel_table(&out, &t).unwrap();
    assert_eq!(written.iter().map(|w| w.2).collect::<Vec<_>>(), vec![21, 6]);
    assert_eq!(crate::tables::read_kernel_table(&out).unwrap(), t);
}
