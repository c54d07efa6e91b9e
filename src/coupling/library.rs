//! A kernel-table library with an environment axis: the tables of a designed set of sheared-box DEM runs, each
//! tagged with the population it was measured in, turned into a table for any other population without a DEM run.
//!
//! **Why an environment axis.** In a dense sheared box the collision coefficient of one class pair is not a
//! property of the pair alone: the granular temperature, and with it every relative speed, is set by the whole
//! population. Kinetic theory gives `C_ab = g_ab π σ_ab² ⟨|u_ab|⟩` with fluctuation speeds that scale with
//! `γ̇ d` of the granules that carry the momentum (Lun et al. 1984; Savage & Jeffrey 1981). The library's own
//! runs show it: pair (0.45, 0.45 mm) has `C` = 2.6e-8, 5.6e-8 and 1.4e-7 m³/s among granules of
//! `d43` (mass-weighted) = 0.64, 1.11 and 2.54 mm, and its median impact speed 0.08, 0.10 and 0.16 m/s. The surface liquid acts
//! through the restitution (wetter granules dissipate more) and the bridges. Pooling such runs (the plain
//! [`crate::tables::merge`]) averages over environments; a refresh DEM measures one.
//!
//! **Model.** The environment of a population is its Sauter mean diameter `d32 = Σ N d³ / Σ N d²` (envelope
//! diameters), its mass-weighted surface-liquid film
//! `h/d = Σ N l / Σ N π d³` (a film of thickness `h` on a sphere holds `π d² h`), and whether its granules carry
//! surface liquid (wet and dry runs are separate groups: bridges change `C` several-fold, `model.md` §3.1).
//! `d32` because at a fixed solid fraction `φ` the collision cross-section per unit volume of a polydisperse
//! packing is its specific surface `6 φ / d32`, so the mean free path, and with it the fluctuation speed
//! `~ γ̇ λ`, scales with `d32 / φ` (the Sauter mean is the representative diameter of polydisperse beds, e.g.
//! in the Ergun equation). Measured on the quickstart library (session of 2026-12-24): against the study's 54
//! refresh DEMs for their own populations, the library's `C` is 0.984× theirs with `d32`, against 1.044× with
//! `d43`, 0.943× with `d30` and 0.891× with the number mean `d10` (the refresh samples carry more fines than the
//! designed runs of the same `d43`); leave-one-out on the library's own runs cannot tell the four apart
//! (0.966–0.971). The third coordinate is the box's shear rate `γ̇`, which in a twin-screw granulator scales with
//! the screw speed: in a rate-independent (inertial) granular flow every relative velocity scales with `γ̇ d`, so
//! `C ∝ γ̇` and impact speeds `∝ γ̇` (Bagnold 1954); soft contacts, viscous bridges and capillary forces break
//! that scaling, so a library with runs at several shear rates fits both exponents, and one measured at a single
//! shear rate uses Bagnold's (1, 1) and says so in the table's provenance (`library_shear_exponents`). With
//! coordinates `x = (ln(d32 / 1 mm), ln(h/d), ln(γ̇ / 100 s⁻¹))` (the film coordinate 0 in the dry group), within a group
//! `C_ab,r = K_ab exp(k_C · x_r)` and every impact speed scales as `exp(k_u · x_r)`:
//! - `k_C` maximises the Poisson likelihood of `n_ab,r ~ Poisson(K_ab exp(k · x_r) E_ab,r)` with `K_ab` profiled
//!   out (`K_ab = Σ_r n_ab,r / Σ_r E_ab,r exp(k · x_r)`); the profile log-likelihood is concave in `k`, maximised
//!   coordinate-wise by golden-section search; standard errors come from the observed information;
//! - `k_u` is the count-weighted within-class least-squares fit of `ln(median impact speed)` on `x_r`.
//!
//! A coordinate without spread in any group (one film, one `d32`) keeps exponent 0 (the shear rate: Bagnold's).
//! The fits are in [`super::library_fit`].
//!
//! **A table for a population** ([`Library::table_for`]): each run of the population's group at the shear rates
//! that bracket the population's (the same shear rate when the library has it) is rescaled to the
//! population's environment (exposures × `exp(k_C · (x_r − x))`, speed quantiles × `exp(k_u · (x − x_r))`) and
//! the rescaled tables are pooled as in [`crate::tables::merge`] (counts over rescaled exposures, Garwood intervals of the
//! pooled counts). Impact frequencies per particle follow from the pooled coefficients and the population's own
//! number densities, `f_a = Σ_b C_ab n_b` (the identity of the table's definitions, [`crate::tables`] module docs; `C`
//! from the surrogate where a pair is not covered), so a population with more fines gives a large granule more
//! impacts.
//!
//! **Refreshes from the library** ([`LibrarySource`], `refresh.source = "library"`): a refresh's sampled DEM
//! configuration is answered with [`Library::table_for`] its population (environment, class number densities at
//! the box's fill), so a coupled run needs no DEM at all once the library exists.
pub use super::library_fit::N_COORDS;
use super::library_fit::{FitRun, active_coords, dot, fit_coeff_exponents, fit_speed_exponents};
use super::{CouplingError, DemState, Rebuilt, TableSource};
use crate::dem::{DemConfig, SceneConfig};
use crate::tables::config::SurrogateSpec;
use crate::tables::merge::merge;
use crate::tables::{KernelTable, TableError};

