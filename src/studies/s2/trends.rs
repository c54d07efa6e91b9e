//! Evaluation of S2's trends T1–T11 (model.md §6.4) on the seed statistics of the measured Z̄_b and V_bf series.
//! Each trend is a list of [`Check`]s: a per-seed statistic (a difference, a relative change) whose 90 % band of
//! the seed mean must lie beyond a threshold. A trend holds when all its checks hold, fails when one fails and is
//! inconclusive otherwise. Windows: index 0 of a series is t_0 (the wetting instant, when only the few contacts
//! touching at that instant become bridges); "the beginning" of S2's plots is read as the first sample after
//! t_0; "end" is the mean of the last three samples, "mid" of three around the middle, "late change" (end − mid)/|end|; "equilibrated" means a
//! late change within ±5 %, "rising" above +2 %.
use super::params::{Case, S2StudyParams, Sweep};
use super::run::{CaseResult, SeedRun};
use super::stats::{Check, Status, Test};

/// One evaluated trend.
#[derive(Debug, Clone, PartialEq)]
pub struct Trend {
    pub id: &'static str,
    /// Which wetting-zone reading it was judged on.
    pub reading: String,
    pub s2: &'static str,
    pub criterion: &'static str,
    pub checks: Vec<Check>,
    pub status: Status,
}

impl Trend {
    pub fn holds(&self) -> bool {
        self.status == Status::Holds
    }
    /// The checks, one per line in Markdown (`; ` separated).
    pub fn band(&self) -> String {
        self.checks.iter().map(Check::describe).collect::<Vec<_>>().join("; ")
    }
}

const EQ: f64 = 0.05;
const RISE: f64 = 0.02;

fn mean(x: &[f64]) -> f64 {
    if x.is_empty() {
        0.0
    } else {
        x.iter().sum::<f64>() / x.len() as f64
    }
}

/// Shape numbers of one series: end, mid, max after t_0 and the three third-increments after t_0.
#[derive(Debug, Clone, Copy, Default)]
struct Shape {
    mid: f64,
    end: f64,
    max: f64,
    thirds: [f64; 3],
}

fn shape(x: &[f64]) -> Shape {
    let s = if x.len() > 1 { &x[1..] } else { x };
    let m = s.len();
    if m < 3 {
        return Shape::default();
    }
    let around = |k: usize| mean(&s[k.saturating_sub(1)..(k + 2).min(m)]);
    let third = |k: usize| around((k * (m - 1)) / 3);
    Shape {
        mid: around(m / 2),
        end: mean(&s[m - 3..]),
        max: s.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        thirds: [third(1) - third(0), third(2) - third(1), s[m - 1] - third(2)],
    }
}

fn late(sh: &Shape) -> f64 {
    (sh.end - sh.mid) / sh.end.abs().max(1e-300)
}

/// Per-seed values of `f` for case `k`.
fn per_seed(r: &[CaseResult], k: usize, f: impl Fn(&SeedRun) -> f64) -> Vec<f64> {
    r[k].seeds.iter().map(f).collect()
}

/// Per-seed differences f(b) − f(a) (seeds paired in order).
fn diff(r: &[CaseResult], a: usize, b: usize, f: impl Fn(&SeedRun) -> f64) -> Vec<f64> {
    r[a].seeds.iter().zip(&r[b].seeds).map(|(x, y)| f(y) - f(x)).collect()
}

fn zs(s: &SeedRun) -> Shape {
    shape(&s.z)
}
fn vs(s: &SeedRun) -> Shape {
    shape(&s.v)
}

/// Index (≥ 2) of the minimum of the seed-mean Z̄_b over the first half of the samples (after the first sample,
/// the reference of the early checks).
fn early_min(r: &CaseResult) -> usize {
    let m = r.mean(|s| &s.z);
    let half = (m.len() / 2).max(3).min(m.len());
    (2..half).min_by(|&a, &b| m[a].total_cmp(&m[b])).unwrap_or(1)
}

fn trend(id: &'static str, reading: &str, s2: &'static str, criterion: &'static str, checks: Vec<Check>) -> Trend {
    Trend {
        id,
        reading: reading.to_string(),
        s2,
        criterion,
        status: Status::all(checks.iter().map(|c| c.status)),
        checks,
    }
}

