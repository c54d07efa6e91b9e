//! Shear-box verification: Lees–Edwards profile and momentum, particle bookkeeping across the boundaries,
//! neighbour-list completeness, determinism across thread counts, checkpoint/restart and events on/off, and the
//! facade.
use super::config::{DemConfig, RunLength, SceneConfig, ShearRate};
use super::setup::{Setup, build, shear_rate};
use super::vec3::Vec3;
use super::world::World;
use super::{StepExecutor, run, shear_box_dry_s2};
use crate::core::par::pool;
use crate::events::{EventSink, NullSink, VecSink};

/// A small box: 10 × 6 × 10 d_p at φ = 0.3 (344 particles).
fn small(shear: ShearRate) -> DemConfig {
    let mut c = DemConfig::default();
    let SceneConfig::ShearBox(b) = &mut c.scene else {
        unreachable!()
    };
    (b.length_x_dp, b.length_y_dp, b.length_z_dp, b.solid_fraction, b.shear) = (10.0, 6.0, 10.0, 0.3, shear);
    c
}

fn setup(c: &DemConfig) -> Setup {
    build(c, &mut NullSink::default()).unwrap()
}

fn steps(w: &mut World, n: u64, sink: &mut dyn EventSink) {
    for _ in 0..n {
        w.step(sink, true).unwrap();
    }
}

fn bits(w: &World) -> Vec<u64> {
    let p = &w.particles;
    p.x.iter()
        .chain(&p.v)
        .chain(&p.omega)
        .flat_map(|v| v.to_array())
        .map(f64::to_bits)
        .collect()
}

#[test]
fn lees_edwards_keeps_a_linear_profile_and_conserves_momentum() {
    let c = small(ShearRate::GammaStar { gamma_star: 0.01 });
    let s = setup(&c);
    let gamma = s.shear_rate;
    let mut w = s.world;
    // Remove the mean noise so that P_x = P_y = 0 and the peculiar z-momentum Q = Σ m (v_z − u(x)) = 0; then
    // dQ/dt = −γ P_x = 0 and all three are conserved to rounding (contact forces cancel pairwise, crossings
    // change v_z and u(x) by the same γ L_x).
    let n = w.particles.len();
    let mut mean = Vec3::ZERO;
    for i in 0..n {
        mean += w.particles.v[i] - w.bx.mean_flow(w.particles.x[i]);
    }
    let mean = mean / n as f64;
    w.particles.v.iter_mut().for_each(|v| *v -= mean);
    let momentum = |w: &World| {
        let p = &w.particles;
        let mut m = Vec3::ZERO;
        for i in 0..p.len() {
            m += (p.v[i] - w.bx.mean_flow(p.x[i])) * p.mass(i);
        }
        m
    };
    let scale: f64 = (0..n).map(|i| w.particles.mass(i) * gamma * w.bx.length.x).sum();
    let strain_steps = (2.0 / (gamma * w.dt)) as u64; // two strain units
    let mut sink = NullSink::default();
    steps(&mut w, strain_steps, &mut sink);
    let p_end = momentum(&w);
    assert!(
        p_end.norm() < 1e-12 * scale,
        "peculiar momentum {p_end:?} (scale {scale:e})"
    );
    assert!(
        w.ended_contacts > 100,
        "the box is colliding: {} contacts ended",
        w.ended_contacts
    );

    // Least-squares slope of v_z(x), averaged over 10 snapshots in a further half strain unit.
    let (mut sx, mut sy, mut sxx, mut sxy, mut k) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for _ in 0..10 {
        steps(&mut w, strain_steps / 40, &mut sink);
        for (x, v) in w.particles.x.iter().zip(&w.particles.v) {
            sx += x.x;
            sy += v.z;
            sxx += x.x * x.x;
            sxy += x.x * v.z;
            k += 1.0;
        }
    }
    let slope = (k * sxy - sx * sy) / (k * sxx - sx * sx);
    assert!(
        (slope / gamma - 1.0).abs() < 0.1,
        "profile slope {slope:e} vs γ = {gamma:e}"
    );
    // Ids and count preserved, every particle inside the primary box.
    let mut ids = w.particles.id.clone();
    ids.sort_unstable();
    assert_eq!(ids, (0..n as u64).collect::<Vec<_>>());
    let l = w.bx.length;
    assert!(
        w.particles
            .x
            .iter()
            .all(|x| (0.0..l.x).contains(&x.x) && (0.0..l.y).contains(&x.y) && (0.0..l.z).contains(&x.z))
    );
    assert!(w.bx.offset > 0.0 && w.bx.offset < l.z);
}

