//! Output tables of a calibration: the estimates (`calibration`), measured against predicted per measurement
//! (`calibration_fit`), the outlet summaries with their 90 % bands and errors per operating point
//! (`calibration_points`), and the parameter correlations (`calibration_correlation`).
use super::bands::{Band, Z90};
use super::fit::{Model, residual};
use super::optimize::FitResult;
use super::params::ParamScale;
use crate::core::schema::{DType::*, TableSchema, col};
use crate::io::{Column, TableData};

pub static CALIBRATION: TableSchema = TableSchema {
    name: "calibration",
    version: 1,
    description: "Fitted constants with standard errors, 90 % intervals, bounds and (synthetic data) the known truth.",
    columns: &[
        col("parameter", Utf8, "", "key path in the PBM configuration"),
        col("estimate", Float64, "", "fitted value (the parameter's own unit)"),
        col(
            "std_error",
            Float64,
            "",
            "standard error of the estimate (delta method on log parameters); NaN: not identifiable",
        ),
        col("relative_std_error", Float64, "1", "std_error / estimate"),
        col(
            "std_error_dem",
            Float64,
            "",
            "spread of the estimate over kernel-table resamples (first-order refits): the DEM statistics' share; NaN without resamples",
        ),
        col(
            "lower_90",
            Float64,
            "",
            "90 % interval, lower end (exp of ln θ ± 1.645 SE on log parameters)",
        ),
        col("upper_90", Float64, "", "90 % interval, upper end"),
        col("initial", Float64, "", "start of the search"),
        col("lower_bound", Float64, "", "search bound"),
        col("upper_bound", Float64, "", "search bound"),
        col("scale", Utf8, "", "log | linear (the fit coordinate)"),
        col(
            "at_bound",
            Boolean,
            "",
            "the estimate sits on a bound (its standard error is then not meaningful)",
        ),
        col(
            "identifiable",
            Boolean,
            "",
            "the data fix the parameter: finite standard error, a 90 % interval narrower than the bounds (in the fit coordinate), not at a bound",
        ),
        col("truth", Float64, "", "known value of synthetic data; NaN otherwise"),
        col(
            "error_in_std_errors",
            Float64,
            "1",
            "(estimate − truth)/std_error in the fit coordinate; NaN without truth or when not identifiable",
        ),
        col(
            "chi2",
            Float64,
            "1",
            "Σ r² of the fitted residuals at the estimate (same on every row)",
        ),
        col("chi2_initial", Float64, "1", "Σ r² at the initial values"),
        col("reduced_chi2", Float64, "1", "χ²/(n − p), the scale of the covariance"),
        col("n_residuals", UInt64, "", "fitted measurements"),
    ],
};

pub static CALIBRATION_FIT: TableSchema = TableSchema {
    name: "calibration_fit",
    version: 1,
    description: "Every measurement against the calibrated prediction, fitted and held-out operating points.",
    columns: &[
        col("operating_point", Utf8, "", "operating point"),
        col("role", Utf8, "", "fit | holdout"),
        col("position", Utf8, "", "outlet or compartment name"),
        col(
            "quantity",
            Utf8,
            "",
            "mass_fraction | q3 | d10 | d50 | d90 | porosity | moisture_percent_ww",
        ),
        col("diameter_lower_m", Float64, "m", "lower sieve; NaN otherwise"),
        col(
            "diameter_upper_m",
            Float64,
            "m",
            "upper sieve or q3 diameter; NaN otherwise",
        ),
        col("measured", Float64, "", "measured value"),
        col("predicted", Float64, "", "PBM value at the estimate"),
        col("initial_predicted", Float64, "", "PBM value at the initial parameters"),
        col("sigma", Float64, "", "standard error used (relative for d-values)"),
        col("residual", Float64, "1", "normalised residual at the estimate"),
        col(
            "measured_q3",
            Float64,
            "1",
            "cumulative measured mass fraction below diameter_upper_m (sieve rows); NaN otherwise",
        ),
        col(
            "predicted_q3",
            Float64,
            "1",
            "cumulative predicted mass fraction below diameter_upper_m (sieve rows); NaN otherwise",
        ),
    ],
};