fn members(sweeps: &[Sweep], title: &str) -> Vec<usize> {
    sweeps
        .iter()
        .find(|(t, _)| t == title)
        .map(|(_, m)| m.iter().map(|(_, k)| *k).collect())
        .unwrap_or_default()
}

/// T1–T11 on the main reading, then T9–T11 for every alternative reading.
pub fn evaluate_trends(p: &S2StudyParams, cases: &[Case], sweeps: &[Sweep], r: &[CaseResult]) -> Vec<Trend> {
    use super::params::{LIQUID_LOADING, SOLID_FRACTION, WETTING_ZONE};
    let main = p.reading().label();
    let mut out = Vec::new();
    let phi = members(sweeps, SOLID_FRACTION);
    if phi.len() >= 2 {
        out.extend(phi_trends(&main, &phi, r));
    }
    let q = members(sweeps, LIQUID_LOADING);
    let nq = q.len() / 2;
    if nq >= 2 {
        out.extend(q_trends(&main, &q[..nq], &q[nq..], r));
    }
    let wz = members(sweeps, WETTING_ZONE);
    if wz.len() >= 2 {
        out.extend(wz_trends(&main, &wz, r));
    }
    for (k, reading) in p.alternative_readings.iter().enumerate() {
        let m = members(sweeps, &format!("{WETTING_ZONE}_reading{}", k + 1));
        if m.len() >= 2 && m.iter().all(|&i| cases[i].reading == *reading) {
            out.extend(wz_trends(&reading.label(), &m, r));
        }
    }
    out
}

fn phi_trends(reading: &str, phi: &[usize], r: &[CaseResult]) -> Vec<Trend> {
    let mut out = Vec::new();
    let pairs: Vec<(usize, usize)> = phi.windows(2).map(|w| (w[0], w[1])).collect();
    out.push(trend(
        "T1",
        reading,
        "At t_0, Z_b is higher for higher phi",
        "at the beginning (first sample after t_0): Z_b of each phi minus that of the next lower phi > 0",
        pairs
            .iter()
            .enumerate()
            .map(|(k, &(a, b))| {
                Check::new(
                    format!("dZ_b(first sample) phi{}->{}", k + 1, k + 2),
                    &diff(r, a, b, |s| s.z[1]),
                    Test::Above(0.0),
                )
            })
            .collect(),
    ));
    let (lo, hi) = (&phi[..phi.len() - 1], phi[phi.len() - 1]);
    let k_min = early_min(&r[hi]);
    let mut checks: Vec<Check> = lo
        .iter()
        .enumerate()
        .map(|(n, &k)| {
            Check::new(
                format!("phi{}: Z_b(end) - Z_b(first sample)", n + 1),
                &per_seed(r, k, |s| zs(s).end - s.z[1]),
                Test::Above(0.0),
            )
        })
        .collect();
    checks.push(Check::new(
        format!(
            "highest phi: Z_b(first sample) - Z_b(early min, strain {:.2})",
            r[hi].strain().get(k_min).copied().unwrap_or(0.0)
        ),
        &per_seed(r, hi, |s| s.z[1] - s.z[k_min]),
        Test::Above(0.0),
    ));
    checks.push(Check::new(
        "highest phi: Z_b(end) - Z_b(early min)",
        &per_seed(r, hi, |s| zs(s).end - s.z[k_min]),
        Test::Above(0.0),
    ));
    out.push(trend(
        "T2",
        reading,
        "Under shear Z_b rises for phi = 0.3, 0.4; for 0.5 it first falls, then recovers somewhat",
        "lower phi: Z_b(end) - Z_b(first sample) > 0; highest phi: Z_b falls from the first sample to the early minimum of the seed-mean curve (first half) and rises after it",
        checks,
    ));
    let mut checks: Vec<Check> = pairs
        .iter()
        .enumerate()
        .map(|(k, &(a, b))| {
            Check::new(
                format!("time-mean dV_bf phi{}->{}", k + 1, k + 2),
                &diff(r, a, b, |s| mean(&s.v[1..])),
                Test::Above(0.0),
            )
        })
        .collect();
    for (k, &(a, b)) in pairs.iter().enumerate() {
        let n = r[a].len().min(r[b].len());
        checks.push(Check::new(
            format!("min over samples of dV_bf phi{}->{}", k + 1, k + 2),
            &r[a]
                .seeds
                .iter()
                .zip(&r[b].seeds)
                .map(|(x, y)| (1..n).map(|s| y.v[s] - x.v[s]).fold(f64::INFINITY, f64::min))
                .collect::<Vec<_>>(),
            Test::Above(0.0),
        ));
    }
    checks.push(Check::new(
        "lowest phi: late V_bf change",
        &per_seed(r, phi[0], |s| late(&vs(s))),
        Test::Above(RISE),
    ));
    for (n, &k) in phi[1..].iter().enumerate() {
        checks.push(Check::new(
            format!("phi{}: late V_bf change", n + 2),
            &per_seed(r, k, |s| late(&vs(s))),
            Test::Within(-EQ, EQ),
        ));
    }
    out.push(trend(
        "T3",
        reading,
        "V_bf is higher for higher phi at all times; equilibrates for 0.4, 0.5, keeps rising for 0.3",
        "V_bf of each phi above the next lower one (time mean after t_0 and minimum over samples, per seed); late change > 2 % for the lowest phi, within ±5 % for the others",
        checks,
    ));
    out.push(trend(
        "T4",
        reading,
        "At phi = 0.5 early shearing lowers Z_b while V_bf rises (elongation then rupture)",
        "highest phi, from the first sample after t_0 to the early minimum of the seed-mean Z_b: Z_b falls while V_bf rises",
        vec![
            Check::new("Z_b(first sample) - Z_b(early min)", &per_seed(r, hi, |s| s.z[1] - s.z[k_min]), Test::Above(0.0)),
            Check::new("V_bf(early min) - V_bf(first sample)", &per_seed(r, hi, |s| s.v[k_min] - s.v[1]), Test::Above(0.0)),
        ],
    ));
    out
}

