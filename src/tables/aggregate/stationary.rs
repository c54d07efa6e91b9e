//! The start of the stationary window (issue 17 §3): kernel tables count only events after the start-up
//! transient of the DEM run (a sheared box started from a lattice, a screw section filled under gravity).
//!
//! Two series of the selected events in [`TIME_BINS`] equal bins of the window after the fixed skip: the
//! collision rate (events per bin) and the mean squared normal impact speed (a granular-temperature proxy, from
//! the impact-speed histogram's bin centres). Each is cut by the MSER-5 truncation rule (White 1997, Simulation
//! 69:323; White, Cobb & Spratt 2000, Proc. Winter Simulation Conf.): batch means `Z_j` of 5 bins, and the
//! truncation `d ∈ [0, k/2]` (batches) that minimises `MSER(d) = Σ_{j ≥ d} (Z_j − Z̄_d)² / (k − d)²`, the squared
//! standard error of the truncated mean. The window starts after the later of the two cuts. A minimum at the
//! bound `k/2` means no stationary stretch was found in the first half: the run is then marked not stationary
//! (the last half is used, and the provenance says so).
//!
//! The check recorded with the window: the events of its two halves, against the binomial split of a stationary
//! Poisson process (z-score `(n₁ − n₂)/√(n₁ + n₂)`).
//!
//! Determinism: the series are integer counts per (time bin, speed bin), reduced in key order, so the cut does not
//! depend on the thread count or engine.
use super::histogram::bin_center;
use super::scan::{self, Selection, collect};
use crate::tables::TableError;
use crate::tables::config::EngineChoice;
use polars::prelude::*;

/// Time bins of the window (20 batches of [`BATCH`]).
pub const TIME_BINS: usize = 100;
/// Bins per batch of the MSER rule (MSER-5).
pub const BATCH: usize = 5;

/// The MSER cut of one series.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cut {
    /// Truncated batches `d*`.
    pub batches: usize,
    /// `d*` lies below the bound `k/2`.
    pub inside: bool,
}

/// MSER-`batch` truncation of `x` (observations in time order; an incomplete last batch is dropped).
pub fn mser(x: &[f64], batch: usize) -> Cut {
    let z: Vec<f64> = x
        .chunks_exact(batch.max(1))
        .map(|c| c.iter().sum::<f64>() / c.len() as f64)
        .collect();
    let k = z.len();
    if k < 4 {
        return Cut {
            batches: 0,
            inside: false,
        };
    }
    let bound = k / 2;
    let (mut best, mut best_d) = (f64::INFINITY, 0);
    for d in 0..=bound {
        let tail = &z[d..];
        let n = tail.len() as f64;
        let mean = tail.iter().sum::<f64>() / n;
        let sse: f64 = tail.iter().map(|v| (v - mean) * (v - mean)).sum();
        let m = sse / (n * n);
        if m < best {
            (best, best_d) = (m, d);
        }
    }
    Cut {
        batches: best_d,
        inside: best_d < bound,
    }
}

/// The window chosen and its evidence.
#[derive(Debug, Clone, PartialEq)]
pub struct Window {
    /// Start of the counted window (s).
    pub t0_s: f64,
    pub t1_s: f64,
    /// Cuts of the collision-rate and the mean-squared-speed series, in batches of [`BATCH`] bins of
    /// `(t1 − t_start) / TIME_BINS` each, `t_start` the window start before the cut.
    pub rate_cut: Cut,
    pub temperature_cut: Option<Cut>,
    pub stationary: bool,
    /// Events in the first and second half of the counted window.
    pub halves: (u64, u64),
}

impl Window {
    /// Two-sided z-score of the halves against a stationary Poisson process.
    pub fn halves_z(&self) -> f64 {
        let (a, b) = (self.halves.0 as f64, self.halves.1 as f64);
        if a + b > 0.0 { (a - b) / (a + b).sqrt() } else { 0.0 }
    }
    /// One line for the table's provenance.
    pub fn describe(&self, start_s: f64) -> String {
        format!(
            "[{:.6e}, {:.6e}) s: MSER-{BATCH} cut {:.6e} s after {:.6e} s (rate {} of {} batches, mean squared \
             speed {}); stationary: {}; events in the halves {} / {} (z = {:.2})",
            self.t0_s,
            self.t1_s,
            self.t0_s - start_s,
            start_s,
            self.rate_cut.batches,
            TIME_BINS / BATCH,
            self.temperature_cut
                .map_or("not usable (empty batches)".to_string(), |c| format!(
                    "{} batches",
                    c.batches
                )),
            if self.stationary {
                "yes"
            } else {
                "no (no stationary stretch in the first half)"
            },
            self.halves.0,
            self.halves.1,
            self.halves_z()
        )
    }
}