#[test]
fn neighbour_list_contains_every_contact_of_a_sheared_dense_box() {
    let mut c = small(ShearRate::GammaStar { gamma_star: 0.3 });
    let SceneConfig::ShearBox(b) = &mut c.scene else {
        unreachable!()
    };
    b.solid_fraction = 0.55;
    let mut w = setup(&c).world;
    let mut sink = NullSink::default();
    for _ in 0..6 {
        steps(&mut w, 25, &mut sink);
        let p = &w.particles;
        let listed: std::collections::HashSet<[u32; 2]> = w.neighbors.pairs.iter().copied().collect();
        let mut overlapping = 0;
        for i in 0..p.len() {
            for j in i + 1..p.len() {
                let (d, _) = w.bx.min_image(p.x[i], p.x[j]);
                if d.norm() < p.radius[i] + p.radius[j] {
                    overlapping += 1;
                    assert!(
                        listed.contains(&[i as u32, j as u32]),
                        "contact ({i}, {j}) missing at step {}",
                        w.step
                    );
                }
            }
        }
        assert_eq!(overlapping as u64, w.tally.contacts, "brute-force contacts vs table");
    }
    assert!(w.neighbors.builds > 1, "the list was rebuilt under shear");
}

#[test]
fn trajectories_are_bit_identical_across_thread_counts_and_with_events_off() {
    let c = small(ShearRate::GammaStar { gamma_star: 0.3 });
    let go = |threads: usize, events: bool| {
        pool(threads).install(|| {
            let mut w = setup(&c).world;
            let mut sink = VecSink::default();
            for _ in 0..150 {
                w.step(&mut sink, events).unwrap();
            }
            (bits(&w), sink.events, w.ended_contacts)
        })
    };
    let (a, ev_a, n_a) = go(1, true);
    let (b, ev_b, n_b) = go(2, true);
    let (c_off, ev_off, n_off) = go(2, false);
    assert!(n_a > 50, "{n_a} contacts ended");
    assert!(a == b, "1 vs 2 threads differ");
    assert_eq!(ev_a, ev_b);
    assert!(a == c_off, "events off changed the trajectory");
    assert!(ev_off.is_empty() && n_off == n_a && n_b == n_a);
}

/// The dry box's 2-thread steps run on the spinning step team (`core/team.rs`) or, switched off, on rayon's
/// fork–join; both, and switching between them mid-run (as `pipeline bench dem` does), give the 1-thread bits.
#[test]
fn the_step_team_and_rayon_fork_join_give_the_same_bits() {
    if std::thread::available_parallelism().map_or(1, usize::from) < 2 {
        eprintln!("skipped: the step team needs two cores and this machine has one");
        return;
    }
    let c = small(ShearRate::GammaStar { gamma_star: 0.3 });
    let go = |threads: usize, team: &(dyn Fn(u64) -> bool + Sync)| {
        pool(threads).install(|| {
            let mut w = setup(&c).world;
            let mut sink = VecSink::default();
            let mut on_team = false;
            for s in 0..300 {
                super::set_step_executor(if team(s) {
                    StepExecutor::Team
                } else {
                    StepExecutor::ForkJoin
                });
                w.step(&mut sink, true).unwrap();
                on_team |= w.has_team();
            }
            super::set_step_executor(StepExecutor::Auto);
            (bits(&w), sink.events, on_team)
        })
    };
    let (one, ev_one, _) = go(1, &|_| true);
    let (team, ev_team, used) = go(2, &|_| true);
    let (fork, ev_fork, _) = go(2, &|_| false);
    let (mixed, ev_mixed, _) = go(2, &|s| (s / 37) % 2 == 0);
    assert!(used, "the 2-thread dry box ran on a team");
    assert!(one == team && one == fork && one == mixed, "trajectories differ");
    assert!(ev_one.len() > 50, "{} events", ev_one.len());
    assert!(
        ev_one == ev_team && ev_one == ev_fork && ev_one == ev_mixed,
        "events differ"
    );
}

