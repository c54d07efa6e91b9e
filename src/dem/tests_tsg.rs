//! Kneading-zone verification (Issue 6): containment over every step, periodic axial flux, element tagging and
//! per-element collision frequencies, rotating-wall velocity, STL vs analytic distances, thread determinism.
use super::config::{DemConfig, ParticleClass, RunLength, SceneConfig};
use super::geometry::{Barrel, KneadingZoneConfig, ScrewElement, TriMesh, WALLS};
use super::setup;
use super::vec3::Vec3;
use super::world::World;
use crate::events::{ElementKind, NullSink, VecSink};

/// A small soft system: 2 mm particles, E = 1e7 Pa, 1000 rpm, one 2-disc neutral kneading block and one
/// conveying element (12.5 mm, pitch 25 mm) — 25 mm periodic section, φ = 0.25 of the free volume.
pub(crate) fn small_config() -> DemConfig {
    let mut c = DemConfig {
        scene: SceneConfig::KneadingZone(KneadingZoneConfig {
            elements: vec![
                ScrewElement::Kneading {
                    discs: 2,
                    disc_thickness_m: 6.25e-3,
                    stagger_deg: 90.0,
                },
                ScrewElement::Conveying {
                    length_m: 12.5e-3,
                    pitch_m: 25e-3,
                },
            ],
            screw_speed_rpm: 1000.0,
            solid_fraction: 0.18,
            initial_noise_m_s: 0.1,
            wall_youngs_modulus_pa: 1e7,
            ..Default::default()
        }),
        run: RunLength::Steps { steps: 3000 },
        ..Default::default()
    };
    c.particles.diameter_m = 2e-3;
    c.particles.classes = vec![
        ParticleClass {
            diameter_m: 2e-3,
            number_fraction: 0.7,
            ..Default::default()
        },
        ParticleClass {
            diameter_m: 1.6e-3,
            number_fraction: 0.3,
            size_class: 1,
            ..Default::default()
        },
    ];
    c.material.youngs_modulus_pa = 1e7;
    c
}

fn build(c: &DemConfig) -> World {
    setup::build(c, &mut NullSink::default()).unwrap().world
}

