//! Parameters of the S2 study, the cases they expand to and their validation.
use crate::core::hash::{CacheKey, KeyHasher};
use crate::core::validate::{ConfigIssue, Validator};
use crate::dem::liquid::LiquidSupply;
use crate::dem::phase::PreShearOptions;
use crate::dem::{BridgeModel, DemConfig, MikamiBridge, RunLength, SceneConfig, ShearRate, WettingZone};

/// Parameters: the shared base configuration, the sweep lists, the seeds and the start-up.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct S2StudyParams {
    /// Base wet DEM configuration (its `run`, `output_interval_s`, `events`, `seed`, solid fraction, shear rate
    /// and wetting zone are overridden per case).
    pub base: DemConfig,
    /// Run length of every case after wetting, in shear strain γ t. Default 15.
    pub strain: f64,
    /// Output samples per case (after t_0). Default 60.
    pub samples: u32,
    /// Seeds of the packing and thermal noise; every case runs at each. Default 1–5.
    pub seeds: Vec<u64>,
    /// Shear dry before wetting until the collision rate and granular temperature are stationary (then t_0 =
    /// the wetting instant). false: wet the jittered lattice at t = 0 (the earlier, contact-free start).
    pub pre_shear: bool,
    pub pre_shear_options: PreShearOptions,
    /// Shear rate of the base cases (1/s).
    pub shear_rate_per_s: f64,
    /// Factor of the "higher shear" runs (S2 gives no value). Default 2.
    pub high_shear_factor: f64,
    /// Regime map: shear rates run at the reference φ, Q_lod and WZ (1/s). Empty: no map.
    pub shear_rate_sweep: Vec<f64>,
    /// Strain of the regime-map runs that are not also sweep cases. Default 6.
    pub shear_rate_sweep_strain: f64,
    pub reference_solid_fraction: f64,
    pub reference_loading: f64,
    pub reference_width_dp: f64,
    /// Axis normal to the wetting slab (0 = x, the shear gradient; 2 = z, the flow).
    pub wetting_zone_axis: usize,
    /// One-off wetting (`"once"`) or a zone held at its liquid content (`"source"`).
    pub supply: LiquidSupply,
    /// Other readings of S2's wetting zone (axis, supply) run on the WZ sweep, whose trends T9–T11 they decide.
    pub alternative_readings: Vec<Reading>,
    /// Which sweeps run (default all four); the alternative readings run whenever they are listed.
    pub sweeps: Vec<SweepKind>,
    pub solid_fractions: Vec<f64>,
    pub liquid_loadings: Vec<f64>,
    /// Widths at constant total liquid: Q_lod = reference_loading · reference_width_dp / WZ.
    pub wetting_zone_widths_dp: Vec<f64>,
}

/// A sweep of the study.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SweepKind {
    /// φ at the reference loading (T1–T4).
    SolidFraction,
    /// Q_lod at the reference φ, at the base and the higher shear rate (T5–T8).
    LiquidLoading,
    /// WZ at constant total liquid (T9–T11).
    WettingZone,
    /// The regime map over `shear_rate_sweep`.
    ShearRate,
}

/// One reading of S2's wetting zone.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Reading {
    /// Axis normal to the slab (0 = x, 1 = y, 2 = z).
    pub axis: usize,
    pub supply: LiquidSupply,
}

impl Reading {
    pub fn label(&self) -> String {
        let axis = ["x (shear gradient)", "y (spanwise)", "z (flow)"]
            .get(self.axis)
            .copied()
            .unwrap_or("?");
        let supply = match self.supply {
            LiquidSupply::Once => "one-off wetting",
            LiquidSupply::Source => "source",
        };
        format!("slab normal to {axis}, {supply}")
    }
}

