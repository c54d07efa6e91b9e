//! Error against run time (the `error_vs_runtime` stage): accuracy against cost of the table-based PBM (issue 9). Runs the coupled reference (the
//! `coupled_pbm` of `base` with `refresh.mode = fixed_interval`: a DEM refresh at every check) once, then
//! table-based variants that change one factor at a time — refresh mode, kernel-table resolution (the input's DEM
//! events re-aggregated on another geometric grid, as nested cached entries), PBM grid ratio, solver tolerance,
//! explicit RK23 instead of BDF — and writes, per run, the errors of `error_metrics.rs` at the outlet compartment
//! at the final time against the reference, next to its wall time:
//!
//! ```text
//! total_wall = table_wall (DEM + aggregation behind the first table) + pbm_wall + refresh_wall
//! speedup    = total_wall(reference) / total_wall(run)
//! ```
//!
//! Refresh wall times are those recorded in the refreshes' store entries, also when a refresh was reused, so a
//! run's cost does not depend on what an earlier run left in the store. With a `pbm_benchmarks` input its
//! exact-solution errors (model.md §7.6) are appended as rows with `reference = exact`.
pub mod table;

use crate::core::hash::{CacheKey, KeyHasher};
use crate::core::validate::{ConfigIssue, Validator};
use crate::coupling::{CoupledParams, RefreshMode, RefreshSource};
use crate::pbm::Method;

pub use table::{ERROR_VS_RUNTIME, Row, Rows, method_name, mode_name};

#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ErrorVsRuntimeParams {
    /// The coupled PBM every run starts from; the reference is this with `refresh.mode = fixed_interval`.
    pub base: CoupledParams,
    /// Refresh modes run at the base settings besides the reference (default: off, drift).
    pub modes: Vec<RefreshMode>,
    /// Refresh mode of the one-factor variants below (default off: table-only).
    pub variant_mode: RefreshMode,
    /// Kernel-table size-grid ratios: the input's DEM events re-aggregated with this ratio and as many classes as
    /// cover the input table's volume range (default: none).
    pub table_grid_ratios: Vec<f64>,
    /// PBM size-grid ratios (n_size scaled to cover the base grid's volume range; default: none).
    pub pbm_grid_ratios: Vec<f64>,
    /// Relative solver tolerances (default: none).
    pub rtols: Vec<f64>,
    /// Also run the explicit RK23 at the base tolerance (default true).
    pub explicit: bool,
    /// Step limit of the explicit runs; reaching it is recorded in `status` (default 20 000).
    pub explicit_max_steps: u64,
    /// Process variations, each run as its own coupled reference (`fixed_interval`), table-only on the input
    /// table, and with a `merge_tables` library input also table-only on the pooled library and with library
    /// refreshes (a table built from the library for the sampled population at every check, no DEM; see
    /// `crate::coupling::library`) (default: none). Each has a `name` and any of `liquid_rate_factor`,
    /// `residence_time_factor`, `binder_viscosity_pa_s`, `pore_saturation`, `feed_median_diameter_m`,
    /// `screw_speed_factor` (the shear rate, or the kneading zone's rpm, of every DEM run × this), `dem_seed` and
    /// `replica`.
    pub variations: Vec<Variation>,
    /// Further refresh-DEM seeds of every coupled reference (default: none). With seeds, each reference is the
    /// seed mean of its coupled runs (the primary one at the input DEM's seed, or the variation's `dem_seed`, and
    /// one per seed here): the mean of their normalised outlet solid distributions
    /// ([`crate::psd::SolidPsd::seed_mean`]), so that the refresh DEMs' sampling noise averages out of the yardstick.
    /// Every run, the single coupled runs included, is then judged against that mean.
    pub reference_seeds: Vec<u64>,
}

/// One process variation of the base coupled run (unset fields keep the base value).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Variation {
    pub name: String,
    /// Liquid-addition rate × this (the L/S ratio at constant feed). Default 1.
    pub liquid_rate_factor: f64,
    /// Residence time of every compartment × this. Default 1.
    pub residence_time_factor: f64,
    /// Binder viscosity (Pa s).
    pub binder_viscosity_pa_s: Option<f64>,
    /// Pore saturation S_g of the liquid split (0–1).
    pub pore_saturation: Option<f64>,
    /// Median (solid-equivalent) diameter of a log-normal feed (m).
    pub feed_median_diameter_m: Option<f64>,
    /// Screw speed × this: the shear rate of the sheared box (or the screw speed of the kneading zone) of every DEM
    /// run × this — the input DEM re-run for the first table of the coupled reference and of the table-only run on
    /// the input table, and every refresh DEM; the library-refresh run builds its tables for that shear rate
    /// ([`crate::coupling::library`]), while the table-only run on the pooled library uses the pooled table as
    /// measured (the naive baseline). The residence time is not changed with it: set `residence_time_factor` for
    /// the shorter residence at a higher screw speed (S1 / `model.md` H5). Default 1.
    pub screw_speed_factor: f64,
    /// Seed of the refresh DEM runs (the input DEM's seed otherwise).
    pub dem_seed: Option<u64>,
    /// Run only the coupled reference with these changes and compare it with the reference before it: with only
    /// `dem_seed` changed, the reference's own DEM-statistics noise. Default false.
    pub replica: bool,
}