#[test]
#[allow(clippy::needless_range_loop)]
fn particles_stay_in_the_free_space_every_step_and_flux_is_periodic() {
    let c = small_config();
    let mut w = build(&c);
    let n = w.particles.len();
    let lz = w.walls.as_ref().unwrap().geometry.length;
    let mut sink = VecSink::default();
    let mut worst = f64::INFINITY; // min over steps and particles of (free distance / radius)
    let (mut up, mut down) = (0u64, 0u64);
    let mut z_prev: Vec<f64> = w.particles.x.iter().map(|x| x.z).collect();
    for _ in 0..3000 {
        w.step(&mut sink, true).unwrap();
        let g = &w.walls.as_ref().unwrap().geometry;
        assert_eq!(w.particles.len(), n);
        for i in 0..n {
            let x = w.particles.x[i];
            assert!((0.0..lz).contains(&x.z), "z = {} outside [0, {lz})", x.z);
            let d = g.free_distance(x, w.time);
            worst = worst.min(d / w.particles.radius[i]);
            let dz = x.z - z_prev[i];
            if dz < -0.5 * lz {
                up += 1;
            } else if dz > 0.5 * lz {
                down += 1;
            }
            z_prev[i] = x.z;
        }
        // In the intermesh a 2 mm particle can be pinched between both screws and the barrel cusp at once (seen:
        // 0.44, 0.51 and 0 mm from the three walls) and pressed past a surface by ~2 % of r before it is squeezed
        // out; escaping through a wall would go far deeper.
        assert!(
            worst > -0.05,
            "a particle centre left the free space (d/r = {worst}) at step {}",
            w.step
        );
    }
    let ws = w.walls.as_ref().unwrap();
    let t = &ws.tally;
    // Particle count conserved and the per-element time-averaged occupancy sums to N.
    let occ: f64 = t.particle_samples.iter().map(|&s| s as f64).sum::<f64>() / t.evaluations as f64;
    assert!((occ - n as f64).abs() < 1e-9, "occupancy {occ} vs {n}");
    let tab = super::setup::kneading::elements_table(ws, w.dt);
    eprintln!(
        "containment: N = {n}, min centre-to-wall distance / r = {worst:.3}, crossings +z {up}, -z {down}; \
         pp collisions {:?}, wall collisions {:?}, mean particles {:?}, duration {:.4} s",
        t.pp_collisions,
        t.wall_collisions,
        t.particle_samples
            .iter()
            .map(|&s| s as f64 / t.evaluations as f64)
            .collect::<Vec<_>>(),
        t.evaluations as f64 * w.dt
    );
    let freq = match &tab.columns[9] {
        crate::io::Column::F64(v) => v.clone(),
        _ => unreachable!(),
    };
    eprintln!(
        "pp collision frequency per particle: kneading {:.1} 1/s, conveying {:.1} 1/s",
        freq[0], freq[1]
    );
    assert!(up + down > 0, "no particle crossed the periodic boundary");
    // Kneading and conveying differ in collision frequency (both non-zero, relative difference > 5 %).
    assert!(freq[0] > 0.0 && freq[1] > 0.0);
    assert!((freq[0] - freq[1]).abs() > 0.05 * freq[0].max(freq[1]), "{freq:?}");
    // Events are tagged: wall events carry the wall index and every event its element by z.
    let g = &ws.geometry;
    let mut walls_seen = [0u64; WALLS];
    for e in &sink.events {
        assert_eq!(e.element, g.element_kind_at(e.axial_position));
        assert_ne!(e.element, ElementKind::None);
        if e.wall {
            walls_seen[e.j as usize] += 1;
            assert_eq!(e.radius_j, 0.0);
        }
    }
    eprintln!("wall events per wall (barrel, A, B): {walls_seen:?}");
    assert!(walls_seen.iter().all(|&k| k > 0));
}

#[test]
fn wall_velocity_is_omega_cross_r_and_moves_the_distance_field() {
    let c = small_config();
    let SceneConfig::KneadingZone(kz) = &c.scene else {
        unreachable!()
    };
    let g = super::setup::kneading::geometry(kz).unwrap();
    let mut rng = super::rng::Rng::seed(5);
    let (mut checked, mut worst_v) = (0, 0.0f64);
    let mut worst_fd = [0.0f64; 2]; // kneading, conveying: both exact distance fields outside the solid
    let t = 1.234e-3;
    while checked < 300 {
        let x = Vec3::new(
            rng.range(g.axes[0][0] - 13e-3, g.axes[1][0] + 13e-3),
            rng.range(g.axes[0][1] - 13e-3, g.axes[0][1] + 13e-3),
            rng.range(0.0, g.length),
        );
        for w in 1..WALLS {
            let Some(s0) = g.query(w, x, t, 1e-3) else { continue };
            if s0.distance < 1e-5 {
                continue;
            }
            // Points at least 1 mm from the element boundaries, so one element's surface is the nearest.
            let kind = if (1e-3..11.5e-3).contains(&x.z) {
                ElementKind::Kneading
            } else if (13.5e-3..24e-3).contains(&x.z) {
                ElementKind::Conveying
            } else {
                continue;
            };
            let s = s0;
            let c = g.axes[w - 1];
            let expect = Vec3::new(0.0, 0.0, g.omega).cross(Vec3::new(s.point.x - c[0], s.point.y - c[1], 0.0));
            worst_v = worst_v.max((s.velocity - expect).norm() / (g.omega * g.tip_radius()));
            // Rigid motion: ∂d/∂t = −v_w · n at a fixed point.
            let h = 1e-7;
            let (Some(a), Some(b)) = (g.query(w, x, t - h, 1e-3), g.query(w, x, t + h, 1e-3)) else {
                continue;
            };
            let dddt = (b.distance - a.distance) / (2.0 * h);
            let e = (dddt + s.velocity.dot(s.normal)).abs() / (g.omega * g.tip_radius());
            let k = usize::from(kind == ElementKind::Conveying);
            worst_fd[k] = worst_fd[k].max(e);
            checked += 1;
        }
    }
    eprintln!(
        "wall velocity: max |v − ω×r|/(ωR) = {worst_v:e}; max |∂d/∂t + v·n|/(ωR): kneading {:e}, conveying {:e}",
        worst_fd[0], worst_fd[1]
    );
    assert!(worst_v < 1e-12);
    assert!(worst_fd[0] < 2e-3, "{worst_fd:?}");
    assert!(worst_fd[1] < 2e-3, "{worst_fd:?}");
}

