//! Tests of the S2 study: case expansion, a short study at two seeds with pre-shear, thread-count independence
//! and the table builders.
use super::*;
use crate::dem::liquid::LiquidSupply;
use crate::dem::{BridgeModel, SceneConfig};

/// Short settings: 8 × 4 × 8 d_p box (~100-160 particles), 0.3 strain at 1000 1/s, 2 seeds, short pre-shear,
/// a 3-rate map and one alternative reading.
fn short() -> S2StudyParams {
    let mut p = S2StudyParams::default();
    let SceneConfig::ShearBox(b) = &mut p.base.scene else {
        unreachable!("shear box")
    };
    (b.length_x_dp, b.length_y_dp, b.length_z_dp) = (8.0, 4.0, 8.0);
    b.initial_noise_m_s = 1.0;
    p.strain = 0.3;
    p.samples = 9;
    p.seeds = vec![1, 2];
    p.shear_rate_per_s = 1000.0;
    p.pre_shear_options.chunk_strain = 0.1;
    p.pre_shear_options.min_strain = 0.2;
    p.pre_shear_options.max_strain = 0.4;
    p.shear_rate_sweep = vec![1000.0, 2000.0, 4000.0];
    p.shear_rate_sweep_strain = 0.2;
    p.alternative_readings = vec![Reading {
        axis: 2,
        supply: LiquidSupply::Source,
    }];
    p
}

#[test]
fn the_pipeline_file_parses_and_validates() {
    let doc: toml::Value = toml::from_str(include_str!("../../../pipelines/s2_shear_box.toml")).unwrap();
    let params = doc["stages"]["s2"]["params"].clone();
    let p: S2StudyParams = params.try_into().unwrap();
    p.validate().unwrap();
    assert!(matches!(p.base.liquid.bridge, BridgeModel::Mikami(m) if m.surface_tension_n_m == 0.072));
    assert!(!p.base.events);
    assert!(
        p.seeds.len() >= 5 && p.strain >= 15.0 && p.pre_shear,
        "issue 21: >= 5 seeds, >= 15 strain"
    );
}

fn pipeline_params(text: &str) -> S2StudyParams {
    let doc: toml::Value = toml::from_str(text).unwrap();
    doc["stages"]["s2"]["params"].clone().try_into().unwrap()
}

#[test]
fn the_readings_pipeline_reruns_only_the_wz_sweep_and_shares_the_main_runs() {
    let main = pipeline_params(include_str!("../../../pipelines/s2_shear_box.toml"));
    let readings = pipeline_params(include_str!("../../../pipelines/s2_shear_box_readings.toml"));
    readings.validate().unwrap();
    let (cases, sweeps) = readings.cases();
    // The main reading's WZ sweep plus two readings x three widths.
    assert_eq!(cases.len(), 9);
    assert_eq!(sweeps.iter().filter(|(_, m)| !m.is_empty()).count(), 3);
    let (main_cases, _) = main.cases();
    for c in cases.iter().filter(|c| c.reading == readings.reading()) {
        let m = main_cases
            .iter()
            .find(|m| m.name == c.name)
            .expect("a main-pipeline case");
        for &seed in &main.seeds {
            assert_eq!(
                main.single_run(m, seed),
                readings.single_run(c, seed),
                "{} seed {seed}",
                c.name
            );
        }
    }
}

/// The one-off pipeline is the main study with the other supply reading and a map reaching the capillary
/// regime; nothing else may differ, or the two would not compare the readings.
#[test]
fn the_once_pipeline_is_the_main_study_wetted_once_with_a_map_from_25_per_s() {
    let main = pipeline_params(include_str!("../../../pipelines/s2_shear_box.toml"));
    let once = pipeline_params(include_str!("../../../pipelines/s2_shear_box_once.toml"));
    once.validate().unwrap();
    assert_eq!((main.supply, once.supply), (LiquidSupply::Source, LiquidSupply::Once));
    assert_eq!(once.shear_rate_sweep.first(), Some(&25.0));
    assert!(main.shear_rate_sweep.iter().all(|r| once.shear_rate_sweep.contains(r)));
    let mut o = once.clone();
    o.supply = main.supply;
    o.shear_rate_sweep = main.shear_rate_sweep.clone();
    assert_eq!(o, main);
}

