//! The library against the DEM for the same populations: for every refresh DEM run of a study, the library's
//! table for that run's population ([`super::library::table_of`]) against the table the DEM measured, as
//! count-weighted geometric means of the ratios over the DEM's covered pairs and classes (table
//! `library_vs_dem`). A library that reproduces refreshes has ratios near 1 with a spread near the Poisson noise
//! of the DEM's counts (≈ 1/√n per pair).
//!
//! The same comparison cross-validates the library on its own runs (`source = library_loo`): each run's table
//! against the table the other runs give for its population ([`super::library::Library::leave_one_out`]). A bias
//! there is the library model's (the power laws in d32, film and shear rate); a bias against the refresh DEMs that is absent
//! there is a difference between the refresh samples and the designed runs.
use crate::core::schema::{DType::*, TableSchema, col};
use crate::io::{Column, TableData};
use crate::tables::KernelTable;

pub static LIBRARY_VS_DEM: TableSchema = TableSchema {
    name: "library_vs_dem",
    version: 3,
    description: "The environment library's kernel table against a DEM run's own table for the same population: \
                  per refresh DEM run of the study, and per library run left out of the library (cross-validation).",
    columns: &[
        col(
            "source",
            Utf8,
            "",
            "refresh_dem (a refresh DEM run of the study against the library) | library_loo (a library run against \
             the library of the other runs, refitted)",
        ),
        col(
            "dem_key",
            Utf8,
            "",
            "store key of the DEM run (the refresh DEM, or the left-out library run's)",
        ),
        col(
            "d32_m",
            Float64,
            "m",
            "Sauter mean envelope diameter Σ N d³ / Σ N d² of its population",
        ),
        col(
            "film",
            Float64,
            "1",
            "mass-weighted surface-liquid film h/d of its population",
        ),
        col("wet", Boolean, "", "the population carries surface liquid"),
        col("shear_per_s", Float64, "1/s", "shear rate of its sheared box"),
        col(
            "pairs",
            UInt32,
            "",
            "class pairs covered in the DEM's table and resolvable in the library's",
        ),
        col(
            "coeff_ratio",
            Float64,
            "1",
            "collision coefficient, library / DEM: count-weighted geometric mean over the pairs",
        ),
        col(
            "coeff_ln_sd",
            Float64,
            "1",
            "count-weighted standard deviation of ln(library / DEM) over the pairs",
        ),
        col("classes", UInt32, "", "classes covered in the DEM's table"),
        col(
            "impact_freq_ratio",
            Float64,
            "1",
            "impact frequency per particle, library / DEM: impact-count-weighted geometric mean over the classes",
        ),
        col(
            "speed_ratio",
            Float64,
            "1",
            "median impact speed, library / DEM: impact-count-weighted geometric mean over the classes",
        ),
    ],
};

/// One DEM run's comparison (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Comparison {
    pub pairs: u32,
    pub coeff_ratio: f64,
    pub coeff_ln_sd: f64,
    pub classes: u32,
    pub impact_freq_ratio: f64,
    pub speed_ratio: f64,
}

/// Count-weighted mean and standard deviation of `(weight, value)` (NaN without weight).
fn weighted(points: &[(f64, f64)]) -> (f64, f64) {
    let w: f64 = points.iter().map(|p| p.0).sum();
    if w <= 0.0 {
        return (f64::NAN, f64::NAN);
    }
    let m = points.iter().map(|p| p.0 * p.1).sum::<f64>() / w;
    let v = points.iter().map(|p| p.0 * (p.1 - m).powi(2)).sum::<f64>() / w;
    (m, v.max(0.0).sqrt())
}

/// `library` against `dem`, classes matched by the DEM class's representative volume and porosity; a library pair
/// that is not covered answers with its surrogate (skipped when there is none).
pub fn compare(library: &KernelTable, dem: &KernelTable) -> Comparison {
    let g = &dem.grid;
    let class_in_library = |c: usize| {
        let (s, p) = g.class_parts(c);
        library
            .grid
            .locate(g.volume_center(s), g.porosity_center(p))
            .ok()
            .map(|(ls, lp)| library.grid.class(ls, lp))
    };
    let mut pairs = Vec::new();
    for a in 0..g.n_classes() {
        for b in a..g.n_classes() {
            let p = dem.pair(a, b);
            let (Some(la), Some(lb)) = (class_in_library(a), class_in_library(b)) else {
                continue;
            };
            if !p.covered || p.collision_coeff_m3_s <= 0.0 {
                continue;
            }
            let lp = library.pair(la, lb);
            let c = if lp.covered {
                lp.collision_coeff_m3_s
            } else {
                lp.surrogate_coeff_m3_s
            };
            if c > 0.0 {
                pairs.push((p.count as f64, (c / p.collision_coeff_m3_s).ln()));
            }
        }
    }
    let median = (crate::tables::N_QUANTILES - 1) / 2;
    let (mut freq, mut speed) = (Vec::new(), Vec::new());
    for a in 0..g.n_classes() {
        let c = &dem.classes[a];
        let Some(la) = class_in_library(a) else { continue };
        if !c.covered {
            continue;
        }
        let l = &library.classes[la];
        let w = c.impact_count as f64;
        if c.impact_freq_per_s > 0.0 && l.impact_freq_per_s > 0.0 {
            freq.push((w, (l.impact_freq_per_s / c.impact_freq_per_s).ln()));
        }
        let (u_dem, u_lib) = (c.speed_quantiles_m_s[median], l.speed_quantiles_m_s[median]);
        if u_dem > 0.0 && u_lib > 0.0 {
            speed.push((w, (u_lib / u_dem).ln()));
        }
    }
    let (c_mean, c_sd) = weighted(&pairs);
    Comparison {
        pairs: pairs.len() as u32,
        coeff_ratio: c_mean.exp(),
        coeff_ln_sd: c_sd,
        classes: freq.len().max(speed.len()) as u32,
        impact_freq_ratio: weighted(&freq).0.exp(),
        speed_ratio: weighted(&speed).0.exp(),
    }
}

