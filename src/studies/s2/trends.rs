//! Evaluation of S2's trends T1–T11 from the measured Z̄_b and V_bf series, each with an explicit criterion.
#[allow(unused_imports)]
use super::*;

/// One evaluated trend.
#[derive(Debug, Clone, PartialEq)]
pub struct Trend {
    pub id: &'static str,
    pub s2: &'static str,
    pub criterion: &'static str,
    pub measured: String,
    pub holds: bool,
}

/// Summary numbers of one series after t_0 (index 1 on): start, early minimum (first half), mid (mean of three
/// samples around the middle), end (mean of the last three samples), maximum, and the three third-increments.
#[derive(Debug, Clone, Copy, Default)]
struct Shape {
    start: f64,
    min_first_half: f64,
    argmin_first_half: usize,
    mid: f64,
    end: f64,
    max: f64,
    thirds: [f64; 3],
}

fn mean(x: &[f64]) -> f64 {
    if x.is_empty() {
        0.0
    } else {
        x.iter().sum::<f64>() / x.len() as f64
    }
}

fn shape(x: &[f64]) -> Shape {
    let s = if x.len() > 1 { &x[1..] } else { x };
    let m = s.len();
    if m < 3 {
        return Shape::default();
    }
    let around = |k: usize| mean(&s[k.saturating_sub(1)..(k + 2).min(m)]);
    let half = &s[..m.div_ceil(2)];
    let (argmin, min) = half.iter().enumerate().fold(
        (0, f64::INFINITY),
        |(ka, a), (k, &b)| if b < a { (k, b) } else { (ka, a) },
    );
    let third = |k: usize| around((k * (m - 1)) / 3);
    Shape {
        start: s[0],
        min_first_half: min,
        argmin_first_half: argmin,
        mid: around(m / 2),
        end: mean(&s[m - 3..]),
        max: s.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        thirds: [third(1) - third(0), third(2) - third(1), s[m - 1] - third(2)],
    }
}

/// Relative change over the last half, (end − mid)/|end|.
fn late_change(sh: &Shape) -> f64 {
    (sh.end - sh.mid) / sh.end.abs().max(1e-300)
}

fn increasing(x: &[f64]) -> bool {
    x.windows(2).all(|w| w[1] > w[0])
}

fn list(x: &[f64]) -> String {
    x.iter().map(|v| format!("{v:.3}")).collect::<Vec<_>>().join(" / ")
}

