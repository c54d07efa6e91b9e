//! Verification of the study start-up pieces: the dry pre-shear to a stationary state, wetting a running box
//! ([`World::wet`]), the wetting-zone source (liquid balance: Σ L + Σ V_b = initial + added, every step) and the
//! Rayleigh-time modulus option.
use super::config::{RayleighModulus, RunLength};
use super::liquid::{LiquidSupply, WettingZone};
use super::phase::{PreShearOptions, pre_shear, run_phase};
use super::setup::build;
use super::snapshot::NoFrames;
use super::tests_wet::wet_box;
use super::world::World;
use crate::events::NullSink;

fn dry_world(rate: f64) -> World {
    let mut c = wet_box(rate);
    c.liquid.wetting_zone = WettingZone::None;
    build(&c, &mut NullSink::default()).unwrap().world
}

fn zone(supply: LiquidSupply) -> WettingZone {
    WettingZone::Slab {
        axis: 0,
        width_dp: 4.0,
        liquid_loading: 7.5e-3,
        supply,
    }
}

#[test]
fn pre_shear_reaches_a_stationary_collision_rate_and_temperature() {
    let mut w = dry_world(1000.0);
    let o = PreShearOptions {
        chunk_strain: 0.5,
        min_strain: 1.0,
        max_strain: 6.0,
        tolerance: 0.1,
    };
    let p = pre_shear(&mut w, 1000.0, &o).unwrap();
    eprintln!("{p:?}");
    assert!(p.stationary, "{p:?}");
    assert!(p.strain >= 1.0 - 1e-9 && p.strain <= 6.0 + 0.5);
    assert!(p.collision_rate > 0.0 && p.granular_temperature > 0.0);
    assert!(p.rate_change.abs() <= 0.1 && p.temperature_change.abs() <= 0.1);
    // Dry: no liquid and no bridges.
    assert_eq!(w.liquid_inventory().total(), 0.0);
    assert_eq!(w.liquid_inventory().count, 0);
}

#[test]
fn wetting_a_sheared_box_bridges_the_contacts_that_touch_a_wet_particle() {
    let mut w = dry_world(1000.0);
    run_phase(&mut w, 800, 1.0, &mut NullSink::default(), &mut |_| {}, &mut NoFrames).unwrap();
    let touching_wet = |w: &World| {
        w.neighbors
            .slots
            .iter()
            .enumerate()
            .filter(|(_, s)| s.is_some())
            .filter(|(k, _)| {
                let [i, j] = w.neighbors.pairs[*k];
                w.particles.liquid[i as usize] + w.particles.liquid[j as usize] > 0.0
            })
            .count() as u64
    };
    let n = w.wet(zone(LiquidSupply::Once), 1e-3);
    assert!(n > 50, "{n} wetted");
    let inv = w.liquid_inventory();
    assert!(touching_wet(&w) > 0, "no contact touches a wet particle");
    assert_eq!(inv.count, touching_wet(&w), "every touching wet contact is a bridge");
    assert_eq!(inv.bridges, 0.0, "new bridges start empty");
    let vp = 4.0 / 3.0 * std::f64::consts::PI * 5e-4f64.powi(3);
    assert!((inv.surface - 7.5e-3 * vp * n as f64).abs() < 1e-12 * inv.surface);
    // Afterwards the bridges fill and conserve the liquid.
    let total = inv.total();
    run_phase(&mut w, 200, 1.0, &mut NullSink::default(), &mut |_| {}, &mut NoFrames).unwrap();
    let after = w.liquid_inventory();
    assert!(after.bridges > 0.0);
    assert!((after.total() - total).abs() < 1e-13 * total);
}

#[test]
fn a_source_zone_balances_liquid_every_step_and_keeps_its_particles_wet() {
    let mut w = dry_world(2000.0);
    run_phase(&mut w, 300, 1.0, &mut NullSink::default(), &mut |_| {}, &mut NoFrames).unwrap();
    w.wet(zone(LiquidSupply::Source), 1e-3);
    let total0 = w.liquid_inventory().total();
    let vp = 4.0 / 3.0 * std::f64::consts::PI * 5e-4f64.powi(3);
    let mut sink = NullSink::default();
    let mut worst = 0.0f64;
    for _ in 0..1500 {
        w.step(&mut sink, false).unwrap();
        let expect = total0 + w.liquid_added();
        worst = worst.max((w.liquid_inventory().total() - expect).abs() / expect);
        let p = &w.particles;
        for i in 0..p.len() {
            if (p.x[i].x - 5e-3).abs() < 2e-3 {
                assert!(
                    p.liquid[i] >= 7.5e-3 * vp * (1.0 - 1e-12),
                    "particle {i} in the source is not topped up"
                );
            }
        }
    }
    eprintln!(
        "source: added {:e} m3 on {total0:e}, worst balance {worst:e}",
        w.liquid_added()
    );
    assert!(w.liquid_added() > 0.0, "bridges drew nothing from the source");
    assert!(worst < 1e-12, "liquid balance {worst:e}");
}

#[test]
fn shear_modulus_rayleigh_time_is_longer_by_the_square_root_of_2_1_plus_nu() {
    let mut c = wet_box(1000.0);
    c.run = RunLength::Steps { steps: 1 };
    let e = build(&c, &mut NullSink::default()).unwrap();
    c.rayleigh_modulus = RayleighModulus::Shear;
    let g = build(&c, &mut NullSink::default()).unwrap();
    let nu = c.material.poisson_ratio;
    let ratio = g.rayleigh_time / e.rayleigh_time;
    assert!((ratio - (2.0 * (1.0 + nu)).sqrt()).abs() < 1e-12, "{ratio}");
    assert!((g.world.dt / e.world.dt - ratio).abs() < 1e-12);
}