/// One row of `library_vs_dem`: `refresh_dem` or `library_loo`, the DEM run's key, its population's environment
/// and the comparison.
pub type Compared = (&'static str, String, super::library::Environment, Comparison);

/// Count-weighted geometric means over the rows of one source: (rows, C ratio, impact-frequency ratio, speed
/// ratio), each run weighted by its compared pairs (classes for the per-class ratios).
pub fn summary(rows: &[Compared], source: &str) -> (usize, f64, f64, f64) {
    let of: Vec<&Comparison> = rows.iter().filter(|r| r.0 == source).map(|r| &r.3).collect();
    let mean = |w: fn(&Comparison) -> f64, x: fn(&Comparison) -> f64| {
        let points: Vec<(f64, f64)> = (of.iter())
            .filter(|c| x(c).is_finite() && x(c) > 0.0)
            .map(|c| (w(c), x(c).ln()))
            .collect();
        weighted(&points).0.exp()
    };
    (
        of.len(),
        mean(|c| f64::from(c.pairs), |c| c.coeff_ratio),
        mean(|c| f64::from(c.classes), |c| c.impact_freq_ratio),
        mean(|c| f64::from(c.classes), |c| c.speed_ratio),
    )
}

/// The `library_vs_dem` table of `rows`.
pub fn table(rows: &[Compared]) -> TableData {
    let f = |g: fn(&Comparison) -> f64| Column::F64(rows.iter().map(|r| g(&r.3)).collect());
    TableData::named(
        &LIBRARY_VS_DEM,
        vec![
            ("source", Column::Str(rows.iter().map(|r| r.0.to_string()).collect())),
            ("dem_key", Column::Str(rows.iter().map(|r| r.1.clone()).collect())),
            ("d32_m", Column::F64(rows.iter().map(|r| r.2.d32_m).collect())),
            ("film", Column::F64(rows.iter().map(|r| r.2.film).collect())),
            ("wet", Column::Bool(rows.iter().map(|r| r.2.wet).collect())),
            (
                "shear_per_s",
                Column::F64(rows.iter().map(|r| r.2.shear_per_s).collect()),
            ),
            ("pairs", Column::U32(rows.iter().map(|r| r.3.pairs).collect())),
            ("coeff_ratio", f(|c| c.coeff_ratio)),
            ("coeff_ln_sd", f(|c| c.coeff_ln_sd)),
            ("classes", Column::U32(rows.iter().map(|r| r.3.classes).collect())),
            ("impact_freq_ratio", f(|c| c.impact_freq_ratio)),
            ("speed_ratio", f(|c| c.speed_ratio)),
        ],
    )
    .expect("the writer names every schema column once")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::coupling::library::tests::grid;

    /// A table against itself gives ratios of exactly 1 and no spread; a library with every coefficient doubled,
    /// impact frequencies × 1.5 and speeds × 1.2 gives exactly those ratios.
    #[test]
    fn ratios_of_a_table_against_itself_and_a_scaled_copy() {
        let dem = KernelTable::uniform(grid(), 2e-7, 100.0, 0.3);
        let same = compare(&dem, &dem);
        assert_eq!((same.pairs, same.classes), (3, 2));
        assert!((same.coeff_ratio - 1.0).abs() < 1e-15 && same.coeff_ln_sd.abs() < 1e-15);
        assert!((same.impact_freq_ratio - 1.0).abs() < 1e-15 && (same.speed_ratio - 1.0).abs() < 1e-15);
        let lib = KernelTable::uniform(grid(), 4e-7, 150.0, 0.36);
        let c = compare(&lib, &dem);
        assert!((c.coeff_ratio - 2.0).abs() < 1e-12, "{c:?}");
        assert!(
            (c.impact_freq_ratio - 1.5).abs() < 1e-12 && (c.speed_ratio - 1.2).abs() < 1e-12,
            "{c:?}"
        );
        // An uncovered DEM pair is not compared.
        let mut partial = dem.clone();
        partial.pairs[1].covered = false;
        assert_eq!(compare(&lib, &partial).pairs, 2);
    }
}
