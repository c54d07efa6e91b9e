//! Report section of an environment library (`crate::coupling::library`): the exponents fitted on the library and
//! the population of every run, from the `error_vs_runtime` stage's statistics.
use super::markdown::{num, table};
use super::sections::Section;

/// The fitted library of `stage`'s statistics (`library_coeff_exponents_d32_film_shear`, `library_runs`, …);
/// empty when the stage had no library input.
pub fn section(stage: &str, stats: &serde_json::Value) -> Section {
    let triple = |key: &str| -> Option<[f64; 3]> {
        let v = stats.get(key)?.as_array()?;
        Some([v.first()?.as_f64()?, v.get(1)?.as_f64()?, v.get(2)?.as_f64()?])
    };
    let (Some(kc), Some(ku)) = (
        triple("library_coeff_exponents_d32_film_shear"),
        triple("library_speed_exponents_d32_film_shear"),
    ) else {
        return Section::default();
    };
    // A standard error that was not identifiable is stored as null.
    let se = stats
        .get("library_coeff_exponents_se")
        .and_then(|v| v.as_array())
        .map(|v| [0, 1, 2].map(|j| v.get(j).and_then(|x| x.as_f64()).unwrap_or(f64::NAN)))
        .unwrap_or([f64::NAN; 3]);
    let shear = if stats
        .get("library_shear_exponents_fitted")
        .and_then(|v| v.as_bool())
        .unwrap_or(false)
    {
        format!("γ̇^{} (±{})", num(kc[2]), num(se[2]))
    } else {
        format!("γ̇^{} (Bagnold scaling: the runs share one shear rate)", num(kc[2]))
    };
    let runs: Vec<Vec<String>> = stats
        .get("library_runs")
        .and_then(|v| v.as_array())
        .map(|runs| {
            runs.iter()
                .map(|r| {
                    let f = |k: &str| r.get(k).and_then(|x| x.as_f64()).unwrap_or(f64::NAN);
                    vec![
                        format!("`{}`", r.get("stage").and_then(|x| x.as_str()).unwrap_or("?")),
                        num(f("d32_m") * 1e3),
                        num(f("film")),
                        num(f("shear_per_s")),
                        if r.get("wet").and_then(|x| x.as_bool()).unwrap_or(false) {
                            "wet".into()
                        } else {
                            "dry".into()
                        },
                        match r.get("stationary").and_then(|x| x.as_bool()) {
                            Some(true) => "yes".into(),
                            Some(false) => "no".into(),
                            None => "–".into(),
                        },
                        num(f("halves_z")),
                    ]
                })
                .collect()
        })
        .unwrap_or_default();
    let listed = stats.get("library_runs").and_then(|v| v.as_array());
    let unsteady = listed.map_or(0, |runs| {
        (runs.iter())
            .filter(|r| r.get("stationary").and_then(|x| x.as_bool()) == Some(false))
            .count()
    });
    let stationarity = match listed {
        Some(runs) if unsteady > 0 => format!(
            "{unsteady} of {} library runs have no stationary stretch by MSER-5 (collision rate and mean squared \
             impact speed); their tables count the last half of the run, whose two halves' event counts differ by \
             the z-score in the table. Their rates depend on the run length.\n\n",
            runs.len()
        ),
        _ => String::new(),
    };
    let compared = |source: &str| -> Option<String> {
        let v = stats.get("library_vs_dem")?.get(source)?;
        let f = |k: &str| v.get(k).and_then(|x| x.as_f64()).unwrap_or(f64::NAN);
        Some(format!(
            "C {}, impact frequency {}, median speed {} over {} runs",
            num(f("coeff_ratio")),
            num(f("impact_freq_ratio")),
            num(f("speed_ratio")),
            v.get("runs").and_then(|x| x.as_u64()).unwrap_or(0)
        ))
    };
    let check = match (compared("refresh_dem"), compared("library_loo")) {
        (Some(dem), Some(loo)) => format!(
            "Library over DEM, count-weighted geometric means of the ratios (table `library_vs_dem`): against the \
             study's refresh DEMs for their own populations, {dem}; against each library run left out of the \
             library and predicted from the others (cross-validation), {loo}.\n\n"
        ),
        _ => String::new(),
    };
    Section {
        markdown: format!(
            "## Library fit (stage `{stage}`)\n\nWithin the wet and the dry runs, C ∝ d32^{} (±{}) · (h/d)^{} (±{}) \
             · {shear} (Poisson maximum likelihood over every pair and run) and impact speeds ∝ d32^{} · (h/d)^{} \
             · γ̇^{} (count-weighted least squares); a library-refresh table rescales every run of the sampled \
             population's wetness at the shear rates that bracket its own (that one alone when the library has it) \
             to its d32 (Sauter mean), film and shear rate and pools them.\n\n{check}{stationarity}{}\n",
            num(kc[0]),
            num(se[0]),
            num(kc[1]),
            num(se[1]),
            num(ku[0]),
            num(ku[1]),
            num(ku[2]),
            table(
                &[
                    "library run",
                    "d32 [mm]",
                    "film h/d",
                    "shear rate [1/s]",
                    "group",
                    "stationary (MSER-5)",
                    "halves z"
                ],
                &runs
            )
        ),
        files: Vec::new(),
    }
}

