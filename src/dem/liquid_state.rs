//! Liquid on a running world (S2 §2.2, model.md §6.2): wetting a running world, the liquid inventory and the
//! `dem_liquid` rows. Observables: Z̄_b = 2 N_b / n_p with N_b the number of bridges, each counted once (S2 eq. 13
//! with Σ n_b,i = N_b); V_bf = Σ V_b / (Σ V_b + Σ L) (eq. 12). The configuration and the wetting zone live in
//! [`super::liquid`].
use super::liquid::{WettingZone, apply_wetting_zone, slab_source};
use super::world::World;

/// Liquid inventory of a world at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Inventory {
    /// Σ L over particles (m³).
    pub surface: f64,
    /// Σ V_b over bridges (m³).
    pub bridges: f64,
    /// Number of bridges (each counted once).
    pub count: u64,
}

impl Inventory {
    pub fn total(&self) -> f64 {
        self.surface + self.bridges
    }
}

impl World {
    /// Wets a running (e.g. dry pre-sheared) world: applies `zone` to the particles where they are now
    /// (replacing their surface liquid), starts its source if it has one, and gives every contact already
    /// touching a bridge when one of its two surfaces is now wet (a bridge forms at touch, S2 §2.2; the contact
    /// was made before the liquid arrived). Returns the number of wetted particles.
    pub fn wet(&mut self, zone: WettingZone, d_p: f64) -> usize {
        let length = self.bx.length.to_array();
        let n = apply_wetting_zone(zone, &mut self.particles, length, d_p);
        self.source = slab_source(zone, length, d_p);
        let liquid = &self.particles.liquid;
        for (k, slot) in self.neighbors.slots.iter_mut().enumerate() {
            if let Some(c) = slot.as_mut() {
                let [i, j] = self.neighbors.pairs[k];
                self.model
                    .form_bridge(&mut c.history, liquid[i as usize], liquid[j as usize]);
            }
        }
        n
    }

    /// Liquid added by the wetting-zone source so far (m³; 0 without a source).
    pub fn liquid_added(&self) -> f64 {
        self.source.map_or(0.0, |s| s.added)
    }

    /// Surface and bridge liquid, summed serially in store / pair order.
    pub fn liquid_inventory(&self) -> Inventory {
        let mut inv = Inventory {
            surface: self.particles.liquid.iter().sum(),
            ..Default::default()
        };
        for c in self
            .neighbors
            .slots
            .iter()
            .flatten()
            .filter(|c| c.history.bridge_formed)
        {
            inv.bridges += c.history.bridge_volume;
            inv.count += 1;
        }
        inv
    }

    /// Bridge volumes of the live bridges in pair order (m³).
    pub fn bridge_volumes(&self) -> Vec<f64> {
        self.neighbors
            .slots
            .iter()
            .flatten()
            .filter(|c| c.history.bridge_formed)
            .map(|c| c.history.bridge_volume)
            .collect()
    }
}

/// Quantile q ∈ [0, 1] of `xs` (linear interpolation between order statistics; 0 for an empty slice).
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    match sorted.len() {
        0 => 0.0,
        1 => sorted[0],
        n => {
            let h = q.clamp(0.0, 1.0) * (n - 1) as f64;
            let k = h.floor() as usize;
            let k1 = (k + 1).min(n - 1);
            sorted[k] + (h - k as f64) * (sorted[k1] - sorted[k])
        }
    }
}

/// One row of the `dem_liquid` table.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LiquidRow {
    pub time: f64,
    pub step: u64,
    pub inventory: Inventory,
    /// Particles carrying surface liquid L > 0.
    pub wet_particles: u64,
    /// Surface liquid quantiles (10, 50, 90 %, max) over all particles (m³).
    pub surface_q: [f64; 4],
    /// Bridge volume quantiles (10, 50, 90 %, max) over the live bridges (m³).
    pub bridge_q: [f64; 4],
}

/// Samples the liquid distribution of `w`.
pub fn sample(w: &World) -> LiquidRow {
    let qs = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        [
            quantile(&v, 0.1),
            quantile(&v, 0.5),
            quantile(&v, 0.9),
            quantile(&v, 1.0),
        ]
    };
    LiquidRow {
        time: w.time,
        step: w.step,
        inventory: w.liquid_inventory(),
        wet_particles: w.particles.liquid.iter().filter(|&&l| l > 0.0).count() as u64,
        surface_q: qs(w.particles.liquid.clone()),
        bridge_q: qs(w.bridge_volumes()),
    }
}

/// Rows → a `dem_liquid` table (columns in schema order).
pub fn to_table(rows: &[LiquidRow]) -> crate::io::TableData {
    use crate::io::Column;
    let f = |g: &dyn Fn(&LiquidRow) -> f64| Column::F64(rows.iter().map(g).collect());
    let mut columns = vec![
        ("time_s", f(&|r| r.time)),
        ("step", Column::U64(rows.iter().map(|r| r.step).collect())),
        ("surface_liquid_m3", f(&|r| r.inventory.surface)),
        ("bridge_liquid_m3", f(&|r| r.inventory.bridges)),
        ("bridges", Column::U64(rows.iter().map(|r| r.inventory.count).collect())),
        (
            "wet_particles",
            Column::U64(rows.iter().map(|r| r.wet_particles).collect()),
        ),
    ];
    let surface = [
        "surface_liquid_q10_m3",
        "surface_liquid_q50_m3",
        "surface_liquid_q90_m3",
        "surface_liquid_max_m3",
    ];
    let bridge = [
        "bridge_volume_q10_m3",
        "bridge_volume_q50_m3",
        "bridge_volume_q90_m3",
        "bridge_volume_max_m3",
    ];
    for (k, name) in surface.into_iter().enumerate() {
        columns.push((name, f(&|r| r.surface_q[k])));
    }
    for (k, name) in bridge.into_iter().enumerate() {
        columns.push((name, f(&|r| r.bridge_q[k])));
    }
    crate::io::TableData::named(&super::schema::DEM_LIQUID, columns).expect("the writer names every schema column once")
}
