//! Unit tests of the external-engine layer that need no engine installed (the side-by-side LAMMPS comparison
//! lives in `pipeline::stages::engine_comparison`, skipping when `lmp` is absent).
use super::convert::{self, AtomInfo, ConvertPlan, PairLaw};
use super::*;
use crate::dem::DemConfig;
use crate::events::VecSink;

fn plan() -> ConvertPlan {
    let atom = AtomInfo {
        ty: 0,
        radius: 5e-4,
        mass: 1e-6,
        size_class: 3,
        porosity_class: 1,
        porosity: 0.2,
        liquid: 0.0,
    };
    ConvertPlan {
        dt: 1e-6,
        dump_every: 1,
        out_every: 2,
        steps: 14,
        shear_rate: 100.0,
        box_lammps: [0.01, 0.01, 0.005],
        volume: 5e-7,
        atoms: vec![atom; 2],
        ntypes: 1,
        laws: vec![PairLaw {
            k_n: 1e4,
            eta_n: 0.1,
            k_t: 1e4,
            eta_t: 0.1,
            friction: 0.1,
            contact_distance: 1e-3,
        }],
        events: true,
    }
}

/// One dump block; `rows` are (id1, id2, delta, force, ft).
fn block(step: u64, rows: &[(u64, u64, f64, f64, f64)]) -> String {
    let mut s = format!(
        "ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ENTRIES\n{}\nITEM: BOX BOUNDS xy xz yz pp pp pp\n0 1 0\n0 1 0\n0 1 0\nITEM: ENTRIES c_pp[1] c_pp[2] c_pl[*]\n",
        rows.len()
    );
    for &(a, b, d, f, ft) in rows {
        // dist force fx fy fz ft1 ft2 ft3 |ft| bx by bz ; normal along X, branch x_1 − x_2 = −dist X̂
        let dist = 1e-3 - d;
        s += &format!(
            "{a} {b} {dist:.17e} {f:.17e} {} 0 0 0 {ft:.17e} 0 {ft:.17e} {} 0 0\n",
            -f, -dist
        );
    }
    s
}

#[test]
fn engine_parses_from_a_name_or_a_table_and_round_trips() {
    let c: DemConfig = toml::from_str("engine = \"lammps\"").unwrap();
    assert_eq!(c.engine, Engine::Lammps(ExternalEngine::default()));
    let c: DemConfig = toml::from_str("engine = { name = \"lammps\", mpi_procs = 2, dump_every = 3 }").unwrap();
    let Engine::Lammps(e) = &c.engine else {
        panic!("{:?}", c.engine)
    };
    assert_eq!((e.mpi_procs, e.dump_every), (2, 3));
    let back: DemConfig = toml::from_str(&toml::to_string(&c).unwrap()).unwrap();
    assert_eq!(back, c);
    assert_eq!(DemConfig::default().engine, Engine::Embedded);
    let err = toml::from_str::<DemConfig>("engine = \"yade\"")
        .unwrap_err()
        .to_string();
    assert!(err.contains("yade"), "{err}");
    let err = toml::from_str::<DemConfig>("engine = { name = \"lammps\", procs = 2 }")
        .unwrap_err()
        .to_string();
    assert!(err.contains("procs"), "{err}");
}

#[test]
fn unsupported_engine_choices_are_validation_errors_with_their_key() {
    let mut c = DemConfig {
        engine: Engine::Liggghts(ExternalEngine::default()),
        ..Default::default()
    };
    let issues = c.validate().unwrap_err();
    assert!(
        issues
            .iter()
            .any(|i| i.path == "engine" && i.message.contains("triclinic")),
        "{issues:?}"
    );
    c.engine = Engine::Lammps(ExternalEngine {
        mpi_procs: 0,
        ..Default::default()
    });
    c.contact.normal = crate::dem::config::NormalModel::Hertz;
    c.contact.damping = crate::dem::config::DampingModel::HertzRestitution;
    let paths: Vec<String> = c.validate().unwrap_err().into_iter().map(|i| i.path).collect();
    for p in ["engine.mpi_procs", "contact.normal", "contact.damping"] {
        assert!(paths.iter().any(|x| x == p), "{p} missing from {paths:?}");
    }
    let d = DemConfig {
        engine: Engine::Lammps(ExternalEngine::default()),
        ..Default::default()
    };
    d.validate().unwrap();
}

#[test]
fn missing_executable_is_a_clear_error() {
    let e = find_executable("granflow-no-such-engine").unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("granflow-no-such-engine") && msg.contains("install-dem-engines.sh"),
        "{msg}"
    );
}

#[test]
fn lammps_log_summary_is_parsed() {
    let log = "Step Atoms KinEng\n0 305 1e-6\nLoop time of 1.25 on 2 procs for 1000 steps with 305 atoms\n\n\
               Neighbor list builds = 42\n";
    let s = lammps::parse_log(log).unwrap();
    assert_eq!((s.procs, s.steps, s.atoms, s.neighbor_builds), (2, 1000, 305, 42));
    assert!((s.loop_time_s - 1.25).abs() < 1e-15);
    assert!(lammps::parse_log("ERROR: bad").is_none());
}

