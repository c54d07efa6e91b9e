use super::*;
use crate::tables::{ClassGrid, KernelTable, N_QUANTILES, TableError};

/// Two size classes, one porosity class: the grid of the library and comparison tests.
pub(crate) fn grid() -> ClassGrid {
    ClassGrid {
        volume_edges_m3: vec![1e-12, 2e-12, 4e-12],
        porosity_edges: vec![0.2, 0.6],
    }
}

/// A run at environment `(d32, film)` whose pairs follow `C_ab = K_ab (d32 / 1 mm)^k_c[0] film^k_c[1]` exactly
/// (counts 1e6 over the matching exposure, so Poisson noise plays no role) and whose speeds are uniform on
/// `[0, 0.1 (d32 / 1 mm)^k_u[0] film^k_u[1]]` (dry runs: film 0, no film factor).
fn run_at(name: &str, d32_m: f64, film: f64, wet: bool, k_c: [f64; 2], k_u: [f64; 2], k_ab: [f64; 3]) -> LibraryRun {
    let s: f64 = d32_m / 1e-3;
    let h = if wet { film } else { 1.0 };
    let mut t = KernelTable::uniform(grid(), 1.0, 1.0, 0.1 * s.powf(k_u[0]) * h.powf(k_u[1]));
    for (p, k) in t.pairs.iter_mut().zip(k_ab) {
        let c = k * s.powf(k_c[0]) * h.powf(k_c[1]);
        p.count = 1_000_000;
        p.exposure_s_per_m3 = 1e6 / c;
        p.collision_coeff_m3_s = c;
    }
    LibraryRun {
        name: name.into(),
        table: t,
        env: Environment {
            d32_m,
            film: if wet { film } else { 0.0 },
            wet,
            shear_per_s: 100.0,
        },
        densities: vec![],
        dem_key: String::new(),
    }
}

/// A run at one film (0.01): the film coordinate has no spread.
fn run(name: &str, d32_m: f64, wet: bool, k_c: f64, k_u: f64, k_ab: [f64; 3]) -> LibraryRun {
    run_at(name, d32_m, 0.01, wet, [k_c, 0.0], [k_u, 0.0], k_ab)
}

fn env(d32_m: f64, wet: bool) -> Environment {
    Environment {
        d32_m,
        film: if wet { 0.01 } else { 0.0 },
        wet,
        shear_per_s: 100.0,
    }
}

const K: [f64; 3] = [1e-7, 2e-7, 4e-7];

/// Wet runs at d32 = 0.5, 1, 2 and 4 mm with `k_C = 1.2`, `k_u = 0.5`.
fn four_environments() -> Library {
    let runs: Vec<LibraryRun> = [0.5e-3, 1e-3, 2e-3, 4e-3]
        .iter()
        .enumerate()
        .map(|(i, &d)| run(&format!("r{i}"), d, true, 1.2, 0.5, K))
        .collect();
    Library::new(runs, 20, 0.95, SurrogateSpec::None).unwrap()
}

/// Runs in four environments with `k_C = 1.2`, `k_u = 0.5`: both exponents are recovered, and the table for a
/// fifth environment has `C = K s^1.2` (to the 1e-6 of the fit) and speeds scaled by `s^0.5`.
#[test]
fn the_environment_exponents_are_recovered_and_rescale_the_pooled_table() {
    let lib = four_environments();
    assert!((lib.coeff_exponents[0] - 1.2).abs() < 1e-5, "{:?}", lib.coeff_exponents);
    // 4e6 collisions: the exponent is pinned to ~1e-3.
    assert!(
        lib.coeff_exponents_se[0] > 0.0 && lib.coeff_exponents_se[0] < 1e-2,
        "{}",
        lib.coeff_exponents_se[0]
    );
    assert!(
        (lib.speed_exponents[0] - 0.5).abs() < 1e-9,
        "{}",
        lib.speed_exponents[0]
    );
    let t = lib.table_for(env(1.5e-3, true), &[]).unwrap();
    for (p, k) in t.pairs.iter().zip(K) {
        let want = k * 1.5f64.powf(1.2);
        assert!(
            (p.collision_coeff_m3_s / want - 1.0).abs() < 1e-5,
            "{} vs {want}",
            p.collision_coeff_m3_s
        );
        assert!(p.covered);
        let top = p.speed_quantiles_m_s[N_QUANTILES - 1];
        assert!((top / (0.1 * 1.5f64.sqrt()) - 1.0).abs() < 1e-6, "{top}");
    }
    assert_eq!(
        t.provenance
            .iter()
            .find(|(k, _)| k == "library_env_inside_runs")
            .unwrap()
            .1,
        "true"
    );
}

