//! Tests of the LIGGGHTS kneading-zone mapping: validation, the wall meshes against the analytic walls, the dump
//! conversion on hand-written dumps, and a short side-by-side run (skipped with a printed reason when `liggghts`
//! is not installed).
use super::convert::AtomInfo;
use super::liggghts_convert::{self as conv, KneadingPlan};
use super::*;
use crate::dem::config::SceneConfig;
use crate::dem::geometry::{KneadingZoneConfig, ScrewElement, TsgGeometry, WALLS};
use crate::dem::vec3::Vec3;
use crate::dem::walls::ElementTally;
use crate::dem::{DemConfig, RunLength};
use crate::events::{ElementKind, VecSink};

fn kneading(engine: Engine) -> DemConfig {
    let mut c = DemConfig {
        scene: SceneConfig::KneadingZone(KneadingZoneConfig {
            elements: vec![ScrewElement::Kneading {
                discs: 2,
                disc_thickness_m: 6.25e-3,
                stagger_deg: 60.0,
            }],
            ..Default::default()
        }),
        run: RunLength::Time { duration_s: 1e-3 },
        output_interval_s: 2e-4,
        engine,
        ..Default::default()
    };
    c.particles.diameter_m = 1e-3;
    c.particles.classes[0].diameter_m = 1e-3;
    c
}

#[test]
fn liggghts_takes_the_kneading_zone_and_refuses_what_it_cannot_map() {
    let lig = Engine::Liggghts(ExternalEngine::default());
    kneading(lig.clone()).validate().unwrap();
    let mut c = kneading(lig);
    c.contact.normal = crate::dem::config::NormalModel::Hertz;
    c.liquid.bridge = crate::dem::contact::BridgeModel::Mikami(Default::default());
    let paths: Vec<String> = c.validate().unwrap_err().into_iter().map(|i| i.path).collect();
    for p in ["contact.damping", "liquid.bridge"] {
        assert!(paths.iter().any(|x| x == p), "{p} missing from {paths:?}");
    }
    c.contact.damping = crate::dem::config::DampingModel::HertzRestitution;
    c.liquid.bridge = crate::dem::contact::BridgeModel::None;
    c.validate().unwrap();
    let issues = kneading(Engine::Lammps(ExternalEngine::default()))
        .validate()
        .unwrap_err();
    assert!(
        issues
            .iter()
            .any(|i| i.path == "engine" && i.message.contains("liggghts")),
        "{issues:?}"
    );
}

fn geometry() -> TsgGeometry {
    let SceneConfig::KneadingZone(kz) = kneading(Engine::Embedded).scene else {
        unreachable!("kneading scene")
    };
    crate::dem::setup::kneading::geometry(&kz).unwrap()
}

/// A conveying element (12.5 mm, pitch 25 mm) followed by a 2-disc 60° kneading block.
fn two_element_geometry() -> TsgGeometry {
    let SceneConfig::KneadingZone(mut kz) = kneading(Engine::Embedded).scene else {
        unreachable!("kneading scene")
    };
    kz.elements.insert(
        0,
        ScrewElement::Conveying {
            length_m: 12.5e-3,
            pitch_m: 25e-3,
        },
    );
    crate::dem::setup::kneading::geometry(&kz).unwrap()
}

/// Distance from `x` to screw `k`'s conveying flight (segment 0, z within 1 mm of x): the refined section
/// polygon swept at 2 µm axial steps, 8 points per polygon edge.
fn brute_force_flight_distance(g: &TsgGeometry, k: usize, x: Vec3) -> f64 {
    let poly = liggghts_mesh::screw_polygon(g);
    let (c, seg) = (g.axes[k], g.segments[0]);
    let mut best = f64::INFINITY;
    for q in 0..=1000 {
        let zp = x.z - 1e-3 + q as f64 * 2e-6;
        let (sn, cs) = (g.phases[k] + seg.angle0 + seg.twist * (zp - seg.z0)).sin_cos();
        for j in 0..poly.len() {
            let (p0, p1) = (poly[j], poly[(j + 1) % poly.len()]);
            for t in 0..8 {
                let u = t as f64 / 8.0;
                let (px, py) = (p0[0] + u * (p1[0] - p0[0]), p0[1] + u * (p1[1] - p0[1]));
                let (lx, ly) = (c[0] + cs * px - sn * py, c[1] + sn * px + cs * py);
                best = best.min(((x.x - lx).powi(2) + (x.y - ly).powi(2) + (x.z - zp).powi(2)).sqrt());
            }
        }
    }
    best
}

