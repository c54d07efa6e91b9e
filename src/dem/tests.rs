//! Two-particle verification of the contact laws and the integrator (LAMMPS `unittest/granular`-style analytic
//! checks): head-on restitution and duration (S2 eq. 4–6), Hertz contact time, oblique impact in the sliding and
//! sticking regimes, the 5/7 sliding-to-rolling law, energy conservation, and first-touch counting.
use super::boundary::LeesEdwardsBox;
use super::config::RestitutionCorrelation;
use super::contact::{ContactModel, DampingModel, MaterialLaw, NormalModel, RollingModel, TangentialModel};
use super::particles::{ParticleSpec, Particles};
use super::rng::Rng;
use super::setup::binary_contact_time;
use super::vec3::Vec3;
use super::world::World;
use crate::events::{CollisionEvent, NullSink, VecSink};

pub(super) const R: f64 = 5e-4;
pub(super) const RHO: f64 = 1540.0;
pub(super) const E: f64 = 3.45e9;

pub(super) fn law(e: f64, mu: f64) -> MaterialLaw {
    MaterialLaw {
        poisson: 0.33,
        restitution_dry: e,
        friction: mu,
        characteristic_velocity: 1.0,
        restitution_correlation: RestitutionCorrelation::None,
    }
}

pub(super) fn sphere(id: u64, radius: f64, density: f64) -> ParticleSpec {
    ParticleSpec {
        id,
        radius,
        mass: density * 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3),
        liquid: 0.0,
        porosity: 0.0,
        youngs: E,
        size_class: id as u32,
        porosity_class: 0,
    }
}

fn model(normal: NormalModel, damping: DampingModel, tangential: TangentialModel) -> ContactModel {
    ContactModel::try_new(normal, damping, tangential, RollingModel::None).unwrap()
}

/// A world of given bodies (spec, x, v, ω) in an unsheared periodic box.
fn world(bodies: &[(ParticleSpec, Vec3, Vec3, Vec3)], length: Vec3, m: ContactModel, l: MaterialLaw, dt: f64) -> World {
    let mut p = Particles::default();
    for &(s, x, v, w) in bodies {
        p.push(s, x, v, w);
    }
    let skin = 0.1 * R;
    World::new(
        p,
        LeesEdwardsBox::new(length, 0.0),
        m,
        l,
        skin,
        dt,
        Rng::seed(0),
        &mut NullSink::default(),
    )
    .unwrap()
}

/// Runs until the first event is recorded (or `max_steps`); returns the event and the world.
fn first_event(mut w: World, max_steps: u64) -> (CollisionEvent, World) {
    let mut sink = VecSink::default();
    for _ in 0..max_steps {
        w.step(&mut sink, true).unwrap();
        if let Some(e) = sink.events.first() {
            return (e.clone(), w);
        }
    }
    panic!("no collision within {max_steps} steps");
}

fn head_on(m: ContactModel, l: MaterialLaw, v: f64, steps_per_contact: f64) -> (CollisionEvent, f64) {
    let a = sphere(0, R, RHO);
    let c = l.pair(
        &super::contact::ParticleProps {
            radius: R,
            inv_mass: 1.0 / a.mass,
            youngs: E,
            liquid: 0.0,
        },
        &super::contact::ParticleProps {
            radius: R,
            inv_mass: 1.0 / a.mass,
            youngs: E,
            liquid: 0.0,
        },
        2.0 * v,
    );
    let t_c = binary_contact_time(m, &c, 2.0 * v);
    let dt = t_c / steps_per_contact;
    let gap = 20.0 * v * dt; // 10 steps of approach at relative speed 2v
    let c0 = Vec3::new(5e-3, 5e-3, 5e-3);
    let bodies = [
        (
            a,
            c0 - Vec3::new(R + 0.5 * gap, 0.0, 0.0),
            Vec3::new(v, 0.0, 0.0),
            Vec3::ZERO,
        ),
        (
            sphere(1, R, RHO),
            c0 + Vec3::new(R + 0.5 * gap, 0.0, 0.0),
            Vec3::new(-v, 0.0, 0.0),
            Vec3::ZERO,
        ),
    ];
    let (ev, _) = first_event(world(&bodies, Vec3::new(1e-2, 1e-2, 1e-2), m, l, dt), 100_000);
    (ev, t_c)
}

