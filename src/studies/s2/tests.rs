//! Tests of the S2 study: case expansion, cache keys, a short study run.
use super::*;

/// Short settings: 8 × 4 × 8 d_p box (~100-160 particles), 0.3 strain at 1000 1/s.
fn short() -> S2StudyParams {
    let mut p = S2StudyParams::default();
    let SceneConfig::ShearBox(b) = &mut p.base.scene else {
        unreachable!("shear box")
    };
    (b.length_x_dp, b.length_y_dp, b.length_z_dp) = (8.0, 4.0, 8.0);
    b.initial_noise_m_s = 1.0;
    p.strain = 0.3;
    p.samples = 9;
    p.shear_rate_per_s = 1000.0;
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
}

#[test]
fn cases_deduplicate_and_keep_total_liquid_in_the_wz_sweep() {
    let p = S2StudyParams::default();
    p.validate().unwrap();
    let (cases, sweeps) = p.cases();
    // 3 phi + 2 new Q + 3 high shear + 2 new WZ = 10 distinct runs.
    assert_eq!(cases.len(), 10);
    assert_eq!(sweeps[1].1.len(), 6);
    for (_, k) in &sweeps[2].1 {
        let c = &cases[*k];
        assert!((c.loading * c.width_dp - 7.5e-4 * 2.0).abs() < 1e-18);
    }
}

#[test]
fn short_study_runs_every_case_and_evaluates_every_trend() {
    let p = short();
    p.validate().unwrap();
    let (cases, sweeps) = p.cases();
    let t = std::time::Instant::now();
    let base = base_case(&p, &cases);
    assert_eq!(base, Some(1), "phi = 0.4 is the second case");
    let (results, table, frames) = run_cases(&p, &cases, base, &|_| {}).unwrap();
    let (start, end) = (frames.start.unwrap(), frames.end.unwrap());
    assert_eq!((start.step, end.step), (0, results[1].steps));
    assert_eq!(end.len() as u64, results[1].particles);
    let trends = evaluate_trends(&p, &cases, &sweeps, &results);
    eprintln!(
        "short study: {} cases in {:.1} s",
        cases.len(),
        t.elapsed().as_secs_f64()
    );
    for tr in &trends {
        eprintln!("{} {} | {}", tr.id, tr.holds, tr.measured);
    }
    assert_eq!(trends.len(), 11);
    assert_eq!(table.columns[0].len(), results.iter().map(|r| r.z.len()).sum::<usize>());
    // Every case wetted particles and formed bridges; V_bf stays a fraction.
    for (c, r) in cases.iter().zip(&results) {
        assert!(r.wetted > 0, "{}", c.name);
        assert!(r.z.iter().skip(1).any(|&z| z > 0.0), "{}: no bridges", c.name);
        assert!(r.v.iter().all(|&v| (0.0..=1.0).contains(&v)));
        assert!((r.strain.last().copied().unwrap_or(0.0) - p.strain).abs() < 0.02);
    }
}
