//! Seed statistics of the S2 study: Student-t 90 % confidence bands of seed means and the three-valued verdict
//! of a criterion judged beyond its band ("holds" / "fails" / "inconclusive").

/// Two-sided 90 % Student-t quantile t_{0.95, df} (tabulated, e.g. NIST/SEMATECH e-Handbook Table 1.4.2.7; the
/// normal 1.645 beyond 30 degrees of freedom; infinite for df = 0).
pub fn t90(df: usize) -> f64 {
    const T: [f64; 30] = [
        6.314, 2.920, 2.353, 2.132, 2.015, 1.943, 1.895, 1.860, 1.833, 1.812, 1.796, 1.782, 1.771, 1.761, 1.753, 1.746,
        1.740, 1.734, 1.729, 1.725, 1.721, 1.717, 1.714, 1.711, 1.708, 1.706, 1.703, 1.701, 1.699, 1.697,
    ];
    match df {
        0 => f64::INFINITY,
        d if d <= 30 => T[d - 1],
        _ => 1.645,
    }
}

/// Mean of per-seed values and the half-width of its 90 % confidence band, t_{0.95, n−1} s/√n.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Band {
    pub mean: f64,
    pub half: f64,
}

impl Band {
    pub fn of(x: &[f64]) -> Band {
        let n = x.len();
        if n == 0 {
            return Band {
                mean: f64::NAN,
                half: f64::INFINITY,
            };
        }
        let mean = x.iter().sum::<f64>() / n as f64;
        if n == 1 {
            return Band {
                mean,
                half: f64::INFINITY,
            };
        }
        let var = x.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1) as f64;
        Band {
            mean,
            half: t90(n - 1) * (var / n as f64).sqrt(),
        }
    }
    pub fn lo(&self) -> f64 {
        self.mean - self.half
    }
    pub fn hi(&self) -> f64 {
        self.mean + self.half
    }
}

/// Verdict of a criterion.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// The whole band satisfies it.
    Holds,
    /// The whole band violates it.
    Fails,
    /// The band straddles the threshold.
    Inconclusive,
}

impl Status {
    pub fn name(self) -> &'static str {
        match self {
            Status::Holds => "holds",
            Status::Fails => "fails",
            Status::Inconclusive => "inconclusive",
        }
    }
    /// All hold → holds; any fails → fails; otherwise inconclusive.
    pub fn all(s: impl IntoIterator<Item = Status>) -> Status {
        let mut out = Status::Holds;
        for x in s {
            match x {
                Status::Fails => return Status::Fails,
                Status::Inconclusive => out = Status::Inconclusive,
                Status::Holds => {}
            }
        }
        out
    }
}

/// The inequality a statistic must satisfy.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Test {
    Above(f64),
    Below(f64),
    Within(f64, f64),
}

/// One judged statistic: its label, per-seed values, band and verdict.
#[derive(Debug, Clone, PartialEq)]
pub struct Check {
    pub label: String,
    pub band: Band,
    pub test: Test,
    pub status: Status,
}

impl Check {
    pub fn new(label: impl Into<String>, values: &[f64], test: Test) -> Check {
        let band = Band::of(values);
        let (lo, hi) = (band.lo(), band.hi());
        let status = if band.mean.is_nan() {
            Status::Inconclusive
        } else {
            match test {
                Test::Above(t) if lo > t => Status::Holds,
                Test::Above(t) if hi < t => Status::Fails,
                Test::Below(t) if hi < t => Status::Holds,
                Test::Below(t) if lo > t => Status::Fails,
                Test::Within(a, b) if lo >= a && hi <= b => Status::Holds,
                Test::Within(a, b) if hi < a || lo > b => Status::Fails,
                _ => Status::Inconclusive,
            }
        };
        Check {
            label: label.into(),
            band,
            test,
            status,
        }
    }

    /// `label = mean ± half (test): status`.
    pub fn describe(&self) -> String {
        let test = match self.test {
            Test::Above(t) => format!("> {}", fmt(t)),
            Test::Below(t) => format!("< {}", fmt(t)),
            Test::Within(a, b) => format!("in [{}, {}]", fmt(a), fmt(b)),
        };
        format!(
            "{} = {} ± {} ({test}: {})",
            self.label,
            fmt(self.band.mean),
            fmt(self.band.half),
            self.status.name()
        )
    }
}

/// Three significant digits.
pub fn fmt(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let a = x.abs();
    if (1e-3..1e4).contains(&a) {
        let digits = (2 - a.log10().floor() as i32).max(0) as usize;
        format!("{x:.digits$}")
    } else {
        format!("{x:.2e}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn band_matches_a_hand_computed_t_interval() {
        // x = 1..5: mean 3, s = √2.5, t_{0.95,4} = 2.132 → half = 2.132 √(2.5/5) = 1.5076.
        let b = Band::of(&[1.0, 2.0, 3.0, 4.0, 5.0]);
        assert_eq!(b.mean, 3.0);
        assert!((b.half - 2.132 * 0.5f64.sqrt()).abs() < 1e-12);
        assert_eq!(Band::of(&[2.0]).half, f64::INFINITY);
    }

    #[test]
    fn verdicts_are_judged_beyond_the_band() {
        let x = [1.0, 2.0, 3.0, 4.0, 5.0]; // band [1.49, 4.51]
        assert_eq!(Check::new("a", &x, Test::Above(1.0)).status, Status::Holds);
        assert_eq!(Check::new("a", &x, Test::Above(2.0)).status, Status::Inconclusive);
        assert_eq!(Check::new("a", &x, Test::Above(5.0)).status, Status::Fails);
        assert_eq!(Check::new("a", &x, Test::Below(5.0)).status, Status::Holds);
        assert_eq!(Check::new("a", &x, Test::Within(1.0, 5.0)).status, Status::Holds);
        assert_eq!(Check::new("a", &x, Test::Within(4.0, 9.0)).status, Status::Inconclusive);
        assert_eq!(Check::new("a", &x, Test::Within(6.0, 9.0)).status, Status::Fails);
        assert_eq!(Status::all([Status::Holds, Status::Inconclusive]), Status::Inconclusive);
        assert_eq!(Status::all([Status::Inconclusive, Status::Fails]), Status::Fails);
        assert_eq!(fmt(0.012345), "0.0123");
        assert_eq!(fmt(123.45), "123");
    }
}