/// Free-space points within reach of each wall whose analytic surface point is 1 mm away from every segment face
/// (the side surfaces), and points above the exposed step between two discs (the faces).
#[test]
fn wall_meshes_match_the_analytic_walls() {
    let g = two_element_geometry();
    let meshes = liggghts_mesh::wall_meshes(&g);
    println!(
        "polygon {} vertices, triangles {:?}",
        liggghts_mesh::screw_polygon(&g).len(),
        meshes.iter().map(|m| m.tris.len()).collect::<Vec<_>>()
    );
    let mut gm = g.clone();
    gm.meshes = Some(Box::new(meshes.clone()));
    let mut rng = crate::dem::rng::Rng::seed(7);
    let rb = g.barrel.radius;
    let (x0, x1) = (g.axes[0][0] - rb, g.axes[1][0] + rb);
    let (y0, y1) = (g.axes[0][1] - rb, g.axes[0][1] + rb);
    let faces: Vec<f64> = g.segments.iter().flat_map(|s| [s.z0, s.z1]).collect();
    let reach = 0.5e-3;
    let mut checked = [0usize; WALLS];
    let mut worst = [0.0f64; WALLS];
    let mut helical_checked = 0;
    let mut tries = 0;
    while checked.iter().any(|&c| c < 200) && tries < 400_000 {
        tries += 1;
        let x = Vec3::new(rng.range(x0, x1), rng.range(y0, y1), rng.range(0.0, g.length));
        for w in 0..WALLS {
            let Some(a) = g.query(w, x, 0.0, reach) else { continue };
            if a.distance <= 0.0 || faces.iter().any(|f| (a.point.z - f).abs() < 1e-3) {
                continue;
            }
            let m = gm.query(w, x, 0.0, 2.0 * reach).expect("mesh wall within reach");
            let helical = w > 0
                && g.segments
                    .iter()
                    .any(|s| s.twist != 0.0 && (s.z0..s.z1).contains(&a.point.z));
            let reference = if helical {
                // The analytic flight distance is first order (geometry/mod.rs) and is off by up to 0.15 mm near
                // the crest corners; check the mesh there against a brute-force distance to the swept section.
                if helical_checked >= 20 {
                    continue;
                }
                helical_checked += 1;
                brute_force_flight_distance(&g, w - 1, x)
            } else {
                a.distance
            };
            let err = (m.distance - reference).abs();
            worst[w] = worst[w].max(err);
            checked[w] += 1;
        }
    }
    println!("checked {checked:?} ({helical_checked} on the flights), worst |d_mesh − d_reference| {worst:?} m");
    assert!(checked.iter().all(|&c| c >= 200), "{checked:?} after {tries} points");
    // Chord error of the 192-gon barrel: R (1 − cos(π/96)) ≈ 7 µm at most; the screw polygon is refined to 2 µm;
    // the helical flights are swept in 5° slices: R (1 − cos 2.5°) ≈ 12 µm at the tip radius, plus the corner
    // chords of at least 20 µm.
    for (w, d) in worst.iter().enumerate() {
        assert!(*d < 20e-6, "wall {w}: {d} m");
    }
    // The faces: a point just above the exposed step of disc 0's top face (inside disc 0's section, outside
    // disc 1's) sees the face at its height.
    // Disc 0 of the kneading block is segment 1 (after the conveying element), disc 1 segment 2.
    let s0 = g.segments[1];
    let c = g.axes[0];
    let mut found = 0;
    for k in 0..720 {
        let phi = std::f64::consts::TAU * k as f64 / 720.0;
        for r in [4e-3, 7e-3, 9e-3] {
            let x = Vec3::new(c[0] + r * phi.cos(), c[1] + r * phi.sin(), s0.z1 + 0.3e-3);
            let (Some(a), Some(m)) = (g.query(1, x, 0.0, reach), gm.query(1, x, 0.0, reach)) else {
                continue;
            };
            // Signed distance from disc s's section boundary (screw A frame at t = 0).
            let off = |s: usize| {
                let th = g.phases[0] + g.segments[s + 1].angle0;
                let (sn, cs) = (-th).sin_cos();
                let (dx, dy) = (x.x - c[0], x.y - c[1]);
                g.profile.distance(cs * dx - sn * dy, sn * dx + cs * dy).0 + g.clearance
            };
            // Exposed step, 1.5 mm (two polar cells) inside disc 0's section and outside disc 1's, with the
            // analytic surface point on the face.
            if off(1) > 1.5e-3 && off(0) < -1.5e-3 && (a.point.z - s0.z1).abs() < 1e-9 && a.distance > 0.0 {
                assert!(
                    (m.distance - a.distance).abs() < 1e-9,
                    "face at {x:?}: {} vs {}",
                    m.distance,
                    a.distance
                );
                found += 1;
            }
        }
    }
    assert!(found > 20, "exposed face points found: {found}");
}