/// Reference diameter of the environment coordinate `ln(d32 / D_REF)` (m); only conditions the numbers.
const D_REF_M: f64 = 1.0e-3;
/// Reference shear rate of the coordinate `ln(γ̇ / G_REF)` (1/s): the quickstart box's, so that a library measured
/// at one shear rate has the coordinate 0 throughout.
const G_REF_PER_S: f64 = 100.0;
/// Exponents of the shear rate, `(C, impact speed)`, where the library does not span shear rates: Bagnold scaling
/// of a rate-independent granular flow (every relative velocity ∝ γ̇ d, so `C ∝ σ² ⟨|u|⟩ ∝ γ̇`; Bagnold 1954,
/// Lun et al. 1984).
const BAGNOLD_SHEAR_EXPONENTS: (f64, f64) = (1.0, 1.0);

/// The population a table was measured in (or is wanted for).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Environment {
    /// Sauter mean envelope diameter `d32 = Σ N d³ / Σ N d²` (m).
    pub d32_m: f64,
    /// Mass-weighted surface-liquid film `h/d = Σ N l / Σ N π d³` (0 dry).
    pub film: f64,
    /// The granules carry surface liquid (liquid bridges form).
    pub wet: bool,
    /// Shear rate of the sheared box `γ̇` (1/s); in a twin-screw granulator it scales with the screw speed.
    pub shear_per_s: f64,
}

impl Environment {
    /// The environment of `(envelope diameter m, number or number fraction, surface liquid m³)` entries sheared
    /// at `shear_per_s`.
    pub fn of(population: impl IntoIterator<Item = (f64, f64, f64)>, shear_per_s: f64) -> Self {
        let (mut m3, mut m2, mut liquid) = (0.0, 0.0, 0.0);
        for (d, n, l) in population {
            m3 += n * d.powi(3);
            m2 += n * d.powi(2);
            liquid += n * l;
        }
        Self {
            d32_m: if m2 > 0.0 { m3 / m2 } else { f64::NAN },
            film: if m3 > 0.0 {
                liquid / (std::f64::consts::PI * m3)
            } else {
                0.0
            },
            wet: liquid > 0.0,
            shear_per_s,
        }
    }
    /// `(ln(d32 / D_REF), ln(h/d), ln(γ̇ / G_REF))`, the film coordinate 0 when dry.
    fn coords(&self) -> [f64; N_COORDS] {
        [
            (self.d32_m / D_REF_M).ln(),
            if self.wet && self.film > 0.0 {
                self.film.ln()
            } else {
                0.0
            },
            (self.shear_per_s / G_REF_PER_S).ln(),
        ]
    }
}

/// One run of the library: its table and the population it was measured in.
#[derive(Debug, Clone)]
pub struct LibraryRun {
    pub name: String,
    pub table: KernelTable,
    pub env: Environment,
    /// Class number densities of the run's own population (for its leave-one-out check).
    pub densities: Vec<ClassDensity>,
    /// Store key of its DEM run (empty when the run was not read from a store).
    pub dem_key: String,
}

/// Granules of the population a table is wanted for: solid volume (m³), porosity and number per m³ of the
/// (DEM-equivalent) box, per class of the population.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClassDensity {
    pub solid_volume_m3: f64,
    pub porosity: f64,
    pub number_per_m3: f64,
}

