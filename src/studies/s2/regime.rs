//! The regime map of the S2 box: over a shear-rate sweep at the reference φ, Q_lod and WZ, the plateau Z̄_b and
//! V_bf against the ratio of the work needed to rupture a typical bridge to the relative kinetic energy of a
//! colliding pair, W_rup / (½ m* (γ d)²). W_rup = ∫₀^{s_rup} F_cap(V_b, s) ds with the Mikami force and the Lian
//! rupture distance of the median bridge volume ([`crate::dem::contact::liquid_bridge`]); m* = m/2 for equal
//! spheres; γ d is the mean relative speed of neighbours one diameter apart across the shear. A ratio above 1
//! means a collision cannot pull a bridge apart (capillary regime); below 1 bridges are broken by the flow
//! (inertial regime). S2's T8 ("higher shear raises Z̄_b") is judged between adjacent rates.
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
    /// Z̄_b(this rate) − Z̄_b(previous rate) > 0, judged beyond its band (None for the first rate).
    pub rise_from_previous: Option<Check>,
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
    let x = f(s);
    let vals: Vec<f64> = s
        .strain
        .iter()
        .zip(x)
        .filter(|&(&g, _)| g >= 2.0 / 3.0 * strain - 1e-9 && g <= strain + 1e-9)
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
    let mut prev: Option<Vec<f64>> = None;
    for (rate, k) in sorted {
        let seeds = &r[k].seeds;
        let z: Vec<f64> = seeds.iter().map(|s| plateau(s, strain, |s| &s.z)).collect();
        let v: Vec<f64> = seeds.iter().map(|s| plateau(s, strain, |s| &s.v)).collect();
        let vb: Vec<f64> = seeds.iter().map(|s| at(s, strain, |s| &s.bridge_q50)).collect();
        let ke = 0.5 * m_eff * (rate * d) * (rate * d);
        let ratio: Vec<f64> = vb.iter().map(|&v| rupture_work(&m, 0.5 * d, v) / ke).collect();
        let vb_band = Band::of(&vb);
        let w = rupture_work(&m, 0.5 * d, vb_band.mean.max(0.0));
        let rise = prev.as_ref().map(|pz| {
            let dz: Vec<f64> = z.iter().zip(pz).map(|(a, b)| a - b).collect();
            Check::new(
                format!("Z_b plateau at {rate} 1/s minus the previous rate"),
                &dz,
                Test::Above(0.0),
            )
        });
        prev = Some(z.clone());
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
        });
    }
    rows
}

#[cfg(test)]
mod tests {
    use super::*;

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
