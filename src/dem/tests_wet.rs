//! Wet-DEM verification: model-C filling against the analytic solution, Lian rupture and liquid return in a
//! pull-apart, liquid conservation in a sheared wet box, the wetting-zone inventory (S2 eq. 10), determinism
//! across thread counts and checkpoint/restart with bridges.
use super::boundary::LeesEdwardsBox;
use super::config::{DemConfig, RunLength, SceneConfig, ShearRate};
use super::contact::{
    BridgeModel, ContactModel, DampingModel, MikamiBridge, NormalModel, RollingModel, TangentialModel,
    liquid_bridge::transfer_fraction,
};
use super::liquid::WettingZone;
use super::particles::Particles;
use super::rng::Rng;
use super::setup::build;
use super::tests::{law, sphere};
use super::vec3::Vec3;
use super::world::World;
use crate::core::par::pool;
use crate::events::{NullSink, VecSink};

const R: f64 = 5e-4;
const RHO: f64 = 1540.0;

fn wet_model(theta: f64) -> ContactModel {
    ContactModel::try_new(
        NormalModel::Hooke,
        DampingModel::LinearRestitution,
        TangentialModel::History {
            tangential_damping: true,
        },
        RollingModel::None,
    )
    .unwrap()
    .with_bridge(BridgeModel::Mikami(MikamiBridge {
        contact_angle_rad: theta,
        ..Default::default()
    }))
}

/// Two spheres along x, i wet with `liquid`, j dry, surfaces overlapping by `overlap`.
fn pair(liquid: f64, overlap: f64, theta: f64, dt: f64) -> World {
    let mut p = Particles::default();
    let mut a = sphere(0, R, RHO);
    a.liquid = liquid;
    let b = sphere(1, R, RHO);
    let c = Vec3::new(5e-3, 5e-3, 5e-3);
    p.push(a, c + Vec3::new(R - 0.5 * overlap, 0.0, 0.0), Vec3::ZERO, Vec3::ZERO);
    p.push(b, c - Vec3::new(R - 0.5 * overlap, 0.0, 0.0), Vec3::ZERO, Vec3::ZERO);
    World::new(
        p,
        LeesEdwardsBox::new(Vec3::new(1e-2, 1e-2, 1e-2), 0.0),
        wet_model(theta),
        law(0.9, 0.1),
        0.1 * R,
        dt,
        Rng::seed(0),
        &mut NullSink::default(),
    )
    .unwrap()
}

fn bridge_volume(w: &World) -> f64 {
    w.neighbors
        .slots
        .iter()
        .flatten()
        .map(|c| c.history.bridge_volume)
        .sum()
}

