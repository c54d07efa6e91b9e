//! Bounded-memory impact-speed distributions: a fixed log-spaced histogram per group, counted by the polars
//! streaming `group_by`, and the [`N_QUANTILES`] stored quantiles derived from it (issue #7: memory must not grow
//! with the number of events).
//!
//! Bin of a speed `u` (m/s): `k = ⌊K ln u⌋` with `K` = [`SPEED_BINS_PER_EFOLD`] for `u ∈ [U_LO, U_HI)`
//! (`U_LO` = 1e-6, `U_HI` = 1e3 m/s), one underflow bin for `u < U_LO` (including `u ≤ 0`) and one overflow bin for
//! `u ≥ U_HI`. The map `u ↦ k` is monotone, so each bin holds a contiguous run of the sorted speeds; every bin also
//! keeps its exact minimum and maximum. The `m`-th of the `n_k` order statistics of bin `k` is estimated as
//! `min_k + (max_k − min_k) m / (n_k − 1)` (exact when `n_k ≤ 2`, and for the overall minimum and maximum), and the
//! quantiles are the type-7 ones (position `p (n − 1)`, linear between order statistics, as
//! [`crate::tables::quantile_cdf`] assumes) of these estimates.
//!
//! Resolution: an estimated order statistic lies in the same bin as the true one, so for speeds in
//! `[U_LO, U_HI)` its error is below the bin width, a relative `δ = e^{1/K} − 1` =
//! [`SPEED_BIN_RELATIVE_WIDTH`] (0.50 %) of the larger of the two; below `U_LO` the error is below `U_LO`.
use crate::tables::N_QUANTILES;
use polars::prelude::*;

/// Bins per e-fold of speed (`K`).
pub const SPEED_BINS_PER_EFOLD: f64 = 200.0;
/// Relative width `e^{1/K} − 1` of a speed bin: the stored quantiles' resolution.
pub const SPEED_BIN_RELATIVE_WIDTH: f64 = 0.005_012_520_859_401_064;
/// Speeds below this (m/s, including zero and negative ones) share the underflow bin.
pub const SPEED_BIN_LO_M_S: f64 = 1e-6;
/// Speeds at or above this (m/s) share the overflow bin.
pub const SPEED_BIN_HI_M_S: f64 = 1e3;
/// `⌊K ln U_LO⌋ − 1`: the index of the underflow bin (bins are stored as offsets from it, so it is offset 0).
const UNDERFLOW: i64 = -2765;
/// Offset of the overflow bin: `⌊K ln U_HI⌋ + 1 − UNDERFLOW`.
pub(super) const OVERFLOW_OFFSET: u64 = (1382 - UNDERFLOW) as u64;

/// Polars expression of the bin offset (`UInt64`, 0 = underflow) of a finite speed column; null for NaN.
pub(super) fn speed_bin(speed: Expr) -> Expr {
    let k = (speed.clone().log(lit(std::f64::consts::E)) * lit(SPEED_BINS_PER_EFOLD))
        .floor()
        .cast(DataType::Int64)
        - lit(UNDERFLOW);
    when(speed.clone().lt(lit(SPEED_BIN_LO_M_S)))
        .then(lit(0i64))
        .when(speed.gt_eq(lit(SPEED_BIN_HI_M_S)))
        .then(lit(OVERFLOW_OFFSET as i64))
        .otherwise(k.clip(lit(1i64), lit(OVERFLOW_OFFSET as i64 - 1)))
        .cast(DataType::UInt64)
}

/// Geometric centre (m/s) of the speed bin at `offset` (0 for the underflow bin, `U_HI` for the overflow bin).
pub(super) fn bin_center(offset: u64) -> f64 {
    if offset == 0 {
        0.0
    } else if offset >= OVERFLOW_OFFSET {
        SPEED_BIN_HI_M_S
    } else {
        (((offset as i64 + UNDERFLOW) as f64 + 0.5) / SPEED_BINS_PER_EFOLD).exp()
    }
}

/// Count and exact extremes of the speeds in one bin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Bin {
    pub n: u64,
    pub min: f64,
    pub max: f64,
}

impl Bin {
    /// Merges another group of the same bin.
    pub fn merge(&mut self, o: Bin) {
        self.n += o.n;
        self.min = self.min.min(o.min);
        self.max = self.max.max(o.max);
    }
}