/// Impact frequencies per particle are `Σ_b C_ab n_b` of the population asked for: a class-0 granule among
/// `n_0` class-0 and `n_1` class-1 granules per m³ sees `C_00 n_0 + C_01 n_1` impacts per second.
#[test]
fn impact_frequencies_follow_from_the_coefficients_and_the_population() {
    let lib = Library::new(vec![run("r", 1e-3, false, 1.0, 0.0, K)], 20, 0.95, SurrogateSpec::None).unwrap();
    let dens = [
        ClassDensity {
            solid_volume_m3: 1.5e-12,
            porosity: 0.4,
            number_per_m3: 3e8,
        },
        ClassDensity {
            solid_volume_m3: 3e-12,
            porosity: 0.4,
            number_per_m3: 1e8,
        },
        // Outside the grid: part of no class.
        ClassDensity {
            solid_volume_m3: 9e-12,
            porosity: 0.4,
            number_per_m3: 5e8,
        },
    ];
    let t = lib.table_for(env(1e-3, false), &dens).unwrap();
    // One run at its own environment: the run's coefficients unchanged.
    for (p, k) in t.pairs.iter().zip(K) {
        assert!((p.collision_coeff_m3_s / k - 1.0).abs() < 1e-12);
    }
    let f0 = K[0] * 3e8 + K[1] * 1e8;
    let f1 = K[1] * 3e8 + K[2] * 1e8;
    assert!(
        (t.classes[0].impact_freq_per_s / f0 - 1.0).abs() < 1e-12,
        "{}",
        t.classes[0].impact_freq_per_s
    );
    assert!((t.classes[1].impact_freq_per_s / f1 - 1.0).abs() < 1e-12);
}

/// Wet and dry runs are separate groups: a wet population's table pools only the wet runs (here 5× less
/// frequent collisions), and the exponent is fitted within groups (both groups follow `k_C = 1`).
#[test]
fn wet_and_dry_runs_are_separate_groups() {
    let dry = K.map(|k| 5.0 * k);
    let runs = vec![
        run("dry1", 0.5e-3, false, 1.0, 0.3, dry),
        run("dry2", 1e-3, false, 1.0, 0.3, dry),
        run("wet1", 1e-3, true, 1.0, 0.3, K),
        run("wet2", 2e-3, true, 1.0, 0.3, K),
    ];
    let lib = Library::new(runs, 20, 0.95, SurrogateSpec::None).unwrap();
    assert!((lib.coeff_exponents[0] - 1.0).abs() < 1e-5, "{:?}", lib.coeff_exponents);
    let wet = lib.table_for(env(1e-3, true), &[]).unwrap();
    let dry_t = lib.table_for(env(1e-3, false), &[]).unwrap();
    assert!((wet.pairs[0].collision_coeff_m3_s / K[0] - 1.0).abs() < 1e-5);
    assert!((dry_t.pairs[0].collision_coeff_m3_s / (5.0 * K[0]) - 1.0).abs() < 1e-5);
    let runs_of = |t: &KernelTable| {
        t.provenance
            .iter()
            .find(|(k, _)| k == "library_runs")
            .unwrap()
            .1
            .clone()
    };
    assert_eq!(runs_of(&wet), "wet1,wet2");
    assert_eq!(runs_of(&dry_t), "dry1,dry2");
}