impl Default for Variation {
    fn default() -> Self {
        Self {
            name: String::new(),
            liquid_rate_factor: 1.0,
            residence_time_factor: 1.0,
            binder_viscosity_pa_s: None,
            pore_saturation: None,
            feed_median_diameter_m: None,
            screw_speed_factor: 1.0,
            dem_seed: None,
            replica: false,
        }
    }
}

impl Variation {
    /// `base` with this variation applied.
    pub fn apply(&self, base: &CoupledParams) -> CoupledParams {
        let mut c = base.clone();
        if let crate::pbm::LiquidAddition::Constant(l) = &mut c.pbm.liquid_addition {
            l.rate_m3_s *= self.liquid_rate_factor;
        }
        for comp in &mut c.pbm.compartments {
            comp.residence_time_s *= self.residence_time_factor;
        }
        if let Some(mu) = self.binder_viscosity_pa_s {
            c.pbm.material.binder_viscosity_pa_s = mu;
        }
        if let Some(sg) = self.pore_saturation {
            c.pbm.material.pore_saturation = sg;
        }
        if let (Some(d), crate::pbm::Distribution::Lognormal { median_diameter_m, .. }) =
            (self.feed_median_diameter_m, &mut c.pbm.feed)
        {
            *median_diameter_m = d;
        }
        c
    }

    fn validate_into(&self, k: usize, v: &mut Validator) {
        v.open_range(
            &format!("variations[{k}].liquid_rate_factor"),
            self.liquid_rate_factor,
            0.0,
            100.0,
        );
        v.open_range(
            &format!("variations[{k}].residence_time_factor"),
            self.residence_time_factor,
            0.0,
            100.0,
        );
        v.open_range(
            &format!("variations[{k}].screw_speed_factor"),
            self.screw_speed_factor,
            0.0,
            100.0,
        );
        if let Some(x) = self.binder_viscosity_pa_s {
            v.open_range(&format!("variations[{k}].binder_viscosity_pa_s"), x, 0.0, 1e4);
        }
        if let Some(x) = self.pore_saturation {
            v.range(&format!("variations[{k}].pore_saturation"), x, 0.0, 1.0);
        }
        if let Some(x) = self.feed_median_diameter_m {
            v.open_range(&format!("variations[{k}].feed_median_diameter_m"), x, 0.0, 0.1);
        }
        if self.name.is_empty() {
            v.push(format!("variations[{k}].name"), "must name the variation");
        }
    }
}

impl Default for ErrorVsRuntimeParams {
    fn default() -> Self {
        Self {
            base: CoupledParams::default(),
            modes: vec![RefreshMode::Off, RefreshMode::Drift],
            variant_mode: RefreshMode::Off,
            table_grid_ratios: vec![],
            pbm_grid_ratios: vec![],
            rtols: vec![],
            explicit: true,
            explicit_max_steps: 20_000,
            variations: vec![],
            reference_seeds: vec![],
        }
    }
}

impl ErrorVsRuntimeParams {
    pub fn validate(&self) -> Result<(), Vec<ConfigIssue>> {
        let mut issues = crate::core::validate::prefixed("base.", self.base.validate());
        let mut v = Validator::new();
        for (k, r) in self.table_grid_ratios.iter().enumerate() {
            v.open_range(&format!("table_grid_ratios[{k}]"), *r, 1.0, 10.0);
        }
        for (k, r) in self.pbm_grid_ratios.iter().enumerate() {
            v.open_range(&format!("pbm_grid_ratios[{k}]"), *r, 1.0, 10.0);
        }
        for (k, r) in self.rtols.iter().enumerate() {
            v.range(&format!("rtols[{k}]"), *r, 1e-14, 0.1);
        }
        v.count("explicit_max_steps", self.explicit_max_steps, 10, 100_000_000);
        for (k, x) in self.variations.iter().enumerate() {
            x.validate_into(k, &mut v);
        }
        if self.reference_seeds.len() > 20 {
            v.push(
                "reference_seeds",
                format!("at most 20 seeds, got {}", self.reference_seeds.len()),
            );
        }
        for (k, s) in self.reference_seeds.iter().enumerate() {
            if self.reference_seeds[..k].contains(s) {
                v.push(format!("reference_seeds[{k}]"), format!("seed {s} is listed twice"));
            }
        }
        let n = self.modes.len()
            + self.table_grid_ratios.len()
            + self.pbm_grid_ratios.len()
            + self.rtols.len()
            + self.variations.len();
        v.count("modes", n as u64 + u64::from(self.explicit), 1, 100);
        if self.base.refresh.source != RefreshSource::Dem {
            v.push(
                "base.refresh.source",
                "must be \"dem\": the coupled reference re-runs the DEM (library refreshes are a variant of their own \
                 when a merge_tables input is present)",
            );
        }
        if let Err(e) = v.finish() {
            issues.extend(e);
        }
        if issues.is_empty() { Ok(()) } else { Err(issues) }
    }
}