/// The soft pipeline is the main study with Young's modulus lowered 1e4× and the time-step fraction the softer
/// contact needs; nothing else may differ, or it would not test the start-up reading of T2/T4 alone.
#[test]
fn the_soft_pipeline_is_the_main_study_with_softer_particles_only() {
    let main = pipeline_params(include_str!("../../../pipelines/s2_shear_box.toml"));
    let soft = pipeline_params(include_str!("../../../pipelines/s2_shear_box_soft.toml"));
    soft.validate().unwrap();
    let (e_main, e_soft) = (
        main.base.material.youngs_modulus_pa,
        soft.base.material.youngs_modulus_pa,
    );
    assert!(
        (e_soft * 1e4 / e_main - 1.0).abs() < 1e-12,
        "E {e_main:e} -> {e_soft:e}"
    );
    assert!(soft.base.dt_fraction < main.base.dt_fraction);
    let mut s = soft.clone();
    s.base.material.youngs_modulus_pa = e_main;
    s.base.dt_fraction = main.base.dt_fraction;
    assert_eq!(s, main);
}

#[test]
fn cases_deduplicate_and_keep_total_liquid_in_the_wz_sweep() {
    let mut p = S2StudyParams::default();
    p.validate().unwrap();
    let (cases, sweeps) = p.cases();
    // 3 phi + 2 new Q + 3 high shear + 2 new WZ = 10 distinct runs.
    assert_eq!(cases.len(), 10);
    assert_eq!(sweeps[1].1.len(), 6);
    for (_, k) in &sweeps[2].1 {
        let c = &cases[*k];
        assert!((c.loading * c.width_dp - 7.5e-4 * 2.0).abs() < 1e-18);
    }
    // The map reuses the 100 and 200 1/s runs (longer) and adds the others at the map strain.
    p.shear_rate_sweep = vec![25.0, 100.0, 200.0, 400.0];
    let (cases, sweeps) = p.cases();
    assert_eq!(cases.len(), 12);
    let map = &sweeps.iter().find(|(t, _)| t == SHEAR_RATE).unwrap().1;
    assert_eq!(cases[map[1].1].strain, p.strain);
    assert_eq!(cases[map[0].1].strain, p.shear_rate_sweep_strain);
    // An alternative reading reruns the WZ sweep only.
    p.alternative_readings = vec![Reading {
        axis: 2,
        supply: LiquidSupply::Once,
    }];
    assert_eq!(p.cases().0.len(), 15);
    p.alternative_readings[0].axis = 3;
    let e = p.validate().unwrap_err();
    assert!(e.iter().any(|i| i.path == "alternative_readings[0].axis"), "{e:?}");
}

#[test]
fn short_study_runs_every_case_at_every_seed_and_judges_every_trend() {
    let p = short();
    p.validate().unwrap();
    let t = std::time::Instant::now();
    let r = run_study(&p, &|_| {}, &NoStore).unwrap();
    eprintln!(
        "short study: {} cases x {} seeds in {:.1} s",
        r.cases.len(),
        p.seeds.len(),
        t.elapsed().as_secs_f64()
    );
    for tr in &r.trends {
        eprintln!("{} [{}] {} | {}", tr.id, tr.reading, tr.status.name(), tr.band());
    }
    // T1–T11 on the main reading plus T9–T11 on the alternative one.
    assert_eq!(r.trends.len(), 14);
    assert_eq!(r.trends.iter().filter(|t| t.reading == p.reading().label()).count(), 11);
    for tr in &r.trends {
        assert!(!tr.checks.is_empty(), "{} has no checks", tr.id);
        assert!(
            tr.checks.iter().all(|c| c.band.half.is_finite()),
            "{}: two seeds give a finite band",
            tr.id
        );
        assert_eq!(tr.status, stats::Status::all(tr.checks.iter().map(|c| c.status)));
    }
    assert_eq!(r.base, Some(1), "phi = 0.4 is the second case");
    for (c, res) in r.cases.iter().zip(&r.results) {
        assert_eq!(res.seeds.len(), 2);
        for s in &res.seeds {
            assert!(s.wetted > 0, "{}", c.name);
            assert!(s.pre.strain >= 0.2 - 1e-9, "{}: pre-shear {}", c.name, s.pre.strain);
            assert_eq!(s.strain[0], 0.0, "series start at t_0");
            assert!(s.z.iter().skip(1).any(|&z| z > 0.0), "{}: no bridges", c.name);
            assert!(s.v.iter().all(|&v| (0.0..=1.0).contains(&v)));
            assert!((s.strain.last().unwrap() - c.strain).abs() < 0.02, "{}", c.name);
            assert_eq!(
                s.liquid_added > 0.0,
                c.reading.supply == LiquidSupply::Source,
                "{}",
                c.name
            );
        }
        // Seeds differ.
        assert_ne!(res.seeds[0].z, res.seeds[1].z, "{}", c.name);
    }
    assert_eq!(r.regime.len(), 3);
    assert!(r.regime.windows(2).all(|w| w[0].rate < w[1].rate));
    assert!(r.regime[0].rise_from_previous.is_none() && r.regime[1].rise_from_previous.is_some());
    // The energy ratio falls as 1/γ² at a similar bridge volume.
    assert!(r.regime[0].work_ratio.mean > r.regime[2].work_ratio.mean);
    for t in all_tables(&r) {
        t.validate().unwrap();
        assert!(t.rows() > 0, "{} is empty", t.schema.name);
    }
    // The report renders.
    let dir = tempfile::tempdir().unwrap();
    let files = crate::report::s2::render(dir.path(), &p, &r, (String::new(), vec![])).unwrap();
    assert!(files.contains(&"s2_regime.svg".to_string()));
    let md = std::fs::read_to_string(dir.path().join("s2_study.md")).unwrap();
    assert!(md.contains("trends hold beyond their 90 % bands") && md.contains("T8 along the map"));
}