/// Brute-force distance from `x` to screw `k`'s conveying segment: the minimum over slices z′ (a 4 001-point
/// scan, then golden-section refinement around the best sample) of √(s⁺(z′)² + (z − z′)²), s the exact in-slice
/// distance of the Erdmenger section rotated to θ(z′).
fn brute_force_flight_distance(g: &super::geometry::TsgGeometry, k: usize, x: Vec3, t: f64, r: f64) -> f64 {
    let s = g.segments.iter().find(|s| s.twist != 0.0).unwrap();
    let [cx, cy] = g.axes[k];
    let (rx, ry) = (x.x - cx, x.y - cy);
    let at = |zs: f64| {
        let th = g.omega * t + g.phases[k] + s.angle0 + s.twist * (zs - s.z0);
        let (sn, cs) = (-th).sin_cos();
        let d = g.section.distance(cs * rx - sn * ry, sn * rx + cs * ry).0;
        (d.max(0.0).powi(2) + (x.z - zs).powi(2)).sqrt()
    };
    let (lo, hi) = ((x.z - r).max(s.z0), (x.z + r).min(s.z1));
    let n = 4000;
    let h = (hi - lo) / n as f64;
    let best = (0..=n)
        .map(|i| lo + i as f64 * h)
        .min_by(|a, b| at(*a).total_cmp(&at(*b)))
        .unwrap();
    let (mut a, mut b) = ((best - h).max(lo), (best + h).min(hi));
    let ratio = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..60 {
        let (c, d) = (b - ratio * (b - a), a + ratio * (b - a));
        if at(c) < at(d) {
            b = d;
        } else {
            a = c;
        }
    }
    at(0.5 * (a + b))
}