impl CacheKey for ErrorVsRuntimeParams {
    fn hash_into(&self, h: &mut KeyHasher) {
        let Self {
            base,
            modes,
            variant_mode,
            table_grid_ratios,
            pbm_grid_ratios,
            rtols,
            explicit,
            explicit_max_steps,
            variations,
            reference_seeds,
        } = self;
        base.hash_into(h);
        h.field("modes", modes)
            .field("variant_mode", variant_mode)
            .field("table_grid_ratios", table_grid_ratios)
            .field("pbm_grid_ratios", pbm_grid_ratios)
            .field("rtols", rtols)
            .field("explicit", explicit)
            .field("explicit_max_steps", explicit_max_steps)
            .field("variations", variations);
        if !reference_seeds.is_empty() {
            h.field("reference_seeds", reference_seeds);
        }
    }
}

/// One run of the study: its name, what it changes and its configuration.
#[derive(Debug, Clone)]
pub struct Variant {
    pub name: String,
    /// reference | reference_seed | mode | table_grid | pbm_grid | rtol | explicit | variation | library |
    /// library_refresh | replica
    pub factor: &'static str,
    pub params: CoupledParams,
    /// Kernel-table grid ratio (`None`: the input's table).
    pub table_ratio: Option<f64>,
    /// Whether and how the run uses the `merge_tables` library input.
    pub library: LibraryUse,
    /// Seed of the refresh DEM runs (`None`: the input DEM's).
    pub dem_seed: Option<u64>,
    /// Screw speed of every DEM run × this ([`Variation::screw_speed_factor`]; 1 for all but such variations).
    pub screw_speed_factor: f64,
}

/// `dem` with its screw speed × `factor`: the shear rate of a sheared box (`γ̇` or `γ*`, which is proportional to
/// it) or the screw speed of the kneading zone.
pub fn with_screw_speed(dem: &crate::dem::DemConfig, factor: f64) -> crate::dem::DemConfig {
    use crate::dem::{SceneConfig, ShearRate};
    let mut d = dem.clone();
    match &mut d.scene {
        SceneConfig::ShearBox(b) => match &mut b.shear {
            ShearRate::Rate { per_s } => *per_s *= factor,
            ShearRate::GammaStar { gamma_star } => *gamma_star *= factor,
        },
        SceneConfig::KneadingZone(k) => k.screw_speed_rpm *= factor,
    }
    d
}

/// How a run uses the `merge_tables` library input.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LibraryUse {
    /// Not at all: the input table (and, for references, DEM refreshes).
    None,
    /// Table-only on the pooled library table (`refresh.mode = off`).
    Pooled,
    /// At every check a table built from the library for the population a DEM refresh would sample
    /// ([`crate::coupling::library`]); no DEM runs.
    Environment,
}

/// Number of cells of ratio `r` that cover `n0` cells of ratio `r0` (same lower edge).
pub fn cells_covering(n0: usize, r0: f64, r: f64) -> usize {
    ((n0 as f64 * r0.ln() / r.ln()) - 1e-9).ceil().max(1.0) as usize
}

/// After a `reference` variant (the last of `v`): its coupled runs at `p.reference_seeds` (factor
/// `reference_seed`), which with it make up the seed-mean reference.
fn push_reference_seeds(p: &ErrorVsRuntimeParams, v: &mut Vec<Variant>) {
    let Some(r) = v.last().cloned() else { return };
    for &seed in &p.reference_seeds {
        v.push(Variant {
            name: format!("{}, refresh DEM seed {seed}", r.name),
            factor: "reference_seed",
            dem_seed: Some(seed),
            ..r.clone()
        });
    }
}