impl Default for S2StudyParams {
    fn default() -> Self {
        let mut base = DemConfig {
            events: false,
            ..DemConfig::default()
        };
        base.liquid.bridge = BridgeModel::Mikami(MikamiBridge::default());
        Self {
            base,
            strain: 15.0,
            samples: 60,
            seeds: vec![1, 2, 3, 4, 5],
            pre_shear: true,
            pre_shear_options: PreShearOptions::default(),
            shear_rate_per_s: 100.0,
            high_shear_factor: 2.0,
            shear_rate_sweep: vec![],
            shear_rate_sweep_strain: 6.0,
            reference_solid_fraction: 0.4,
            reference_loading: 7.5e-4,
            reference_width_dp: 2.0,
            wetting_zone_axis: 0,
            supply: LiquidSupply::Once,
            alternative_readings: vec![],
            sweeps: vec![
                SweepKind::SolidFraction,
                SweepKind::LiquidLoading,
                SweepKind::WettingZone,
                SweepKind::ShearRate,
            ],
            solid_fractions: vec![0.3, 0.4, 0.5],
            liquid_loadings: vec![3.75e-4, 7.5e-4, 1.5e-3],
            wetting_zone_widths_dp: vec![2.0, 4.0, 8.0],
        }
    }
}

/// One distinct simulation (run at every seed).
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    pub name: String,
    pub solid_fraction: f64,
    pub loading: f64,
    pub width_dp: f64,
    pub rate: f64,
    pub reading: Reading,
    /// Strain after wetting.
    pub strain: f64,
}

impl Case {
    /// Same physics as `o` up to the run length.
    fn same_state(&self, o: &Case) -> bool {
        (self.solid_fraction, self.loading, self.width_dp, self.rate)
            == (o.solid_fraction, o.loading, o.width_dp, o.rate)
            && self.reading == o.reading
    }
}

/// A sweep: a title and its members (label, index into the cases).
pub type Sweep = (String, Vec<(String, usize)>);

/// Sweep titles, in order: φ, Q_lod (base rate then high shear), WZ, the regime map, then one WZ sweep per
/// alternative reading.
pub const SOLID_FRACTION: &str = "solid_fraction";
pub const LIQUID_LOADING: &str = "liquid_loading";
pub const WETTING_ZONE: &str = "wetting_zone";
pub const SHEAR_RATE: &str = "shear_rate";

impl S2StudyParams {
    pub fn reading(&self) -> Reading {
        Reading {
            axis: self.wetting_zone_axis,
            supply: self.supply,
        }
    }

    /// The distinct cases and the sweeps referring to them.
    pub fn cases(&self) -> (Vec<Case>, Vec<Sweep>) {
        let mut cases: Vec<Case> = Vec::new();
        let mut add = |phi: f64, q: f64, wz: f64, rate: f64, reading: Reading, strain: f64| {
            let tag = if reading == self.reading() {
                String::new()
            } else {
                format!(" axis={} {:?}", reading.axis, reading.supply).to_lowercase()
            };
            let c = Case {
                name: format!("phi={phi} Q={q:e} WZ={wz} rate={rate}{tag}"),
                solid_fraction: phi,
                loading: q,
                width_dp: wz,
                rate,
                reading,
                strain,
            };
            // A shorter run of a state already simulated reuses the longer run.
            match cases.iter().position(|x| x.same_state(&c) && x.strain >= c.strain) {
                Some(k) => k,
                None => {
                    cases.push(c);
                    cases.len() - 1
                }
            }
        };
        let (phi0, q0, w0, g, s, r0) = (
            self.reference_solid_fraction,
            self.reference_loading,
            self.reference_width_dp,
            self.shear_rate_per_s,
            self.strain,
            self.reading(),
        );
        let on = |k: SweepKind| self.sweeps.contains(&k);
        let none: &[f64] = &[];
        let list = |k: SweepKind, l: &'_ [f64]| if on(k) { l.to_vec() } else { none.to_vec() };
        let (phis, qs, wzs, rs) = (
            list(SweepKind::SolidFraction, &self.solid_fractions),
            list(SweepKind::LiquidLoading, &self.liquid_loadings),
            list(SweepKind::WettingZone, &self.wetting_zone_widths_dp),
            list(SweepKind::ShearRate, &self.shear_rate_sweep),
        );
        let phi: Vec<_> = phis
            .iter()
            .map(|&p| (format!("phi = {p}"), add(p, q0, w0, g, r0, s)))
            .collect();
        let mut q: Vec<_> = qs
            .iter()
            .map(|&x| (format!("Q_lod = {x:e}"), add(phi0, x, w0, g, r0, s)))
            .collect();
        let hs: Vec<_> = qs
            .iter()
            .map(|&x| {
                let r = g * self.high_shear_factor;
                (format!("Q_lod = {x:e}, {r} 1/s"), add(phi0, x, w0, r, r0, s))
            })
            .collect();
        q.extend(hs);
        let wz_sweep =
            |reading: Reading, widths: &[f64], add: &mut dyn FnMut(f64, f64, f64, f64, Reading, f64) -> usize| {
                widths
                    .iter()
                    .map(|&w| (format!("WZ = {w} d_p"), add(phi0, q0 * w0 / w, w, g, reading, s)))
                    .collect::<Vec<_>>()
            };
        let wz = wz_sweep(r0, &wzs, &mut add);
        let rates: Vec<_> = rs
            .iter()
            .map(|&r| {
                (
                    format!("{r} 1/s"),
                    add(phi0, q0, w0, r, r0, self.shear_rate_sweep_strain),
                )
            })
            .collect();
        let mut sweeps = vec![
            (SOLID_FRACTION.to_string(), phi),
            (LIQUID_LOADING.to_string(), q),
            (WETTING_ZONE.to_string(), wz),
            (SHEAR_RATE.to_string(), rates),
        ];
        for (k, r) in self.alternative_readings.iter().enumerate() {
            let members = wz_sweep(*r, &self.wetting_zone_widths_dp, &mut add);
            sweeps.push((format!("{WETTING_ZONE}_reading{}", k + 1), members));
        }
        (cases, sweeps)
    }

