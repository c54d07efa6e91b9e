//! Adaptive explicit Bogacki–Shampine RK2(3) (FSAL, error from the embedded second-order solution), used for
//! contrast with the implicit BDF on stiff problems: its step is bounded by stability (|hλ| ≲ 2.5), so stiff runs
//! need orders of magnitude more steps or hit `max_steps`, which is reported as an error, never a hang.
use super::config::SolverConfig;
use super::error::PbmError;
use super::invariants::{Tolerance, moment_factor, scales};
use super::problem::{Problem, Workspace};
use super::stats::SolverStats;
use super::steps::{Record, Solution, initial_step, max_step, stop_times};
use std::time::Instant;

pub fn rk23(p: &Problem, outs: &[f64], cfg: &SolverConfig) -> Result<Solution, PbmError> {
    let clock = Instant::now();
    let n = p.n();
    let t_end = outs.last().copied().unwrap_or(0.0);
    let tol = Tolerance::new(p, cfg.rtol, cfg.atol, &scales(p, t_end));
    let mut ws = Workspace::default();
    let mut stats = SolverStats {
        method: "explicit_rk23",
        ..Default::default()
    };
    let breaks = p.breakpoints();
    let stops = stop_times(outs, &breaks);
    let hmax = max_step(cfg);
    let mut record = Record::new(&p.y0);
    let mut t = 0.0;
    let mut y = p.y0.clone();
    let (mut k1, mut k2, mut k3, mut k4) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let (mut tmp, mut ynew, mut le) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let first = stops.first().copied().unwrap_or(1.0);
    p.rhs(0.5e-6 * first, &y, &mut k1, &mut ws);
    stats.rhs_evaluations += 1;
    let mut h = initial_step(&tol, &y, &k1, first).min(hmax);
    let mut k1_regime = f64::NAN;
    let mut si = 0;
    while si < stops.len() {
        let target = stops[si];
        if stats.steps >= cfg.max_steps {
            return Err(PbmError::MaxSteps {
                method: "explicit_rk23",
                t,
                max_steps: cfg.max_steps,
            });
        }
        let hmin = 1e-14 * t.abs().max(1e-10 * t_end).max(f64::MIN_POSITIVE);
        if h < hmin {
            return Err(PbmError::StepTooSmall {
                method: "explicit_rk23",
                t,
                h,
                steps: stats.steps,
            });
        }
        let mut hh = h.min(hmax);
        let hits = t + hh * (1.0 + 1e-9) >= target;
        if hits {
            hh = target - t;
        }
        let tm = t + 0.5 * hh;
        // k1 is reused (FSAL) unless the regime (liquid window) may differ.
        if k1_regime.is_nan() || p.spray.is_some_and(|s| s.active(k1_regime) != s.active(tm)) {
            p.rhs(tm, &y, &mut k1, &mut ws);
            stats.rhs_evaluations += 1;
        }
        for i in 0..n {
            tmp[i] = y[i] + 0.5 * hh * k1[i];
        }
        p.rhs(tm, &tmp, &mut k2, &mut ws);
        for i in 0..n {
            tmp[i] = y[i] + 0.75 * hh * k2[i];
        }
        p.rhs(tm, &tmp, &mut k3, &mut ws);
        for i in 0..n {
            ynew[i] = y[i] + hh * (2.0 / 9.0 * k1[i] + 1.0 / 3.0 * k2[i] + 4.0 / 9.0 * k3[i]);
        }
        p.rhs(tm, &ynew, &mut k4, &mut ws);
        stats.rhs_evaluations += 3;
        for i in 0..n {
            le[i] = hh * (-5.0 / 72.0 * k1[i] + 1.0 / 12.0 * k2[i] + 1.0 / 9.0 * k3[i] - 1.0 / 8.0 * k4[i]);
        }
        let err = tol.with_moments(
            tol.norm(&le, &ynew),
            moment_factor(cfg.moment_control, hh, t_end),
            1.0,
            &le,
            &ynew,
        );
        if !(err <= 1.0) {
            stats.error_test_failures += 1;
            stats.rejections += 1;
            h = hh
                * if err.is_finite() {
                    (0.9 * err.powf(-1.0 / 3.0)).max(0.2)
                } else {
                    0.2
                };
            continue;
        }
        if !tol.clip(&mut ynew, &mut stats) {
            stats.positivity_rejections += 1;
            stats.rejections += 1;
            h = 0.5 * hh;
            continue;
        }
        t = if hits { target } else { t + hh };
        y.copy_from_slice(&ynew);
        std::mem::swap(&mut k1, &mut k4);
        k1_regime = tm;
        stats.steps += 1;
        let fac = if err > 0.0 {
            (0.9 * err.powf(-1.0 / 3.0)).clamp(0.2, 5.0)
        } else {
            5.0
        };
        h = if hits { (hh * fac).max(h) } else { hh * fac };
        if hits {
            si += 1;
            record.reach(outs, t, &y, &stats);
            if breaks.contains(&t) {
                k1_regime = f64::NAN;
            }
        }
    }
    stats.wall_time_s = clock.elapsed().as_secs_f64();
    Ok(record.finish(stats))
}