/// The reference and every variant of `p`, in the order they are run (`library`: a `merge_tables` input exists).
pub fn variants(p: &ErrorVsRuntimeParams, library: bool) -> Vec<Variant> {
    let with_mode = |m: RefreshMode| {
        let mut c = p.base.clone();
        c.refresh.mode = m;
        c
    };
    let mut v = vec![Variant {
        name: "reference (fixed_interval)".into(),
        factor: "reference",
        params: with_mode(RefreshMode::FixedInterval),
        table_ratio: None,
        library: LibraryUse::None,
        dem_seed: None,
        screw_speed_factor: 1.0,
    }];
    // The first reference's seeds only when runs other than the variations are judged against it.
    let judged = p.modes.len() + p.table_grid_ratios.len() + p.pbm_grid_ratios.len() + p.rtols.len();
    if judged > 0 || p.explicit {
        push_reference_seeds(p, &mut v);
    }
    for &m in &p.modes {
        v.push(Variant {
            name: format!("mode {}", mode_name(m)),
            factor: "mode",
            params: with_mode(m),
            table_ratio: None,
            library: LibraryUse::None,
            dem_seed: None,
            screw_speed_factor: 1.0,
        });
    }
    let vm = mode_name(p.variant_mode);
    for &r in &p.table_grid_ratios {
        v.push(Variant {
            name: format!("{vm}, table ratio {r:.3}"),
            factor: "table_grid",
            params: with_mode(p.variant_mode),
            table_ratio: Some(r),
            library: LibraryUse::None,
            dem_seed: None,
            screw_speed_factor: 1.0,
        });
    }
    for &r in &p.pbm_grid_ratios {
        let mut c = with_mode(p.variant_mode);
        let g = &mut c.pbm.grid;
        g.n_size = cells_covering(g.n_size, g.ratio, r);
        g.ratio = r;
        v.push(Variant {
            name: format!("{vm}, PBM ratio {r:.3} ({} cells)", g.n_size),
            factor: "pbm_grid",
            params: c,
            table_ratio: None,
            library: LibraryUse::None,
            dem_seed: None,
            screw_speed_factor: 1.0,
        });
    }
    for &tol in &p.rtols {
        let mut c = with_mode(p.variant_mode);
        c.pbm.solver.rtol = tol;
        v.push(Variant {
            name: format!("{vm}, rtol {tol:.0e}"),
            factor: "rtol",
            params: c,
            table_ratio: None,
            library: LibraryUse::None,
            dem_seed: None,
            screw_speed_factor: 1.0,
        });
    }
    if p.explicit {
        let mut c = with_mode(p.variant_mode);
        c.pbm.solver.method = Method::ExplicitRk23;
        c.pbm.solver.max_steps = p.explicit_max_steps;
        v.push(Variant {
            name: format!("{vm}, explicit RK23"),
            factor: "explicit",
            params: c,
            table_ratio: None,
            library: LibraryUse::None,
            dem_seed: None,
            screw_speed_factor: 1.0,
        });
    }
    for x in &p.variations {
        let varied = x.apply(&p.base);
        let with = |m: RefreshMode| {
            let mut c = varied.clone();
            c.refresh.mode = m;
            c.refresh.allow_extrapolation = true;
            c
        };
        // A replica is the variation's coupled reference only (another DEM seed); a variation also runs
        // table-only below.
        let factor = if x.replica { "replica" } else { "reference" };
        v.push(Variant {
            name: format!("{factor}: {}", x.name),
            factor,
            params: {
                let mut c = with(RefreshMode::FixedInterval);
                c.refresh.allow_extrapolation = p.base.refresh.allow_extrapolation;
                c
            },
            table_ratio: None,
            library: LibraryUse::None,
            dem_seed: x.dem_seed,
            screw_speed_factor: x.screw_speed_factor,
        });
        if x.replica {
            continue;
        }
        push_reference_seeds(p, &mut v);
        v.push(Variant {
            name: format!("off, input table: {}", x.name),
            factor: "variation",
            params: with(RefreshMode::Off),
            table_ratio: None,
            library: LibraryUse::None,
            dem_seed: None,
            screw_speed_factor: x.screw_speed_factor,
        });
        if library {
            v.push(Variant {
                name: format!("off, library: {}", x.name),
                factor: "library",
                params: with(RefreshMode::Off),
                table_ratio: None,
                library: LibraryUse::Pooled,
                dem_seed: x.dem_seed,
                screw_speed_factor: x.screw_speed_factor,
            });
            v.push(Variant {
                name: format!("library refresh: {}", x.name),
                factor: "library_refresh",
                params: {
                    let mut c = with(RefreshMode::FixedInterval);
                    c.refresh.source = RefreshSource::Library;
                    c
                },
                table_ratio: None,
                library: LibraryUse::Environment,
                dem_seed: x.dem_seed,
                screw_speed_factor: x.screw_speed_factor,
            });
        }
    }
    v
}

#[cfg(test)]
#[path = "tests_variants.rs"]
mod tests;
