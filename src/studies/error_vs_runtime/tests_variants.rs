use super::*;

fn names(v: &[Variant]) -> Vec<(String, &'static str, Option<u64>)> {
    v.iter().map(|x| (x.name.clone(), x.factor, x.dem_seed)).collect()
}

#[test]
fn reference_seeds_follow_each_reference_with_its_settings() {
    let p = ErrorVsRuntimeParams {
        modes: vec![],
        explicit: false,
        variations: vec![
            Variation {
                name: "viscous".into(),
                binder_viscosity_pa_s: Some(0.1),
                ..Variation::default()
            },
            Variation {
                name: "other seed".into(),
                dem_seed: Some(9),
                replica: true,
                ..Variation::default()
            },
        ],
        reference_seeds: vec![2, 3],
        ..ErrorVsRuntimeParams::default()
    };
    let v = variants(&p, false);
    let r = |n: &str, f, s| (n.to_string(), f, s);
    assert_eq!(
        names(&v),
        [
            // Nothing but the variations is judged against the first reference: it gets no seeds.
            r("reference (fixed_interval)", "reference", None),
            r("reference: viscous", "reference", None),
            r("reference: viscous, refresh DEM seed 2", "reference_seed", Some(2)),
            r("reference: viscous, refresh DEM seed 3", "reference_seed", Some(3)),
            r("off, input table: viscous", "variation", None),
            // A replica is judged against the reference before it and gets no seeds of its own.
            r("replica: other seed", "replica", Some(9)),
        ]
    );
    // A seed run is its reference's coupled run with only the refresh-DEM seed changed.
    assert_eq!(v[2].params, v[1].params);
    assert_eq!(v[1].params.pbm.material.binder_viscosity_pa_s, 0.1);
    // With a mode judged against it, the first reference gets its seeds too.
    let q = ErrorVsRuntimeParams {
        modes: vec![RefreshMode::Off],
        ..p.clone()
    };
    let w = variants(&q, false);
    assert_eq!(w[1].factor, "reference_seed");
    assert_eq!(w[1].name, "reference (fixed_interval), refresh DEM seed 2");
    assert_eq!(w[3].factor, "mode");
}

/// A screw-speed variation carries its factor to every run of it (reference, seeds, table-only, library) and
/// nothing else; `with_screw_speed` scales the shear rate of either form and the kneading zone's screw speed.
#[test]
fn the_screw_speed_factor_reaches_every_run_of_its_variation() {
    let p = ErrorVsRuntimeParams {
        modes: vec![RefreshMode::Off],
        explicit: false,
        variations: vec![Variation {
            name: "faster".into(),
            screw_speed_factor: 1.5,
            residence_time_factor: 1.0 / 1.5,
            ..Variation::default()
        }],
        reference_seeds: vec![2],
        ..ErrorVsRuntimeParams::default()
    };
    let v = variants(&p, true);
    let factors: Vec<(&str, f64)> = v.iter().map(|x| (x.factor, x.screw_speed_factor)).collect();
    assert_eq!(
        factors,
        [
            ("reference", 1.0),
            ("reference_seed", 1.0),
            ("mode", 1.0),
            ("reference", 1.5),
            ("reference_seed", 1.5),
            ("variation", 1.5),
            ("library", 1.5),
            ("library_refresh", 1.5),
        ]
    );
    let r = v[3].params.pbm.compartments[0].residence_time_s / v[0].params.pbm.compartments[0].residence_time_s;
    assert!((r - 1.0 / 1.5).abs() < 1e-15);
    let mut bad = p.clone();
    bad.variations[0].screw_speed_factor = 0.0;
    let issues = bad.validate().unwrap_err();
    assert!(
        issues.iter().any(|i| i.path == "variations[0].screw_speed_factor"),
        "{issues:?}"
    );

    use crate::dem::{DemConfig, SceneConfig, ShearBoxConfig, ShearRate};
    let rate = |d: &DemConfig| match &d.scene {
        SceneConfig::ShearBox(b) => b.shear,
        _ => unreachable!(),
    };
    let mut box_ = DemConfig {
        scene: SceneConfig::ShearBox(ShearBoxConfig {
            shear: ShearRate::Rate { per_s: 100.0 },
            ..ShearBoxConfig::default()
        }),
        ..DemConfig::default()
    };
    assert_eq!(rate(&with_screw_speed(&box_, 1.5)), ShearRate::Rate { per_s: 150.0 });
    if let SceneConfig::ShearBox(b) = &mut box_.scene {
        b.shear = ShearRate::GammaStar { gamma_star: 0.2 };
    }
    let fast = with_screw_speed(&box_, 1.5);
    assert!((crate::dem::setup::shear_rate(&fast) / crate::dem::setup::shear_rate(&box_) - 1.5).abs() < 1e-12);
    let kneading = DemConfig {
        scene: SceneConfig::KneadingZone(Default::default()),
        ..DemConfig::default()
    };
    let SceneConfig::KneadingZone(k0) = &kneading.scene else {
        unreachable!()
    };
    let SceneConfig::KneadingZone(k1) = with_screw_speed(&kneading, 2.0).scene else {
        unreachable!()
    };
    assert_eq!(k1.screw_speed_rpm, 2.0 * k0.screw_speed_rpm);
}

#[test]
fn reference_seeds_are_validated_and_keyed() {
    let mut p = ErrorVsRuntimeParams {
        reference_seeds: vec![2, 3, 2],
        ..ErrorVsRuntimeParams::default()
    };
    let issues = p.validate().unwrap_err();
    assert!(
        issues.iter().any(|i| i.to_string().contains("reference_seeds[2]")),
        "{issues:?}"
    );
    let key = |p: &ErrorVsRuntimeParams| {
        let mut h = KeyHasher::new();
        p.hash_into(&mut h);
        h.finish()
    };
    p.reference_seeds = vec![2, 3];
    // (The default base is not a valid coupled PBM; only the seeds matter here.)
    let left = p.validate().err().unwrap_or_default();
    assert!(left.iter().all(|i| !i.path.starts_with("reference_seeds")), "{left:?}");
    let seeded = key(&p);
    p.reference_seeds.clear();
    // No seeds: the key of a study written before the field existed.
    assert_ne!(seeded, key(&p));
    assert_eq!(key(&p), key(&ErrorVsRuntimeParams::default()));
}