pub static CALIBRATION_POINTS: TableSchema = TableSchema {
    name: "calibration_points",
    version: 1,
    description: "Outlet d10/d50/d90 and porosity per operating point: measured, predicted, error, and the 90 % band split into fit and DEM-statistics shares.",
    columns: &[
        col("operating_point", Utf8, "", "operating point"),
        col("role", Utf8, "", "fit | holdout"),
        col(
            "quantity",
            Utf8,
            "",
            "d10_envelope_m | d50_envelope_m | d90_envelope_m | porosity",
        ),
        col(
            "measured",
            Float64,
            "",
            "measured (d-values read off the measured cumulative distribution when not measured directly)",
        ),
        col(
            "predicted",
            Float64,
            "",
            "PBM value at the estimate (d-values read off its cumulative curve at the measured sieves when the measured ones are)",
        ),
        col(
            "error",
            Float64,
            "1",
            "predicted/measured − 1 for diameters, predicted − measured for porosity",
        ),
        col(
            "fit_std",
            Float64,
            "",
            "σ from the parameter covariance (of ln d for diameters)",
        ),
        col(
            "table_std",
            Float64,
            "",
            "σ over kernel-table resamples (of ln d for diameters)",
        ),
        col("lower_90", Float64, "", "90 % band, lower end"),
        col("upper_90", Float64, "", "90 % band, upper end"),
        col("fit_variance_share", Float64, "1", "fit_std² / (fit_std² + table_std²)"),
    ],
};

pub static CALIBRATION_CORRELATION: TableSchema = TableSchema {
    name: "calibration_correlation",
    version: 1,
    description: "Correlation matrix of the fitted parameters (in the fit coordinates).",
    columns: &[
        col("parameter_a", Utf8, "", "parameter"),
        col("parameter_b", Utf8, "", "parameter"),
        col("correlation", Float64, "1", "Cov_ab/(σ_a σ_b)"),
    ],
};

pub const ALL: [&TableSchema; 4] = [
    &CALIBRATION,
    &CALIBRATION_FIT,
    &CALIBRATION_POINTS,
    &CALIBRATION_CORRELATION,
];

fn role(model: &Model, op: usize) -> String {
    if model.ops[op].holdout { "holdout" } else { "fit" }.to_string()
}

pub fn calibration_table(model: &Model, r: &FitResult, spread: &super::bands::TableSpread) -> TableData {
    let p = model.params.len();
    // The f64 columns, named by the row below.
    let mut c: Vec<(&str, Vec<f64>)> = vec![("", Vec::new()); 13];
    let (mut names, mut scales, mut bound, mut ident) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (k, q) in model.params.iter().enumerate() {
        let (est, se_phi) = (r.theta[k], r.se_phi[k]);
        let (se, lo, hi) = match q.scale {
            ParamScale::Log => (est * se_phi, est * (-Z90 * se_phi).exp(), est * (Z90 * se_phi).exp()),
            ParamScale::Linear => (se_phi, est - Z90 * se_phi, est + Z90 * se_phi),
        };
        let truth = q.truth.unwrap_or(f64::NAN);
        let (plo, phi_hi) = q.phi_bounds();
        let identifiable = se_phi.is_finite() && 2.0 * Z90 * se_phi < phi_hi - plo && !r.at_bound[k];
        let err = if identifiable {
            (r.phi[k] - q.to_phi(truth)) / se_phi
        } else {
            f64::NAN
        };
        ident.push(identifiable);
        let dem = super::bands::std_dev(spread.phi.iter().map(|phi| q.from_phi(phi[k])));
        for (col, (name, v)) in c.iter_mut().zip([
            ("estimate", est),
            ("std_error", se),
            ("relative_std_error", if est != 0.0 { se / est.abs() } else { f64::NAN }),
            ("std_error_dem", dem),
            ("lower_90", lo),
            ("upper_90", hi),
            ("initial", r.initial[k]),
            ("lower_bound", q.lower),
            ("upper_bound", q.upper),
            ("truth", truth),
            ("error_in_std_errors", err),
            ("chi2", r.chi2),
            ("chi2_initial", r.chi2_initial),
        ]) {
            col.0 = name;
            col.1.push(v);
        }
        names.push(q.name.clone());
        scales.push(
            match q.scale {
                ParamScale::Log => "log",
                ParamScale::Linear => "linear",
            }
            .to_string(),
        );
        bound.push(r.at_bound[k]);
    }
    if p == 0 {
        return TableData::empty(&CALIBRATION);
    }
    let mut cols: Vec<(&str, Column)> = c.into_iter().map(|(name, v)| (name, Column::F64(v))).collect();
    cols.extend([
        ("parameter", Column::Str(names)),
        ("scale", Column::Str(scales)),
        ("at_bound", Column::Bool(bound)),
        ("identifiable", Column::Bool(ident)),
        ("reduced_chi2", Column::F64(vec![r.reduced_chi2; p])),
        ("n_residuals", Column::U64(vec![r.n_residuals as u64; p])),
    ]);
    TableData::named(&CALIBRATION, cols).expect("the writer names every schema column once")
}