/// The environment of a population: its Sauter mean `d32 = Σ N d³ / Σ N d²` and the wet flag; a library of one environment has no
/// exponent to fit and keeps `k = 0`.
#[test]
fn environment_of_a_population_and_a_single_environment_library() {
    let e = Environment::of([(1e-3, 1.0, 0.0), (2e-3, 1.0, 1e-12)], 150.0);
    assert!((e.d32_m - (1.0 + 8.0) / (1.0 + 4.0) * 1e-3).abs() < 1e-15);
    // h/d = Σ N l / Σ N π d³.
    assert!((e.film - 1e-12 / (std::f64::consts::PI * 9e-9)).abs() < 1e-15);
    assert!(e.wet);
    assert_eq!(e.shear_per_s, 150.0);
    assert!(!Environment::of([(1e-3, 1.0, 0.0)], 100.0).wet);
    let lib = Library::new(
        vec![run("a", 1e-3, true, 1.0, 0.5, K), run("b", 1e-3, true, 1.0, 0.5, K)],
        20,
        0.95,
        SurrogateSpec::None,
    )
    .unwrap();
    assert_eq!(lib.coeff_exponents[0], 0.0);
    assert!(lib.coeff_exponents_se[0].is_nan());
    // No spread in shear rate either: Bagnold's exponents.
    assert_eq!(lib.speed_exponents, [0.0, 0.0, 1.0]);
    assert_eq!(lib.coeff_exponents[2], 1.0);
    assert!(!lib.shear_fitted);
    let mut other = run("c", 1e-3, true, 1.0, 0.5, K);
    other.table.grid.volume_edges_m3[2] = 5e-12;
    assert!(matches!(
        Library::new(
            vec![run("a", 1e-3, true, 1.0, 0.5, K), other],
            20,
            0.95,
            SurrogateSpec::None
        ),
        Err(TableError::GridMismatch { table: 1 })
    ));
}

/// Runs over two diameters and two films with `k_C = (1.2, −0.15)`, `k_u = (0.6, −0.1)`: both pairs of exponents
/// are recovered, and the table for an environment between the runs has `C = K s^1.2 h^−0.15` and speeds scaled by
/// `s^0.6 h^−0.1`.
#[test]
fn diameter_and_film_exponents_are_recovered_together() {
    let (kc, ku) = ([1.2, -0.15], [0.6, -0.1]);
    let mut runs = Vec::new();
    for (i, d) in [0.6e-3, 1.1e-3, 2.5e-3].into_iter().enumerate() {
        for (j, h) in [0.005, 0.02].into_iter().enumerate() {
            runs.push(run_at(&format!("r{i}{j}"), d, h, true, kc, ku, K));
        }
    }
    let lib = Library::new(runs, 20, 0.95, SurrogateSpec::None).unwrap();
    assert_eq!(lib.coeff_exponents[2], 1.0);
    assert!(lib.coeff_exponents_se[2].is_nan());
    for j in 0..2 {
        assert!(
            (lib.coeff_exponents[j] - kc[j]).abs() < 1e-5,
            "{:?}",
            lib.coeff_exponents
        );
        assert!(
            (lib.speed_exponents[j] - ku[j]).abs() < 1e-9,
            "{:?}",
            lib.speed_exponents
        );
        assert!(lib.coeff_exponents_se[j] > 0.0 && lib.coeff_exponents_se[j] < 1e-2);
    }
    let target = Environment {
        d32_m: 0.9e-3,
        film: 0.03,
        wet: true,
        shear_per_s: 100.0,
    };
    let t = lib.table_for(target, &[]).unwrap();
    let f = 0.9f64.powf(kc[0]) * 0.03f64.powf(kc[1]);
    for (p, k) in t.pairs.iter().zip(K) {
        assert!(
            (p.collision_coeff_m3_s / (k * f) - 1.0).abs() < 1e-4,
            "{}",
            p.collision_coeff_m3_s
        );
    }
    let top = t.pairs[0].speed_quantiles_m_s[N_QUANTILES - 1];
    let want = 0.1 * 0.9f64.powf(ku[0]) * 0.03f64.powf(ku[1]);
    assert!((top / want - 1.0).abs() < 1e-6, "{top} vs {want}");
}

