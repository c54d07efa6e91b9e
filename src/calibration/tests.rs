//! Verification of the calibration: a fit on noise-free synthetic data returns the truth; on noisy data the
//! truth lies within the reported standard errors; bad configurations and data get named errors.
use super::fit::{FitSettings, Model, Sigma};
use super::params::{FreeParameter, OperatingPoint, ParamScale};
use super::run::{CalibrateConfig, calibrate};
use super::synthetic::{SyntheticSettings, generate};
use crate::pbm::*;

/// Two compartments in series, sum-kernel aggregation and exponential consolidation (analytic kernels, so no
/// table); 8 s of process.
pub fn base() -> PbmConfig {
    PbmConfig {
        grid: GridConfig {
            min_volume_m3: 1e-12,
            ratio: 2.0,
            n_size: 14,
            porosity_edges: vec![0.2, 0.3, 0.4, 0.5, 0.6],
        },
        compartments: vec![
            CompartmentConfig {
                name: "kneading".into(),
                residence_time_s: 2.0,
                ..Default::default()
            },
            CompartmentConfig {
                name: "discharge".into(),
                residence_time_s: 2.0,
                ..Default::default()
            },
        ],
        transport: Transport::Series,
        feed: Distribution::Lognormal {
            solid_volume_m3: 2.78e-6,
            median_diameter_m: 3.5e-4,
            geometric_std: 1.25,
            porosity: 0.45,
            liquid_to_solid: 0.0,
        },
        initial: Distribution::None,
        aggregation: AggregationModel::Sum(AnalyticAggregation {
            beta0: 3e-7,
            reference_volume_m3: 2.2e-11,
        }),
        breakage: BreakageModel::None,
        consolidation: ConsolidationModel::Exponential(ExponentialConsolidation {
            rate_per_s: 0.05,
            min_porosity: 0.25,
        }),
        liquid_addition: LiquidAddition::None,
        output_times_s: vec![8.0],
        ..PbmConfig::default()
    }
}

pub fn params() -> Vec<FreeParameter> {
    vec![
        FreeParameter {
            name: "aggregation.beta0".into(),
            lower: 1e-8,
            upper: 1e-5,
            truth: Some(1e-6),
            ..Default::default()
        },
        FreeParameter {
            name: "consolidation.rate_per_s".into(),
            lower: 0.01,
            upper: 2.0,
            truth: Some(0.2),
            ..Default::default()
        },
    ]
}

pub fn ops() -> Vec<OperatingPoint> {
    let op = |name: &str, f: f64, holdout: bool| OperatingPoint {
        name: name.into(),
        residence_time_factor: f,
        holdout,
        ..Default::default()
    };
    vec![op("A", 1.0, false), op("B", 1.5, false), op("C", 1.25, true)]
}

fn data(noise: f64) -> Vec<super::Measurement> {
    let model = Model::new(base(), vec![], vec![], ops(), params(), vec![], &Sigma::default()).unwrap();
    let s = SyntheticSettings {
        mass_fraction_noise: noise,
        porosity_noise: noise,
        ..Default::default()
    };
    generate(&model, &[1e-6, 0.2], &s).unwrap()
}

fn config(noise: f64) -> CalibrateConfig {
    CalibrateConfig {
        pbm: base(),
        operating_points: ops(),
        parameters: params(),
        sigma: Sigma {
            mass_fraction: noise.max(1e-3),
            porosity: noise.max(1e-3),
            ..Sigma::default()
        },
        fit: FitSettings {
            max_iterations: 60,
            ..FitSettings::default()
        },
        table_resamples: 0,
        seed: 1,
    }
}

fn column<'a>(t: &'a crate::io::TableData, name: &str) -> &'a [f64] {
    t.col(name).and_then(crate::io::Column::as_f64).unwrap()
}