fn q_trends(reading: &str, q: &[usize], qhs: &[usize], r: &[CaseResult]) -> Vec<Trend> {
    let mut out = Vec::new();
    let pairs: Vec<(usize, usize)> = q.windows(2).map(|w| (w[0], w[1])).collect();
    let mut checks = Vec::new();
    for (k, &(a, b)) in pairs.iter().enumerate() {
        checks.push(Check::new(
            format!("dZ_b(end) Q{}->{}", k + 1, k + 2),
            &diff(r, a, b, |s| zs(s).end),
            Test::Above(0.0),
        ));
        checks.push(Check::new(
            format!("dV_bf(end) Q{}->{}", k + 1, k + 2),
            &diff(r, a, b, |s| vs(s).end),
            Test::Above(0.0),
        ));
    }
    out.push(trend(
        "T5",
        reading,
        "Larger Q_lod gives larger Z_b and V_bf",
        "Z_b(end) and V_bf(end) of each Q_lod minus those of the next lower one > 0 (base shear rate)",
        checks,
    ));
    let mut checks = vec![
        Check::new(
            "lowest Q: first-third rise d1",
            &per_seed(r, q[0], |s| zs(s).thirds[0]),
            Test::Above(0.0),
        ),
        Check::new(
            "lowest Q: d1/2 - d2 (plateau)",
            &per_seed(r, q[0], |s| 0.5 * zs(s).thirds[0] - zs(s).thirds[1]),
            Test::Above(0.0),
        ),
        Check::new(
            "lowest Q: d3 - d2 (rises again)",
            &per_seed(r, q[0], |s| zs(s).thirds[2] - zs(s).thirds[1]),
            Test::Above(0.0),
        ),
    ];
    for (n, &k) in q[1..].iter().enumerate() {
        for t in 0..3 {
            checks.push(Check::new(
                format!("Q{}: d{}", n + 2, t + 1),
                &per_seed(r, k, |s| zs(s).thirds[t]),
                Test::Above(0.0),
            ));
        }
    }
    out.push(trend(
        "T6",
        reading,
        "Lowest Q_lod: Z_b rises, plateaus, rises again; higher Q_lod: Z_b rises monotonically",
        "Z_b increments over the three thirds after t_0: lowest Q_lod d1 > 0, d2 < d1/2, d3 > d2; others d1, d2, d3 > 0",
        checks,
    ));
    let base = q[q.len() / 2];
    out.push(trend(
        "T7",
        reading,
        "V_bf reaches its plateau while Z_b is still rising",
        "reference case: late V_bf change within ±5 %, late Z_b change > 2 %",
        vec![
            Check::new(
                "late V_bf change",
                &per_seed(r, base, |s| late(&vs(s))),
                Test::Within(-EQ, EQ),
            ),
            Check::new(
                "late Z_b change",
                &per_seed(r, base, |s| late(&zs(s))),
                Test::Above(RISE),
            ),
        ],
    ));
    let gain = |a: usize, b: usize| diff(r, a, b, |s| zs(s).end);
    let mut checks: Vec<Check> = q
        .iter()
        .zip(qhs)
        .enumerate()
        .map(|(k, (&a, &b))| {
            Check::new(
                format!("Q{}: Z_b(end) high - base shear", k + 1),
                &gain(a, b),
                Test::Above(0.0),
            )
        })
        .collect();
    for k in 1..q.len().min(qhs.len()) {
        let (g0, g1) = (gain(q[k - 1], qhs[k - 1]), gain(q[k], qhs[k]));
        let d: Vec<f64> = g1.iter().zip(&g0).map(|(a, b)| a - b).collect();
        checks.push(Check::new(
            format!("gain Q{} - gain Q{}", k + 1, k),
            &d,
            Test::Above(0.0),
        ));
    }
    out.push(trend(
        "T8",
        reading,
        "Higher shear raises Z_b further, more so at higher Q_lod",
        "at equal strain: Z_b(end, high shear) - Z_b(end, base) > 0 for every Q_lod, and the gain grows with Q_lod (see the regime map for other rates)",
        checks,
    ));
    out
}

