//! Engine comparison (the `engine_comparison` stage): side-by-side validation of the embedded DEM against an external engine on the same
//! scene (issue 10). Inputs: two `dem` stages, the first with `engine = "embedded"`, the second external. From
//! their `collision_events` and `dem_observables` it computes, per quantity, the granflow value, the external
//! value and their ratio external/granflow, and flags |ratio − 1| ≤ `tolerance`:
//! collision frequency per particle f = 2 C/(N T) (C contacts ended, T the run time), mean coordination number
//! and granular temperature (time averages over the rows after t = 0), and the normal impact-velocity
//! distribution (mean and 10/50/90 % quantiles of v_n_first over ended contacts), plus diagnostics (contact
//! duration, maximum overlap, shear stress σ_xz). For a kneading-zone scene (inputs with `dem_elements`) the
//! particle–particle and particle–wall collision frequencies and impact speeds are compared separately, and per
//! screw element the collision frequency per particle (validated) and the mean particle count and axial velocity
//! (diagnostics: the net axial velocity of a short run is a small difference of large fluctuations).
use crate::core::hash::{CacheKey, KeyHasher};
use crate::core::schema::{DType::*, TableSchema, col};
use crate::core::validate::{ConfigIssue, Validator};
use crate::io::{Column, IoError, TableData};
use serde::{Deserialize, Serialize};

/// Why two runs cannot be compared.
#[derive(Debug, thiserror::Error)]
pub enum ComparisonError {
    #[error(transparent)]
    Table(#[from] IoError),
    #[error("the two runs are not the same scene (their statistics differ in kind or elements)")]
    DifferentScenes,
}

pub static ENGINE_COMPARISON: TableSchema = TableSchema {
    name: "engine_comparison",
    version: 1,
    description: "The same DEM scene in granflow's embedded engine and in an external engine, quantity by quantity.",
    columns: &[
        col("quantity", Utf8, "", "compared quantity"),
        col("unit", Utf8, "", "unit of the two values"),
        col("granflow", Float64, "", "value from granflow's embedded engine"),
        col("external", Float64, "", "value from the external engine"),
        col("ratio", Float64, "1", "external / granflow"),
        col(
            "within_tolerance",
            Boolean,
            "",
            "|ratio − 1| ≤ tolerance (always true for diagnostics)",
        ),
    ],
};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EngineComparisonParams {
    /// Allowed relative difference |ratio − 1| for the validated quantities. Default 0.05.
    pub tolerance: f64,
}

impl Default for EngineComparisonParams {
    fn default() -> Self {
        Self { tolerance: 0.05 }
    }
}

impl EngineComparisonParams {
    pub fn validate(&self) -> Result<(), Vec<ConfigIssue>> {
        let mut v = Validator::new();
        v.range("tolerance", self.tolerance, 0.0, 10.0);
        v.finish()
    }
}

impl CacheKey for EngineComparisonParams {
    fn hash_into(&self, h: &mut KeyHasher) {
        let Self { tolerance } = self;
        h.field("tolerance", tolerance);
    }
}

/// The tables of one DEM run (`dem_elements` for kneading-zone runs).
#[derive(Debug, Clone)]
pub struct RunTables {
    pub events: TableData,
    pub observables: TableData,
    pub elements: Option<TableData>,
    /// Simulated time of the run (s), from the DEM stage's statistics; `None`: the last observation time. The
    /// external engines write observation rows at multiples of their dump interval, so their last row can fall
    /// short of the run's end while events are counted to the end.
    pub duration_s: Option<f64>,
}

/// One compared quantity.
#[derive(Debug, Clone, PartialEq)]
pub struct Quantity {
    pub name: String,
    pub unit: &'static str,
    pub granflow: f64,
    pub external: f64,
    /// Validated (false: diagnostic only).
    pub validated: bool,
}

impl Quantity {
    pub fn ratio(&self) -> f64 {
        self.external / self.granflow
    }
}

/// A column the comparison needs is missing or of another type.
fn missing(t: &TableData, name: &str, dtype: &str) -> IoError {
    IoError::InvalidData {
        table: t.schema.name,
        column: name.to_string(),
        problem: format!("is missing or not {dtype}"),
    }
}

fn f64s<'a>(t: &'a TableData, name: &str) -> Result<&'a [f64], IoError> {
    t.col(name)
        .and_then(Column::as_f64)
        .ok_or_else(|| missing(t, name, "Float64"))
}

/// Linear-interpolation quantile of sorted data.
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let x = q.clamp(0.0, 1.0) * (sorted.len() - 1) as f64;
    let (lo, hi) = (x.floor() as usize, x.ceil() as usize);
    sorted[lo] + (sorted[hi] - sorted[lo]) * (x - lo as f64)
}

fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        f64::NAN
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

