//! Parameter validation shared by every stage's configuration: each problem names the key path (relative to the
//! stage's parameter table, e.g. `grid.ratio`) and the allowed range, so the pipeline layer can prefix the file and
//! stage and print one clear message.
use std::fmt;

/// One invalid parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigIssue {
    /// Dotted key path relative to the stage's parameters, e.g. `solver.rtol`.
    pub path: String,
    /// What is wrong and what is allowed, e.g. `must be in (1, 10], got 0.5`.
    pub message: String,
}

/// The issues of a nested configuration's validation with their key paths under `prefix` (e.g. `base.`).
pub fn prefixed(prefix: &str, result: Result<(), Vec<ConfigIssue>>) -> Vec<ConfigIssue> {
    result
        .err()
        .unwrap_or_default()
        .into_iter()
        .map(|i| ConfigIssue {
            path: format!("{prefix}{}", i.path),
            ..i
        })
        .collect()
}

impl fmt::Display for ConfigIssue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "`{}` {}", self.path, self.message)
    }
}

/// Collects problems; `finish` returns them all at once.
#[derive(Debug, Default)]
pub struct Validator {
    pub issues: Vec<ConfigIssue>,
}

impl Validator {
    pub fn new() -> Self {
        Self::default()
    }
    pub fn push(&mut self, path: impl Into<String>, message: impl Into<String>) {
        self.issues.push(ConfigIssue {
            path: path.into(),
            message: message.into(),
        });
    }
    /// `lo <= x <= hi` (and finite).
    pub fn range(&mut self, path: &str, x: f64, lo: f64, hi: f64) {
        if !(x.is_finite() && x >= lo && x <= hi) {
            self.push(path, format!("must be a finite number in [{lo}, {hi}], got {x}"));
        }
    }
    /// `lo < x < hi` (and finite).
    pub fn open_range(&mut self, path: &str, x: f64, lo: f64, hi: f64) {
        if !(x.is_finite() && x > lo && x < hi) {
            self.push(path, format!("must be a finite number in ({lo}, {hi}), got {x}"));
        }
    }
    /// `x > 0` (and finite).
    pub fn positive(&mut self, path: &str, x: f64) {
        if !(x.is_finite() && x > 0.0) {
            self.push(path, format!("must be a finite number > 0, got {x}"));
        }
    }
    /// `x >= 0` (and finite).
    pub fn non_negative(&mut self, path: &str, x: f64) {
        if !(x.is_finite() && x >= 0.0) {
            self.push(path, format!("must be a finite number >= 0, got {x}"));
        }
    }
    /// Integer in `[lo, hi]`.
    pub fn count(&mut self, path: &str, n: u64, lo: u64, hi: u64) {
        if n < lo || n > hi {
            self.push(path, format!("must be an integer in [{lo}, {hi}], got {n}"));
        }
    }
    pub fn finish(self) -> Result<(), Vec<ConfigIssue>> {
        if self.issues.is_empty() {
            Ok(())
        } else {
            Err(self.issues)
        }
    }
}
