//! Exact Poisson confidence intervals (Garwood 1936) from chi-square quantiles, implemented here without a
//! statistics dependency.
//!
//! For `n` observed events the central `1 − α` interval of the Poisson mean is
//! `[χ²(α/2; 2n) / 2, χ²(1 − α/2; 2n + 2) / 2]` (lower bound 0 for `n = 0`), where `χ²(p; k)` is the `p`-quantile
//! of the chi-square distribution with `k` degrees of freedom, `χ²(p; k) = 2 Γ⁻¹(p; k/2)` with `Γ⁻¹` the inverse of
//! the regularised lower incomplete gamma function `P(a, x)`.
//!
//! Method: `ln Γ` by the Lanczos approximation (g = 7, 9 terms, relative error < 1e-14 for the arguments used
//! here); `P(a, x)` by its power series for `x < a + 1` and by the Lentz continued fraction of `Q = 1 − P`
//! otherwise (Numerical Recipes, 3rd ed., §6.2); the inverse by Newton's method started from the Wilson–Hilferty
//! approximation and safeguarded by bisection on a maintained bracket, iterated to a relative step of 1e-14. The
//! series and fraction need O(√a) terms, so for `n > EXACT_MAX_COUNT` the Wilson–Hilferty cube-root approximation
//! `χ²(p; k) ≈ k (1 − 2/(9k) + z_p √(2/(9k)))³` is used directly; its relative error there is below 1e-8
//! (`wilson_hilferty_is_accurate_for_large_counts` measures it at the switch-over point).

/// Above this count the interval uses the Wilson–Hilferty approximation instead of the exact inversion.
pub const EXACT_MAX_COUNT: u64 = 100_000;

/// A Poisson rate `n / exposure` with the Garwood interval of its mean divided by the exposure, as
/// `(rate, lo, hi)`; zeros (and a zero rate) for a zero exposure.
pub fn rate_interval(n: u64, exposure: f64, confidence: f64) -> (f64, f64, f64) {
    let (lo, hi) = garwood_interval(n, confidence);
    let per = |x: f64| if exposure > 0.0 { x / exposure } else { 0.0 };
    (per(n as f64), per(lo), per(hi))
}

/// Central `confidence` interval `(lo, hi)` of a Poisson mean given `n` observed events (Garwood 1936).
/// `confidence` must lie in (0, 1).
pub fn garwood_interval(n: u64, confidence: f64) -> (f64, f64) {
    let alpha = 1.0 - confidence;
    let k = n as f64;
    let quantile = |df: f64, p: f64| {
        if n > EXACT_MAX_COUNT {
            wilson_hilferty(df, p)
        } else {
            chi2_quantile(df, p)
        }
    };
    let lo = if n == 0 {
        0.0
    } else {
        0.5 * quantile(2.0 * k, 0.5 * alpha)
    };
    let hi = 0.5 * quantile(2.0 * k + 2.0, 1.0 - 0.5 * alpha);
    (lo, hi)
}

/// `p`-quantile of the chi-square distribution with `df > 0` degrees of freedom (exact inversion).
pub fn chi2_quantile(df: f64, p: f64) -> f64 {
    2.0 * gamma_p_inv(0.5 * df, p)
}

/// Wilson–Hilferty (1931) approximation of the chi-square `p`-quantile.
pub fn wilson_hilferty(df: f64, p: f64) -> f64 {
    let c = 2.0 / (9.0 * df);
    let t = 1.0 - c + normal_quantile(p) * c.sqrt();
    df * (t * t * t).max(0.0)
}