/// Events per time bin and the sum of their squared speeds (from the histogram's bin centres).
fn series(
    paths: &[std::path::PathBuf],
    sel: &Selection,
    engine: EngineChoice,
) -> Result<(Vec<u64>, Vec<f64>), TableError> {
    const Q: &str = "stationarity";
    let lf = scan::timed_events(paths, sel, TIME_BINS)?
        .group_by([col("time_bin"), col("speed_bin")])
        .agg([len().cast(DataType::UInt64).alias("n")])
        .sort(["time_bin", "speed_bin"], SortMultipleOptions::default());
    let df = collect(lf, engine, Q)?;
    let get = |name: &'static str| -> Result<Vec<u64>, TableError> {
        let err = || TableError::ResultColumn { query: Q, column: name };
        Ok(df
            .column(name)
            .map_err(|_| err())?
            .u64()
            .map_err(|_| err())?
            .into_no_null_iter()
            .collect())
    };
    let (tb, sb, n) = (get("time_bin")?, get("speed_bin")?, get("n")?);
    let (mut counts, mut sq) = (vec![0u64; TIME_BINS], vec![0.0f64; TIME_BINS]);
    for ((t, s), n) in tb.iter().zip(&sb).zip(&n) {
        let t = *t as usize;
        counts[t] += n;
        let u = bin_center(*s);
        sq[t] += *n as f64 * u * u;
    }
    Ok((counts, sq))
}