#[test]
fn conveying_flight_distance_is_the_exact_distance_to_the_helical_surface() {
    let c = small_config();
    let SceneConfig::KneadingZone(kz) = &c.scene else {
        unreachable!()
    };
    let g = super::setup::kneading::geometry(kz).unwrap();
    let mut rng = super::rng::Rng::seed(11);
    let (mut checked, mut worst, mut worst_first_order, mut worst_surface) = (0, 0.0f64, 0.0f64, 0.0f64);
    let reach = 1e-3; // one particle radius of the 2 mm class
    let t = 0.7e-3;
    while checked < 1500 {
        // Points inside the conveying element, ≥ 1.5 mm from its ends, within contact range of a screw.
        let x = Vec3::new(
            rng.range(g.axes[0][0] - 13e-3, g.axes[1][0] + 13e-3),
            rng.range(g.axes[0][1] - 13e-3, g.axes[0][1] + 13e-3),
            rng.range(14e-3, 23.5e-3),
        );
        for w in 1..WALLS {
            let Some(q) = g.query(w, x, t, reach) else { continue };
            if q.distance <= 0.0 {
                continue;
            }
            let exact = brute_force_flight_distance(&g, w - 1, x, t, 2.0 * reach);
            worst = worst.max((q.distance - exact).abs());
            // The returned surface point lies on the surface: its in-slice distance is zero.
            let s = g.segments.iter().find(|s| s.twist != 0.0).unwrap();
            let [cx, cy] = g.axes[w - 1];
            let th = g.omega * t + g.phases[w - 1] + s.angle0 + s.twist * (q.point.z - s.z0);
            let (sn, cs) = (-th).sin_cos();
            let (px, py) = (q.point.x - cx, q.point.y - cy);
            let on = g.section.distance(cs * px - sn * py, sn * px + cs * py).0;
            worst_surface = worst_surface.max(on.abs());
            // The first-order correction s/|∇f| used before, for the record.
            let th0 = g.omega * t + g.phases[w - 1] + s.angle0 + s.twist * (x.z - s.z0);
            let (sn0, cs0) = (-th0).sin_cos();
            let (qx0, qy0) = (cs0 * (x.x - cx) - sn0 * (x.y - cy), sn0 * (x.x - cx) + cs0 * (x.y - cy));
            let (d2, n2) = g.profile.distance(qx0, qy0);
            let gz = s.twist * (n2[0] * qy0 - n2[1] * qx0);
            let first_order = (d2 + g.clearance) / (1.0 + gz * gz).sqrt();
            worst_first_order = worst_first_order.max((first_order - exact).abs());
            checked += 1;
        }
    }
    eprintln!(
        "conveying flight distance within {reach:e} m, {checked} points: max |d − d_exact| = {worst:e} m (first-order \
         s/|∇f|: {worst_first_order:e} m); max |s(surface point)| = {worst_surface:e} m"
    );
    assert!(worst < 1e-7, "{worst:e}");
    assert!(worst_surface < 1e-7, "{worst_surface:e}");
}

#[test]
fn kneading_zone_is_bit_identical_on_one_and_two_threads() {
    let mut c = small_config();
    c.run = RunLength::Steps { steps: 150 };
    let run = |threads: usize| {
        crate::core::par::pool(threads).install(|| {
            let mut w = build(&c);
            let mut sink = VecSink::default();
            for _ in 0..150 {
                w.step(&mut sink, true).unwrap();
            }
            w.flush_open_contacts(&mut sink).unwrap();
            let t = w.walls.as_ref().unwrap().tally.clone();
            (w.particles.x.clone(), w.particles.v.clone(), sink.events, t)
        })
    };
    let (a, b) = (run(1), run(2));
    assert!(a.2.iter().any(|e| e.wall), "no wall contacts in the determinism run");
    assert_eq!(
        a.0.iter().map(|v| v.to_array().map(f64::to_bits)).collect::<Vec<_>>(),
        b.0.iter().map(|v| v.to_array().map(f64::to_bits)).collect::<Vec<_>>()
    );
    assert_eq!(a.1, b.1);
    assert_eq!(a.2, b.2);
    assert_eq!(a.3, b.3);
}

#[test]
fn kneading_zone_validation_names_its_keys() {
    let mut c = small_config();
    c.run = RunLength::Strain { strain: 1.0 };
    let SceneConfig::KneadingZone(kz) = &mut c.scene else {
        unreachable!()
    };
    kz.centre_distance_m = 30e-3;
    kz.elements.clear();
    let issues = c.validate().unwrap_err();
    let paths: Vec<&str> = issues.iter().map(|i| i.path.as_str()).collect();
    for p in ["run.by", "scene.centre_distance_m", "scene.elements"] {
        assert!(paths.contains(&p), "{p} missing from {paths:?}");
    }
    let back: DemConfig = toml::from_str(&toml::to_string(&small_config()).unwrap()).unwrap();
    assert_eq!(back, small_config());
}

/// An inward-facing triangulated cylinder (the free space inside) of radius r about (cx, cy), z ∈ [0, l].
fn cylinder_mesh(cx: f64, cy: f64, r: f64, l: f64, m: usize) -> TriMesh {
    let mut tris = Vec::new();
    let p = |k: usize, z: f64| {
        let a = k as f64 / m as f64 * std::f64::consts::TAU;
        Vec3::new(cx + r * a.cos(), cy + r * a.sin(), z)
    };
    for k in 0..m {
        let (a0, a1, b0, b1) = (p(k, 0.0), p(k + 1, 0.0), p(k, l), p(k + 1, l));
        // Winding with the normal pointing to the axis.
        tris.push([a0, b0, a1]);
        tris.push([a1, b0, b1]);
    }
    TriMesh::from_triangles(tris)
}