#[test]
fn checkpoint_restart_continues_bit_identically() {
    let c = small(ShearRate::GammaStar { gamma_star: 0.3 });
    let mut straight = setup(&c).world;
    let mut ev_straight = VecSink::default();
    steps(&mut straight, 80, &mut ev_straight);
    let bytes = straight.checkpoint();
    let tail_start = ev_straight.events.len();
    steps(&mut straight, 80, &mut ev_straight);

    let mut restored = World::restore(&bytes).unwrap();
    assert_eq!(restored.step, 80);
    let mut ev_restored = VecSink::default();
    steps(&mut restored, 80, &mut ev_restored);
    assert!(bits(&straight) == bits(&restored), "restart diverged");
    assert_eq!(ev_straight.events[tail_start..], ev_restored.events[..]);
    assert_eq!(restored.checkpoint(), straight.checkpoint());
    assert!(
        World::restore(&bytes[..bytes.len() - 3]).is_err(),
        "truncated checkpoint rejected"
    );
}

#[test]
fn facade_runs_a_short_box_and_reports_consistent_outputs() {
    let mut c = small(ShearRate::GammaStar { gamma_star: 0.3 });
    c.run = RunLength::Steps { steps: 120 };
    let mut sink = VecSink::default();
    let mut last = 0.0;
    let out = run(&c, &mut sink, &mut |f| last = f).unwrap();
    assert_eq!(last, 1.0);
    let t = &out.observables;
    t.validate().unwrap();
    assert!(t.rows() >= 3);
    let n = out.stats.particles as f64;
    assert_eq!(out.particles_per_class.iter().sum::<f64>(), n);
    assert_eq!(out.stats.events, sink.events.len() as u64);
    let open = sink.events.iter().filter(|e| e.open_at_end).count() as u64;
    assert_eq!(open, out.stats.open_at_end);
    assert_eq!(out.stats.contacts_ended + open, out.stats.events);
    let phi = t.col("solid_fraction").unwrap().as_f64().unwrap()[0];
    assert!((phi - 0.3).abs() < 0.01, "φ = {phi}");
    assert!((out.domain_volume_m3 - 600e-9).abs() < 1e-15);
    let z = t.col("coordination_number").unwrap().as_f64().unwrap();
    assert!(z.iter().all(|&z| (0.0..12.0).contains(&z)));
    assert!(
        sink.events
            .iter()
            .all(|e| e.duration >= 0.0 && e.max_overlap > 0.0 && !e.bridge_formed)
    );

    // Events off: nothing reaches the sink, the trajectory statistics are unchanged.
    c.events = false;
    let mut off = VecSink::default();
    let out_off = run(&c, &mut off, &mut |_| {}).unwrap();
    assert!(off.events.is_empty() && out_off.stats.events == 0);
    assert_eq!(out_off.observables.columns[4], out.observables.columns[4]);
}

