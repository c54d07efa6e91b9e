//! Snapshot verification: the VTK text parses as XML with the declared counts and arrays, the schedule picks the
//! intended steps, observing leaves the trajectory bit-identical, the kneading-zone wall surface is closed
//! around the screws.
use super::*;
use crate::dem::config::{DemConfig, RunLength, SceneConfig};
use crate::events::VecSink;

/// The wet box of `tests_wet` shortened to 300 steps (458 particles; bridges form within ~100 steps).
fn short_wet() -> DemConfig {
    let mut c = crate::dem::tests_wet::wet_box(1000.0);
    c.run = RunLength::Steps { steps: 300 };
    c
}

/// Captures every frame it is offered.
#[derive(Default)]
struct All {
    scheduler: Option<Scheduler>,
    frames: Vec<Frame>,
}

impl FrameObserver for All {
    type Error = DemError;
    fn wants(&mut self, step: u64, time: f64, dt: f64, last: bool) -> bool {
        self.scheduler.as_mut().is_none_or(|s| s.due(step, time, dt, last))
    }
    fn observe(&mut self, w: &World) -> Result<(), DemError> {
        self.frames.push(Frame::capture(w));
        Ok(())
    }
}

fn attr<T: std::str::FromStr>(n: roxmltree::Node, name: &str) -> T {
    n.attribute(name)
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("attribute {name}"))
}

/// (array name → (components, values)) of every DataArray below `node`.
fn arrays(node: roxmltree::Node) -> Vec<(String, usize, Vec<f64>)> {
    node.descendants()
        .filter(|n| n.has_tag_name("DataArray"))
        .map(|n| {
            let comps = n.attribute("NumberOfComponents").map_or(1, |s| s.parse().unwrap());
            let vals = n
                .text()
                .unwrap_or("")
                .split_whitespace()
                .map(|t| t.parse::<f64>().unwrap())
                .collect();
            (n.attribute("Name").unwrap_or("").to_string(), comps, vals)
        })
        .collect()
}