#[test]
fn noise_free_synthetic_data_give_back_the_truth() {
    let cfg = config(0.0);
    assert!(cfg.validate().is_ok(), "{:?}", cfg.validate());
    let out = calibrate(&cfg, vec![], vec![], data(0.0), &|_| {}).unwrap();
    let est = column(&out.tables[0], "estimate");
    assert!((est[0] / 1e-6 - 1.0).abs() < 0.01, "beta0 {}", est[0]);
    assert!((est[1] / 0.2 - 1.0).abs() < 0.01, "rate {}", est[1]);
    // The fit started far off: χ² fell by orders of magnitude.
    let chi2 = column(&out.tables[0], "chi2")[0];
    let chi2_0 = column(&out.tables[0], "chi2_initial")[0];
    assert!(chi2 < 1e-3 * chi2_0, "{chi2} vs {chi2_0}");
    // The held-out point is predicted as well as the fitted ones: its d50 error is tiny.
    let points = &out.tables[2];
    let err = column(points, "error");
    assert!(err.iter().all(|e| e.abs() < 0.01), "{err:?}");
}

#[test]
fn noisy_synthetic_data_hold_the_truth_within_the_standard_errors() {
    let noise = 0.005;
    let out = calibrate(&config(noise), vec![], vec![], data(noise), &|_| {}).unwrap();
    let t = &out.tables[0];
    let (se, err) = (column(t, "std_error"), column(t, "error_in_std_errors"));
    assert!(se.iter().all(|s| s.is_finite() && *s > 0.0), "{se:?}");
    // With this seed the errors are about one standard error; a broken covariance would put them far outside.
    assert!(err.iter().all(|e| e.abs() < 3.0), "{err:?}");
    // The reduced χ² estimates the noise variance over the assumed one (1 when σ is right).
    let rc = column(t, "reduced_chi2")[0];
    assert!(rc > 0.3 && rc < 3.0, "{rc}");
    let rel = column(t, "relative_std_error");
    assert!(rel.iter().all(|r| *r < 0.5), "{rel:?}");
    // Bands contain the predictions and have a fit share of 1 without table resamples.
    let p = &out.tables[2];
    let (lo, pred, hi) = (column(p, "lower_90"), column(p, "predicted"), column(p, "upper_90"));
    assert!((0..lo.len()).all(|k| lo[k] < pred[k] && pred[k] < hi[k]));
    assert!(column(p, "fit_variance_share").iter().all(|s| (s - 1.0).abs() < 1e-12));
}

#[test]
fn measurements_must_name_listed_operating_points_and_positions() {
    let mut ms = data(0.0);
    ms[0].operating_point = "Z".into();
    let err = calibrate(&config(0.0), vec![], vec![], ms, &|_| {})
        .unwrap_err()
        .to_string();
    assert!(err.contains("operating point `Z`") && err.contains("A, B, C"), "{err}");
    let mut ms = data(0.0);
    ms[0].position = "barrel".into();
    let err = calibrate(&config(0.0), vec![], vec![], ms, &|_| {})
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("position `barrel`") && err.contains("kneading, discharge"),
        "{err}"
    );
}

#[test]
fn configurations_name_the_bad_key() {
    let mut cfg = config(0.0);
    cfg.parameters[0].name = "breakage.beta_b".into();
    cfg.parameters[1].lower = -1.0;
    cfg.operating_points[1].name = "A".into();
    let issues: Vec<String> = cfg.validate().unwrap_err().iter().map(|i| i.to_string()).collect();
    let all = issues.join("\n");
    assert!(
        all.contains("`parameters[0].name` the base PBM's `breakage` model has no constant"),
        "{all}"
    );
    assert!(all.contains("`parameters[1].lower` must be > 0 (log scale)"), "{all}");
    assert!(all.contains("`operating_points[1].name` `A` is listed twice"), "{all}");
    let mut lin = config(0.0);
    lin.parameters[1].scale = ParamScale::Linear;
    lin.operating_points.iter_mut().for_each(|o| o.holdout = true);
    let all: Vec<String> = lin.validate().unwrap_err().iter().map(|i| i.to_string()).collect();
    assert!(
        all.iter().any(|i| i.contains("every operating point is a holdout")),
        "{all:?}"
    );
}