/// One statistic: name, unit, value, validated (false: diagnostic).
pub type Stat = (String, &'static str, f64, bool);

/// The statistics of one run, in table order: the shear-box set, or for a kneading-zone run (one with
/// `dem_elements`) particle–particle and particle–wall collision frequencies and impact-speed quantiles
/// separately, and per screw element the collision frequency and mean axial velocity.
pub fn statistics(r: &RunTables) -> Result<Vec<Stat>, IoError> {
    let open = r
        .events
        .col("open_at_end")
        .and_then(Column::as_bool)
        .ok_or_else(|| missing(&r.events, "open_at_end", "Boolean"))?;
    let wall = r
        .events
        .col("wall")
        .and_then(Column::as_bool)
        .ok_or_else(|| missing(&r.events, "wall", "Boolean"))?;
    let kneading = r.elements.is_some();
    let ended: Vec<usize> = (0..open.len()).filter(|&k| !open[k]).collect();
    let of = |w: bool| -> Vec<usize> { ended.iter().copied().filter(|&k| wall[k] == w).collect() };
    let (pairs, walls) = if kneading {
        (of(false), of(true))
    } else {
        (ended.clone(), vec![])
    };
    let pick = |name: &str, rows: &[usize]| -> Result<Vec<f64>, IoError> {
        let c = f64s(&r.events, name)?;
        let mut v: Vec<f64> = rows.iter().map(|&k| c[k]).collect();
        v.sort_by(f64::total_cmp);
        Ok(v)
    };
    let time = f64s(&r.observables, "time_s")?;
    let duration = r.duration_s.unwrap_or_else(|| time.iter().copied().fold(0.0, f64::max));
    let n = r
        .observables
        .col("particles")
        .and_then(Column::as_u64)
        .and_then(|p| p.first().copied())
        .ok_or_else(|| missing(&r.observables, "particles", "UInt64"))? as f64;
    let later = |name: &str| -> Result<f64, IoError> {
        let c = f64s(&r.observables, name)?;
        Ok(mean(
            &(0..c.len())
                .filter(|&k| time[k] > 0.0)
                .map(|k| c[k])
                .collect::<Vec<_>>(),
        ))
    };
    let s = |name: &str, unit: &'static str, v: f64, validated: bool| (name.to_string(), unit, v, validated);
    let vn = pick("v_n_first_m_s", &pairs)?;
    let prefix = if kneading { "pp_" } else { "" };
    let mut out = vec![
        s(
            &format!("{prefix}collision_frequency_per_particle"),
            "1/s",
            2.0 * pairs.len() as f64 / (n * duration),
            true,
        ),
        s("mean_coordination_number", "1", later("coordination_number")?, true),
        s(
            "mean_granular_temperature",
            "m2/s2",
            later("granular_temperature_m2_s2")?,
            true,
        ),
        s(&format!("{prefix}v_n_first_mean"), "m/s", mean(&vn), true),
        s(&format!("{prefix}v_n_first_p10"), "m/s", quantile(&vn, 0.1), true),
        s(&format!("{prefix}v_n_first_p50"), "m/s", quantile(&vn, 0.5), true),
        s(&format!("{prefix}v_n_first_p90"), "m/s", quantile(&vn, 0.9), true),
    ];
    if let Some(el) = &r.elements {
        let vw = pick("v_n_first_m_s", &walls)?;
        out.extend([
            s(
                "wall_collision_frequency_per_particle",
                "1/s",
                walls.len() as f64 / (n * duration),
                true,
            ),
            s("wall_v_n_first_mean", "m/s", mean(&vw), true),
            s("wall_v_n_first_p50", "m/s", quantile(&vw, 0.5), true),
            s("wall_v_n_first_p90", "m/s", quantile(&vw, 0.9), true),
        ]);
        let kind = el
            .col("kind")
            .and_then(Column::as_str)
            .ok_or_else(|| missing(el, "kind", "Utf8"))?;
        let freq = f64s(el, "pp_collision_frequency_per_s")?;
        let vz = f64s(el, "mean_axial_velocity_m_s")?;
        let np = f64s(el, "mean_particles")?;
        for e in 0..kind.len() {
            let tag = format!("element_{e}_{}", kind[e]);
            out.extend([
                s(&format!("{tag}_pp_collision_frequency"), "1/s", freq[e], true),
                s(&format!("{tag}_mean_particles"), "1", np[e], false),
                s(&format!("{tag}_mean_axial_velocity"), "m/s", vz[e], false),
            ]);
        }
    }
    out.extend([
        s("contacts_ended", "1", pairs.len() as f64, false),
        s("mean_contact_duration", "s", mean(&pick("duration_s", &pairs)?), false),
        s("mean_max_overlap", "m", mean(&pick("max_overlap_m", &pairs)?), false),
        s("mean_shear_stress_xz", "Pa", later("stress_xz_pa")?, false),
    ]);
    Ok(out)
}

/// Compares two runs quantity by quantity.
pub fn compare(granflow: &RunTables, external: &RunTables) -> Result<Vec<Quantity>, ComparisonError> {
    let a = statistics(granflow)?;
    let b = statistics(external)?;
    if a.len() != b.len() || a.iter().zip(&b).any(|(x, y)| x.0 != y.0) {
        return Err(ComparisonError::DifferentScenes);
    }
    Ok(a.into_iter()
        .zip(b)
        .map(|((name, unit, g, validated), (_, _, e, _))| Quantity {
            name,
            unit,
            granflow: g,
            external: e,
            validated,
        })
        .collect())
}

/// The `engine_comparison` table.
pub fn to_table(q: &[Quantity], tolerance: f64) -> TableData {
    TableData::named(
        &ENGINE_COMPARISON,
        vec![
            ("quantity", Column::Str(q.iter().map(|x| x.name.to_string()).collect())),
            ("unit", Column::Str(q.iter().map(|x| x.unit.to_string()).collect())),
            ("granflow", Column::F64(q.iter().map(|x| x.granflow).collect())),
            ("external", Column::F64(q.iter().map(|x| x.external).collect())),
            ("ratio", Column::F64(q.iter().map(Quantity::ratio).collect())),
            (
                "within_tolerance",
                Column::Bool(
                    q.iter()
                        .map(|x| !x.validated || (x.ratio() - 1.0).abs() <= tolerance)
                        .collect(),
                ),
            ),
        ],
    )
    .expect("the writer names every schema column once")
}
