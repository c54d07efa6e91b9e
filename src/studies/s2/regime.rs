//! The regime map of the S2 box: over a shear-rate sweep at the reference φ, Q_lod and WZ, the plateau Z̄_b and
//! V_bf against the ratio of the work needed to rupture a typical bridge to the relative kinetic energy of a
//! colliding pair, W_rup / (½ m* (γ d)²). W_rup = ∫₀^{s_rup} F_cap(V_b, s) ds with the Mikami force and the Lian
//! rupture distance of the median bridge volume ([`crate::dem::contact::liquid_bridge`]); m* = m/2 for equal
//! spheres; γ d is the mean relative speed of neighbours one diameter apart across the shear. A ratio above 1
//! means a collision cannot pull a bridge apart (capillary regime); below 1 bridges are broken by the flow
//! (inertial regime). S2's T8 ("higher shear raises Z̄_b") is judged between adjacent rates, at equal strain
//! and at equal time (S2's axes carry no units and its text says "as the shearing time increases"; at equal
//! time the higher rate has sheared r₂/r₁ times as far).
use super::params::{Case, S2StudyParams, Sweep};
use super::run::{CaseResult, SeedRun};
use super::stats::{Band, Check, Test};
use crate::dem::{BridgeModel, MikamiBridge};

/// One shear rate of the map.
#[derive(Debug, Clone, PartialEq)]
pub struct RegimeRow {
    pub rate: f64,
    pub case: usize,
    /// Seed bands of the plateau Z̄_b and V_bf (means over the last third of the map's strain).
    pub z: Band,
    pub v: Band,
    /// Median bridge volume at the map's strain (m³).
    pub bridge_volume: Band,
    /// W_rup / (½ m* (γ d)²).
    pub work_ratio: Band,
    /// Separation speed √(2 W_rup / m*) that ruptures the median bridge (m/s).
    pub critical_speed: f64,
    /// γ d (m/s).
    pub shear_speed: f64,
    /// Z̄_b(this rate) − Z̄_b(previous rate) > 0 at equal strain, judged beyond its band (None for the first
    /// rate).
    pub rise_from_previous: Option<Check>,
    /// The same at equal time: this rate's plateau window [⅔ S, S] of strain against the previous rate's samples
    /// over the same span of time, strains [⅔ S, S] · r_prev / r (None for the first rate).
    pub rise_at_equal_time: Option<Check>,
}

/// ∫₀^{s_rup} F_cap ds for a bridge of volume `v` between spheres of radius `r` (J; Simpson, 400 intervals).
pub fn rupture_work(m: &MikamiBridge, r: f64, v: f64) -> f64 {
    let s_rup = m.rupture_distance(v);
    if v <= 0.0 || s_rup <= 0.0 {
        return 0.0;
    }
    let n = 400;
    let h = s_rup / n as f64;
    let f = |k: usize| m.capillary_force(r, r, v, k as f64 * h);
    let mut sum = f(0) + f(n);
    for k in 1..n {
        sum += if k % 2 == 1 { 4.0 } else { 2.0 } * f(k);
    }
    sum * h / 3.0
}

/// Plateau window: samples with strain in [2/3 S, S].
fn plateau(s: &SeedRun, strain: f64, f: impl Fn(&SeedRun) -> &[f64]) -> f64 {
    window(s, 2.0 / 3.0 * strain, strain, f)
}

/// Mean of `f` over the samples with strain in [lo, hi] (0 when there are none).
fn window(s: &SeedRun, lo: f64, hi: f64, f: impl Fn(&SeedRun) -> &[f64]) -> f64 {
    let x = f(s);
    let vals: Vec<f64> = s
        .strain
        .iter()
        .zip(x)
        .filter(|&(&g, _)| g >= lo - 1e-9 && g <= hi + 1e-9)
        .map(|(_, &v)| v)
        .collect();
    if vals.is_empty() {
        0.0
    } else {
        vals.iter().sum::<f64>() / vals.len() as f64
    }
}

/// Value of `f` at the sample nearest to `strain`.
fn at(s: &SeedRun, strain: f64, f: impl Fn(&SeedRun) -> &[f64]) -> f64 {
    let x = f(s);
    (0..x.len().min(s.strain.len()))
        .min_by(|&a, &b| (s.strain[a] - strain).abs().total_cmp(&(s.strain[b] - strain).abs()))
        .map_or(0.0, |k| x[k])
}

