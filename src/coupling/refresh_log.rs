//! The `refresh_log` table of the coupled PBM and the bookkeeping that builds it: one row per drift check, and
//! the concatenation of the PBM segments' output tables.
use super::refresh::Metrics;
use crate::core::schema::{DType::*, TableSchema, col};
use crate::io::{Column, TableData};

pub static REFRESH_LOG: TableSchema = TableSchema {
    name: "refresh_log",
    version: 2,
    description: "Drift checks of the coupled PBM and the DEM refreshes they triggered.",
    columns: &[
        col("time_s", Float64, "s", "PBM time of the check"),
        col(
            "refresh",
            UInt32,
            "",
            "number of DEM refreshes so far (after this check)",
        ),
        col(
            "trigger",
            Utf8,
            "",
            "initial | coverage | distance | d50 | porosity | interval | none",
        ),
        col(
            "outside_number_fraction",
            Float64,
            "1",
            "granule number outside the table's coverage",
        ),
        col(
            "outside_mass_fraction",
            Float64,
            "1",
            "solid volume outside the table's coverage",
        ),
        col(
            "l1_distance",
            Float64,
            "1",
            "L1 distance of normalised solid-volume size distributions to the table's",
        ),
        col(
            "d50_solid_m",
            Float64,
            "m",
            "volume-median solid-equivalent diameter of the PBM population",
        ),
        col(
            "d50_shift",
            Float64,
            "1",
            "relative d50 change since the table's DEM run",
        ),
        col(
            "porosity_shift",
            Float64,
            "1",
            "absolute mean-porosity change since the table's DEM run",
        ),
        col(
            "refreshed",
            Boolean,
            "",
            "a DEM refresh ran (or was reused from the store) at this check",
        ),
        col(
            "dem_key",
            Utf8,
            "",
            "store key of the DEM run behind the table in use after this check",
        ),
        col("dem_particles", UInt64, "", "particles of that DEM run"),
        col(
            "dem_particle_steps",
            UInt64,
            "",
            "cost of the DEM run in particle-steps (0 when reused; wall times are in the stage manifest)",
        ),
        col("dem_reused", Boolean, "", "the DEM run was found in the store (cached)"),
    ],
};

#[derive(Default)]
pub struct Log {
    pub time: Vec<f64>,
    pub refresh: Vec<u32>,
    pub trigger: Vec<String>,
    pub m: Vec<Metrics>,
    pub refreshed: Vec<bool>,
    pub dem_key: Vec<String>,
    pub particles: Vec<u64>,
    pub cost: Vec<u64>,
    pub reused: Vec<bool>,
}

impl Log {
    pub fn into_table(self) -> TableData {
        let f = |g: fn(&Metrics) -> f64| Column::F64(self.m.iter().map(g).collect());
        TableData::named(
            &REFRESH_LOG,
            vec![
                ("time_s", Column::F64(self.time.clone())),
                ("refresh", Column::U32(self.refresh.clone())),
                ("trigger", Column::Str(self.trigger.clone())),
                ("outside_number_fraction", f(|m| m.outside_number)),
                ("outside_mass_fraction", f(|m| m.outside_mass)),
                ("l1_distance", f(|m| m.l1)),
                ("d50_solid_m", f(|m| m.d50_m)),
                ("d50_shift", f(|m| m.d50_shift)),
                ("porosity_shift", f(|m| m.porosity_shift)),
                ("refreshed", Column::Bool(self.refreshed.clone())),
                ("dem_key", Column::Str(self.dem_key.clone())),
                ("dem_particles", Column::U64(self.particles.clone())),
                ("dem_particle_steps", Column::U64(self.cost.clone())),
                ("dem_reused", Column::Bool(self.reused.clone())),
            ],
        )
        .expect("the writer names every schema column once")
    }
}

/// Appends the rows of `b` with time > `after` to `a` (segments share their boundary time).
pub fn append_rows(a: &mut Option<TableData>, b: TableData, after: Option<f64>) {
    let Some(acc) = a else {
        *a = Some(b);
        return;
    };
    let times = b
        .col("time_s")
        .and_then(Column::as_f64)
        .map(<[f64]>::to_vec)
        .unwrap_or_default();
    let keep: Vec<bool> = times.iter().map(|t| after.is_none_or(|x| *t > x)).collect();
    for (dst, src) in acc.columns.iter_mut().zip(b.columns) {
        macro_rules! ext {
            ($d:expr, $s:expr) => {
                $d.extend($s.into_iter().zip(&keep).filter(|(_, k)| **k).map(|(v, _)| v))
            };
        }
        match (dst, src) {
            (Column::F64(d), Column::F64(s)) => ext!(d, s),
            (Column::U32(d), Column::U32(s)) => ext!(d, s),
            (Column::U64(d), Column::U64(s)) => ext!(d, s),
            (Column::I64(d), Column::I64(s)) => ext!(d, s),
            (Column::Bool(d), Column::Bool(s)) => ext!(d, s),
            (Column::Str(d), Column::Str(s)) => ext!(d, s),
            _ => {}
        }
    }
}