/// Static contact: the bridge fills by model C. With L_i + L_j = L − V_b and equal spheres (φ_j = φ_i = φ),
/// dV/dt = k (½ φ (L − V) − V), k = c_f/t_ref: V(t) = V_∞ (1 − e^{−k(1+φ/2)t}), V_∞ = φ L/(2 + φ), which is the
/// eq.-11 volume ½ φ (L_i + L_j) of the liquid left on the surfaces. The step update is the exact exponential
/// with L frozen over the step, so the discrete solution is the recurrence V' = V + a(½φ(L − V) − V).
#[test]
fn bridge_filling_follows_the_model_c_exponential_to_the_eq11_volume() {
    let (l0, dt) = (1e-12, 2e-7);
    let mut w = pair(l0, 1e-7, 0.0, dt);
    let (x0, m) = (w.particles.x.clone(), MikamiBridge::default());
    let k = m.rate(R, R);
    let phi = transfer_fraction(R, R);
    let a = -(-k * dt).exp_m1();
    let v_inf = phi * l0 / (2.0 + phi);
    // World::new already applied one transfer (contact at t = 0).
    let mut v_disc = a * 0.5 * phi * l0;
    assert!((bridge_volume(&w) - v_disc).abs() < 1e-12 * v_inf);
    let (mut worst_disc, mut worst_ode) = (0.0f64, 0.0f64);
    for n in 1..=600 {
        w.step(&mut NullSink::default(), true).unwrap();
        // Hold the geometry fixed (static contact).
        w.particles.x.clone_from(&x0);
        w.particles.v.iter_mut().for_each(|v| *v = Vec3::ZERO);
        w.particles.omega.iter_mut().for_each(|v| *v = Vec3::ZERO);
        v_disc += a * (0.5 * phi * (l0 - v_disc) - v_disc);
        let vb = bridge_volume(&w);
        let t = (n + 1) as f64 * dt;
        let v_ode = v_inf * (1.0 - (-k * (1.0 + 0.5 * phi) * t).exp());
        worst_disc = worst_disc.max((vb - v_disc).abs() / v_inf);
        worst_ode = worst_ode.max((vb - v_ode).abs() / v_inf);
    }
    eprintln!("model C: discrete error {worst_disc:e}, ODE error {worst_ode:e} (of V_inf {v_inf:e})");
    assert!(worst_disc < 1e-12, "discrete recurrence error {worst_disc:e}");
    // The frozen-L step lags the coupled ODE by O(k Δt φ/2) ≈ 2e-3 of V_∞.
    assert!(worst_ode < 3e-3, "ODE error {worst_ode:e}");
    let vb = bridge_volume(&w);
    let (li, lj) = (w.particles.liquid[0], w.particles.liquid[1]);
    assert!((vb - v_inf).abs() < 1e-6 * v_inf, "steady volume {vb:e} vs {v_inf:e}");
    assert!((vb - 0.5 * phi * (li + lj)).abs() < 1e-6 * vb, "eq. 11 at steady state");
    assert!((li + lj + vb - l0).abs() < 1e-13 * l0, "conserved");
    // Model C moves liquid through the bridge to the dry partner (the surfaces equalise on ~15 t_ref).
    assert!(li > lj && lj > 0.1 * l0, "surfaces {li:e} {lj:e}");
}

/// Pull-apart: after filling, the pair separates at constant relative speed; the contact must end (rupture) in
/// the first step whose gap reaches (1 + θ/2) V_b^{1/3}, with the interpolated end time within one step of the
/// analytic crossing, and the bridge liquid must go back to the surfaces 50/50.
#[test]
fn bridge_ruptures_at_the_lian_distance_and_returns_its_liquid() {
    let (l0, dt, theta, speed) = (1e-12, 2e-7, 0.5, 0.05);
    let mut w = pair(l0, 1e-7, theta, dt);
    let x0 = w.particles.x.clone();
    for _ in 0..800 {
        w.step(&mut NullSink::default(), true).unwrap();
        w.particles.x.clone_from(&x0);
        w.particles.v.iter_mut().for_each(|v| *v = Vec3::ZERO);
    }
    let vb = bridge_volume(&w);
    let rup = (1.0 + 0.5 * theta) * vb.cbrt();
    let (li, lj) = (w.particles.liquid[0], w.particles.liquid[1]);
    let t0 = w.time;
    let mut sink = VecSink::default();
    let mut last_gap = -1e-7;
    let mut before = [0.0; 2];
    for _ in 0..100_000 {
        before = [w.particles.liquid[0], w.particles.liquid[1]];
        w.particles.v[0] = Vec3::new(0.5 * speed, 0.0, 0.0);
        w.particles.v[1] = Vec3::new(-0.5 * speed, 0.0, 0.0);
        w.step(&mut sink, true).unwrap();
        let gap = (w.particles.x[0] - w.particles.x[1]).norm() - 2.0 * R;
        if !sink.events.is_empty() {
            assert!(
                gap >= rup && last_gap < rup,
                "ended at gap {gap:e}, previous {last_gap:e}, rup {rup:e}"
            );
            break;
        }
        assert!(gap < rup, "still bridged beyond rupture: {gap:e} >= {rup:e}");
        last_gap = gap;
    }
    assert_eq!(sink.events.len(), 1);
    let e = &sink.events[0];
    assert!(e.bridge_formed && e.bridge_ruptured);
    assert!(
        (e.bridge_volume - vb).abs() < 1e-7 * vb,
        "volume at rupture {:e} vs {vb:e}",
        e.bridge_volume
    );
    assert_eq!(e.liquid_i, l0, "surface liquid at first touch");
    assert_eq!(e.liquid_j, 0.0);
    // Analytic crossing: the gap grows from −1e-7 m at t0 at the set speed (the velocity reset makes it exact).
    let t_rup = t0 + (rup + 1e-7) / speed;
    let t_end = e.t_first + e.duration;
    eprintln!(
        "rupture: distance {rup:e} m, t_end - t_analytic = {:e} s (dt {dt:e})",
        t_end - t_rup
    );
    assert!((t_end - t_rup).abs() < 1.5 * dt, "t_end {t_end:e} vs {t_rup:e}");
    assert_eq!(bridge_volume(&w), 0.0);
    let (li2, lj2) = (w.particles.liquid[0], w.particles.liquid[1]);
    let total = li2 + lj2;
    assert!((total - l0).abs() < 1e-13 * l0, "liquid returned: {total:e} vs {l0:e}");
    // 50/50 split: each surface gains exactly half the bridge in the rupture step (no transfer in that step).
    let half = 0.5 * e.bridge_volume;
    assert!((li2 - before[0] - half).abs() < 1e-15 * l0 && (lj2 - before[1] - half).abs() < 1e-15 * l0);
    assert!(li < l0 && lj > 0.0);
}