/// Leave-one-out on runs that follow the power laws exactly: every run's coefficients and median speeds are
/// predicted from the other three (refitted) to the fit's precision, inside and at the ends of the d32 range.
#[test]
fn leave_one_out_predicts_each_run_of_an_exact_power_law() {
    let lib = four_environments();
    for (k, r) in lib.runs().iter().enumerate() {
        let predicted = lib.leave_one_out(k).unwrap();
        let c = crate::coupling::library_compare::compare(&predicted, &r.table);
        assert_eq!(c.pairs, 3, "run {k}");
        assert!((c.coeff_ratio - 1.0).abs() < 1e-4, "run {k}: {c:?}");
        assert!((c.speed_ratio - 1.0).abs() < 1e-6, "run {k}: {c:?}");
        // The held-out run is not among those the prediction pools.
        let used = &predicted
            .provenance
            .iter()
            .find(|(n, _)| n == "library_runs")
            .unwrap()
            .1;
        assert!(!used.split(',').any(|n| n == r.name), "run {k}: {used}");
    }
    assert!(matches!(lib.leave_one_out(4), Err(TableError::NothingToMerge)));
}

/// `run_at` sheared at `shear_per_s` with `C ∝ γ̇^k_g[0]` and speeds `∝ γ̇^k_g[1]` on top of its d32 laws.
fn sheared(name: &str, d32_m: f64, shear_per_s: f64, k_g: [f64; 2]) -> LibraryRun {
    let g = shear_per_s / 100.0;
    let mut r = run_at(
        name,
        d32_m,
        0.01,
        true,
        [1.2, 0.0],
        [0.5, 0.0],
        K.map(|k| k * g.powf(k_g[0])),
    );
    let u = g.powf(k_g[1]);
    for p in &mut r.table.pairs {
        p.speed_quantiles_m_s.iter_mut().for_each(|q| *q *= u);
    }
    for c in &mut r.table.classes {
        c.speed_quantiles_m_s.iter_mut().for_each(|q| *q *= u);
    }
    r.env.shear_per_s = shear_per_s;
    r
}