/// A store that keeps runs in memory, to check resuming and the kept frames.
#[derive(Default)]
struct MemStore {
    runs: std::sync::Mutex<Vec<(String, u64, SeedRun)>>,
    frames: std::sync::Mutex<Vec<(String, u64, u64, u64)>>,
}

impl RunStore for MemStore {
    type Error = crate::dem::DemError;
    fn load(&self, c: &Case, seed: u64) -> Result<Option<SeedRun>, Self::Error> {
        let runs = self.runs.lock().unwrap();
        Ok(runs
            .iter()
            .find(|(n, s, _)| *n == c.name && *s == seed)
            .map(|(_, _, r)| r.clone()))
    }
    fn save(
        &self,
        c: &Case,
        seed: u64,
        run: &SeedRun,
        frames: Option<&crate::dem::snapshot::StartEnd>,
    ) -> Result<(), Self::Error> {
        if let Some(f) = frames {
            let (a, b) = (f.start.as_ref().unwrap(), f.end.as_ref().unwrap());
            self.frames.lock().unwrap().push((c.name.clone(), seed, a.step, b.step));
        }
        self.runs.lock().unwrap().push((c.name.clone(), seed, run.clone()));
        Ok(())
    }
}

#[test]
fn a_resumed_study_reuses_stored_runs_and_the_tables_round_trip() {
    let mut p = short();
    p.shear_rate_sweep.clear();
    p.alternative_readings.clear();
    p.seeds = vec![3];
    let (cases, _) = p.cases();
    let store = MemStore::default();
    let base = base_case(&p, &cases);
    let first = run_cases(&p, &cases[..4], base, &|_| {}, &store).unwrap();
    assert_eq!(store.runs.lock().unwrap().len(), 4);
    // The captured case saved its frames: t_0 after the pre-shear, end after the run's steps.
    let f = store.frames.lock().unwrap().clone();
    assert_eq!(f.len(), 1);
    let run = &first[1].seeds[0];
    assert_eq!(f[0].3 - f[0].2, run.steps);
    assert!(f[0].2 > 0, "t_0 comes after the dry pre-shear");
    // Resuming runs only the missing cases and gives the same results for the stored ones.
    let all = run_cases(&p, &cases, base, &|_| {}, &store).unwrap();
    assert_eq!(store.runs.lock().unwrap().len(), cases.len());
    assert_eq!(all[0].seeds[0].z, first[0].seeds[0].z);
    // A run survives its tables.
    let [a, b] = run_tables(&cases[1], run);
    let back = run_from_tables(&a, &b).unwrap();
    assert_eq!(
        (back.z.clone(), back.v.clone(), back.steps, back.pre.strain),
        (run.z.clone(), run.v.clone(), run.steps, run.pre.strain)
    );
    assert_eq!(back.wet, run.wet);
    // A table without the expected column is a typed error naming the table and the column.
    let err = run_from_tables(&b, &b).unwrap_err();
    assert!(
        matches!(&err, crate::io::IoError::InvalidData { table: "s2_cases", column, .. } if column == "time_s"),
        "{err}"
    );
    let err = run_from_tables(&a, &a).unwrap_err();
    assert!(err.to_string().contains("expected 1"), "{err}");
}

#[test]
fn study_series_are_bit_identical_on_one_and_two_threads() {
    let mut p = short();
    p.shear_rate_sweep.clear();
    p.alternative_readings.clear();
    p.solid_fractions = vec![0.3, 0.4];
    p.liquid_loadings = vec![7.5e-4, 1.5e-3];
    p.wetting_zone_widths_dp = vec![2.0, 4.0];
    let (cases, _) = p.cases();
    let bits = |threads: usize| {
        crate::core::par::pool(threads).install(|| {
            let r = run_cases(&p, &cases, None, &|_| {}, &NoStore).unwrap();
            r.iter()
                .flat_map(|c| c.seeds.iter().flat_map(|s| s.z.iter().chain(&s.v).map(|x| x.to_bits())))
                .collect::<Vec<u64>>()
        })
    };
    assert_eq!(bits(1), bits(2));
}