#[test]
fn linear_head_on_restitution_and_duration_match_s2_eq4_to_6() {
    let m = model(
        NormalModel::Hooke,
        DampingModel::LinearRestitution,
        TangentialModel::None,
    );
    for &e in &[0.9, 0.5] {
        let (ev, t_c) = head_on(m, law(e, 0.0), 1.0, 400.0);
        let e_eff = ev.v_n_sep / ev.v_n_first;
        assert!((e_eff / e - 1.0).abs() < 0.005, "e = {e}: effective {e_eff}");
        assert!(
            (ev.duration / t_c - 1.0).abs() < 0.01,
            "e = {e}: duration {:e} vs eq. 4 {t_c:e}",
            ev.duration
        );
        assert!((ev.v_n_first - 2.0).abs() < 1e-12 && ev.v_t_first < 1e-12);
        assert!(ev.max_overlap > 0.0 && ev.max_force_n > 0.0 && !ev.open_at_end && !ev.wall);
        assert_eq!((ev.i, ev.j, ev.size_class_i, ev.size_class_j), (0, 1, 0, 1));
    }
}

#[test]
fn hertz_contact_time_matches_the_analytic_value() {
    let m = model(NormalModel::Hertz, DampingModel::None, TangentialModel::None);
    for &v in &[0.1, 1.0] {
        let (ev, t_c) = head_on(m, law(1.0, 0.0), v, 100.0);
        assert!(
            (ev.duration / t_c - 1.0).abs() < 0.01,
            "v = {v}: {:e} vs {t_c:e}",
            ev.duration
        );
        assert!((ev.v_n_sep / ev.v_n_first - 1.0).abs() < 1e-4, "elastic rebound");
        // Peak overlap δ_max = (15 m* v² / (16 Y* √R*))^{2/5}.
        let (me, re, ye) = (0.5 * sphere(0, R, RHO).mass, 0.5 * R, E / (2.0 * (1.0 - 0.33 * 0.33)));
        let d_max = (15.0 * me * (2.0 * v).powi(2) / (16.0 * ye * re.sqrt())).powf(0.4);
        assert!(
            (ev.max_overlap / d_max - 1.0).abs() < 0.01,
            "overlap {:e} vs {d_max:e}",
            ev.max_overlap
        );
    }
    // The LIGGGHTS Hertz dashpot gives an approximately velocity-independent restitution.
    let m = model(
        NormalModel::Hertz,
        DampingModel::HertzRestitution,
        TangentialModel::None,
    );
    for &v in &[0.1, 1.0] {
        let (ev, _) = head_on(m, law(0.9, 0.0), v, 100.0);
        let e_eff = ev.v_n_sep / ev.v_n_first;
        assert!((e_eff - 0.9).abs() < 0.01, "v = {v}: e_eff = {e_eff}");
    }
}

fn oblique(v_n: f64, v_t: f64, mu: f64) -> (CollisionEvent, World) {
    let m = model(
        NormalModel::Hooke,
        DampingModel::LinearRestitution,
        TangentialModel::History {
            tangential_damping: true,
        },
    );
    let l = law(0.9, mu);
    let dt = 7.8e-6 / 200.0;
    let c0 = Vec3::new(5e-3, 5e-3, 5e-3);
    let gap = 10.0 * v_n * dt;
    let bodies = [
        (
            sphere(0, R, RHO),
            c0 - Vec3::new(R + 0.5 * gap, 0.0, 0.0),
            Vec3::new(0.5 * v_n, 0.5 * v_t, 0.0),
            Vec3::ZERO,
        ),
        (
            sphere(1, R, RHO),
            c0 + Vec3::new(R + 0.5 * gap, 0.0, 0.0),
            Vec3::new(-0.5 * v_n, -0.5 * v_t, 0.0),
            Vec3::ZERO,
        ),
    ];
    first_event(world(&bodies, Vec3::new(1e-2, 1e-2, 1e-2), m, l, dt), 100_000)
}