/// Rows of `calibration_fit`; `pred` and `init` are the model values of every measurement (data order).
pub fn fit_table(model: &Model, pred: &[f64], init: &[f64]) -> TableData {
    use super::measurements::Quantity;
    let mut cum = vec![(f64::NAN, f64::NAN); model.data.len()];
    // Cumulative sieve fractions per (operating point, position), in sieve order.
    let mut seen = std::collections::BTreeSet::new();
    for b in &model.data {
        if b.m.quantity != Quantity::MassFraction || !seen.insert((b.op, b.compartment)) {
            continue;
        }
        let mut idx: Vec<usize> = (0..model.data.len())
            .filter(|&i| {
                let x = &model.data[i];
                x.op == b.op && x.compartment == b.compartment && x.m.quantity == Quantity::MassFraction
            })
            .collect();
        idx.sort_by(|&a, &c| model.data[a].m.lower_m.total_cmp(&model.data[c].m.lower_m));
        let total: f64 = idx.iter().map(|&i| model.data[i].m.value).sum();
        let (mut am, mut ap) = (0.0, 0.0);
        for i in idx {
            am += model.data[i].m.value / total;
            ap += pred[i];
            cum[i] = (am, ap);
        }
    }
    let d = &model.data;
    let s = |f: &dyn Fn(usize) -> String| Column::Str((0..d.len()).map(f).collect());
    let x = |f: &dyn Fn(usize) -> f64| Column::F64((0..d.len()).map(f).collect());
    TableData::named(
        &CALIBRATION_FIT,
        vec![
            ("operating_point", s(&|i| model.ops[d[i].op].name.clone())),
            ("role", s(&|i| role(model, d[i].op))),
            ("position", s(&|i| d[i].m.position.clone())),
            ("quantity", s(&|i| d[i].m.quantity.tag().to_string())),
            ("diameter_lower_m", x(&|i| d[i].m.lower_m)),
            ("diameter_upper_m", x(&|i| d[i].m.upper_m)),
            ("measured", x(&|i| d[i].m.value)),
            ("predicted", x(&|i| pred[i])),
            ("initial_predicted", x(&|i| init[i])),
            ("sigma", x(&|i| d[i].sigma)),
            ("residual", x(&|i| residual(&d[i], pred[i]))),
            ("measured_q3", x(&|i| cum[i].0)),
            ("predicted_q3", x(&|i| cum[i].1)),
        ],
    )
    .expect("the writer names every schema column once")
}

pub fn points_table(model: &Model, bands: &[Band]) -> TableData {
    let s = |f: &dyn Fn(&Band) -> String| Column::Str(bands.iter().map(f).collect());
    let x = |f: &dyn Fn(&Band) -> f64| Column::F64(bands.iter().map(f).collect());
    TableData::named(
        &CALIBRATION_POINTS,
        vec![
            ("operating_point", s(&|b| model.ops[b.op].name.clone())),
            ("role", s(&|b| role(model, b.op))),
            ("quantity", s(&|b| b.quantity.to_string())),
            ("measured", x(&|b| b.measured)),
            ("predicted", x(&|b| b.predicted)),
            (
                "error",
                x(&|b| {
                    if b.quantity == "porosity" {
                        b.predicted - b.measured
                    } else {
                        b.predicted / b.measured - 1.0
                    }
                }),
            ),
            ("fit_std", x(&|b| b.fit_std)),
            ("table_std", x(&|b| b.table_std)),
            ("lower_90", x(&|b| b.lower_90)),
            ("upper_90", x(&|b| b.upper_90)),
            (
                "fit_variance_share",
                x(&|b| {
                    let t = if b.table_std.is_finite() {
                        b.table_std.powi(2)
                    } else {
                        0.0
                    };
                    b.fit_std.powi(2) / (b.fit_std.powi(2) + t)
                }),
            ),
        ],
    )
    .expect("the writer names every schema column once")
}

pub fn correlation_table(model: &Model, r: &FitResult) -> TableData {
    let (mut a, mut b, mut c) = (Vec::new(), Vec::new(), Vec::new());
    for (i, pi) in model.params.iter().enumerate() {
        for (j, pj) in model.params.iter().enumerate() {
            a.push(pi.name.clone());
            b.push(pj.name.clone());
            c.push(r.correlation[i][j]);
        }
    }
    TableData::named(
        &CALIBRATION_CORRELATION,
        vec![
            ("parameter_a", Column::Str(a)),
            ("parameter_b", Column::Str(b)),
            ("correlation", Column::F64(c)),
        ],
    )
    .expect("the writer names every schema column once")
}