/// Quantiles at `p = k/(N_QUANTILES − 1)` from bins in ascending speed order (see module docs); zeros for no data.
pub(super) fn histogram_quantiles(bins: &[Bin]) -> Vec<f64> {
    let n: u64 = bins.iter().map(|b| b.n).sum();
    if n == 0 {
        return vec![0.0; N_QUANTILES];
    }
    // Start index (in the sorted data) of every bin.
    let mut starts = Vec::with_capacity(bins.len());
    let mut acc = 0u64;
    for b in bins {
        starts.push(acc);
        acc += b.n;
    }
    let value = |idx: u64| {
        let k = starts.partition_point(|&s| s <= idx).saturating_sub(1);
        let b = bins[k];
        if b.n <= 1 {
            b.min
        } else {
            let m = (idx - starts[k]) as f64;
            b.min + (b.max - b.min) * m / (b.n - 1) as f64
        }
    };
    let m = N_QUANTILES as u128;
    (0..N_QUANTILES as u128)
        .map(|k| {
            // Position k (n − 1) / (m − 1) split exactly in integer arithmetic.
            let num = k * u128::from(n - 1);
            let lo = (num / (m - 1)) as u64;
            let frac = (num % (m - 1)) as f64 / (m - 1) as f64;
            let x = value(lo);
            if frac > 0.0 { x + frac * (value(lo + 1) - x) } else { x }
        })
        .collect()
}

/// Exact type-7 quantiles of ascending data (the reference the histogram quantiles are tested against).
#[cfg(test)]
pub(super) fn exact_quantiles(x: &[f64]) -> Vec<f64> {
    let m = N_QUANTILES;
    if x.is_empty() {
        return vec![0.0; m];
    }
    (0..m)
        .map(|k| {
            let num = k * (x.len() - 1);
            let lo = num / (m - 1);
            let frac = (num % (m - 1)) as f64 / (m - 1) as f64;
            match x.get(lo + 1) {
                Some(&next) if frac > 0.0 => x[lo] + frac * (next - x[lo]),
                _ => x[lo],
            }
        })
        .collect()
}