#[cfg(test)]
mod tests {
    /// The exponents with their standard errors and one row per run; nothing without a library.
    #[test]
    fn the_fit_and_the_runs_are_reported_and_nothing_without_a_library() {
        let stats = serde_json::json!({
            "library_coeff_exponents_d32_film_shear": [1.2, -0.03, 0.85],
            "library_coeff_exponents_se": [0.02, null, 0.04],
            "library_speed_exponents_d32_film_shear": [0.7, 0.0, 0.95],
            "library_shear_exponents_fitted": true,
            "library_runs": [{ "stage": "a_tables", "d32_m": 1.1e-3, "film": 0.02, "wet": true, "shear_per_s": 100.0,
                               "stationary": false, "halves_z": 7.5 },
                             { "stage": "b_tables", "d32_m": 4.7e-4, "film": 0.0, "wet": false, "shear_per_s": 150.0,
                               "stationary": true, "halves_z": 0.5 }],
            "library_vs_dem": {
                "refresh_dem": { "runs": 54, "coeff_ratio": 1.037, "impact_freq_ratio": 1.058, "speed_ratio": 1.002 },
                "library_loo": { "runs": 32, "coeff_ratio": 1.01, "impact_freq_ratio": 0.99, "speed_ratio": 1.0 } },
        });
        let md = super::section("check", &stats).markdown;
        assert!(
            md.contains("d32^1.200 (±0.02000) · (h/d)^-0.03000 (±NaN) · γ̇^0.8500 (±0.04000)"),
            "{md}"
        );
        assert!(md.contains("· γ̇^0.9500 (count-weighted"), "{md}");
        assert!(
            md.contains("| `a_tables` | 1.100 | 0.02000 | 100.0 | wet | no | 7.500 |"),
            "{md}"
        );
        assert!(
            md.contains("| `b_tables` | 0.4700 | 0 | 150.0 | dry | yes | 0.5000 |"),
            "{md}"
        );
        assert!(
            md.contains("1 of 2 library runs have no stationary stretch by MSER-5"),
            "{md}"
        );
        assert!(
            md.contains("refresh DEMs for their own populations, C 1.037, impact frequency 1.058, median speed 1.002 over 54 runs"),
            "{md}"
        );
        assert!(
            md.contains("(cross-validation), C 1.010, impact frequency 0.9900"),
            "{md}"
        );
        assert!(
            super::section("check", &serde_json::json!({ "runs": 3 }))
                .markdown
                .is_empty()
        );
    }
}