/// A small wet shear box (10 × 6 × 10 d_p, φ = 0.4, 458 particles, 2 m/s noise so that contacts start within
/// a few hundred steps), 4 d_p wetting zone at Q_lod = 7.5e-3.
pub(super) fn wet_box(rate: f64) -> DemConfig {
    let mut c = DemConfig::default();
    let SceneConfig::ShearBox(b) = &mut c.scene else {
        unreachable!("shear box")
    };
    (b.length_x_dp, b.length_y_dp, b.length_z_dp, b.solid_fraction) = (10.0, 6.0, 10.0, 0.4);
    b.shear = ShearRate::Rate { per_s: rate };
    b.initial_noise_m_s = 2.0;
    c.liquid.bridge = BridgeModel::Mikami(MikamiBridge::default());
    c.liquid.wetting_zone = WettingZone::Slab {
        axis: 0,
        width_dp: 4.0,
        liquid_loading: 7.5e-3,
        supply: Default::default(),
    };
    c.run = RunLength::Steps { steps: 1500 };
    c.output_interval_s = 1e-4;
    c
}

#[test]
fn wetting_zone_carries_q_lod_times_particle_volume() {
    let c = wet_box(1000.0);
    let s = build(&c, &mut NullSink::default()).unwrap();
    let p = &s.world.particles;
    let vp = 4.0 / 3.0 * std::f64::consts::PI * R * R * R;
    let in_zone = (0..p.len()).filter(|&i| (p.x[i].x - 5e-3).abs() < 2e-3).count();
    assert_eq!(s.wetted, in_zone);
    assert!(in_zone > 100, "{in_zone} wetted");
    // The initial force evaluation already moved liquid into the bridges of overlapping pairs: count both.
    let inv = s.world.liquid_inventory();
    let expect = 7.5e-3 * vp * in_zone as f64;
    assert!(
        (inv.total() - expect).abs() < 1e-14 * expect,
        "{:e} vs {expect:e}",
        inv.total()
    );
    for i in 0..p.len() {
        if (p.x[i].x - 5e-3).abs() >= 2e-3 {
            assert!(
                p.liquid[i] <= 7.5e-3 * vp * 0.2,
                "dry particle {i} got {:e}",
                p.liquid[i]
            );
        }
    }
}