#[test]
fn oblique_impact_sliding_regime_follows_coulomb_impulse() {
    // v_t/v_n = 1 > (7/2) μ (1 + e) = 0.665: gross sliding throughout. Decomposing the force on sphere 0 along
    // the instantaneous normal at every step gives |F_t| = μ|F_n| exactly; the normal impulse is m*(v_n + v_n,sep)
    // (so the tangential impulse is μ(1 + e) m* v_n), and the angular impulse is r|J_t| per sphere.
    // (The lab-frame Δv_y is not the tangential impulse: the normal turns by ~v_t t_c/d ≈ 0.008 rad, not small
    // against μ, while the spheres slide past each other.)
    let (mu, v_n, v_t) = (0.1, 1.0, 1.0);
    let m = model(
        NormalModel::Hooke,
        DampingModel::LinearRestitution,
        TangentialModel::History {
            tangential_damping: true,
        },
    );
    let l = law(0.9, mu);
    let dt = 7.8e-6 / 200.0;
    let c0 = Vec3::new(5e-3, 5e-3, 5e-3);
    let gap = 10.0 * v_n * dt;
    let bodies = [
        (
            sphere(0, R, RHO),
            c0 - Vec3::new(R + 0.5 * gap, 0.0, 0.0),
            Vec3::new(0.5 * v_n, 0.5 * v_t, 0.0),
            Vec3::ZERO,
        ),
        (
            sphere(1, R, RHO),
            c0 + Vec3::new(R + 0.5 * gap, 0.0, 0.0),
            Vec3::new(-0.5 * v_n, -0.5 * v_t, 0.0),
            Vec3::ZERO,
        ),
    ];
    let mut w = world(&bodies, Vec3::new(1e-2, 1e-2, 1e-2), m, l, dt);
    let mut sink = VecSink::default();
    let (mut j_n, mut j_t, mut worst) = (0.0, 0.0, 0.0f64);
    while sink.events.is_empty() {
        w.step(&mut sink, true).unwrap();
        let p = &w.particles;
        let (b, _) = w.bx.min_image(p.x[0], p.x[1]);
        let n = b / b.norm();
        let f = p.force[0];
        let f_n = f.dot(n);
        let f_t = (f - n * f_n).norm();
        if f.norm() > 0.0 {
            worst = worst.max((f_t / (mu * f_n.abs()) - 1.0).abs());
            j_n += f_n * dt;
            j_t += f_t * dt;
        }
    }
    let ev = &sink.events[0];
    let m_eff = 0.5 * sphere(0, R, RHO).mass;
    assert!(worst < 1e-9, "|F_t|/(μ|F_n|) − 1 up to {worst:e}");
    assert!(
        (j_n / (m_eff * (ev.v_n_first + ev.v_n_sep)) - 1.0).abs() < 0.005,
        "normal impulse {j_n:e}"
    );
    assert!(
        (j_t / (mu * (1.0 + 0.9) * m_eff * v_n) - 1.0).abs() < 0.01,
        "J_t = {j_t:e}"
    );
    let (p, mass) = (&w.particles, sphere(0, R, RHO).mass);
    let spin = p.omega[0].norm() * 0.4 * mass * R * R; // I |ω|
    assert!(
        (spin / (R * j_t) - 1.0).abs() < 1e-3,
        "angular impulse {spin:e} vs r J_t {:e}",
        R * j_t
    );
    assert_eq!(
        p.omega[0].z.to_bits(),
        p.omega[1].z.to_bits(),
        "equal spheres spin alike"
    );
}

#[test]
fn oblique_impact_sticking_regime_stays_below_the_coulomb_limit() {
    // v_t/v_n = 0.1 with μ = 0.5: the contact sticks; the tangential change stays below both the Coulomb impulse
    // and the elastic no-slip bound (2/7)(1 + 1) v_t.
    let (mu, v_n, v_t) = (0.5, 1.0, 0.1);
    let (ev, w) = oblique(v_n, v_t, mu);
    let dv_t = v_t - (w.particles.v[0].y - w.particles.v[1].y);
    assert!(dv_t > 0.0);
    assert!(dv_t < 0.9 * mu * (ev.v_n_first + ev.v_n_sep), "Δv_t = {dv_t}");
    assert!(dv_t <= 4.0 / 7.0 * v_t * 1.01, "Δv_t = {dv_t}");
}

