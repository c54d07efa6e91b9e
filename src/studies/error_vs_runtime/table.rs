//! The `error_vs_runtime` table: one row per run of the study (coupled reference, table-based variants) and per
//! exact-solution benchmark (from a `pbm_benchmarks` input).
use super::Variant;
use crate::core::schema::{DType::*, TableSchema, col};
use crate::coupling::RefreshMode;
use crate::io::{Column, TableData};
use crate::psd::Errors;

pub static ERROR_VS_RUNTIME: TableSchema = TableSchema {
    name: "error_vs_runtime",
    version: 1,
    description: "Errors of table-based PBM runs against the coupled reference (and of the PBM against exact \
                  solutions) with their wall times.",
    columns: &[
        col("run", Utf8, "", "run name"),
        col(
            "reference",
            Utf8,
            "",
            "coupled (errors against the coupled reference: its run, or with reference_seeds the seed mean of its runs) | exact (against an exact solution, model.md §7)",
        ),
        col(
            "factor",
            Utf8,
            "",
            "reference (the coupled reference at the primary refresh-DEM seed) | reference_seed (the coupled reference at a further seed of reference_seeds; with seeds, every row is judged against the seed mean of these runs) | mode | table_grid | pbm_grid | rtol | explicit | variation (table-only on the input table) | library (table-only on a merge_tables library) | library_refresh (refreshes from the library, no DEM) | replica (a coupled reference with other DEM seeds, against the one before) | benchmark case",
        ),
        col("refresh_mode", Utf8, "", "fixed_interval | drift | off"),
        col("method", Utf8, "", "bdf | explicit_rk23"),
        col("rtol", Float64, "1", "relative solver tolerance"),
        col(
            "pbm_grid_ratio",
            Float64,
            "1",
            "ratio of consecutive PBM size-cell edges",
        ),
        col("pbm_n_size", UInt32, "", "PBM size cells"),
        col(
            "table_grid_ratio",
            Float64,
            "1",
            "size-class ratio of the kernel table (NaN for explicit edges and exact rows)",
        ),
        col("table_n_size", UInt32, "", "size classes of the kernel table"),
        col(
            "status",
            Utf8,
            "",
            "ok, or the error that stopped the run (its errors are NaN)",
        ),
        col("refreshes", UInt32, "", "DEM refreshes of the run"),
        col("pbm_steps", UInt64, "", "accepted PBM steps"),
        col(
            "table_wall_s",
            Float64,
            "s",
            "wall time of the DEM and aggregation behind the first kernel table",
        ),
        col("pbm_wall_s", Float64, "s", "wall time of the PBM integration"),
        col(
            "refresh_wall_s",
            Float64,
            "s",
            "wall time of the DEM refreshes (DEM + aggregation, as recorded in their store entries even when reused)",
        ),
        col(
            "total_wall_s",
            Float64,
            "s",
            "table_wall_s + pbm_wall_s + refresh_wall_s",
        ),
        col(
            "speedup",
            Float64,
            "1",
            "total wall time of the coupled reference / this run's (NaN for exact rows)",
        ),
        col(
            "d10_rel_error",
            Float64,
            "1",
            "|d10/d10_ref − 1| at the outlet, final time (solid-equivalent diameter)",
        ),
        col("d50_rel_error", Float64, "1", "|d50/d50_ref − 1|"),
        col("d90_rel_error", Float64, "1", "|d90/d90_ref − 1|"),
        col(
            "psd_l1",
            Float64,
            "1",
            "L1 distance of normalised solid-volume size distributions on the reference's cells (0 … 2)",
        ),
        col("porosity_abs_error", Float64, "1", "|mean porosity − reference's|"),
        col(
            "exact_m2_rel_error",
            Float64,
            "1",
            "exact rows: (M2 − exact)/exact at the final time; NaN otherwise",
        ),
        col(
            "exact_density_error",
            Float64,
            "1",
            "exact rows: mass-weighted number-density error (model.md §7.6); NaN otherwise",
        ),
    ],
};

/// One row of the table.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    pub run: String,
    pub reference: &'static str,
    pub factor: String,
    pub refresh_mode: &'static str,
    pub method: &'static str,
    pub rtol: f64,
    pub pbm_grid_ratio: f64,
    pub pbm_n_size: u32,
    pub table_grid_ratio: f64,
    pub table_n_size: u32,
    pub status: String,
    pub refreshes: u32,
    pub pbm_steps: u64,
    /// [table, pbm, refresh, total] wall times (s).
    pub walls: [f64; 4],
    pub speedup: f64,
    pub errors: Errors,
    pub exact_m2: f64,
    pub exact_density: f64,
}

/// The rows of the table, in run order.
#[derive(Debug, Default, Clone)]
pub struct Rows(pub Vec<Row>);

pub fn mode_name(m: RefreshMode) -> &'static str {
    match m {
        RefreshMode::Off => "off",
        RefreshMode::Drift => "drift",
        RefreshMode::FixedInterval => "fixed_interval",
    }
}