#[test]
fn s2_preset_matches_table_1_and_rejects_a_coarse_time_step() {
    let c = shear_box_dry_s2();
    c.validate().unwrap();
    let s = setup(&c);
    assert_eq!(s.world.particles.len(), 1528);
    // γ* = γ d_p^{3/2}/√(k_n/ρ_p) = 1 with the Table 1 Hooke stiffness (≈ 6.6e4 N/m).
    let gamma = shear_rate(&c);
    let p = s.world.particles.props(0);
    let k_n = s.world.law.pair(&p, &p, 1.0).k_linear;
    let gamma_star = gamma * 1e-3f64.powf(1.5) / (k_n / 1540.0).sqrt();
    assert!((gamma_star - 1.0).abs() < 1e-12, "γ* = {gamma_star}");
    assert!(
        (5e4..1e5).contains(&k_n) && (1.5e5..2.5e5).contains(&gamma),
        "k_n = {k_n:e}, γ = {gamma:e}"
    );
    assert!((s.world.dt / 2.26e-7 - 1.0).abs() < 0.01, "Δt = {:e}", s.world.dt);
    assert!(s.contact_time / s.world.dt >= 20.0);
    let mut coarse = c.clone();
    coarse.dt_fraction = 1.0;
    assert!(matches!(
        build(&coarse, &mut NullSink::default()),
        Err(super::DemError::TimeStepTooCoarse { .. })
    ));
}

/// Two free spheres carried by the imposed flow with the same peculiar velocity along x, one of them crossing the
/// upper x face: their minimum-image separation must change by exactly the affine drift γ b_x Δt along z in every
/// step, the step of the crossing included (the crossing particle re-enters with the offset of the instant its
/// position belongs to, as the images of every pair are measured).
#[test]
fn a_particle_crossing_the_sheared_face_moves_continuously_against_its_partners() {
    use super::boundary::LeesEdwardsBox;
    use super::particles::Particles;
    use super::rng::Rng;
    use super::tests::{R, RHO, law, sphere};
    let (l, gamma, dt) = (Vec3::new(1e-2, 1e-2, 1e-2), 2000.0, 1e-6);
    let bx = LeesEdwardsBox::new(l, gamma);
    let u = 2.0; // peculiar velocity along x (m/s), the same for both
    let xa = Vec3::new(l.x - 0.5e-3, 2e-3, 5e-3); // crosses x = L_x after 250 steps
    let xb = Vec3::new(1.0e-3, 5e-3, 5e-3);
    let mut p = Particles::default();
    for (k, x) in [xa, xb].into_iter().enumerate() {
        p.push(
            sphere(k as u64, R, RHO),
            x,
            bx.mean_flow(x) + Vec3::new(u, 0.0, 0.0),
            Vec3::ZERO,
        );
    }
    use super::contact::{ContactModel, DampingModel, NormalModel, RollingModel, TangentialModel};
    let model = ContactModel::try_new(
        NormalModel::Hooke,
        DampingModel::None,
        TangentialModel::None,
        RollingModel::None,
    )
    .unwrap();
    let mut w = World::new(
        p,
        bx,
        model,
        law(0.9, 0.0),
        0.1 * R,
        dt,
        Rng::seed(0),
        &mut NullSink::default(),
    )
    .unwrap();
    let sep = |w: &World| w.bx.min_image(w.particles.x[0], w.particles.x[1]).0;
    let mut crossed = false;
    for _ in 0..500 {
        let (before, xa0) = (sep(&w), w.particles.x[0].x);
        w.step(&mut NullSink::default(), false).unwrap();
        crossed |= w.particles.x[0].x < xa0;
        let after = sep(&w);
        let affine = gamma * before.x * dt;
        assert!((after.x - before.x).abs() < 1e-15 && (after.y - before.y).abs() < 1e-15);
        assert!(
            (after.z - before.z - affine).abs() < 1e-12,
            "step {}: Δb_z = {:e}, affine drift {affine:e}",
            w.step,
            after.z - before.z
        );
    }
    assert!(crossed, "the first sphere never crossed the face");
}