#[test]
fn vtp_files_parse_with_declared_counts_and_arrays() {
    let mut obs = StartEnd::default();
    crate::dem::run_observed(&short_wet(), &mut VecSink::default(), &mut |_| {}, &mut obs).unwrap();
    let f = obs.end.unwrap();
    assert!(f.bridges.len() > 20, "{} bridges", f.bridges.len());
    let n = f.len();
    // Particles: every named point array has n tuples; positions round-trip bit-exactly through `{:e}`.
    let text = vtk::particles(&f).to_xml();
    let doc = roxmltree::Document::parse(&text).unwrap();
    let piece = doc.descendants().find(|n| n.has_tag_name("Piece")).unwrap();
    assert_eq!(attr::<usize>(piece, "NumberOfPoints"), n);
    assert_eq!(attr::<usize>(piece, "NumberOfVerts"), n);
    let pd = piece.children().find(|c| c.has_tag_name("PointData")).unwrap();
    let names: Vec<_> = arrays(pd).into_iter().map(|(a, c, v)| (a, c, v.len())).collect();
    for (name, comps) in [
        ("radius", 1),
        ("velocity", 3),
        ("surface_liquid", 1),
        ("bridge_count", 1),
        ("porosity", 1),
        ("size_class", 1),
        ("bridge_liquid", 1),
    ] {
        assert!(
            names.contains(&(name.to_string(), comps, comps * n)),
            "{name} in {names:?}"
        );
    }
    let pts = &arrays(piece.children().find(|c| c.has_tag_name("Points")).unwrap())[0].2;
    assert!(
        pts.chunks(3).zip(&f.x).all(|(a, b)| a == b),
        "positions round-trip exactly"
    );
    let liquid = arrays(pd).into_iter().find(|a| a.0 == "surface_liquid").unwrap().2;
    assert_eq!(liquid, f.liquid);
    let counts = arrays(pd).into_iter().find(|a| a.0 == "bridge_count").unwrap().2;
    assert_eq!(
        counts.iter().sum::<f64>() as usize,
        2 * f.bridges.len(),
        "each bridge has two ends"
    );

    // Bridges: 2 points and one line per bridge; volume and force per cell; liquid conserved in the frame.
    let text = vtk::bridges(&f).to_xml();
    let doc = roxmltree::Document::parse(&text).unwrap();
    let piece = doc.descendants().find(|n| n.has_tag_name("Piece")).unwrap();
    let nb = f.bridges.len();
    assert_eq!(attr::<usize>(piece, "NumberOfPoints"), 2 * nb);
    assert_eq!(attr::<usize>(piece, "NumberOfLines"), nb);
    let cd = arrays(piece.children().find(|c| c.has_tag_name("CellData")).unwrap());
    let vol = &cd.iter().find(|a| a.0 == "volume").unwrap().2;
    let force = &cd.iter().find(|a| a.0 == "force").unwrap().2;
    assert_eq!((vol.len(), force.len()), (nb, nb));
    assert!(force.iter().all(|&x| x > 0.0), "capillary forces attract");
    let lines = arrays(piece.children().find(|c| c.has_tag_name("Lines")).unwrap());
    assert_eq!(lines[0].2.len(), 2 * nb);
    assert_eq!(lines[1].2.last().copied(), Some(2.0 * nb as f64), "last offset");
    let total: f64 = f.liquid.iter().sum::<f64>() + vol.iter().sum::<f64>();
    let bl: f64 = f.bridge_liquid.iter().sum();
    assert!((bl - vol.iter().sum::<f64>()).abs() <= 1e-12 * bl);
    eprintln!("frame: {n} particles, {nb} bridges, total liquid {total:e} m3");
    // Every bridge is short (minimum image): the ends are at most the rupture distance past contact.
    for b in &f.bridges {
        let d = (0..3)
            .map(|k| (b.ends[0][k] - b.ends[1][k]).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(d < 1.2e-3, "bridge length {d:e}");
    }
}

#[test]
fn schedule_picks_the_intended_steps_and_pvd_lists_them() {
    let mut c = short_wet();
    c.run = RunLength::Steps { steps: 25 };
    let mut every = All {
        scheduler: Some(Scheduler::new(&SnapshotSchedule::EverySteps { steps: 10 })),
        ..Default::default()
    };
    let out = crate::dem::run_observed(&c, &mut VecSink::default(), &mut |_| {}, &mut every).unwrap();
    let steps: Vec<u64> = every.frames.iter().map(|f| f.step).collect();
    assert_eq!(steps, vec![0, 10, 20, 25]);
    let dt = out.stats.dt_s;
    let mut times = All {
        scheduler: Some(Scheduler::new(&SnapshotSchedule::Times {
            times_s: vec![0.0, 3.6 * dt, 7.0 * dt, 1.0],
        })),
        ..Default::default()
    };
    crate::dem::run_observed(&c, &mut VecSink::default(), &mut |_| {}, &mut times).unwrap();
    let steps: Vec<u64> = times.frames.iter().map(|f| f.step).collect();
    assert_eq!(
        steps,
        vec![0, 4, 7],
        "first step at or after each time; 1 s is past the end"
    );
    let entries: Vec<(f64, String)> = every
        .frames
        .iter()
        .map(|f| (f.time, format!("p{}.vtp", f.step)))
        .collect();
    let pvd = vtk::collection(&entries);
    let doc = roxmltree::Document::parse(&pvd).unwrap();
    let sets: Vec<_> = doc.descendants().filter(|n| n.has_tag_name("DataSet")).collect();
    assert_eq!(sets.len(), 4);
    for (n, (t, file)) in sets.iter().zip(&entries) {
        assert_eq!(n.attribute("file"), Some(file.as_str()));
        assert_eq!(attr::<f64>(*n, "timestep"), *t);
    }
}

#[test]
fn observing_every_step_leaves_events_and_state_bit_identical() {
    let c = short_wet();
    let mut plain_events = VecSink::default();
    let mut ends = StartEnd::default();
    crate::dem::run_observed(&c, &mut plain_events, &mut |_| {}, &mut ends).unwrap();
    let mut events = VecSink::default();
    let mut all = All::default();
    crate::dem::run_observed(&c, &mut events, &mut |_| {}, &mut all).unwrap();
    assert_eq!(all.frames.len(), 301);
    assert!(plain_events.events.len() > 100, "{} events", plain_events.events.len());
    assert_eq!(plain_events.events, events.events);
    let (a, b) = (ends.end.unwrap(), all.frames.pop().unwrap());
    let bits = |f: &Frame| -> Vec<u64> {
        f.x.iter()
            .chain(&f.v)
            .flatten()
            .chain(&f.liquid)
            .chain(f.bridges.iter().map(|b| &b.volume))
            .map(|x| x.to_bits())
            .collect()
    };
    assert_eq!(bits(&a), bits(&b));
}

#[test]
fn validation_names_snapshot_keys_and_ranges() {
    let mut c = DemConfig {
        snapshots: SnapshotSchedule::Times {
            times_s: vec![0.0, 2e-3, 1e-3],
        },
        ..Default::default()
    };
    let issues = c.validate().unwrap_err();
    assert!(
        issues
            .iter()
            .any(|i| i.path == "snapshots.times_s[2]" && i.message.contains("ascending")),
        "{issues:?}"
    );
    c.snapshots = SnapshotSchedule::EverySteps { steps: 0 };
    let issues = c.validate().unwrap_err();
    assert_eq!(issues[0].path, "snapshots.steps");
    assert!(issues[0].message.contains('1'), "{}", issues[0].message);
    let t: DemConfig = toml::from_str("snapshots = { model = \"every_steps\", steps = 50 }\nrenders = true").unwrap();
    assert_eq!(t.snapshots, SnapshotSchedule::EverySteps { steps: 50 });
    t.validate().unwrap();
}

#[test]
fn kneading_walls_and_section_outline() {
    // The small soft kneading scene of the kneading-zone tests, nearly empty: only the walls matter here.
    let mut c = crate::dem::tests_tsg::small_config();
    if let SceneConfig::KneadingZone(k) = &mut c.scene {
        k.solid_fraction = 0.05;
    }
    c.run = RunLength::Steps { steps: 1 };
    c.material.youngs_modulus_pa = 1e7;
    let w = crate::dem::setup::build(&c, &mut VecSink::default()).unwrap().world;
    let ws = w.walls.as_deref().unwrap();
    let g = &ws.geometry;
    // Screw polygon: between root and tip radius minus the clearance; tips at the rotated x axis.
    let poly = surface::screw_polygon(g);
    let radii: Vec<f64> = poly.iter().map(|p| p[0].hypot(p[1])).collect();
    let (rmin, rmax) = radii
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &r| (a.min(r), b.max(r)));
    assert!(
        (rmax - g.tip_radius()).abs() < 1e-9,
        "tip {rmax:e} vs {:e}",
        g.tip_radius()
    );
    assert!(
        (rmin - (g.profile.root_radius - g.clearance)).abs() < 1e-9,
        "root {rmin:e}"
    );
    // Every outline point of the section lies on a wall: free distance ≈ 0.
    for line in surface::section_outline(g, 3e-3, 0.0) {
        for p in line.iter().step_by(7) {
            let d = g.free_distance(Vec3::new(p[0], p[1], 3e-3), 0.0);
            assert!(d.abs() < 2e-6, "outline point {p:?} at distance {d:e}");
        }
    }
    // Surface: 2 × 96 barrel quads (two bore arcs); discs 96 quads + 2 caps each; the conveying flight
    // (180° twist) 36 slices of 96 quads + 2 caps.
    let pd = surface::walls(&w);
    let expect = 2 * 96 + 2 * (2 * (96 + 2) + (36 * 96 + 2));
    assert_eq!(pd.cells.len(), expect);
    let doc_text = pd.to_xml();
    let doc = roxmltree::Document::parse(&doc_text).unwrap();
    let piece = doc.descendants().find(|n| n.has_tag_name("Piece")).unwrap();
    assert_eq!(attr::<usize>(piece, "NumberOfPolys"), expect);
    assert_eq!(attr::<usize>(piece, "NumberOfPoints"), pd.points.len());
    let wall = arrays(piece.children().find(|c| c.has_tag_name("CellData")).unwrap());
    assert_eq!(wall[0].2.len(), expect);
    // The shear box outline: 8 corners, 12 edges.
    let b = surface::box_outline([1.0, 2.0, 3.0], 0.0);
    assert_eq!((b.points.len(), b.cells.len()), (8, 12));
}

use crate::dem::vec3::Vec3;
