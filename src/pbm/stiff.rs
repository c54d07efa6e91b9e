//! The stiff and extreme test matrix: each case is a small but complete configuration solved by the implicit BDF
//! and by the explicit RK23; the `stiff_cases` table records finiteness, positivity, the worst conservation
//! errors over the outputs, steps and whether the run completed (the explicit method may hit its step limit).
use super::config::*;
use super::error::PbmError;
use super::integrator::integrate;
use super::invariants::{Tolerance, balance_errors, scales};
use super::problem::Problem;
use super::schema::STIFF_CASES;
use crate::io::{Column, TableData};
use crate::tables::{ClassGrid, KernelTable};
use std::time::Instant;

/// Settings of the stiff matrix.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StiffConfig {
    /// Step limit of the explicit method (default 20 000); reaching it marks the run incomplete.
    pub explicit_max_steps: u64,
    /// Relative tolerance of both methods (default 1e-6).
    pub rtol: f64,
}

impl Default for StiffConfig {
    fn default() -> Self {
        Self {
            explicit_max_steps: 20_000,
            rtol: 1e-6,
        }
    }
}

/// The small base problem: 2 compartments × 10 size × 2 porosity bins, lognormal granules with liquid.
fn base() -> PbmConfig {
    let mut c = PbmConfig {
        grid: GridConfig {
            min_volume_m3: 1e-13,
            ratio: 2.0,
            n_size: 10,
            porosity_edges: vec![0.15, 0.4, 0.65],
        },
        transport: Transport::Closed,
        feed: Distribution::None,
        initial: Distribution::Lognormal {
            solid_volume_m3: 1e-6,
            median_diameter_m: 150e-6,
            geometric_std: 1.6,
            porosity: 0.5,
            liquid_to_solid: 0.1,
        },
        aggregation: AggregationModel::Constant(AnalyticAggregation {
            beta0: 2e-7,
            reference_volume_m3: 1e-12,
        }),
        breakage: BreakageModel::Power(PowerBreakage {
            s0: 1.0,
            exponent: 1.0,
            reference_volume_m3: 1e-10,
        }),
        consolidation: ConsolidationModel::Exponential(ExponentialConsolidation {
            rate_per_s: 0.5,
            min_porosity: 0.2,
        }),
        liquid_addition: LiquidAddition::None,
        output_times_s: vec![1.0, 5.0],
        ..PbmConfig::default()
    };
    c.compartments.truncate(2);
    c
}