/// Runs at two shear rates (and three d32) with `C ∝ γ̇^0.8`, speeds `∝ γ̇^0.9`: the shear exponents are fitted
/// with the d32 ones and rescale the runs at the bracketing shear rates to a third one (between them or beyond);
/// a library at one shear rate uses Bagnold's
/// `C ∝ γ̇`, speeds `∝ γ̇`, and says so.
#[test]
fn shear_rate_exponents_are_fitted_across_shear_rates_and_bagnold_otherwise() {
    let kg = [0.8, 0.9];
    let mut runs = Vec::new();
    for (i, d) in [0.6e-3, 1.1e-3, 2.5e-3].into_iter().enumerate() {
        runs.push(sheared(&format!("a{i}"), d, 100.0, kg));
    }
    runs.push(sheared("b0", 0.8e-3, 150.0, kg));
    runs.push(sheared("b1", 2.0e-3, 150.0, kg));
    let lib = Library::new(runs.clone(), 20, 0.95, SurrogateSpec::None).unwrap();
    assert!(lib.shear_fitted);
    assert!((lib.coeff_exponents[0] - 1.2).abs() < 1e-5, "{:?}", lib.coeff_exponents);
    assert!(
        (lib.coeff_exponents[2] - kg[0]).abs() < 1e-5,
        "{:?}",
        lib.coeff_exponents
    );
    assert!(lib.coeff_exponents_se[2] > 0.0 && lib.coeff_exponents_se[2] < 1e-2);
    assert!(
        (lib.speed_exponents[2] - kg[1]).abs() < 1e-9,
        "{:?}",
        lib.speed_exponents
    );
    let at = |lib: &Library, shear_per_s: f64| {
        let e = Environment {
            shear_per_s,
            ..env(1e-3, true)
        };
        lib.table_for(e, &[]).unwrap()
    };
    let t = at(&lib, 125.0);
    let (c, u) = (1.25f64.powf(kg[0]), 1.25f64.powf(kg[1]));
    for (p, k) in t.pairs.iter().zip(K) {
        assert!(
            (p.collision_coeff_m3_s / (k * c) - 1.0).abs() < 1e-4,
            "{}",
            p.collision_coeff_m3_s
        );
        let top = p.speed_quantiles_m_s[N_QUANTILES - 1];
        assert!((top / (0.1 * u) - 1.0).abs() < 1e-6, "{top}");
    }
    let prov = |t: &KernelTable, key: &str| t.provenance.iter().find(|(k, _)| k == key).unwrap().1.clone();
    assert_eq!(prov(&t, "library_shear_exponents"), "fitted");
    assert_eq!(prov(&t, "library_env_inside_runs"), "true");
    // Between the shear rates of the runs: both pooled; at one of them, its runs only; beyond them, the nearest.
    assert_eq!(prov(&t, "library_runs"), "a0,a1,a2,b0,b1");
    assert_eq!(prov(&at(&lib, 100.0), "library_runs"), "a0,a1,a2");
    let beyond = at(&lib, 200.0);
    assert_eq!(prov(&beyond, "library_runs"), "b0,b1");
    assert_eq!(prov(&beyond, "library_env_inside_runs"), "false");
    let c = 2.0f64.powf(kg[0]);
    for (p, k) in beyond.pairs.iter().zip(K) {
        assert!(
            (p.collision_coeff_m3_s / (k * c) - 1.0).abs() < 1e-4,
            "{}",
            p.collision_coeff_m3_s
        );
    }
    // One shear rate: Bagnold.
    let one = Library::new(runs[..3].to_vec(), 20, 0.95, SurrogateSpec::None).unwrap();
    assert!(!one.shear_fitted);
    let t = at(&one, 150.0);
    assert_eq!(prov(&t, "library_shear_exponents"), "bagnold");
    for (p, k) in t.pairs.iter().zip(K) {
        assert!(
            (p.collision_coeff_m3_s / (k * 1.5) - 1.0).abs() < 1e-4,
            "{}",
            p.collision_coeff_m3_s
        );
    }
}

/// Films that grow with d32 (film = 0.01 · d32 / 1 mm) make the film coordinate collinear with d32 over the runs:
/// the speed fit drops the film, keeps d32 and the shear rate, and the shear exponents still count as fitted;
/// the coefficient fit recovers the shear exponent with a small standard error, d32's and the film's are large.
#[test]
fn a_coordinate_collinear_with_another_is_dropped_and_the_shear_rate_still_fitted() {
    let kg = [0.8, 0.9];
    let mut runs = Vec::new();
    for (g, tag) in [(100.0, "a"), (150.0, "b")] {
        for (i, d) in [0.6e-3, 1.1e-3, 2.5e-3].into_iter().enumerate() {
            let mut r = sheared(&format!("{tag}{i}"), d, g, kg);
            r.env.film = 0.01 * d / 1e-3;
            runs.push(r);
        }
    }
    let lib = Library::new(runs, 20, 0.95, SurrogateSpec::None).unwrap();
    assert!(lib.shear_fitted);
    assert!((lib.speed_exponents[0] - 0.5).abs() < 1e-9, "{:?}", lib.speed_exponents);
    assert_eq!(lib.speed_exponents[1], 0.0);
    assert!(
        (lib.speed_exponents[2] - kg[1]).abs() < 1e-9,
        "{:?}",
        lib.speed_exponents
    );
    assert!(
        (lib.coeff_exponents[2] - kg[0]).abs() < 1e-4,
        "{:?}",
        lib.coeff_exponents
    );
    // The likelihood cannot tell d32 from the film either: their standard errors are large (the finite-difference
    // information is singular only to its own error) or undefined, the shear rate's small.
    let se = lib.coeff_exponents_se;
    assert!(se[2] > 0.0 && se[2] < 1e-2, "{se:?}");
    let unresolved = |x: f64| x.is_nan() || x >= 0.1;
    assert!(unresolved(se[0]) && unresolved(se[1]), "{se:?}");
}