#[test]
fn stl_distances_match_the_analytic_barrel_lobe() {
    let (r, l, m) = (12.75e-3, 25e-3, 512);
    let mesh = cylinder_mesh(0.0, 0.0, r, l, m);
    let bin = TriMesh::parse(&mesh.to_binary(), "mem.stl").unwrap();
    assert_eq!(bin.tris.len(), 2 * m);
    // ASCII parse of a few facets reproduces them exactly.
    let mut ascii = String::from("solid t\n");
    for t in &mesh.tris[..4] {
        ascii.push_str("facet normal 0 0 0\nouter loop\n");
        for v in t {
            ascii.push_str(&format!("vertex {:e} {:e} {:e}\n", v.x, v.y, v.z));
        }
        ascii.push_str("endloop\nendfacet\n");
    }
    ascii.push_str("endsolid t\n");
    let asc = TriMesh::parse(ascii.as_bytes(), "mem.stl").unwrap();
    assert_eq!(asc.tris[..], mesh.tris[..4]);
    // Against the analytic figure-eight barrel lobe: the sagitta r (1 − cos(π/m)) plus f32 rounding bounds the
    // difference (points away from the cusps, where the analytic barrel is a single cylinder).
    let g = Barrel::new([[0.0, 0.0], [20e-3, 0.0]], r);
    let tol = r * (1.0 - (std::f64::consts::PI / m as f64).cos()) + 1e-8;
    let mut rng = super::rng::Rng::seed(9);
    let mut worst = 0.0f64;
    for _ in 0..300 {
        let rho = rng.range(r - 1e-3, r - 1e-5);
        let a = rng.range(0.6 * std::f64::consts::PI, 1.4 * std::f64::consts::PI);
        let x = Vec3::new(rho * a.cos(), rho * a.sin(), rng.range(2e-3, l - 2e-3));
        let (d, n) = bin.signed_distance(x, 2e-3).unwrap();
        let s = g.query(x, 2e-3).unwrap();
        worst = worst.max((d - s.distance).abs());
        assert!((n - s.normal).norm() < 0.02, "normal {n:?} vs {:?}", s.normal);
    }
    eprintln!("STL vs analytic barrel: max |d_stl − d_exact| = {worst:e} m (tolerance {tol:e} m)");
    assert!(worst <= tol, "{worst:e} > {tol:e}");
}

/// The per-element exposure that normalises element kernel tables: every particle is in exactly one element at
/// every evaluation, so the per-class time averages add up to the class counts, and the elements' free volumes
/// add up to the section's free volume (within the raster and station sampling).
#[test]
fn element_exposure_adds_up_to_the_whole_section() {
    let mut c = small_config();
    c.run = RunLength::Steps { steps: 60 };
    let out = crate::dem::run(&c, &mut crate::events::NullSink::default(), &mut |_| {}).unwrap();
    let ex = &out.element_exposure;
    assert!(ex.len() >= 2, "{ex:?}");
    for (k, &n) in out.particles_per_class.iter().enumerate() {
        let sum: f64 = ex.iter().map(|e| e.particles_per_class[k]).sum();
        assert!((sum - n).abs() < 1e-9 * n.max(1.0), "class {k}: {sum} vs {n}");
    }
    let v: f64 = ex.iter().map(|e| e.free_volume_m3).sum();
    assert!(
        (v / out.domain_volume_m3 - 1.0).abs() < 0.05,
        "{v:e} vs {:e}",
        out.domain_volume_m3
    );
    assert!(ex.iter().all(|e| e.free_volume_m3 > 0.0 && e.z_end_m > e.z_start_m));
}