/// The stationary window of the events selected by `sel` (whose `[t0, t1)` is the window after the fixed skip).
pub(super) fn detect(
    paths: &[std::path::PathBuf],
    sel: &Selection,
    engine: EngineChoice,
) -> Result<Window, TableError> {
    let (counts, sq) = series(paths, sel, engine)?;
    let rate: Vec<f64> = counts.iter().map(|&c| c as f64).collect();
    let rate_cut = mser(&rate, BATCH);
    // Mean squared speed per batch (count-weighted); unusable when a batch holds no event.
    let batches: Vec<(u64, f64)> = counts
        .chunks_exact(BATCH)
        .zip(sq.chunks_exact(BATCH))
        .map(|(c, s)| (c.iter().sum::<u64>(), s.iter().sum::<f64>()))
        .collect();
    let temperature_cut = if batches.iter().all(|(n, _)| *n > 0) {
        let z: Vec<f64> = batches.iter().map(|(n, s)| s / *n as f64).collect();
        Some(mser(&z, 1))
    } else {
        None
    };
    let cut = rate_cut.batches.max(temperature_cut.map_or(0, |c| c.batches));
    let width = (sel.t1_s - sel.t0_s) / TIME_BINS as f64;
    let first = cut * BATCH;
    let kept = &counts[first..];
    let half = kept.len() / 2;
    let halves = (kept[..half].iter().sum(), kept[half..].iter().sum());
    Ok(Window {
        t0_s: sel.t0_s + first as f64 * width,
        t1_s: sel.t1_s,
        rate_cut,
        temperature_cut,
        stationary: rate_cut.inside && temperature_cut.is_none_or(|c| c.inside),
        halves,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The MSER statistic cuts a decaying start-up transient and keeps a stationary series whole (or nearly).
    #[test]
    fn mser_cuts_an_exponential_transient() {
        let mut rng = super::super::synthetic::Rng(7);
        let noise = |rng: &mut super::super::synthetic::Rng| 0.05 * rng.normal();
        let transient: Vec<f64> = (0..100)
            .map(|i| 1.0 + 3.0 * (-(i as f64) / 8.0).exp() + noise(&mut rng))
            .collect();
        let c = mser(&transient, 5);
        // 3 e^{-t/8} falls below the noise's batch standard error (0.05/√5 ≈ 0.022) after ~40 bins = 8 batches.
        assert!((4..=9).contains(&c.batches) && c.inside, "{c:?}");
        let flat: Vec<f64> = (0..100).map(|_| 1.0 + noise(&mut rng)).collect();
        let c = mser(&flat, 5);
        assert!(c.batches <= 5 && c.inside, "{c:?}");
        let ramp: Vec<f64> = (0..100).map(|i| i as f64 * 0.1 + noise(&mut rng)).collect();
        assert!(
            !mser(&ramp, 5).inside,
            "a series still drifting has no stationary stretch"
        );
    }

    /// Issue 17 §3 on synthetic events: three pairs collide at known rates over 4 s, plus a start-up transient at
    /// up to 3× those rates and 3× the speeds, decaying as e^{−t/0.25 s}. The detected window starts after the
    /// transient; `C_ab` of its two halves agree within their 95 % Poisson intervals, the whole window's
    /// interval covers the true `C_ab`, and counting from t = 0 (19 % excess events) does not.
    #[test]
    fn window_skips_the_transient_and_its_halves_agree() {
        use crate::events::EventSink;
        use crate::events::parquet::ParquetSink;
        use crate::tables::aggregate::synthetic::{Rng, poisson_times, pp_event};
        use crate::tables::aggregate::{AggregateInput, ParticlePopulation, aggregate};
        use crate::tables::config::{AggregateConfig, GridSpec, Stationarity};
        let config = |stationarity, skip| AggregateConfig {
            grid: GridSpec::Edges {
                volume_edges_m3: vec![1e-12, 2e-12, 4e-12],
                porosity_edges: vec![0.2, 0.5],
            },
            skip_transient_s: skip,
            stationarity,
            ..Default::default()
        };
        let g = config(Stationarity::Off, 0.0).grid.to_grid();
        let (run, tau, v_dem, particles) = ((0.0, 4.0), 0.25, 1e-6, vec![40.0, 30.0]);
        let mut rng = Rng(11);
        let mut events = Vec::new();
        let mut truth = Vec::new();
        for (k, (a, b, mu)) in [(0, 0, 2000.0), (0, 1, 3000.0), (1, 1, 1500.0)].into_iter().enumerate() {
            let e = super::super::collision_rate::exposure(run.1 - run.0, v_dem, particles[a], particles[b], a == b);
            truth.push((k, mu / e));
            // Thinning of a Poisson process at 4× the rate: accepted with (1 + 3 e^{−t/τ}) / 4.
            for t in poisson_times(&mut rng, 4.0 * mu / run.1, run.0, run.1) {
                let excess = (-t / tau).exp();
                if rng.uniform() < (1.0 + 3.0 * excess) / 4.0 {
                    let u = rng.range(0.0, 1.0) * (1.0 + 2.0 * excess);
                    events.push(pp_event(&mut rng, &g, a, b, t, u));
                }
            }
        }
        events.sort_by(|x, y| x.t_first.total_cmp(&y.t_first));
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("ev.parquet");
        let mut sink = ParquetSink::create(&path, &[]).unwrap();
        for e in &events {
            sink.record(e).unwrap();
        }
        sink.finish().unwrap();
        let input = |window| AggregateInput {
            events: vec![path.clone()],
            dem_volume_m3: v_dem,
            window,
            particles: ParticlePopulation::MeanPerClass(particles.clone()),
            elements: Vec::new(),
            provenance: Vec::new(),
        };
        let (auto, _) = aggregate(&config(Stationarity::Mser5, 0.0), &input(run)).unwrap();
        let t0 = run.1 - auto.dem_duration_s;
        assert!((0.5..2.0).contains(&t0), "window starts at {t0} s");
        let note = &auto.provenance.iter().find(|(k, _)| k == "aggregate.window").unwrap().1;
        assert!(note.contains("stationary: yes"), "{note}");
        let mid = 0.5 * (t0 + run.1);
        let (first, _) = aggregate(&config(Stationarity::Off, t0), &input((0.0, mid))).unwrap();
        let (second, _) = aggregate(&config(Stationarity::Off, mid), &input((0.0, run.1))).unwrap();
        let (from_zero, _) = aggregate(&config(Stationarity::Off, 0.0), &input(run)).unwrap();
        let mut missed = 0;
        for (k, c) in truth {
            let (p, q, a) = (&first.pairs[k], &second.pairs[k], &auto.pairs[k]);
            assert!(
                p.coeff_lo_m3_s <= q.coeff_hi_m3_s && q.coeff_lo_m3_s <= p.coeff_hi_m3_s,
                "pair {k}: halves [{:e}, {:e}] and [{:e}, {:e}]",
                p.coeff_lo_m3_s,
                p.coeff_hi_m3_s,
                q.coeff_lo_m3_s,
                q.coeff_hi_m3_s
            );
            assert!(
                (a.coeff_lo_m3_s..=a.coeff_hi_m3_s).contains(&c),
                "pair {k}: {c:e} outside {a:?}"
            );
            let z = &from_zero.pairs[k];
            if !(z.coeff_lo_m3_s..=z.coeff_hi_m3_s).contains(&c) {
                missed += 1;
            }
        }
        assert_eq!(missed, 3, "counting from t = 0 must be biased by the transient");
    }
}