    /// The DEM configuration of one case at one seed (wetting zone included; a pre-sheared run builds it dry
    /// and wets it later).
    pub fn case_config(&self, c: &Case, seed: u64) -> DemConfig {
        let mut cfg = self.base.clone();
        let SceneConfig::ShearBox(b) = &mut cfg.scene else {
            unreachable!("validate() requires a shear-box base scene")
        };
        b.solid_fraction = c.solid_fraction;
        b.shear = ShearRate::Rate { per_s: c.rate };
        cfg.liquid.wetting_zone = WettingZone::Slab {
            axis: c.reading.axis,
            width_dp: c.width_dp,
            liquid_loading: c.loading,
            supply: c.reading.supply,
        };
        cfg.run = RunLength::Strain { strain: c.strain };
        cfg.output_interval_s = self.sample_interval(c);
        cfg.events = false;
        cfg.seed = seed;
        cfg
    }

    /// The study reduced to the one run of `c` at `seed` (same base, start-up and sampling): the identity of
    /// that run's cached entry.
    pub fn single_run(&self, c: &Case, seed: u64) -> S2StudyParams {
        S2StudyParams {
            base: self.base.clone(),
            strain: c.strain,
            samples: self.samples,
            seeds: vec![seed],
            pre_shear: self.pre_shear,
            pre_shear_options: self.pre_shear_options,
            shear_rate_per_s: c.rate,
            high_shear_factor: 1.0,
            shear_rate_sweep: vec![],
            shear_rate_sweep_strain: c.strain,
            reference_solid_fraction: c.solid_fraction,
            reference_loading: c.loading,
            reference_width_dp: c.width_dp,
            wetting_zone_axis: c.reading.axis,
            supply: c.reading.supply,
            alternative_readings: vec![],
            sweeps: vec![SweepKind::SolidFraction],
            solid_fractions: vec![c.solid_fraction],
            liquid_loadings: vec![c.loading],
            wetting_zone_widths_dp: vec![c.width_dp],
        }
        .with_sample_strain(self.strain / self.samples.max(1) as f64)
    }

    fn with_sample_strain(mut self, per_sample: f64) -> Self {
        // Same sampling interval as the full study: keep strain / samples.
        self.samples = ((self.strain / per_sample).round() as u32).max(1);
        self
    }