/// `small_config` with four 6.25 mm kneading discs at 60° in place of its elements (no conveying flight).
fn disc_only_config() -> DemConfig {
    let mut c = small_config();
    let SceneConfig::KneadingZone(kz) = &mut c.scene else {
        unreachable!()
    };
    kz.elements = vec![ScrewElement::Kneading {
        discs: 4,
        disc_thickness_m: 6.25e-3,
        stagger_deg: 60.0,
    }];
    c
}

#[test]
fn far_wall_bound_is_a_lower_bound_and_skips_only_unreachable_walls() {
    use super::walls::FarBound;
    let mut rng = super::rng::Rng::seed(21);
    for (label, c) in [
        ("discs only", disc_only_config()),
        ("discs and a flight", small_config()),
    ] {
        let w0 = build(&c);
        let g = &w0.walls.as_ref().unwrap().geometry;
        let (rb, [cx0, cy], [cx1, _]) = (g.barrel.radius, g.axes[0], g.axes[1]);
        let (mut bounded, mut skipped) = (0usize, 0usize);
        for _ in 0..4000 {
            let x = Vec3::new(
                rng.range(cx0 - rb, cx1 + rb),
                rng.range(cy - rb, cy + rb),
                rng.range(0.0, g.length),
            );
            let (t, reach) = (rng.range(0.0, 0.05), rng.range(0.5e-3, 1.5e-3));
            for w in 0..WALLS {
                let Err(b) = g.query_bounded(w, x, t, reach) else {
                    continue;
                };
                if !b.is_finite() {
                    continue;
                }
                // The bound never exceeds the distance measured with every segment in reach.
                let exact = g.query(w, x, t, f64::INFINITY).map_or(f64::INFINITY, |s| s.distance);
                assert!(
                    b <= exact + 1e-12,
                    "{label}: wall {w} at {x:?}, t = {t}: bound {b} > distance {exact}"
                );
                bounded += 1;
                let far = FarBound::new(g, w, x, t, b);
                for _ in 0..8 {
                    let step = rng.range(0.0, b.max(0.0));
                    let dir = Vec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0));
                    let x2 = x + dir * (step / dir.norm2().sqrt().max(1e-12));
                    let t2 = t + rng.range(0.0, 2e-3);
                    if far.out_of_reach(x2, t2, reach) {
                        skipped += 1;
                        assert!(
                            g.query(w, x2, t2, reach).is_none(),
                            "{label}: wall {w} skipped at {x2:?}, t = {t2} but within reach {reach}"
                        );
                    }
                }
            }
        }
        eprintln!("{label}: {bounded} bounded queries, {skipped} skips checked against the query");
        assert!(
            bounded > 1000 && skipped > 1000,
            "{label}: {bounded} bounded, {skipped} skipped"
        );
    }
}

#[test]
fn skipping_far_walls_leaves_the_kneading_zone_bit_identical() {
    for c in [disc_only_config(), small_config()] {
        let run = |skip: bool| {
            let mut w = build(&c);
            w.walls.as_mut().unwrap().skip_far = skip;
            let mut sink = VecSink::default();
            for _ in 0..400 {
                w.step(&mut sink, true).unwrap();
            }
            w.flush_open_contacts(&mut sink).unwrap();
            let ws = w.walls.as_ref().unwrap();
            let known = ws.far_bounds_known();
            let bits = |v: &[Vec3]| v.iter().map(|v| v.to_array().map(f64::to_bits)).collect::<Vec<_>>();
            (
                bits(&w.particles.x),
                bits(&w.particles.v),
                sink.events,
                ws.tally.clone(),
                known,
            )
        };
        let (a, b) = (run(true), run(false));
        assert!(a.2.iter().any(|e| e.wall), "no wall contacts");
        assert!(a.4 > 0, "no wall query was ever bounded");
        assert_eq!(a.0, b.0);
        assert_eq!(a.1, b.1);
        assert_eq!(a.2, b.2);
        assert_eq!(a.3, b.3);
    }
}