/// The fitted library (see the module docs).
#[derive(Debug, Clone)]
pub struct Library {
    runs: Vec<LibraryRun>,
    /// `k_C` over `(ln d32, ln h/d, ln γ̇)`: `C_ab ∝ d32^k₀ (h/d)^k₁ γ̇^k₂` within a group.
    pub coeff_exponents: [f64; N_COORDS],
    /// Standard errors of `k_C` from the observed Poisson information (NaN where a coordinate has no spread).
    pub coeff_exponents_se: [f64; N_COORDS],
    /// `k_u`: impact speeds `∝ d32^k₀ (h/d)^k₁ γ̇^k₂` within a group.
    pub speed_exponents: [f64; N_COORDS],
    /// The shear exponents were fitted (the runs span shear rates); otherwise they are Bagnold's (1, 1).
    pub shear_fitted: bool,
    min_count: u64,
    confidence: f64,
    surrogate: SurrogateSpec,
}

impl Library {
    /// Fits the exponents over `runs` (one class grid); `min_count`, `confidence` and `surrogate` as in the
    /// aggregation and [`crate::tables::merge`].
    pub fn new(
        runs: Vec<LibraryRun>,
        min_count: u64,
        confidence: f64,
        surrogate: SurrogateSpec,
    ) -> Result<Self, TableError> {
        // Refused here rather than at the first table (the merge would refuse it too).
        let first = runs.first().ok_or(TableError::NothingToMerge)?;
        if let Some(k) = runs.iter().position(|r| r.table.grid != first.table.grid) {
            return Err(TableError::GridMismatch { table: k });
        }
        let fit: Vec<FitRun> = (runs.iter())
            .map(|r| FitRun {
                wet: r.env.wet,
                x: r.env.coords(),
                table: &r.table,
            })
            .collect();
        let active = active_coords(&fit);
        let (mut coeff_exponents, coeff_exponents_se) = fit_coeff_exponents(&fit, active);
        let (mut speed_exponents, speed_fitted) = fit_speed_exponents(&fit, active, min_count);
        // Fitted only where both fits resolve the shear rate (not collinear with d32 or film over the runs).
        let shear_fitted = active[2] && speed_fitted[2] && coeff_exponents_se[2].is_finite();
        if !shear_fitted {
            (coeff_exponents[2], speed_exponents[2]) = BAGNOLD_SHEAR_EXPONENTS;
        }
        Ok(Self {
            runs,
            coeff_exponents,
            coeff_exponents_se,
            speed_exponents,
            shear_fitted,
            min_count,
            confidence,
            surrogate,
        })
    }

    pub fn runs(&self) -> &[LibraryRun] {
        &self.runs
    }

    /// Leave-one-out cross-validation of run `k`: the library of all the other runs, refitted, gives the table for
    /// run `k`'s own population (environment and class densities), to be held against the table run `k` measured.
    pub fn leave_one_out(&self, k: usize) -> Result<KernelTable, TableError> {
        let run = self.runs.get(k).ok_or(TableError::NothingToMerge)?;
        let others: Vec<LibraryRun> = (self.runs.iter().enumerate())
            .filter(|(j, _)| *j != k)
            .map(|(_, r)| r.clone())
            .collect();
        Library::new(others, self.min_count, self.confidence, self.surrogate)?.table_for(run.env, &run.densities)
    }

    /// The runs a table for `env` is built from: those of its wetness, or all runs when the library has none.
    fn group(&self, wet: bool) -> (Vec<&LibraryRun>, bool) {
        let same: Vec<&LibraryRun> = self.runs.iter().filter(|r| r.env.wet == wet).collect();
        if same.is_empty() {
            (self.runs.iter().collect(), false)
        } else {
            (same, true)
        }
    }