/// Natural log of the gamma function for `x > 0` (Lanczos, g = 7, n = 9).
pub fn ln_gamma(x: f64) -> f64 {
    const G: f64 = 7.0;
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Reflection: Γ(x) Γ(1 − x) = π / sin(πx).
        let pi = std::f64::consts::PI;
        return (pi / (pi * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = C[0];
    let t = x + G + 0.5;
    for (i, &c) in C.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// Regularised lower incomplete gamma function `P(a, x)` for `a > 0`, `x ≥ 0`.
pub fn gamma_p(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    let ln_prefactor = a * x.ln() - x - ln_gamma(a);
    if x < a + 1.0 {
        // Series: P = e^{-x} x^a / Γ(a+1) Σ_n x^n / ((a+1)…(a+n)).
        let mut term = 1.0 / a;
        let mut sum = term;
        let mut ap = a;
        for _ in 0..100_000 {
            ap += 1.0;
            term *= x / ap;
            sum += term;
            if term.abs() < sum.abs() * 1e-16 {
                break;
            }
        }
        (sum.ln() + ln_prefactor).exp().min(1.0)
    } else {
        // Continued fraction for Q(a, x) (modified Lentz).
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..100_000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < tiny {
                d = tiny;
            }
            c = b + an / c;
            if c.abs() < tiny {
                c = tiny;
            }
            d = 1.0 / d;
            let delta = d * c;
            h *= delta;
            if (delta - 1.0).abs() < 1e-16 {
                break;
            }
        }
        (1.0 - (ln_prefactor + h.ln()).exp()).max(0.0)
    }
}

/// Inverse of `P(a, ·)`: the `x ≥ 0` with `P(a, x) = p`, for `a > 0`, `p` in [0, 1).
pub fn gamma_p_inv(a: f64, p: f64) -> f64 {
    if p <= 0.0 {
        return 0.0;
    }
    let ln_ga = ln_gamma(a);
    let (mut lo, mut hi) = (0.0_f64, f64::INFINITY);
    let mut x = (0.5 * wilson_hilferty(2.0 * a, p)).max(1e-300);
    for _ in 0..200 {
        let f = gamma_p(a, x) - p;
        if f > 0.0 {
            hi = hi.min(x);
        } else {
            lo = lo.max(x);
        }
        let pdf = ((a - 1.0) * x.ln() - x - ln_ga).exp();
        let mut next = if pdf > 0.0 { x - f / pdf } else { f64::NAN };
        if !(next > lo && next < hi) {
            next = if hi.is_finite() {
                0.5 * (lo + hi)
            } else {
                2.0 * x.max(1.0)
            };
        }
        let step = (next - x).abs();
        x = next;
        if step <= 1e-14 * x || (hi.is_finite() && hi - lo <= 1e-15 * hi) {
            break;
        }
    }
    x
}

/// Standard normal quantile (Acklam's rational approximation, relative error < 1.2e-9).
pub fn normal_quantile(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    const P_LOW: f64 = 0.024_25;
    if p <= 0.0 {
        return f64::NEG_INFINITY;
    }
    if p >= 1.0 {
        return f64::INFINITY;
    }
    let tail = |q: f64| {
        let q = (-2.0 * q.ln()).sqrt();
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    if p < P_LOW {
        tail(p)
    } else if p > 1.0 - P_LOW {
        -tail(1.0 - p)
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ln_gamma_matches_factorials() {
        // Γ(n) = (n−1)!; Γ(1/2) = √π.
        let mut fact = 1.0_f64;
        for n in 1..30 {
            let rel = (ln_gamma(n as f64) - fact.ln()).abs() / fact.ln().abs().max(1.0);
            assert!(rel < 1e-13, "n = {n}: {rel}");
            fact *= n as f64;
        }
        assert!((ln_gamma(0.5) - std::f64::consts::PI.sqrt().ln()).abs() < 1e-14);
    }

    #[test]
    fn gamma_p_matches_closed_form_for_integer_shape() {
        // P(a, x) = 1 − e^{−x} Σ_{k<a} x^k / k! for integer a.
        for a in [1u32, 2, 5, 20, 50] {
            for x in [0.3, 1.0, 4.0, 17.0, 45.0, 80.0] {
                let mut term = 1.0;
                let mut sum = 0.0;
                for k in 0..a {
                    if k > 0 {
                        term *= x / k as f64;
                    }
                    sum += term;
                }
                let want = 1.0 - (-x).exp() * sum;
                let got = gamma_p(a as f64, x);
                assert!((got - want).abs() < 1e-13, "a {a} x {x}: {got} vs {want}");
            }
        }
    }

    #[test]
    fn chi2_quantiles_match_tables() {
        // Reference values computed with mpmath 1.3 at 30 digits (findroot on the regularised gammainc).
        let cases = [
            (1.0, 0.95, 3.841_458_820_694_124),
            (2.0, 0.975, 7.377_758_908_227_871),
            (2.0, 0.025, 0.050_635_615_968_579_7),
            (10.0, 0.5, 9.341_817_765_591_963),
            (100.0, 0.975, 129.561_197_185_836_6),
            (100.0, 0.025, 74.221_927_474_923_73),
        ];
        for (df, p, want) in cases {
            let got = chi2_quantile(df, p);
            assert!(((got - want) / want).abs() < 1e-9, "df {df} p {p}: {got} vs {want}");
            assert!((gamma_p(0.5 * df, 0.5 * got) - p).abs() < 1e-12);
        }
    }

    #[test]
    fn garwood_known_intervals() {
        // Reference values from mpmath 1.3 (30 digits).
        let cases = [
            (0, 0.0, 3.688_879_454_113_935),
            (1, 0.025_317_807_984_289_88, 5.571_643_390_938_898),
            (10, 4.795_388_696_132_434, 18.390_356_042_017_78),
        ];
        for (n, lo, hi) in cases {
            let (l, h) = garwood_interval(n, 0.95);
            assert!((l - lo).abs() <= 1e-10 * lo, "n {n}: lo {l}");
            assert!((h - hi).abs() <= 1e-10 * hi, "n {n}: hi {h}");
        }
    }

    #[test]
    fn wilson_hilferty_is_accurate_for_large_counts() {
        let n = EXACT_MAX_COUNT as f64;
        for (df, p) in [(2.0 * n, 0.025), (2.0 * n + 2.0, 0.975)] {
            let rel = (wilson_hilferty(df, p) / chi2_quantile(df, p) - 1.0).abs();
            eprintln!("Wilson-Hilferty relative error at df {df}, p {p}: {rel:.2e}");
            assert!(rel < 1e-8, "df {df}: relative error {rel:e}");
        }
    }
}