#[test]
fn sphere_sliding_on_a_fixed_body_reaches_five_sevenths_rolling() {
    // A sphere (r = 0.5 mm) pressed by gravity onto a fixed sphere of radius 0.1 m (locally a flat wall), launched
    // sliding with v0 and no spin: it decelerates at μg until v = 5 v0/7 and then rolls (ω r = v).
    let (mu, g, v0) = (0.3, 100.0, 0.05);
    let m = model(
        NormalModel::Hooke,
        DampingModel::LinearRestitution,
        TangentialModel::History {
            tangential_damping: true,
        },
    );
    let l = law(0.5, mu);
    let big = 0.1;
    let ball = sphere(0, R, RHO);
    let wall = ParticleSpec {
        mass: f64::INFINITY,
        ..sphere(1, big, RHO)
    };
    let props = |s: &ParticleSpec| super::contact::ParticleProps {
        radius: s.radius,
        inv_mass: if s.mass.is_finite() { 1.0 / s.mass } else { 0.0 },
        youngs: E,
        liquid: 0.0,
    };
    let c = l.pair(&props(&ball), &props(&wall), 1.0);
    let delta_eq = ball.mass * g / c.k_linear;
    let t_c = binary_contact_time(m, &c, 1.0);
    let dt = t_c / 50.0;
    let centre = Vec3::new(0.25, 0.25, 0.25);
    let bodies = [
        (
            ball,
            centre + Vec3::new(0.0, big + R - delta_eq, 0.0),
            Vec3::new(v0, 0.0, 0.0),
            Vec3::ZERO,
        ),
        (wall, centre, Vec3::ZERO, Vec3::ZERO),
    ];
    let mut w = world(&bodies, Vec3::new(0.5, 0.5, 0.5), m, l, dt);
    w.gravity = Vec3::new(0.0, -g, 0.0);
    let t_roll = 2.0 * v0 / (7.0 * mu * g);
    let mut sink = NullSink::default();
    let half = (0.5 * t_roll / dt).round() as u64;
    for _ in 0..half {
        w.step(&mut sink, true).unwrap();
    }
    let v_half = v0 - mu * g * w.time;
    assert!(
        (w.particles.v[0].x / v_half - 1.0).abs() < 0.01,
        "sliding: {} vs {v_half}",
        w.particles.v[0].x
    );
    for _ in half..6 * half {
        w.step(&mut sink, true).unwrap();
    }
    let (v, om) = (w.particles.v[0].x, w.particles.omega[0].z);
    assert!(
        (v / (5.0 / 7.0 * v0) - 1.0).abs() < 0.01,
        "rolling speed {v} vs 5/7 v0 = {}",
        5.0 / 7.0 * v0
    );
    assert!((-om * R / v - 1.0).abs() < 0.01, "no-slip: ω r = {}, v = {v}", -om * R);
    assert_eq!(sink.count, 0, "the contact never opened");
    assert_eq!(w.particles.x[1], centre, "the fixed body did not move");
}