    /// A kernel table for a population of environment `env` and class number densities `densities` (see the
    /// module docs), with provenance naming the runs, the exponents and the environment.
    pub fn table_for(&self, env: Environment, densities: &[ClassDensity]) -> Result<KernelTable, TableError> {
        let (all, matched) = self.group(env.wet);
        let group = bracketing(&all, env.shear_per_s);
        // Without runs of the population's wetness the film coordinates are not comparable: d32 and shear only.
        let keep = |k: [f64; N_COORDS]| if matched { k } else { [k[0], 0.0, k[2]] };
        let (k_c, k_u) = (keep(self.coeff_exponents), keep(self.speed_exponents));
        let x = env.coords();
        let scaled: Vec<KernelTable> = group
            .iter()
            .map(|r| {
                let xr = r.env.coords();
                let d = [0, 1, 2].map(|j| xr[j] - x[j]);
                rescaled(&r.table, dot(k_c, d).exp(), (-dot(k_u, d)).exp())
            })
            .collect();
        let mut t = merge(&scaled, self.min_count, self.confidence, self.surrogate)?;
        // Impact frequencies from the pooled coefficients and the population's own number densities.
        let mut n_of_class = vec![0.0; t.grid.n_classes()];
        for d in densities {
            if let Ok((sz, p)) = t.grid.locate(d.solid_volume_m3, d.porosity) {
                n_of_class[t.grid.class(sz, p)] += d.number_per_m3;
            }
        }
        let volume = t.dem_volume_m3;
        for a in 0..t.classes.len() {
            let f: f64 = (0..t.classes.len())
                .map(|b| {
                    let p = t.pair(a, b);
                    let c = if p.covered {
                        p.collision_coeff_m3_s
                    } else {
                        p.surrogate_coeff_m3_s
                    };
                    c * n_of_class[b]
                })
                .sum();
            let class = &mut t.classes[a];
            class.impact_freq_per_s = f;
            class.particles_mean = n_of_class[a] * volume;
            class.wall_impact_count = 0;
            class.wall_impact_freq_per_s = 0.0;
        }
        let span = |runs: &[&LibraryRun], f: fn(&Environment) -> f64| {
            let lo = runs.iter().map(|r| f(&r.env)).fold(f64::INFINITY, f64::min);
            let hi = runs.iter().map(|r| f(&r.env)).fold(0.0, f64::max);
            lo * (1.0 - 1e-9) <= f(&env) && f(&env) <= hi * (1.0 + 1e-9)
        };
        let inside = span(&group, |e| e.d32_m) && span(&all, |e| e.shear_per_s);
        t.provenance = vec![
            (
                "library_runs".into(),
                group.iter().map(|r| r.name.as_str()).collect::<Vec<_>>().join(","),
            ),
            ("library_env_d32_m".into(), format!("{:e}", env.d32_m)),
            ("library_env_film".into(), format!("{:e}", env.film)),
            ("library_env_wet".into(), env.wet.to_string()),
            ("library_env_shear_per_s".into(), format!("{:e}", env.shear_per_s)),
            ("library_group_matched".into(), matched.to_string()),
            ("library_env_inside_runs".into(), inside.to_string()),
            (
                "library_coeff_exponents".into(),
                format!("{} {} {}", k_c[0], k_c[1], k_c[2]),
            ),
            (
                "library_speed_exponents".into(),
                format!("{} {} {}", k_u[0], k_u[1], k_u[2]),
            ),
            (
                "library_shear_exponents".into(),
                if self.shear_fitted { "fitted" } else { "bagnold" }.into(),
            ),
        ];
        Ok(t)
    }
}

/// The runs of `runs` at the shear rates that bracket `shear_per_s`: the runs at that shear rate if the library
/// has it, else those at the nearest one below and above (one side beyond the library's range).
///
/// Why not all of them, rescaled: the shear exponents are averages over pairs and populations, and pooling
/// rescaled runs of another shear rate moved the library refreshes at the measured one (quickstart library,
/// 2026-12-24: adding twelve runs at 150 1/s to the 32 at 100 1/s moved the feed-0.45 mm run's d50 from 0.9 % to
/// 3.6 % off its reference with `C ∝ γ̇^0.94`, speeds `∝ γ̇^0.69`). The exponents bridge between shear rates only.
fn bracketing<'a>(runs: &[&'a LibraryRun], shear_per_s: f64) -> Vec<&'a LibraryRun> {
    let same = |a: f64, b: f64| (a / b).ln().abs() < 1e-9;
    let below = (runs.iter().map(|r| r.env.shear_per_s))
        .filter(|&g| g <= shear_per_s || same(g, shear_per_s))
        .fold(None, |m: Option<f64>, g| Some(m.map_or(g, |m| m.max(g))));
    let above = (runs.iter().map(|r| r.env.shear_per_s))
        .filter(|&g| g >= shear_per_s || same(g, shear_per_s))
        .fold(None, |m: Option<f64>, g| Some(m.map_or(g, |m| m.min(g))));
    let keep = |g: f64| [below, above].iter().flatten().any(|&l| same(g, l));
    runs.iter().copied().filter(|r| keep(r.env.shear_per_s)).collect()
}