fn plan() -> KneadingPlan {
    let g = geometry();
    let atom = AtomInfo {
        ty: 0,
        radius: 5e-4,
        mass: 1e-6,
        size_class: 0,
        porosity_class: 0,
        porosity: 0.0,
        liquid: 0.0,
    };
    KneadingPlan {
        dt: 1e-6,
        dump_every: 1,
        out_every: 2,
        length: g.length,
        volume: 1e-6,
        atoms: vec![atom; 3],
        class_of_id: vec![0; 3],
        n_classes: 1,
        geometry: g,
    }
}

fn local_block(step: u64, rows: &[[f64; conv::LOCAL_COLUMNS]]) -> String {
    let mut s = format!(
        "ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ENTRIES\n{}\nITEM: BOX BOUNDS ff ff pp\n0 1\n0 1\n0 0.0125\nITEM: ENTRIES c[1]\n",
        rows.len()
    );
    for r in rows {
        let cols: Vec<String> = r.iter().map(|x| format!("{x:.17e}")).collect();
        s.push_str(&cols.join(" "));
        s.push('\n');
    }
    s
}

#[test]
fn dumps_convert_to_pair_and_wall_events_with_measured_speeds() {
    let p = plan();
    let (r, v) = (5e-4, 0.2);
    // Atoms 1 and 2 approach along x at ±v/2 (closing speed v) and overlap for dumps 1–3; atom 3 touches the
    // barrel (mesh 0, two triangles) at dumps 2–3, moving into it at 0.1 m/s, near z = 0.011 (disc 1).
    let pair = |step: u64, delta: f64| {
        let d = 2.0 * r - delta;
        let mut f = [0.0; conv::LOCAL_COLUMNS];
        f[..6].copy_from_slice(&[0.01, 0.02, 0.003, 0.01 + d, 0.02, 0.003]);
        f[6] = v / 2.0;
        f[9] = -v / 2.0;
        f[10] = 0.05; // tangential relative speed 0.05 (atom 2 moves along y)
        f[12] = 1.0;
        f[13] = 2.0;
        f[15] = -1e3 * delta; // repulsive on atom 1 (pushed towards −x)
        f[18] = delta;
        let _ = step;
        f
    };
    let wall = |delta: f64, tri: f64| {
        let mut f = [0.0; conv::LOCAL_COLUMNS];
        f[..6].copy_from_slice(&[0.05, 0.0, 0.011, 0.05, r - delta, 0.011]);
        f[10] = -0.1;
        f[12] = 0.0;
        f[13] = tri;
        f[14] = 3.0;
        f[16] = 1e3 * delta;
        f[18] = delta;
        f
    };
    let dir = tempfile::tempdir().unwrap();
    let (pp, wp) = (dir.path().join("pairs.dump"), dir.path().join("walls.dump"));
    let mut ps = String::new();
    let mut ws = String::new();
    for step in 0..6u64 {
        let rows: Vec<_> = match step {
            1..=3 => vec![pair(step, 1e-6 * step as f64)],
            _ => vec![],
        };
        ps.push_str(&local_block(step, &rows));
        let wrows: Vec<_> = match step {
            2 => vec![wall(1e-6, 7.0), wall(2e-6, 8.0)],
            3 => vec![wall(3e-6, 8.0)],
            _ => vec![],
        };
        ws.push_str(&local_block(step, &wrows));
    }
    std::fs::write(&pp, ps).unwrap();
    std::fs::write(&wp, ws).unwrap();
    let mut sink = VecSink::default();
    let mut tally = ElementTally {
        sum_vz: vec![0.0; 1],
        particle_samples: vec![0; 1],
        class_samples: vec![0; 1],
        pp_collisions: vec![0; 1],
        wall_collisions: vec![0; 1],
        evaluations: 0,
    };
    let out = conv::contacts(&p, &pp, &wp, &mut sink, &mut tally).unwrap();
    assert_eq!((out.pair_ended, out.wall_ended, out.open_at_end), (1, 1, 0));
    assert_eq!((tally.pp_collisions[0], tally.wall_collisions[0]), (1, 1));
    let e = &sink.events;
    assert_eq!(e.len(), 2);
    let (pe, we) = (&e[0], &e[1]);
    assert!(!pe.wall && (pe.i, pe.j) == (0, 1));
    assert!((pe.v_n_first - v).abs() < 1e-12, "{}", pe.v_n_first);
    assert!((pe.v_t_first - 0.05).abs() < 1e-12, "{}", pe.v_t_first);
    // Onset: δ₁ = 1e-6 at step 1, closing at 0.2 m/s → 5e-6 s back, capped at one dump interval (1e-6 s).
    assert!((pe.t_first - 0.0).abs() < 1e-15, "{}", pe.t_first);
    assert!((pe.max_overlap - 3e-6).abs() < 1e-18);
    assert!((pe.max_force_n - 3e-3).abs() < 1e-12);
    assert_eq!(pe.element, ElementKind::Kneading);
    assert!(we.wall && (we.i, we.j) == (2, 0));
    // The deeper of the two triangles at step 2; approach 0.1 m/s towards the wall.
    assert!((we.v_n_first - 0.1).abs() < 1e-12, "{}", we.v_n_first);
    assert!((we.max_overlap - 3e-6).abs() < 1e-18);
    assert!((we.axial_position - 0.011).abs() < 1e-12);
}