    /// Time between samples of a case (s): the study's strain per sample at the case's rate.
    pub fn sample_interval(&self, c: &Case) -> f64 {
        self.strain / c.rate.abs().max(1e-300) / self.samples.max(1) as f64
    }

    pub fn validate(&self) -> Result<(), Vec<ConfigIssue>> {
        let mut v = Validator::new();
        if !matches!(self.base.scene, SceneConfig::ShearBox(_)) {
            v.push(
                "base.scene.kind",
                "the S2 study runs the shear box: must be \"shear_box\"",
            );
        }
        v.range("strain", self.strain, 1e-4, 1e3);
        v.count("samples", self.samples as u64, 3, 10_000);
        v.count("seeds (number of)", self.seeds.len() as u64, 1, 1000);
        let o = &self.pre_shear_options;
        v.range("pre_shear_options.chunk_strain", o.chunk_strain, 1e-3, 100.0);
        v.range("pre_shear_options.min_strain", o.min_strain, 0.0, 1e3);
        v.range(
            "pre_shear_options.max_strain",
            o.max_strain,
            o.min_strain.max(1e-3),
            1e3,
        );
        v.range("pre_shear_options.tolerance", o.tolerance, 1e-4, 1.0);
        v.range("shear_rate_per_s", self.shear_rate_per_s, 1e-3, 1e7);
        v.range("high_shear_factor", self.high_shear_factor, 1.0, 100.0);
        for (k, &r) in self.shear_rate_sweep.iter().enumerate() {
            v.range(&format!("shear_rate_sweep[{k}]"), r, 1e-3, 1e7);
        }
        v.range("shear_rate_sweep_strain", self.shear_rate_sweep_strain, 1e-4, 1e3);
        if self.wetting_zone_axis > 2 {
            v.push(
                "wetting_zone_axis",
                format!("must be 0, 1 or 2, got {}", self.wetting_zone_axis),
            );
        }
        for (k, r) in self.alternative_readings.iter().enumerate() {
            if r.axis > 2 {
                v.push(
                    format!("alternative_readings[{k}].axis"),
                    format!("must be 0, 1 or 2, got {}", r.axis),
                );
            }
        }
        let wz_needed = self.sweeps.contains(&SweepKind::WettingZone) || !self.alternative_readings.is_empty();
        for (name, list, needed) in [
            (
                "solid_fractions",
                &self.solid_fractions,
                self.sweeps.contains(&SweepKind::SolidFraction),
            ),
            (
                "liquid_loadings",
                &self.liquid_loadings,
                self.sweeps.contains(&SweepKind::LiquidLoading),
            ),
            ("wetting_zone_widths_dp", &self.wetting_zone_widths_dp, wz_needed),
        ] {
            if needed && list.len() < 2 {
                v.push(name, format!("must list at least 2 values, got {}", list.len()));
            }
        }
        if !matches!(self.base.liquid.bridge, BridgeModel::Mikami(_)) {
            v.push(
                "base.liquid.bridge",
                "the S2 study needs a liquid-bridge model (model = \"mikami\")",
            );
        }
        let mut issues = match v.finish() {
            Ok(()) => vec![],
            Err(e) => e,
        };
        if let Err(e) = self.base.validate() {
            issues.extend(e.into_iter().map(|i| ConfigIssue {
                path: format!("base.{}", i.path),
                message: i.message,
            }));
        }
        if issues.is_empty() {
            let (cases, _) = self.cases();
            for c in &cases {
                if let Err(e) = self.case_config(c, self.seeds[0]).validate() {
                    issues.extend(e.into_iter().map(|i| ConfigIssue {
                        path: format!("case `{}`: {}", c.name, i.path),
                        message: i.message,
                    }));
                }
            }
        }
        if issues.is_empty() { Ok(()) } else { Err(issues) }
    }
}

impl CacheKey for S2StudyParams {
    fn hash_into(&self, h: &mut KeyHasher) {
        // Every field through serde: the struct is plain data.
        h.field("s2_study_params", self);
    }
}