/// Σ L + Σ V_b over a sheared wet run, checked every step, stays at its initial value to round-off while bridges
/// form, fill, move liquid to dry particles and rupture.
#[test]
fn liquid_is_conserved_every_step_in_a_sheared_wet_box() {
    let c = wet_box(2000.0);
    let mut w = build(&c, &mut NullSink::default()).unwrap().world;
    let total0 = w.liquid_inventory().total();
    let mut sink = VecSink::default();
    let mut worst = 0.0f64;
    for _ in 0..1500 {
        w.step(&mut sink, true).unwrap();
        let inv = w.liquid_inventory();
        worst = worst.max((inv.total() - total0).abs() / total0);
        assert!(w.particles.liquid.iter().all(|&l| l >= 0.0), "negative surface liquid");
    }
    let ruptured = sink.events.iter().filter(|e| e.bridge_ruptured).count();
    let inv = w.liquid_inventory();
    eprintln!(
        "conservation: worst {worst:e}, {ruptured} ruptures of {} events, {} bridges, V_bf {:.3}",
        sink.events.len(),
        inv.count,
        inv.bridges / inv.total()
    );
    assert!(worst < 1e-13, "liquid drift {worst:e}");
    assert!(ruptured > 20, "only {ruptured} ruptures");
    assert!(inv.count > 50, "{} bridges", inv.count);
    assert!(sink.events.iter().all(|e| !e.bridge_ruptured || e.bridge_formed));
}

fn wet_bits(w: &World) -> Vec<u64> {
    let p = &w.particles;
    p.x.iter()
        .chain(&p.v)
        .chain(&p.omega)
        .flat_map(|v| v.to_array())
        .chain(p.liquid.iter().copied())
        .chain(w.bridge_volumes())
        .map(f64::to_bits)
        .collect()
}

#[test]
fn wet_run_is_bit_identical_on_one_and_two_threads() {
    let c = wet_box(2000.0);
    let run = |threads: usize| {
        pool(threads).install(|| {
            let mut w = build(&c, &mut NullSink::default()).unwrap().world;
            let mut sink = VecSink::default();
            for _ in 0..600 {
                w.step(&mut sink, true).unwrap();
            }
            (wet_bits(&w), sink.events)
        })
    };
    let (a, ea) = run(1);
    let (b, eb) = run(2);
    assert!(a == b, "state differs between 1 and 2 threads");
    assert_eq!(ea, eb);
    assert!(ea.iter().any(|e| e.bridge_ruptured));
}

/// The Verlet skin sets how often the list is rebuilt and how many idle pairs it holds, not the physics: every
/// pair within contact (or bridge) range is listed whatever the skin, forces are gathered over the active pairs
/// in pair order, and bridges take their liquid in the same order. A thin skin (the S2 study's 0.05) and the
/// default 0.2 give the same state and events to every bit.
#[test]
fn wet_trajectory_does_not_depend_on_the_skin() {
    let run = |skin: f64| {
        let mut c = wet_box(2000.0);
        c.skin_fraction = skin;
        let mut w = build(&c, &mut NullSink::default()).unwrap().world;
        let mut sink = VecSink::default();
        for _ in 0..600 {
            w.step(&mut sink, true).unwrap();
        }
        (wet_bits(&w), sink.events, w.neighbors.builds, w.neighbors.pairs.len())
    };
    let (a, ea, builds_a, pairs_a) = run(0.2);
    let (b, eb, builds_b, pairs_b) = run(0.05);
    assert!(a == b, "state differs between skins 0.2 and 0.05");
    assert_eq!(ea, eb);
    assert!(ea.iter().any(|e| e.bridge_ruptured));
    // The runs really differ in their lists: more rebuilds of a shorter list.
    assert!(
        builds_b > builds_a && pairs_b < pairs_a,
        "{builds_a}/{builds_b} builds, {pairs_a}/{pairs_b} pairs"
    );
}

#[test]
fn wet_checkpoint_restart_continues_bit_identically() {
    let c = wet_box(2000.0);
    let mut straight = build(&c, &mut NullSink::default()).unwrap().world;
    let mut sink = NullSink::default();
    for _ in 0..300 {
        straight.step(&mut sink, true).unwrap();
    }
    let bytes = straight.checkpoint();
    assert!(straight.liquid_inventory().count > 0);
    let mut restored = World::restore(&bytes).unwrap();
    assert_eq!(restored.model, straight.model);
    let (mut ea, mut eb) = (VecSink::default(), VecSink::default());
    for _ in 0..300 {
        straight.step(&mut ea, true).unwrap();
        restored.step(&mut eb, true).unwrap();
    }
    assert!(wet_bits(&straight) == wet_bits(&restored), "restart diverged");
    assert_eq!(ea.events, eb.events);
}