/// The named cases of the matrix (rates spanning 1e-6…1e6, δ initial condition, empty bins, mass at the top,
/// zero liquid, saturated pores, porosity at ε_min, very small and very large output intervals).
pub fn cases() -> Vec<(&'static str, PbmConfig)> {
    let mut out = Vec::new();
    let mut c = base();
    c.transport = Transport::Series;
    c.feed = c.initial.clone();
    c.compartments[0].residence_time_s = 1e-6;
    c.compartments[1].residence_time_s = 1e6;
    c.breakage = BreakageModel::Power(PowerBreakage {
        s0: 1e6,
        exponent: 1.0,
        reference_volume_m3: 5e-11,
    });
    c.consolidation = ConsolidationModel::Exponential(ExponentialConsolidation {
        rate_per_s: 1e-6,
        min_porosity: 0.2,
    });
    out.push(("rates_1e-6_to_1e6", c));
    let mut c = base();
    c.initial = Distribution::Monodisperse {
        number: 1e6,
        volume_m3: 1.5e-12,
        porosity: 0.5,
        liquid_to_solid: 0.1,
    };
    out.push(("delta_initial", c));
    let mut c = base();
    c.initial = Distribution::None;
    c.transport = Transport::Series;
    c.feed = Distribution::Monodisperse {
        number: 1e5,
        volume_m3: 3e-13,
        porosity: 0.5,
        liquid_to_solid: 0.1,
    };
    out.push(("empty_bins", c));
    let mut c = base();
    c.initial = Distribution::Monodisperse {
        number: 1e5,
        volume_m3: 3.5e-11,
        porosity: 0.5,
        liquid_to_solid: 0.1,
    };
    c.aggregation = AggregationModel::Constant(AnalyticAggregation {
        beta0: 1e-4,
        reference_volume_m3: 1e-12,
    });
    c.breakage = BreakageModel::None;
    out.push(("mass_near_top", c));
    let mut c = base();
    if let Distribution::Lognormal { liquid_to_solid, .. } = &mut c.initial {
        *liquid_to_solid = 0.0;
    }
    c.aggregation = AggregationModel::Mechanistic(MechanisticAggregation::default());
    out.push(("zero_liquid", c));
    let mut c = base();
    if let Distribution::Lognormal { liquid_to_solid, .. } = &mut c.initial {
        *liquid_to_solid = 1.0;
    }
    c.consolidation = ConsolidationModel::Exponential(ExponentialConsolidation {
        rate_per_s: 20.0,
        min_porosity: 0.2,
    });
    c.liquid_addition = LiquidAddition::Constant(ConstantLiquidAddition {
        compartment: 1,
        start_s: 0.5,
        end_s: 3.0,
        rate_m3_s: 1e-7,
    });
    out.push(("saturated_pores", c));
    let mut c = base();
    if let Distribution::Lognormal { porosity, .. } = &mut c.initial {
        *porosity = 0.2;
    }
    c.consolidation = ConsolidationModel::Exponential(ExponentialConsolidation {
        rate_per_s: 5.0,
        min_porosity: 0.2,
    });
    out.push(("porosity_at_min", c));
    let mut c = base();
    c.output_times_s = (1..=50).map(|k| 1e-9 * k as f64).chain([1.0]).collect();
    out.push(("tiny_output_intervals", c));
    let mut c = base();
    c.transport = Transport::Series;
    c.feed = c.initial.clone();
    c.output_times_s = vec![1e6];
    out.push(("huge_output_interval", c));
    out
}

/// An analytic kernel table for the mechanistic case (constant C, uniform impact speeds up to 2 m/s).
fn table() -> KernelTable {
    KernelTable::uniform(
        ClassGrid {
            volume_edges_m3: vec![1e-14, 1e-12, 1e-10, 1e-8],
            porosity_edges: vec![0.1, 0.4, 0.7],
        },
        1e-10,
        10.0,
        2.0,
    )
}

/// One row of the matrix.
#[derive(Debug, Clone)]
pub struct StiffRow {
    pub case: &'static str,
    pub method: &'static str,
    pub finite: bool,
    pub non_negative: bool,
    pub errors: [f64; 4],
    pub steps: u64,
    pub rejections: u64,
    pub run_time_s: f64,
    pub completed: bool,
}

/// Solves every case with both methods.
pub fn stiff_rows(cfg: &StiffConfig) -> Result<Vec<StiffRow>, PbmError> {
    let t = table();
    let mut rows = Vec::new();
    for (name, mut c) in cases() {
        for method in [Method::Bdf, Method::ExplicitRk23] {
            c.solver.method = method;
            c.solver.rtol = cfg.rtol;
            c.solver.max_steps = if method == Method::Bdf {
                200_000
            } else {
                cfg.explicit_max_steps
            };
            let p = Problem::new(&c, &[&t])?;
            let clock = Instant::now();
            let label = if method == Method::Bdf { "bdf" } else { "explicit_rk23" };
            let row = match integrate(&p, &c.output_times_s, &c.solver) {
                Ok(sol) => {
                    let sc = scales(&p, c.output_times_s.last().copied().unwrap_or(1.0));
                    let mut errors = [0.0f64; 4];
                    for y in &sol.states {
                        for (e, b) in errors.iter_mut().zip(balance_errors(&p, y, &sc)) {
                            *e = e.max(b.abs());
                        }
                    }
                    let tol = Tolerance::new(&p, c.solver.rtol, c.solver.atol, &sc);
                    StiffRow {
                        case: name,
                        method: label,
                        finite: sol.states.iter().all(|y| y.iter().all(|v| v.is_finite())),
                        // Negatives inside the absolute tolerance are round-off of an empty cell (kept: clipping
                        // them would break the balances); anything below −atol counts as negative.
                        non_negative: sol.states.iter().all(|y| tol.atol.iter().zip(y).all(|(a, v)| *v >= -a)),
                        errors,
                        steps: sol.stats.steps,
                        rejections: sol.stats.rejections,
                        run_time_s: sol.stats.wall_time_s,
                        completed: true,
                    }
                }
                Err(PbmError::MaxSteps { max_steps, .. }) => incomplete(name, label, max_steps, clock),
                Err(PbmError::StepTooSmall { steps, .. }) => incomplete(name, label, steps, clock),
                Err(e) => return Err(e),
            };
            rows.push(row);
        }
    }
    Ok(rows)
}