#[test]
fn liggghts_log_with_its_finish_time_is_parsed() {
    let log = "Loop time of 20.2031 on 1 procs for 4433 steps with 3267 atoms, finish time Tue Dec 22 06:19:48 2026\n\
               Neighbor list builds = 2\n";
    let s = lammps::parse_log(log).unwrap();
    assert_eq!((s.procs, s.steps, s.atoms, s.neighbor_builds), (1, 4433, 3267, 2));
}

/// A short run in both engines from the same state (skips when `liggghts` is absent): the chain runs, writes
/// the same tables, and the first millisecond's collision counts agree within 5 % (measured: 1665 / 1667 pair and
/// 203 / 205 wall contacts).
#[test]
fn liggghts_and_granflow_run_the_same_kneading_zone() {
    if find_executable("liggghts").is_err() {
        println!("skipped: liggghts not installed (scripts/install-dem-engines.sh)");
        return;
    }
    let cfg = |e: Engine| {
        let mut c = kneading(e);
        c.events = true;
        let SceneConfig::KneadingZone(kz) = &mut c.scene else {
            unreachable!("kneading scene")
        };
        kz.solid_fraction = 0.15;
        kz.initial_noise_m_s = 0.3;
        c
    };
    let mut a = VecSink::default();
    let ga = crate::dem::run(&cfg(Engine::Embedded), &mut a, &mut |_| {}).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let mut b = VecSink::default();
    let lig = Engine::Liggghts(ExternalEngine {
        dump_every: 4,
        ..Default::default()
    });
    let gb = run(&cfg(lig), dir.path(), &mut b, &mut |_| {}).unwrap();
    let count = |s: &VecSink, wall: bool| s.events.iter().filter(|e| e.wall == wall && !e.open_at_end).count();
    let (pa, pb, wa, wb) = (count(&a, false), count(&b, false), count(&a, true), count(&b, true));
    println!("pair contacts ended: granflow {pa}, liggghts {pb}; wall contacts: {wa}, {wb}");
    assert!(pa > 200 && wa > 50, "too few contacts for a comparison: {pa}, {wa}");
    assert!((pb as f64 / pa as f64 - 1.0).abs() < 0.05, "pairs {pa} vs {pb}");
    assert!((wb as f64 / wa as f64 - 1.0).abs() < 0.05, "walls {wa} vs {wb}");
    assert_eq!(ga.stats.particles, gb.output.stats.particles);
    assert!(gb.output.elements.is_some() && !gb.output.element_exposure.is_empty());
}