#[test]
fn elastic_frictionless_gas_conserves_energy() {
    // e = 1, μ = 0, Hertz: total (kinetic + elastic) energy drift below 1e-6 relative over 1e5 steps.
    let m = model(
        NormalModel::Hertz,
        DampingModel::None,
        TangentialModel::History {
            tangential_damping: true,
        },
    );
    let l = law(1.0, 0.0);
    let mut rng = Rng::seed(11);
    let length = Vec3::new(3e-3, 3e-3, 3e-3);
    let mut bodies = Vec::new();
    for k in 0..8u64 {
        let site = |bit: u64| 0.75e-3 + 1.5e-3 * ((k >> bit) & 1) as f64;
        let v = Vec3::new(rng.normal(), rng.normal(), rng.normal()) * 2.0;
        bodies.push((sphere(k, R, RHO), Vec3::new(site(0), site(1), site(2)), v, Vec3::ZERO));
    }
    let c = l.pair(
        &super::contact::ParticleProps {
            radius: R,
            inv_mass: 1.0 / bodies[0].0.mass,
            youngs: E,
            liquid: 0.0,
        },
        &super::contact::ParticleProps {
            radius: R,
            inv_mass: 1.0 / bodies[0].0.mass,
            youngs: E,
            liquid: 0.0,
        },
        1.0,
    );
    let dt = binary_contact_time(m, &c, 1.0) / 400.0;
    let mut w = world(&bodies, length, m, l, dt);
    let energy = |w: &World| w.kinetic_energy() + w.tally.elastic_energy;
    let e0 = energy(&w);
    let mut sink = NullSink::default();
    let mut worst: f64 = 0.0;
    for _ in 0..100_000 {
        w.step(&mut sink, true).unwrap();
        if w.tally.contacts == 0 {
            worst = worst.max((energy(&w) / e0 - 1.0).abs());
        }
    }
    assert!(w.ended_contacts >= 5, "only {} collisions", w.ended_contacts);
    let drift = (energy(&w) / e0 - 1.0).abs();
    eprintln!(
        "energy: {} collisions, drift {drift:e}, worst between contacts {worst:e}",
        w.ended_contacts
    );
    assert!(
        drift < 1e-6 && worst < 1e-6,
        "drift {drift:e}, worst between contacts {worst:e}"
    );
}

#[test]
fn first_touch_count_matches_periodic_revisits() {
    // Two spheres approach along y in a periodic box; with the Hooke law the contact time t_c is independent of
    // speed and each collision multiplies the relative speed by e, so first touches happen at
    // t_1 = (L/2 − 2r)/u, t_{k+1} = t_k + t_c + (L − 4r)/(u e^k).
    let m = model(
        NormalModel::Hooke,
        DampingModel::LinearRestitution,
        TangentialModel::None,
    );
    let (e, u) = (0.8, 1.0);
    let l = law(e, 0.0);
    let length = Vec3::new(3e-3, 5e-3, 3e-3);
    let c0 = Vec3::new(1.5e-3, 0.0, 1.5e-3);
    let bodies = [
        (
            sphere(0, R, RHO),
            c0 + Vec3::new(0.0, 1.25e-3, 0.0),
            Vec3::new(0.0, 0.5 * u, 0.0),
            Vec3::ZERO,
        ),
        (
            sphere(1, R, RHO),
            c0 + Vec3::new(0.0, 3.75e-3, 0.0),
            Vec3::new(0.0, -0.5 * u, 0.0),
            Vec3::ZERO,
        ),
    ];
    let props = super::contact::ParticleProps {
        radius: R,
        inv_mass: 1.0 / bodies[0].0.mass,
        youngs: E,
        liquid: 0.0,
    };
    let t_c = binary_contact_time(m, &l.pair(&props, &props, u), u);
    let dt = t_c / 40.0;
    let mut w = world(&bodies, length, m, l, dt);
    let mut analytic = Vec::new();
    let (mut t, mut speed) = ((length.y / 2.0 - 2.0 * R) / u, u);
    while t < 0.05 {
        analytic.push(t);
        t += t_c + (length.y - 4.0 * R) / (speed * e);
        speed *= e;
    }
    // Stop half-way between the last two analytic first touches, far from either.
    let n = analytic.len();
    let t_end = 0.5 * (analytic[n - 1] + analytic[n - 2]);
    analytic.pop();
    let mut sink = VecSink::default();
    while w.time < t_end {
        w.step(&mut sink, true).unwrap();
    }
    w.flush_open_contacts(&mut sink).unwrap();
    assert_eq!(sink.events.len(), analytic.len(), "analytic first touches {analytic:?}");
    for (ev, t) in sink.events.iter().zip(&analytic) {
        assert!((ev.t_first - t).abs() < 1e-2 * t, "t_first {} vs {t}", ev.t_first);
    }
}