/// The map over the `shear_rate` sweep (empty without one).
pub fn regime_map(p: &S2StudyParams, cases: &[Case], sweeps: &[Sweep], r: &[CaseResult]) -> Vec<RegimeRow> {
    let Some((_, members)) = sweeps.iter().find(|(t, _)| t == super::params::SHEAR_RATE) else {
        return vec![];
    };
    let m = match p.base.liquid.bridge {
        BridgeModel::Mikami(m) => m,
        BridgeModel::None => return vec![],
    };
    let d = p.base.particles.diameter_m;
    let mass = p.base.particles.density_kg_m3 * std::f64::consts::PI / 6.0 * d * d * d;
    let m_eff = 0.5 * mass;
    let strain = p.shear_rate_sweep_strain;
    let mut rows: Vec<RegimeRow> = Vec::new();
    let mut sorted: Vec<(f64, usize)> = members.iter().map(|(_, k)| (cases[*k].rate, *k)).collect();
    sorted.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut prev: Option<(Vec<f64>, f64, usize)> = None;
    for (rate, k) in sorted {
        let seeds = &r[k].seeds;
        let z: Vec<f64> = seeds.iter().map(|s| plateau(s, strain, |s| &s.z)).collect();
        let v: Vec<f64> = seeds.iter().map(|s| plateau(s, strain, |s| &s.v)).collect();
        let vb: Vec<f64> = seeds.iter().map(|s| at(s, strain, |s| &s.bridge_q50)).collect();
        let ke = 0.5 * m_eff * (rate * d) * (rate * d);
        let ratio: Vec<f64> = vb.iter().map(|&v| rupture_work(&m, 0.5 * d, v) / ke).collect();
        let vb_band = Band::of(&vb);
        let w = rupture_work(&m, 0.5 * d, vb_band.mean.max(0.0));
        let rise = prev.as_ref().map(|(pz, _, _)| {
            let dz: Vec<f64> = z.iter().zip(pz).map(|(a, b)| a - b).collect();
            Check::new(
                format!("Z_b plateau at {rate} 1/s minus the previous rate"),
                &dz,
                Test::Above(0.0),
            )
        });
        let rise_time = prev.as_ref().map(|(_, prate, pk)| {
            let f = prate / rate;
            let dz: Vec<f64> = z
                .iter()
                .zip(&r[*pk].seeds)
                .map(|(a, s)| a - window(s, 2.0 / 3.0 * strain * f, strain * f, |s| &s.z))
                .collect();
            Check::new(
                format!("Z_b plateau at {rate} 1/s minus the previous rate's over the same time"),
                &dz,
                Test::Above(0.0),
            )
        });
        prev = Some((z.clone(), rate, k));
        rows.push(RegimeRow {
            rate,
            case: k,
            z: Band::of(&z),
            v: Band::of(&v),
            bridge_volume: vb_band,
            work_ratio: Band::of(&ratio),
            critical_speed: (2.0 * w / m_eff).sqrt(),
            shear_speed: rate * d,
            rise_from_previous: rise,
            rise_at_equal_time: rise_time,
        });
    }
    rows
}

#[cfg(test)]
mod tests {
    use super::super::stats::Status;
    use super::*;

    /// Synthetic runs whose Z̄_b grows with time alone (plus a small seed offset): at equal strain a higher rate
    /// has had less time, so "higher shear raises Z̄_b" reverses; over the same time it is a tie, and a small
    /// rate-dependent bonus makes it hold.
    #[test]
    fn equal_time_and_equal_strain_readings_of_t8_differ_as_the_time_axis_says() {
        let mut p = S2StudyParams {
            shear_rate_sweep: vec![50.0, 100.0],
            shear_rate_sweep_strain: 6.0,
            sweeps: vec![super::super::params::SweepKind::ShearRate],
            ..S2StudyParams::default()
        };
        p.seeds = vec![1, 2, 3];
        let (cases, sweeps) = p.cases();
        let results: Vec<CaseResult> = cases
            .iter()
            .map(|c| CaseResult {
                seeds: (0..3)
                    .map(|k| {
                        let strain: Vec<f64> = (0..=60).map(|i| i as f64 * 0.25).collect();
                        let z = strain
                            .iter()
                            .map(|g| 100.0 * g / c.rate + 1e-3 * c.rate + 1e-3 * k as f64)
                            .collect();
                        SeedRun {
                            seed: k,
                            strain: strain.clone(),
                            v: vec![0.1; strain.len()],
                            bridge_q50: vec![5e-15; strain.len()],
                            z,
                            ..SeedRun::default()
                        }
                    })
                    .collect(),
            })
            .collect();
        let rows = regime_map(&p, &cases, &sweeps, &results);
        assert_eq!(rows.len(), 2);
        assert!(rows[0].rise_from_previous.is_none() && rows[0].rise_at_equal_time.is_none());
        let strain = rows[1].rise_from_previous.as_ref().unwrap();
        let time = rows[1].rise_at_equal_time.as_ref().unwrap();
        // Equal strain: 100 · 5/100 + 0.1 − (100 · 5/50 + 0.05) = −4.95 (the plateau mean strain is 5).
        assert_eq!(strain.status, Status::Fails, "{}", strain.describe());
        assert!((strain.band.mean + 4.95).abs() < 1e-9, "{}", strain.band.mean);
        // Equal time: the 50 1/s window is strains [2, 3], mean 2.5 → 100 · 2.5/50 = 5 = 100 · 5/100; the rate
        // bonus 0.1 − 0.05 remains.
        assert_eq!(time.status, Status::Holds, "{}", time.describe());
        assert!((time.band.mean - 0.05).abs() < 1e-9, "{}", time.band.mean);
    }

    #[test]
    fn rupture_work_of_a_constant_force_bridge_is_force_times_distance() {
        // For V* → large the Mikami force varies slowly; check Simpson against a fine trapezoid instead.
        let m = MikamiBridge::default();
        let (r, v) = (5e-4, 1e-13);
        let s = m.rupture_distance(v);
        let n = 200_000;
        let h = s / n as f64;
        let trap: f64 = (0..n)
            .map(|k| {
                0.5 * h * (m.capillary_force(r, r, v, k as f64 * h) + m.capillary_force(r, r, v, (k + 1) as f64 * h))
            })
            .sum();
        let w = rupture_work(&m, r, v);
        assert!((w - trap).abs() / trap < 1e-6, "{w} vs {trap}");
        // Bounded by F(0) s_rup (the force decreases with the gap).
        assert!(w < m.capillary_force(r, r, v, 0.0) * s && w > 0.0);
        assert_eq!(rupture_work(&m, r, 0.0), 0.0);
    }
}