/// Rough wet/dry cost ratio per particle-step on the same box (debug profile, timing: run manually with
/// `cargo test --lib wet_over_dry -- --ignored --nocapture`). Target: wet ≤ 1.3 × dry.
#[test]
#[ignore = "timing measurement; run manually on an idle machine"]
fn wet_over_dry_cost_per_particle_step() {
    let wet = wet_box(1000.0);
    let mut dry = wet.clone();
    dry.liquid = super::liquid::LiquidConfig::default();
    let time = |c: &DemConfig| {
        let mut w = build(c, &mut NullSink::default()).unwrap().world;
        let mut sink = NullSink::default();
        for _ in 0..1500 {
            w.step(&mut sink, true).unwrap();
        }
        let t = std::time::Instant::now();
        for _ in 0..3000 {
            w.step(&mut sink, true).unwrap();
        }
        (t.elapsed().as_secs_f64(), w.liquid_inventory().count)
    };
    let (td, _) = time(&dry);
    let (tw, bridges) = time(&wet);
    eprintln!(
        "debug profile: dry {td:.3} s, wet {tw:.3} s ({bridges} bridges), wet/dry = {:.2}",
        tw / td
    );
    assert!(bridges > 0);
    assert!(tw / td < 1.3, "wet/dry = {:.2}", tw / td);
}

/// The per-particle parallel force gather gives, bit for bit, what a serial scatter over the pairs in pair order
/// gives, on 1 and 2 threads, at every step of a sheared wet box (bridges forming and rupturing, neighbour-list
/// rebuilds changing the pair list).
#[test]
fn parallel_force_gather_equals_the_serial_scatter_bitwise() {
    forces_equal_the_serial_scatter_bitwise(&wet_box(2000.0), &[1, 2], 50);
}

/// The dry step adds the active pairs' forces in parts of the store, two per thread of at least 256 particles
/// (`pair_sums.rs`); on 1, 2 and 3 threads (1, 4 and 5 parts of ~1 170 particles) the forces equal a serial
/// scatter bit for bit.
#[test]
fn dry_scatter_in_parts_equals_the_serial_scatter_bitwise() {
    let mut c = wet_box(2000.0);
    let SceneConfig::ShearBox(b) = &mut c.scene else {
        unreachable!("shear box")
    };
    (b.length_x_dp, b.length_z_dp) = (16.0, 16.0);
    c.liquid.bridge = BridgeModel::None;
    c.liquid.wetting_zone = WettingZone::None;
    forces_equal_the_serial_scatter_bitwise(&c, &[1, 2, 3], 10);
}

fn forces_equal_the_serial_scatter_bitwise(c: &DemConfig, thread_counts: &[usize], min_contacts: usize) {
    for &threads in thread_counts {
        pool(threads).install(|| {
            let mut w = build(c, &mut NullSink::default()).unwrap().world;
            let mut sink = NullSink::default();
            let builds0 = w.neighbors.builds;
            for step in 0..600 {
                w.step(&mut sink, true).unwrap();
                let (f, t) = w.serial_pair_forces();
                let same = |a: &[Vec3], b: &[Vec3]| {
                    a.iter()
                        .zip(b)
                        .all(|(x, y)| x.to_array().map(f64::to_bits) == y.to_array().map(f64::to_bits))
                };
                assert!(
                    same(&w.particles.force, &f),
                    "forces differ at step {step} on {threads} threads"
                );
                assert!(
                    same(&w.particles.torque, &t),
                    "torques differ at step {step} on {threads} threads"
                );
            }
            assert!(
                w.neighbors.builds > builds0 + 2,
                "the pair list was rebuilt during the run"
            );
            assert!(w.neighbors.active_contacts() > min_contacts);
        });
    }
}