impl Rows {
    /// A run against the coupled reference: `walls` = [table, pbm, refresh, total], `speedup` reference/total.
    #[allow(clippy::too_many_arguments)]
    pub fn push_run(
        &mut self,
        v: &Variant,
        status: &str,
        (table_grid_ratio, table_n_size): (f64, u32),
        (refreshes, pbm_steps): (u32, u64),
        walls: [f64; 4],
        speedup: f64,
        errors: Errors,
    ) {
        let p = &v.params.pbm;
        self.0.push(Row {
            run: v.name.clone(),
            reference: "coupled",
            factor: v.factor.to_string(),
            refresh_mode: mode_name(v.params.refresh.mode),
            method: method_name(p.solver.method),
            rtol: p.solver.rtol,
            pbm_grid_ratio: p.grid.ratio,
            pbm_n_size: p.grid.n_size as u32,
            table_grid_ratio,
            table_n_size,
            status: status.to_string(),
            refreshes,
            pbm_steps,
            walls,
            speedup,
            errors,
            exact_m2: f64::NAN,
            exact_density: f64::NAN,
        });
    }

    /// The rows of a `benchmark_errors` table (errors against exact solutions, BDF at `rtol`).
    pub fn push_exact(&mut self, b: &TableData, rtol: f64) {
        let s = |n: &str| {
            b.col(n)
                .and_then(Column::as_str)
                .map(<[String]>::to_vec)
                .unwrap_or_default()
        };
        let f = |n: &str| {
            b.col(n)
                .and_then(Column::as_f64)
                .map(<[f64]>::to_vec)
                .unwrap_or_default()
        };
        let (case, scheme, status) = (s("case"), s("scheme"), s("status"));
        let (ratio, m2, dens, time) = (f("grid_ratio"), f("m2_rel_error"), f("density_error"), f("run_time_s"));
        let steps = b
            .col("steps")
            .and_then(Column::as_u64)
            .map(<[u64]>::to_vec)
            .unwrap_or_default();
        for k in 0..case.len().min(scheme.len()).min(ratio.len()).min(time.len()) {
            self.0.push(Row {
                run: format!("{} {} r={:.3}", case[k], scheme[k], ratio[k]),
                reference: "exact",
                factor: case[k].clone(),
                refresh_mode: "off",
                method: "bdf",
                rtol,
                pbm_grid_ratio: ratio[k],
                pbm_n_size: 0,
                table_grid_ratio: f64::NAN,
                table_n_size: 0,
                status: status.get(k).cloned().unwrap_or_default(),
                refreshes: 0,
                pbm_steps: steps.get(k).copied().unwrap_or(0),
                walls: [0.0, time[k], 0.0, time[k]],
                speedup: f64::NAN,
                errors: Errors::NAN,
                exact_m2: m2.get(k).copied().unwrap_or(f64::NAN),
                exact_density: dens.get(k).copied().unwrap_or(f64::NAN),
            });
        }
    }

    pub fn into_table(self) -> TableData {
        let r = &self.0;
        let s = |g: fn(&Row) -> String| Column::Str(r.iter().map(g).collect());
        let f = |g: fn(&Row) -> f64| Column::F64(r.iter().map(g).collect());
        let u = |g: fn(&Row) -> u32| Column::U32(r.iter().map(g).collect());
        TableData::named(
            &ERROR_VS_RUNTIME,
            vec![
                ("run", s(|x| x.run.clone())),
                ("reference", s(|x| x.reference.to_string())),
                ("factor", s(|x| x.factor.clone())),
                ("refresh_mode", s(|x| x.refresh_mode.to_string())),
                ("method", s(|x| x.method.to_string())),
                ("rtol", f(|x| x.rtol)),
                ("pbm_grid_ratio", f(|x| x.pbm_grid_ratio)),
                ("pbm_n_size", u(|x| x.pbm_n_size)),
                ("table_grid_ratio", f(|x| x.table_grid_ratio)),
                ("table_n_size", u(|x| x.table_n_size)),
                ("status", s(|x| x.status.clone())),
                ("refreshes", u(|x| x.refreshes)),
                ("pbm_steps", Column::U64(r.iter().map(|x| x.pbm_steps).collect())),
                ("table_wall_s", f(|x| x.walls[0])),
                ("pbm_wall_s", f(|x| x.walls[1])),
                ("refresh_wall_s", f(|x| x.walls[2])),
                ("total_wall_s", f(|x| x.walls[3])),
                ("speedup", f(|x| x.speedup)),
                ("d10_rel_error", f(|x| x.errors.d10)),
                ("d50_rel_error", f(|x| x.errors.d50)),
                ("d90_rel_error", f(|x| x.errors.d90)),
                ("psd_l1", f(|x| x.errors.psd_l1)),
                ("porosity_abs_error", f(|x| x.errors.porosity)),
                ("exact_m2_rel_error", f(|x| x.exact_m2)),
                ("exact_density_error", f(|x| x.exact_density)),
            ],
        )
        .expect("the writer names every schema column once")
    }
}

pub fn method_name(m: crate::pbm::Method) -> &'static str {
    match m {
        crate::pbm::Method::Bdf => "bdf",
        crate::pbm::Method::ExplicitRk23 => "explicit_rk23",
    }
}
