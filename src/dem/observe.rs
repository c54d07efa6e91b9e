//! Read-only observers: one `dem_observables` row from the current world state (never mutates it).
//!
//! Granular temperature T = (1/3N) Σ |v_i − u(x_i)|² (mobile particles, u the imposed flow); stress
//! σ = (1/V)[Σ m v′⊗v′ + Σ_c b⊗F] (compression positive, contact part from the last force evaluation);
//! coordination Z = 2 C/N (C = touching contacts; bridged pairs held apart count only as bridges);
//! bridges per particle Z̄_b = 2 N_b/N and bridge liquid fraction V_bf (S2 eq. 12–13, see [`super::liquid`]).
use super::schema::DEM_OBSERVABLES;
use super::world::World;
use crate::io::{Column, TableData};

/// One row of observables.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ObservableRow {
    pub time: f64,
    pub step: u64,
    pub particles: u64,
    pub coordination: f64,
    pub granular_temperature: f64,
    /// Row-major 3 × 3 stress (Pa).
    pub stress: [f64; 9],
    pub collision_rate: f64,
    pub kinetic_energy: f64,
    pub solid_fraction: f64,
    /// Z̄_b = 2 N_b / n_p (S2 eq. 13, each bridge counted once).
    pub bridges_per_particle: f64,
    /// V_bf = Σ V_b / (Σ V_b + Σ L) (S2 eq. 12).
    pub bridge_liquid_fraction: f64,
}

/// Samples the world; `collision_rate` is supplied by the caller (events in the interval / interval).
pub fn sample(w: &World, collision_rate: f64) -> ObservableRow {
    let p = &w.particles;
    let n = p.len();
    let mobile = (0..n).filter(|&i| p.inv_mass[i] > 0.0).count().max(1);
    let mut kin = [0.0; 9];
    let mut t_sum = 0.0;
    for i in (0..n).filter(|&i| p.inv_mass[i] > 0.0) {
        let vp = (p.v[i] - w.bx.mean_flow(p.x[i])).to_array();
        let m = 1.0 / p.inv_mass[i];
        t_sum += vp.iter().map(|c| c * c).sum::<f64>();
        for a in 0..3 {
            for b in 0..3 {
                kin[3 * a + b] += m * vp[a] * vp[b];
            }
        }
    }
    let vol = w.bx.volume();
    let mut stress = [0.0; 9];
    for k in 0..9 {
        stress[k] = (kin[k] + w.tally.contact_virial[k]) / vol;
    }
    let inv = w.liquid_inventory();
    ObservableRow {
        bridges_per_particle: 2.0 * inv.count as f64 / n.max(1) as f64,
        bridge_liquid_fraction: if inv.total() > 0.0 {
            inv.bridges / inv.total()
        } else {
            0.0
        },
        time: w.time,
        step: w.step,
        particles: n as u64,
        coordination: 2.0 * w.tally.contacts as f64 / n.max(1) as f64,
        granular_temperature: t_sum / (3.0 * mobile as f64),
        stress,
        collision_rate,
        kinetic_energy: w.kinetic_energy(),
        solid_fraction: p.volume() / vol,
    }
}

/// Rows → a `dem_observables` table (columns in schema order).
pub fn to_table(rows: &[ObservableRow]) -> TableData {
    let f = |g: &dyn Fn(&ObservableRow) -> f64| Column::F64(rows.iter().map(g).collect());
    TableData::named(
        &DEM_OBSERVABLES,
        vec![
            ("time_s", f(&|r| r.time)),
            ("step", Column::U64(rows.iter().map(|r| r.step).collect())),
            ("particles", Column::U64(rows.iter().map(|r| r.particles).collect())),
            ("coordination_number", f(&|r| r.coordination)),
            ("granular_temperature_m2_s2", f(&|r| r.granular_temperature)),
            ("stress_xx_pa", f(&|r| r.stress[0])),
            ("stress_yy_pa", f(&|r| r.stress[4])),
            ("stress_zz_pa", f(&|r| r.stress[8])),
            ("stress_xy_pa", f(&|r| 0.5 * (r.stress[1] + r.stress[3]))),
            ("stress_xz_pa", f(&|r| 0.5 * (r.stress[2] + r.stress[6]))),
            ("stress_yz_pa", f(&|r| 0.5 * (r.stress[5] + r.stress[7]))),
            ("collision_rate_per_s", f(&|r| r.collision_rate)),
            ("kinetic_energy_j", f(&|r| r.kinetic_energy)),
            ("solid_fraction", f(&|r| r.solid_fraction)),
            ("bridges_per_particle", f(&|r| r.bridges_per_particle)),
            ("bridge_liquid_fraction", f(&|r| r.bridge_liquid_fraction)),
        ],
    )
    .expect("the writer names every schema column once")
}