#[test]
fn contact_dump_converts_to_one_event_with_exact_kinematics() {
    let p = plan();
    // F = k δ + η v_approach: approach 0.5 m/s at δ = 1e-7, 0.4 at 2e-7, receding 0.3 at 1e-7.
    let f = |d: f64, v: f64| 1e4 * d + 0.1 * v;
    let mut text = block(8, &[]);
    text += &block(9, &[]);
    text += &block(10, &[(1, 2, 1e-7, f(1e-7, 0.5), 0.0)]);
    text += &block(11, &[(2, 1, 2e-7, f(2e-7, 0.4), 0.0), (2, 1, 2e-7, f(2e-7, 0.4), 0.0)]);
    text += &block(12, &[(1, 2, 1e-7, f(1e-7, -0.3), 0.0)]);
    text += &block(13, &[]);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("contacts.dump");
    std::fs::write(&path, text).unwrap();
    let mut sink = VecSink::default();
    let s = convert::contacts(&p, &path, &mut sink).unwrap();
    assert_eq!((s.ended, s.open_at_end), (1, 0));
    let e = &sink.events[0];
    assert_eq!((e.i, e.j, e.size_class_i, e.open_at_end), (0, 1, 3, false));
    assert!((e.v_n_first - 0.5).abs() < 1e-9, "{}", e.v_n_first);
    assert!((e.v_n_sep - 0.3).abs() < 1e-9, "{}", e.v_n_sep);
    assert!((e.t_first - 9.8e-6).abs() < 1e-15, "{}", e.t_first);
    let t_end = 12e-6 + 1e-7 / 0.3;
    assert!((e.duration - (t_end - 9.8e-6)).abs() < 1e-15, "{}", e.duration);
    assert!((e.max_overlap - 2e-7).abs() < 1e-18);
    assert!((e.max_force_n - f(1e-7, 0.5)).abs() < 1e-12);
    // Observation steps 8, 10, 12: one contact at 10 and 12 (the duplicate at 11 is dropped, not counted).
    assert_eq!(s.at_step[&10].contacts, 1);
    assert_eq!(s.at_step[&12].ended_so_far, 0);
    // Virial b ⊗ F with b = −dist X̂, F = −F X̂ on atom 1: the LAMMPS XX entry is granflow zz.
    let zz = s.at_step[&10].virial[8];
    assert!((zz - (1e-3 - 1e-7) * f(1e-7, 0.5)).abs() < 1e-15, "{zz}");
    assert_eq!(s.at_step[&10].virial[0], 0.0);
}

#[test]
fn observables_subtract_the_shear_flow_and_map_axes() {
    let p = plan();
    let dir = tempfile::tempdir().unwrap();
    let cpath = dir.path().join("c.dump");
    std::fs::write(&cpath, block(0, &[]) + &block(2, &[])).unwrap();
    let summary = convert::contacts(&p, &cpath, &mut VecSink::default()).unwrap();
    // Two atoms at Y = 0.25 l_y and 0.75 l_y moving exactly with the flow ± a 0.1 m/s spanwise (Z) velocity.
    let ly = p.box_lammps[1];
    let u = |y: f64| 100.0 * (y - 0.5 * ly);
    let mut a = String::new();
    for step in [0u64, 2] {
        a += &format!(
            "ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS xy xz yz pp pp pp\n0 1 0\n0 1 0\n0 1 0\n\
             ITEM: ATOMS id radius mass x y z vx vy vz omegax omegay omegaz\n\
             1 5e-4 1e-6 0 {y1} 0 {u1} 0 0.1 0 0 0\n2 5e-4 1e-6 0 {y2} 0 {u2} 0 -0.1 0 0 0\n",
            y1 = 0.25 * ly,
            y2 = 0.75 * ly,
            u1 = u(0.25 * ly),
            u2 = u(0.75 * ly)
        );
    }
    let apath = dir.path().join("a.dump");
    std::fs::write(&apath, a).unwrap();
    let rows = convert::observables(&p, &apath, &summary).unwrap();
    assert_eq!(rows.len(), 2);
    let r = &rows[1];
    assert!((r.granular_temperature - 0.01 / 3.0).abs() < 1e-15);
    // Spanwise LAMMPS Z is granflow y: kinetic stress yy = 2 m (0.1)² / V.
    assert!((r.stress[4] - 2e-6 * 0.01 / 5e-7).abs() < 1e-12, "{:?}", r.stress);
    assert_eq!(r.stress[0], 0.0);
    let ke = 2.0 * 0.5 * 1e-6 * (u(0.25 * ly).powi(2) + 0.01);
    assert!((r.kinetic_energy - ke).abs() < 1e-18);
}