fn incomplete(case: &'static str, method: &'static str, steps: u64, clock: Instant) -> StiffRow {
    StiffRow {
        case,
        method,
        finite: false,
        non_negative: false,
        errors: [f64::NAN; 4],
        steps,
        rejections: 0,
        run_time_s: clock.elapsed().as_secs_f64(),
        completed: false,
    }
}

/// The `stiff_cases` table (incomplete runs have NaN errors and `finite`/`non_negative` false: no final state).
pub fn run_stiff_cases(cfg: &StiffConfig) -> Result<TableData, PbmError> {
    let rows = stiff_rows(cfg)?;
    let f = |g: &dyn Fn(&StiffRow) -> f64| Column::F64(rows.iter().map(g).collect());
    let t = TableData::named(
        &STIFF_CASES,
        vec![
            ("case", Column::Str(rows.iter().map(|r| r.case.to_string()).collect())),
            (
                "method",
                Column::Str(rows.iter().map(|r| r.method.to_string()).collect()),
            ),
            ("finite", Column::Bool(rows.iter().map(|r| r.finite).collect())),
            (
                "non_negative",
                Column::Bool(rows.iter().map(|r| r.non_negative).collect()),
            ),
            ("number_error", f(&|r| r.errors[0])),
            ("solid_error", f(&|r| r.errors[1])),
            ("liquid_error", f(&|r| r.errors[2])),
            ("gas_error", f(&|r| r.errors[3])),
            ("steps", Column::U64(rows.iter().map(|r| r.steps).collect())),
            ("rejections", Column::U64(rows.iter().map(|r| r.rejections).collect())),
            ("run_time_s", f(&|r| r.run_time_s)),
            ("completed", Column::Bool(rows.iter().map(|r| r.completed).collect())),
        ],
    )
    .expect("the writer names every schema column once");
    t.validate()?;
    Ok(t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stiff_matrix_implicit_completes_and_explicit_needs_far_more_steps() {
        let rows = stiff_rows(&StiffConfig {
            explicit_max_steps: 5_000,
            rtol: 1e-6,
        })
        .expect("matrix");
        for r in &rows {
            println!(
                "{:24} {:14} finite {} nonneg {} err {:.1e} {:.1e} {:.1e} {:.1e} steps {} rej {} {:.2}s done {}",
                r.case,
                r.method,
                r.finite,
                r.non_negative,
                r.errors[0],
                r.errors[1],
                r.errors[2],
                r.errors[3],
                r.steps,
                r.rejections,
                r.run_time_s,
                r.completed
            );
            if r.method == "bdf" {
                assert!(r.completed && r.finite && r.non_negative, "{}", r.case);
                assert!(r.errors.iter().all(|e| *e < 1e-9), "{}: {:?}", r.case, r.errors);
            }
        }
        let bdf = rows
            .iter()
            .find(|r| r.case == "rates_1e-6_to_1e6" && r.method == "bdf")
            .map(|r| r.steps)
            .unwrap_or(0);
        let exp = rows
            .iter()
            .find(|r| r.case == "rates_1e-6_to_1e6" && r.method != "bdf")
            .expect("explicit row");
        assert!(
            !exp.completed || exp.steps >= 100 * bdf,
            "explicit {} vs implicit {bdf} steps",
            exp.steps
        );
    }
}