/// `table` measured at `x_r`, rescaled to the environment `x`: exposures × `e = exp(k_C · (x_r − x))` (so `C` /
/// `e`), every speed quantile × `u = exp(k_u · (x − x_r))`, impact frequencies / `e`.
fn rescaled(table: &KernelTable, e: f64, u: f64) -> KernelTable {
    let mut t = table.clone();
    for p in &mut t.pairs {
        p.exposure_s_per_m3 *= e;
        p.collision_coeff_m3_s /= e;
        p.coeff_lo_m3_s /= e;
        p.coeff_hi_m3_s /= e;
        p.speed_quantiles_m_s.iter_mut().for_each(|q| *q *= u);
    }
    for c in &mut t.classes {
        c.impact_freq_per_s /= e;
        c.speed_quantiles_m_s.iter_mut().for_each(|q| *q *= u);
        c.wall_speed_quantiles_m_s.iter_mut().for_each(|q| *q *= u);
    }
    t
}

/// The environment (population and shear rate) and class number densities of the particle population of a
/// sheared-box configuration: number densities `n_i = x_i φ / Σ_j x_j (π/6) d_j³` at the box's solid fraction `φ`.
pub fn population_of(dem: &DemConfig) -> Result<(Environment, Vec<ClassDensity>), CouplingError> {
    let SceneConfig::ShearBox(b) = &dem.scene else {
        return Err(CouplingError::LibraryScene);
    };
    let classes = &dem.particles.classes;
    let sphere = |d: f64| std::f64::consts::PI / 6.0 * d.powi(3);
    let mean_v: f64 = classes.iter().map(|c| c.number_fraction * sphere(c.diameter_m)).sum();
    let total: f64 = classes.iter().map(|c| c.number_fraction).sum();
    if mean_v <= 0.0 || total <= 0.0 {
        return Err(CouplingError::EmptyPopulation);
    }
    let n_tot = b.solid_fraction * total / mean_v;
    let densities = classes
        .iter()
        .map(|c| ClassDensity {
            solid_volume_m3: sphere(c.diameter_m) * (1.0 - c.porosity),
            porosity: c.porosity,
            number_per_m3: n_tot * c.number_fraction / total,
        })
        .collect();
    // The sense of the shear does not matter; its rate does.
    let shear_per_s = crate::dem::setup::shear_rate(dem).abs();
    if !(shear_per_s.is_finite() && shear_per_s > 0.0) {
        return Err(CouplingError::LibraryShear { shear_per_s });
    }
    let env = Environment::of(
        classes.iter().map(|c| (c.diameter_m, c.number_fraction, c.liquid_m3)),
        shear_per_s,
    );
    Ok((env, densities))
}

/// The library's table for the population of `dem`.
pub fn table_of(library: &Library, dem: &DemConfig) -> Result<KernelTable, CouplingError> {
    let (env, densities) = population_of(dem)?;
    Ok(library.table_for(env, &densities)?)
}

/// [`TableSource`] over a [`Library`]: every refresh is a table built from the library for the sampled
/// population; no DEM runs.
pub struct LibrarySource<'a> {
    pub library: &'a Library,
    /// Tables built so far (names the state of each).
    pub built: u32,
}

impl TableSource for LibrarySource<'_> {
    fn rebuild(&mut self, dem: DemConfig, edges: &[f64]) -> Result<Rebuilt, CouplingError> {
        let clock = std::time::Instant::now();
        let (env, _) = population_of(&dem)?;
        let table = table_of(self.library, &dem)?;
        self.built += 1;
        tracing::info!(
            d32_m = env.d32_m,
            wet = env.wet,
            classes = dem.particles.classes.len(),
            inside = table
                .provenance
                .iter()
                .any(|(k, v)| k == "library_env_inside_runs" && v == "true"),
            "library refresh {}",
            self.built
        );
        let wall = clock.elapsed().as_secs_f64();
        let counts: Vec<f64> = dem.particles.classes.iter().map(|c| c.number_fraction).collect();
        Ok(Rebuilt {
            tables: vec![table],
            state: DemState {
                dem_key: format!(
                    "library table {} (d32 {:.3e} m; {})",
                    self.built,
                    env.d32_m,
                    if env.wet { "wet" } else { "dry" }
                ),
                reference: super::refresh::of_dem(&dem.particles.classes, &counts, edges),
                particles: 0,
                axial: Vec::new(),
            },
            particle_steps: 0,
            wall_s: wall,
            build_wall_s: wall,
            reused: false,
        })
    }
}

#[cfg(test)]
#[path = "tests_library.rs"]
pub(crate) mod tests;