fn wz_trends(reading: &str, wz: &[usize], r: &[CaseResult]) -> Vec<Trend> {
    let mut out = Vec::new();
    let norm = |s: &SeedRun| -> Vec<f64> {
        let e = vs(s).end.abs().max(1e-300);
        s.v.iter().map(|v| v / e).collect()
    };
    let (narrow, wide) = (wz[0], wz[wz.len() - 1]);
    let checks = wz[1..]
        .iter()
        .enumerate()
        .map(|(n, &k)| {
            let dev: Vec<f64> = r[narrow]
                .seeds
                .iter()
                .zip(&r[k].seeds)
                .map(|(a, b)| {
                    norm(a)
                        .iter()
                        .zip(norm(b))
                        .skip(1)
                        .map(|(x, y)| (x - y).abs())
                        .fold(0.0, f64::max)
                })
                .collect();
            Check::new(
                format!("WZ{}: max |normalised V_bf - narrowest|", n + 2),
                &dev,
                Test::Below(0.2),
            )
        })
        .collect();
    out.push(trend(
        "T9",
        reading,
        "The V_bf rise pattern is essentially unchanged by the WZ width",
        "per seed, max over samples of |V_bf/V_bf(end) - the same for the narrowest WZ| < 0.2 for every width",
        checks,
    ));
    out.push(trend(
        "T10",
        reading,
        "Narrow WZ: later, bridge liquid returns to the surfaces; V_bf rises very little",
        "narrowest WZ: V_bf(end) < 0.95 max V_bf (liquid back on surfaces), and its rise max - V_bf(first sample) below the widest WZ's",
        vec![
            Check::new("narrowest: 0.95 max V_bf - V_bf(end)", &per_seed(r, narrow, |s| 0.95 * vs(s).max - vs(s).end), Test::Above(0.0)),
            Check::new(
                "rise widest - rise narrowest",
                &diff(r, narrow, wide, |s| vs(s).max - s.v.get(1).copied().unwrap_or(0.0)),
                Test::Above(0.0),
            ),
        ],
    ));
    let mut checks = Vec::new();
    for (n, &k) in wz.iter().enumerate() {
        checks.push(Check::new(
            format!("WZ{}: late V_bf change", n + 1),
            &per_seed(r, k, |s| late(&vs(s))),
            Test::Within(-EQ, EQ),
        ));
        checks.push(Check::new(
            format!("WZ{}: late Z_b rise", n + 1),
            &per_seed(r, k, |s| zs(s).end - zs(s).mid),
            Test::Above(0.0),
        ));
    }
    checks.push(Check::new(
        "late Z_b rise widest - narrowest",
        &diff(r, narrow, wide, |s| zs(s).end - zs(s).mid),
        Test::Above(0.0),
    ));
    out.push(trend(
        "T11",
        reading,
        "For all WZ, Z_b keeps rising after V_bf equilibrates; more so for the wider zone",
        "every WZ: late V_bf change within ±5 % and late Z_b rise (end - mid) > 0; the widest's late rise above the narrowest's",
        checks,
    ));
    out
}