/// Evaluates T1–T11 on the measured series (criteria in the `criterion` strings; "equilibrated" means
/// |late change| ≤ 5 %, "rising" late change > 2 %).
pub fn evaluate_trends(p: &S2StudyParams, _cases: &[Case], sweeps: &[Sweep], r: &[CaseResult]) -> Vec<Trend> {
    const EQ: f64 = 0.05;
    const RISE: f64 = 0.02;
    let idx = |s: usize| -> Vec<usize> { sweeps[s].1.iter().map(|(_, k)| *k).collect() };
    let (phi, qall, wz) = (idx(0), idx(1), idx(2));
    let nq = p.liquid_loadings.len();
    let (q, qhs) = (qall[..nq].to_vec(), qall[nq..].to_vec());
    let zs = |k: usize| shape(&r[k].z);
    // Z_b of case k at the sample nearest to a strain.
    let z_near = |k: usize, g: f64| {
        let c = &r[k];
        (0..c.strain.len())
            .min_by(|&a, &b| (c.strain[a] - g).abs().total_cmp(&(c.strain[b] - g).abs()))
            .map_or(0.0, |s| c.z[s])
    };
    let vs = |k: usize| shape(&r[k].v);
    let mut out = Vec::new();
    let mut push = |id, s2, criterion, measured: String, holds| {
        out.push(Trend {
            id,
            s2,
            criterion,
            measured,
            holds,
        })
    };

    // T1
    let z0: Vec<f64> = phi.iter().map(|&k| zs(k).start).collect();
    push(
        "T1",
        "At t_0, Z_b is higher for higher phi",
        "Z_b(t_0) strictly increasing over the phi list",
        format!("Z_b(t_0) = {} for phi = {}", list(&z0), list(&p.solid_fractions)),
        increasing(&z0),
    );
    // T2
    let (lo, hi) = (&phi[..phi.len() - 1], phi[phi.len() - 1]);
    let rises: Vec<bool> = lo.iter().map(|&k| zs(k).end > zs(k).start).collect();
    let h = zs(hi);
    let dip = h.min_first_half < h.start && h.end > h.min_first_half;
    push(
        "T2",
        "Under shear Z_b rises for phi = 0.3, 0.4; for 0.5 it first falls, then recovers somewhat",
        "Z_b(end) > Z_b(t_0) for all but the highest phi; highest phi: min over the first half < Z_b(t_0) and Z_b(end) > that min",
        format!(
            "lower phi Z_b t_0 -> end: {}; highest phi: t_0 {:.3}, first-half min {:.3}, end {:.3}",
            lo.iter()
                .map(|&k| format!("{:.3} -> {:.3}", zs(k).start, zs(k).end))
                .collect::<Vec<_>>()
                .join(", "),
            h.start,
            h.min_first_half,
            h.end
        ),
        rises.iter().all(|&b| b) && dip,
    );
    // T3
    let n = phi.iter().map(|&k| r[k].v.len()).min().unwrap_or(0);
    let ordered = (1..n)
        .filter(|&s| increasing(&phi.iter().map(|&k| r[k].v[s]).collect::<Vec<_>>()))
        .count();
    let frac = if n > 1 { ordered as f64 / (n - 1) as f64 } else { 0.0 };
    let ch: Vec<f64> = phi.iter().map(|&k| late_change(&vs(k))).collect();
    let eq_hi = ch[1..].iter().all(|c| c.abs() <= EQ);
    let rise_lo = ch[0] > RISE;
    push(
        "T3",
        "V_bf is higher for higher phi at all times; equilibrates for 0.4, 0.5, keeps rising for 0.3",
        "V_bf increasing in phi at >= 90 % of samples; late change <= 5 % for all but the lowest phi, > 2 % for the lowest",
        format!(
            "ordered at {:.0} % of samples; late V_bf change {} ; V_bf end {}",
            100.0 * frac,
            ch.iter()
                .map(|c| format!("{:+.1} %", 100.0 * c))
                .collect::<Vec<_>>()
                .join(" / "),
            list(&phi.iter().map(|&k| vs(k).end).collect::<Vec<_>>())
        ),
        frac >= 0.9 && eq_hi && rise_lo,
    );
    // T4
    let vh = &r[hi].v;
    let at = (h.argmin_first_half + 1).min(vh.len().saturating_sub(1));
    let v_at = vh.get(at).copied().unwrap_or(0.0);
    let v_t0 = vh.get(1).copied().unwrap_or(0.0);
    push(
        "T4",
        "At phi = 0.5 early shearing lowers Z_b while V_bf rises (elongation then rupture)",
        "highest phi: at the first-half minimum of Z_b, Z_b < Z_b(t_0) and V_bf > V_bf(t_0)",
        format!(
            "Z_b {:.3} -> {:.3}, V_bf {:.3} -> {:.3} (t_0 -> strain {:.2})",
            h.start,
            h.min_first_half,
            v_t0,
            v_at,
            r[hi].strain.get(at).copied().unwrap_or(0.0)
        ),
        h.min_first_half < h.start && v_at > v_t0,
    );
    // T5
    let zl: Vec<f64> = q.iter().map(|&k| zs(k).end).collect();
    let vl: Vec<f64> = q.iter().map(|&k| vs(k).end).collect();
    push(
        "T5",
        "Larger Q_lod gives larger Z_b and V_bf",
        "Z_b(end) and V_bf(end) strictly increasing over the Q_lod list (base shear rate)",
        format!(
            "Z_b end {}; V_bf end {} for Q_lod {:?}",
            list(&zl),
            list(&vl),
            p.liquid_loadings
        ),
        increasing(&zl) && increasing(&vl),
    );
    // T6
    let t_lo = zs(q[0]).thirds;
    let plateau_then_rise = t_lo[0] > 0.0 && t_lo[1] < 0.5 * t_lo[0] && t_lo[2] > t_lo[1];
    let mono: Vec<bool> = q[1..].iter().map(|&k| zs(k).thirds.iter().all(|&d| d > 0.0)).collect();
    push(
        "T6",
        "Lowest Q_lod: Z_b rises, plateaus, rises again; higher Q_lod: Z_b rises monotonically",
        "lowest Q_lod: Z_b increments over the three thirds d1 > 0, d2 < d1/2, d3 > d2; others: all three increments > 0",
        format!(
            "lowest Q_lod thirds {}; others {}",
            t_lo.iter().map(|d| format!("{d:+.3}")).collect::<Vec<_>>().join(" "),
            q[1..]
                .iter()
                .map(|&k| zs(k)
                    .thirds
                    .iter()
                    .map(|d| format!("{d:+.3}"))
                    .collect::<Vec<_>>()
                    .join(" "))
                .collect::<Vec<_>>()
                .join("; ")
        ),
        plateau_then_rise && mono.iter().all(|&b| b),
    );
    // T7
    let base = q[nq / 2];
    let (cz, cv) = (late_change(&zs(base)), late_change(&vs(base)));
    push(
        "T7",
        "V_bf reaches its plateau while Z_b is still rising",
        "reference case: |late V_bf change| <= 5 % and late Z_b change > 2 %",
        format!("late change: V_bf {:+.1} %, Z_b {:+.1} %", 100.0 * cv, 100.0 * cz),
        cv.abs() <= EQ && cz > RISE,
    );
    // T8
    let gain: Vec<f64> = q.iter().zip(&qhs).map(|(&a, &b)| zs(b).end - zs(a).end).collect();
    push(
        "T8",
        "Higher shear raises Z_b further, more so at higher Q_lod",
        "at equal strain: Z_b(end, high shear) > Z_b(end, base) for every Q_lod, and the gain is increasing in Q_lod",
        format!(
            "gain in Z_b(end) at {}x shear, equal strain: {}; for information, at equal time (base case at strain \
             {:.2}): {}",
            p.high_shear_factor,
            list(&gain),
            p.strain / p.high_shear_factor,
            list(
                &q.iter()
                    .zip(&qhs)
                    .map(|(&a, &b)| zs(b).end - z_near(a, p.strain / p.high_shear_factor))
                    .collect::<Vec<_>>()
            )
        ),
        gain.iter().all(|&g| g > 0.0) && increasing(&gain),
    );
    // T9
    let norm = |k: usize| -> Vec<f64> {
        let e = vs(k).end.abs().max(1e-300);
        r[k].v.iter().map(|v| v / e).collect()
    };
    let reference = norm(wz[0]);
    let dev: Vec<f64> = wz[1..]
        .iter()
        .map(|&k| {
            norm(k)
                .iter()
                .zip(&reference)
                .skip(1)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
        })
        .collect();
    push(
        "T9",
        "The V_bf rise pattern is essentially unchanged by the WZ width",
        "max over samples of |V_bf/V_bf(end) - same for the narrowest WZ| <= 0.2 for every width",
        format!("max deviation of the normalised V_bf curves: {}", list(&dev)),
        dev.iter().all(|&d| d <= 0.2),
    );
    // T10
    let (wn, ww) = (vs(wz[0]), vs(wz[wz.len() - 1]));
    let back = wn.end < 0.95 * wn.max;
    let small_rise = wn.max - wn.start < ww.max - ww.start;
    push(
        "T10",
        "Narrow WZ: later, bridge liquid returns to the surfaces; V_bf rises very little",
        "narrowest WZ: V_bf(end) < 0.95 max V_bf, and its rise max - V_bf(t_0) smaller than the widest WZ's",
        format!(
            "narrowest: V_bf t_0 {:.3}, max {:.3}, end {:.3}; widest: t_0 {:.3}, max {:.3}",
            wn.start, wn.max, wn.end, ww.start, ww.max
        ),
        back && small_rise,
    );
    // T11
    let cvz: Vec<(f64, f64)> = wz
        .iter()
        .map(|&k| (late_change(&vs(k)), zs(k).end - zs(k).mid))
        .collect();
    let all = cvz.iter().all(|&(cv, dz)| cv.abs() <= EQ && dz > 0.0);
    let wider = cvz[cvz.len() - 1].1 > cvz[0].1;
    push(
        "T11",
        "For all WZ, Z_b keeps rising after V_bf equilibrates; more so for the wider zone",
        "every WZ: |late V_bf change| <= 5 % and late Z_b rise > 0; late Z_b rise of the widest > narrowest",
        format!(
            "late V_bf change / late Z_b rise: {}",
            cvz.iter()
                .map(|(a, b)| format!("{:+.1} % / {:+.3}", 100.0 * a, b))
                .collect::<Vec<_>>()
                .join(", ")
        ),
        all && wider,
    );
    out
}