/// Whether `got` is within the histogram resolution of the exact quantiles `want` (relative
/// [`SPEED_BIN_RELATIVE_WIDTH`] of the larger value above [`SPEED_BIN_LO_M_S`], absolute `SPEED_BIN_LO_M_S` below).
#[cfg(test)]
pub(super) fn within_resolution(got: &[f64], want: &[f64]) -> bool {
    got.len() == want.len()
        && got.iter().zip(want).all(|(g, w)| {
            let scale = g.abs().max(w.abs());
            let tol = (SPEED_BIN_RELATIVE_WIDTH * scale).max(SPEED_BIN_LO_M_S) * (1.0 + 1e-9);
            (g - w).abs() <= tol
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tables::aggregate::synthetic::Rng;

    /// A test law: name, sampler, quantile function.
    type Law = (&'static str, Box<dyn Fn(&mut Rng) -> f64>, Box<dyn Fn(f64) -> f64>);

    /// Bins the data through the polars expression and the accumulation, as the reduction does.
    fn through_polars(x: &[f64]) -> Vec<f64> {
        let df = df!("u" => x).unwrap();
        let out = df
            .lazy()
            .group_by([speed_bin(col("u")).alias("bin")])
            .agg([
                len().cast(DataType::UInt64).alias("n"),
                col("u").min().alias("min"),
                col("u").max().alias("max"),
            ])
            .sort(["bin"], SortMultipleOptions::default())
            .collect()
            .unwrap();
        let n = out.column("n").unwrap().u64().unwrap();
        let lo = out.column("min").unwrap().f64().unwrap();
        let hi = out.column("max").unwrap().f64().unwrap();
        let bins: Vec<Bin> = (0..out.height())
            .map(|k| Bin {
                n: n.get(k).unwrap(),
                min: lo.get(k).unwrap(),
                max: hi.get(k).unwrap(),
            })
            .collect();
        histogram_quantiles(&bins)
    }

    #[test]
    fn relative_width_matches_bins_per_efold() {
        assert_eq!(SPEED_BIN_RELATIVE_WIDTH, (1.0 / SPEED_BINS_PER_EFOLD).exp_m1());
        assert_eq!(
            UNDERFLOW,
            (SPEED_BINS_PER_EFOLD * SPEED_BIN_LO_M_S.ln()).floor() as i64 - 1
        );
        assert_eq!(
            OVERFLOW_OFFSET as i64,
            (SPEED_BINS_PER_EFOLD * SPEED_BIN_HI_M_S.ln()).floor() as i64 + 1 - UNDERFLOW
        );
    }

    #[test]
    fn exact_for_small_samples_and_extremes() {
        assert_eq!(through_polars(&[0.75]), vec![0.75; N_QUANTILES]);
        let two = through_polars(&[1.0, 3.0]);
        assert_eq!((two[0], two[10], two[20]), (1.0, 2.0, 3.0));
        // Evenly spaced data 0..=100 (0 in the underflow bin): far apart relative to the bin width, so exact.
        let x: Vec<f64> = (0..=100).map(f64::from).collect();
        assert_eq!(through_polars(&x), exact_quantiles(&x));
        assert_eq!(histogram_quantiles(&[]), vec![0.0; N_QUANTILES]);
    }

    #[test]
    fn known_distributions_recover_quantiles_within_the_bin_width() {
        // Log-normal (median 0.3 m/s, σ 0.8), uniform on [0, 2] and an exponential, 200 000 speeds each, plus a
        // few below U_LO and above U_HI: every quantile within the stated resolution of the exact one, and close
        // to the law's.
        let mut rng = Rng(23);
        let n = 200_000;
        let laws: [Law; 3] = [
            (
                "lognormal",
                Box::new(|r: &mut Rng| 0.3 * (0.8 * r.normal()).exp()),
                Box::new(|p: f64| 0.3 * (0.8 * probit(p)).exp()),
            ),
            (
                "uniform",
                Box::new(|r: &mut Rng| r.range(0.0, 2.0)),
                Box::new(|p: f64| 2.0 * p),
            ),
            (
                "exponential",
                Box::new(|r: &mut Rng| -(1.0 - r.uniform()).ln()),
                Box::new(|p: f64| -(1.0 - p).ln()),
            ),
        ];
        for (name, draw, quantile) in &laws {
            let mut x: Vec<f64> = (0..n).map(|_| draw(&mut rng)).collect();
            x.extend([0.0, 1e-8, 2e3]);
            let got = through_polars(&x);
            x.sort_by(f64::total_cmp);
            let want = exact_quantiles(&x);
            let worst = got
                .iter()
                .zip(&want)
                .map(|(g, w)| (g - w).abs() / w.max(SPEED_BIN_LO_M_S))
                .fold(0.0, f64::max);
            eprintln!("{name}: worst relative quantile error {worst:.2e} (resolution {SPEED_BIN_RELATIVE_WIDTH:.2e})");
            assert!(within_resolution(&got, &want), "{name}: {got:?} vs {want:?}");
            assert_eq!((got[0], got[20]), (0.0, 2e3));
            for (k, g) in got.iter().enumerate().take(19).skip(2) {
                let p = k as f64 / 20.0;
                assert!((g / quantile(p) - 1.0).abs() < 0.03, "{name} q{k}");
            }
        }
    }

    /// Standard normal quantile (Acklam's rational approximation, relative error < 1.2e-9).
    fn probit(p: f64) -> f64 {
        let a = [
            -39.696_830_286_653_76,
            220.946_098_424_520_5,
            -275.928_510_446_968_7,
            138.357_751_867_269,
            -30.664_798_066_147_16,
            2.506_628_277_459_239,
        ];
        let b = [
            -54.476_098_798_224_06,
            161.585_836_858_040_9,
            -155.698_979_859_886_6,
            66.801_311_887_719_72,
            -13.280_681_552_885_72,
        ];
        let c = [
            -0.007_784_894_002_430_293,
            -0.322_396_458_041_136_4,
            -2.400_758_277_161_838,
            -2.549_732_539_343_734,
            4.374_664_141_464_968,
            2.938_163_982_698_783,
        ];
        let d = [
            0.007_784_695_709_041_462,
            0.322_467_129_070_039_8,
            2.445_134_137_142_996,
            3.754_408_661_907_416,
        ];
        let tail = |q: f64| {
            (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5])
                / ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1.0)
        };
        if p < 0.02425 {
            tail((-2.0 * p.ln()).sqrt())
        } else if p > 1.0 - 0.02425 {
            -tail((-2.0 * (1.0 - p).ln()).sqrt())
        } else {
            let q = p - 0.5;
            let r = q * q;
            (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q
                / (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1.0)
        }
    }
}
