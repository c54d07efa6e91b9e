//! LIGGGHTS-PUBLIC 3.8 (Debian `liggghts`) for the kneading-zone scene (issue 19 item 5): input deck, meshes, run.
//!
//! **Why only the kneading zone.** Checked on this machine image (anchors.md §E): with a periodic *triclinic* box
//! LIGGGHTS 3.8 creates no ghost particles (`Nghost 0`), silently loses atoms and hangs under `mpirun -np 2`, so
//! the Lees–Edwards shear box runs on LAMMPS instead ([`SHEAR_BOX_REFUSAL`]). Its mesh walls work.
//!
//! **Same scene, same initial state.** granflow builds the kneading zone (`dem::setup::kneading::build`: geometry, particle
//! count from the free volume, jittered FCC packing with wall clearance, Gaussian velocities, same seed) and
//! writes it as an `atom_style granular` data file in granflow's own frame (x across the screws, y vertical,
//! z along the axes; box `f f p`, periodic along z with the section length L). Per-particle density is m/V.
//! The walls are three `fix mesh/surface` STL meshes ([`super::liggghts_mesh`], or the scene's own STL files),
//! the screws turned by `fix move/mesh … rotate origin (axis) axis 0 0 1 period 2π/ω` (positive period:
//! counter-clockwise about +z, as granflow's ω > 0; checked on the wall velocities in the dump).
//!
//! **Same contact law.** granflow's Hooke and Hertz laws are LIGGGHTS' own (`contact/normal.rs`,
//! `contact/damping.rs` cite them): `pair_style gran model hooke|hertz tangential history` and the same for
//! `fix wall/gran`, with per-type `youngsModulus`, `poissonsRatio` and per-type-pair `coefficientRestitution` and
//! `coefficientFriction` taken from granflow's `MaterialLaw::pair` and `WallSet::coefficients`, the wall a type
//! of its own with `wall_youngs_modulus_pa`, and `characteristicVelocity` for Hooke. `tangential_damping
//! on|off` follows granflow's tangential model (after the mesh list in `fix wall/gran`, where 3.8 parses it). `hard_particles yes` allows E > 1e9 Pa in SI units.
//!
//! **Differences, stated:** (1) when sliding, LIGGGHTS caps the tangential spring at μ|F_n| with its own
//! rescaling of the history; (2) the screw-face steps between staggered discs are resolved to one polar cell of
//! the cap triangulation; (3) the element tallies of `dem_elements` average over the observation dumps, not over
//! every step; (4) v_t_first omits the spin term (the local dumps carry no angular velocities). Liquid bridges
//! are refused: LIGGGHTS-PUBLIC's `cohesion easo/capillary/viscous` has its own bridge volume, rupture distance
//! and liquid transfer that do not map onto granflow's Mikami bridge (S2 §2.2) without changing the model.
use super::convert::AtomInfo;
use super::liggghts_convert::{self as conv, KneadingPlan};
use super::{ExternalEngine, ExternalError, ExternalOutput, process};
use crate::dem::config::{DemConfig, SceneConfig};
use crate::dem::contact::ParticleProps;
use crate::dem::geometry::WallSource;
use crate::dem::setup::Setup;
use crate::dem::setup::kneading;
use crate::dem::{DemOutput, DemStats};
use crate::events::{EventSink, NullSink};
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

/// The refusal message for `engine = "liggghts"` on the shear box.
pub use crate::dem::engine::SHEAR_BOX_REFUSAL;

pub const DATA_FILE: &str = "data.granflow";
pub const INPUT_FILE: &str = "in.granflow";
pub const LOG_FILE: &str = "log.liggghts";
pub const PAIR_DUMP: &str = "pairs.dump";
pub const WALL_DUMP: &str = "walls.dump";
pub const ATOM_DUMP: &str = "atoms.dump";
/// Mesh files, in wall order (0 barrel, 1 screw A, 2 screw B).
pub const MESH_FILES: [&str; 3] = ["barrel.stl", "screw_a.stl", "screw_b.stl"];
const MESH_IDS: [&str; 3] = ["barrel", "screwA", "screwB"];

/// The conversion plan plus the text files of a LIGGGHTS run.
#[derive(Debug, Clone)]
pub struct Deck {
    pub plan: KneadingPlan,
    pub data: String,
    pub input: String,
    /// (file name, ASCII STL) in wall order.
    pub meshes: Vec<(String, String)>,
    pub steps: u64,
}

fn unsupported(what: impl Into<String>) -> ExternalError {
    ExternalError::Unsupported {
        engine: "liggghts",
        what: what.into(),
    }
}

/// Builds the deck for a validated kneading-zone configuration and its granflow setup.
#[allow(clippy::needless_range_loop)] // i indexes the particle arrays and type_of together
pub fn deck(cfg: &DemConfig, s: &Setup, e: &ExternalEngine) -> Result<Deck, ExternalError> {
    let SceneConfig::KneadingZone(kz) = &cfg.scene else {
        return Err(unsupported(SHEAR_BOX_REFUSAL));
    };
    let w = &s.world;
    let ws = w
        .walls
        .as_deref()
        .ok_or_else(|| unsupported("a kneading-zone setup without walls"))?;
    let p = &w.particles;
    let n = p.len();
    let mut types: Vec<(f64, f64, f64)> = Vec::new();
    let mut type_of = vec![0usize; n];
    let mut atoms = vec![None; n];
    for i in 0..n {
        let key = (p.radius[i], p.inv_mass[i], p.youngs[i]);
        let ty = types.iter().position(|t| *t == key).unwrap_or_else(|| {
            types.push(key);
            types.len() - 1
        });
        type_of[i] = ty;
        let id = p.id[i] as usize;
        if id >= n || atoms[id].is_some() {
            return Err(unsupported(format!("particle ids are not 0..{n}")));
        }
        atoms[id] = Some(AtomInfo {
            ty,
            radius: p.radius[i],
            mass: 1.0 / p.inv_mass[i],
            size_class: p.size_class[i],
            porosity_class: p.porosity_class[i],
            porosity: p.porosity[i],
            liquid: p.liquid[i],
        });
    }
    let atoms: Vec<AtomInfo> = atoms.into_iter().map(|a| a.expect("every id seen once")).collect();
    let nt = types.len() + 1; // + the wall type
    let wall_ty = nt - 1;
    let v_char = cfg.material.characteristic_velocity_m_s;
    let props = |t: &(f64, f64, f64)| ParticleProps {
        radius: t.0,
        inv_mass: t.1,
        youngs: t.2,
        liquid: 0.0,
    };
    let (mut rest, mut fric) = (vec![0.0; nt * nt], vec![0.0; nt * nt]);
    for a in 0..nt {
        for b in 0..nt {
            let c = match (a == wall_ty, b == wall_ty) {
                (false, false) => w.law.pair(&props(&types[a]), &props(&types[b]), v_char),
                (true, false) => ws.coefficients(&w.law, &props(&types[b]), v_char),
                (false, true) => ws.coefficients(&w.law, &props(&types[a]), v_char),
                (true, true) => ws.coefficients(&w.law, &props(&types[0]), v_char),
            };
            rest[a * nt + b] = c.restitution;
            fric[a * nt + b] = c.friction;
        }
    }
    let model = match cfg.contact.normal {
        crate::dem::contact::NormalModel::Hooke => "hooke",
        crate::dem::contact::NormalModel::Hertz => "hertz",
    };
    let tdamp = match cfg.contact.tangential {
        crate::dem::config::TangentialModel::History { tangential_damping } => {
            if tangential_damping {
                "on"
            } else {
                "off"
            }
        }
        crate::dem::config::TangentialModel::None => {
            return Err(unsupported(
                "contact.tangential = none (LIGGGHTS runs `tangential history`)",
            ));
        }
    };

    let l = w.bx.length;
    let out_every = {
        let raw = (cfg.output_interval_s / w.dt).round().max(1.0) as u64;
        raw.div_ceil(e.dump_every) * e.dump_every
    };
    let plan = KneadingPlan {
        dt: w.dt,
        dump_every: e.dump_every,
        out_every,
        length: l.z,
        volume: w.bx.volume(),
        atoms,
        class_of_id: ws.class_of_id.clone(),
        n_classes: ws.n_classes,
        geometry: ws.geometry.clone(),
    };

    // Meshes: the scene's own STL surfaces, or the analytic walls triangulated.
    let meshes = match (&kz.walls, &ws.geometry.meshes) {
        (WallSource::Stl { .. }, Some(m)) => m.as_ref().clone(),
        _ => super::liggghts_mesh::wall_meshes(&ws.geometry),
    };
    let meshes: Vec<(String, String)> = meshes
        .iter()
        .zip(MESH_FILES)
        .zip(MESH_IDS)
        .map(|((m, f), id)| (f.to_string(), super::liggghts_mesh::ascii_stl(m, id)))
        .collect();

    // Data file.
    let mut data = String::new();
    let _ = writeln!(
        data,
        "granflow kneading zone (x across the screws, y vertical, z along the axes)\n"
    );
    let _ = writeln!(data, "{n} atoms\n{nt} atom types\n");
    let _ = writeln!(data, "0 {:e} xlo xhi\n0 {:e} ylo yhi\n0 {:e} zlo zhi", l.x, l.y, l.z);
    let _ = writeln!(data, "\nAtoms\n");
    for i in 0..n {
        let d = 2.0 * p.radius[i];
        let rho = 1.0 / p.inv_mass[i] / (std::f64::consts::PI / 6.0 * d * d * d);
        let x = p.x[i];
        let _ = writeln!(
            data,
            "{} {} {:e} {:e} {:e} {:e} {:e}",
            p.id[i] + 1,
            type_of[i] + 1,
            d,
            rho,
            x.x,
            x.y,
            x.z
        );
    }
    let _ = writeln!(data, "\nVelocities\n");
    for i in 0..n {
        let (v, o) = (p.v[i], p.omega[i]);
        let _ = writeln!(
            data,
            "{} {:e} {:e} {:e} {:e} {:e} {:e}",
            p.id[i] + 1,
            v.x,
            v.y,
            v.z,
            o.x,
            o.y,
            o.z
        );
    }

    // Input script.
    let d_max = 2.0 * p.radius.iter().copied().fold(0.0, f64::max);
    let skin = cfg.skin_fraction * d_max;
    let list = |v: &[f64]| v.iter().map(|x| format!("{x:e}")).collect::<Vec<_>>().join(" ");
    let mut youngs: Vec<f64> = types.iter().map(|t| t.2).collect();
    youngs.push(ws.wall_youngs);
    let mut si = String::new();
    let _ = writeln!(
        si,
        "# granflow-generated LIGGGHTS input: kneading zone (see src/engines/liggghts.rs)\n\
         atom_style granular\natom_modify map array\nboundary f f p\nnewton off\ncommunicate single vel yes\n\
         units si\nprocessors * * 1\nread_data {DATA_FILE}\nneighbor {skin:e} bin\nneigh_modify delay 0"
    );
    if youngs.iter().any(|&y| y > 1e9) {
        let _ = writeln!(si, "hard_particles yes");
    }
    let _ = writeln!(
        si,
        "fix m1 all property/global youngsModulus peratomtype {}",
        list(&youngs)
    );
    let _ = writeln!(
        si,
        "fix m2 all property/global poissonsRatio peratomtype {}",
        list(&vec![w.law.poisson; nt])
    );
    let _ = writeln!(
        si,
        "fix m3 all property/global coefficientRestitution peratomtypepair {nt} {}",
        list(&rest)
    );
    let _ = writeln!(
        si,
        "fix m4 all property/global coefficientFriction peratomtypepair {nt} {}",
        list(&fric)
    );
    if model == "hooke" {
        let _ = writeln!(
            si,
            "fix m5 all property/global characteristicVelocity scalar {v_char:e}"
        );
    }
    let law = format!("model {model} tangential history");
    let _ = writeln!(
        si,
        "pair_style gran {law} tangential_damping {tdamp}\npair_coeff * *\ntimestep {:e}",
        w.dt
    );
    let g = crate::dem::vec3::Vec3::from_array(kz.gravity_m_s2);
    if g.norm() > 0.0 {
        let u = g * (1.0 / g.norm());
        let _ = writeln!(
            si,
            "fix gravi all gravity {:e} vector {:e} {:e} {:e}",
            g.norm(),
            u.x,
            u.y,
            u.z
        );
    }
    for (id, f) in MESH_IDS.iter().zip(MESH_FILES) {
        let _ = writeln!(
            si,
            "fix {id} all mesh/surface file {f} type {} curvature_tolerant yes",
            wall_ty + 1
        );
    }
    let _ = writeln!(
        si,
        "fix walls all wall/gran {law} mesh n_meshes 3 meshes {} tangential_damping {tdamp}",
        MESH_IDS.join(" ")
    );
    let omega = ws.geometry.omega;
    if omega != 0.0 {
        let period = std::f64::consts::TAU / omega.abs();
        let sign = if omega > 0.0 { 1 } else { -1 };
        for k in 0..2 {
            let [cx, cy] = ws.geometry.axes[k];
            let _ = writeln!(
                si,
                "fix rot{k} all move/mesh mesh {} rotate origin {cx:e} {cy:e} 0 axis 0 0 {sign} period {period:e}",
                MESH_IDS[k + 1]
            );
        }
    }
    let _ = writeln!(si, "fix integr all nve/sphere");
    let fmt = vec!["%.17g"; conv::LOCAL_COLUMNS].join(" ");
    for (c, kind, file) in [("pgl", "pair", PAIR_DUMP), ("wgl", "wall", WALL_DUMP)] {
        let cols: Vec<String> = (1..=conv::LOCAL_COLUMNS).map(|k| format!("c_{c}[{k}]")).collect();
        let _ = writeln!(
            si,
            "compute {c} all {kind}/gran/local pos vel id force delta\n\
             dump d{c} all local {} {file} {}\ndump_modify d{c} format \"{fmt}\"",
            e.dump_every,
            cols.join(" ")
        );
    }
    let _ = writeln!(
        si,
        "dump atoms all custom {out_every} {ATOM_DUMP} id radius mass x y z vx vy vz omegax omegay omegaz\n\
         dump_modify atoms format \"%d {}\" sort id",
        ["%.17g"; 11].join(" ")
    );
    let _ = writeln!(
        si,
        "thermo_style custom step atoms ke\nthermo {out_every}\nrun {}",
        s.steps
    );
    Ok(Deck {
        plan,
        data,
        input: si,
        meshes,
        steps: s.steps,
    })
}

/// Writes the deck and meshes into `dir`, runs LIGGGHTS and converts its dumps.
pub fn run(
    cfg: &DemConfig,
    e: &ExternalEngine,
    dir: &Path,
    sink: &mut dyn EventSink,
    progress: &mut dyn FnMut(f64),
) -> Result<ExternalOutput, ExternalError> {
    let t0 = Instant::now();
    let s = super::prepare(cfg, e)?;
    let exe = process::find_executable(if e.executable.is_empty() {
        "liggghts"
    } else {
        &e.executable
    })?;
    let deck = deck(cfg, &s, e)?;
    std::fs::create_dir_all(dir).map_err(ExternalError::fs(dir, "create"))?;
    let mut texts: Vec<(&str, &String)> = vec![(DATA_FILE, &deck.data), (INPUT_FILE, &deck.input)];
    texts.extend(deck.meshes.iter().map(|(f, t)| (f.as_str(), t)));
    for (name, text) in texts {
        let path = dir.join(name);
        std::fs::write(&path, text).map_err(ExternalError::fs(&path, "write"))?;
    }
    let mut args: Vec<String> = ["-in", INPUT_FILE, "-log", LOG_FILE]
        .iter()
        .map(|a| a.to_string())
        .collect();
    // LIGGGHTS 3.8 calls MPI_Abort on errors without flushing stdout, which loses the error message; run it
    // unbuffered under coreutils' stdbuf when that exists so the message reaches the error tail.
    let exe = match process::find_executable("stdbuf") {
        Ok(stdbuf) => {
            let mut a = vec!["-o0".to_string(), "-e0".to_string(), exe.display().to_string()];
            a.append(&mut args);
            args = a;
            stdbuf
        }
        Err(_) => exe,
    };
    let argv = process::command_line(e, &exe, &args)?;
    let command = argv.join(" ");
    progress(0.02);
    process::run(&argv, dir)?;
    progress(0.7);
    let log_path = dir.join(LOG_FILE);
    let log_text = std::fs::read_to_string(&log_path).map_err(ExternalError::fs(&log_path, "read"))?;
    let log = super::lammps::parse_log(&log_text).ok_or_else(|| ExternalError::Failed {
        command: command.clone(),
        status: "no \"Loop time\" line in log.liggghts".into(),
        tail: process::tail(&log_path, 15),
    })?;

    let tc = Instant::now();
    let mut walls = Box::new(s.world.walls.as_deref().expect("kneading-zone setup has walls").clone());
    let mut null = NullSink::default();
    let target: &mut dyn EventSink = if cfg.events { &mut *sink } else { &mut null };
    let contacts = conv::contacts(
        &deck.plan,
        &dir.join(PAIR_DUMP),
        &dir.join(WALL_DUMP),
        target,
        &mut walls.tally,
    )?;
    let rows = conv::observables(&deck.plan, &dir.join(ATOM_DUMP), &contacts, &mut walls.tally)?;
    let events = if cfg.events {
        sink.finish()?
    } else {
        sink.finish()?;
        0
    };
    let convert_time = tc.elapsed().as_secs_f64();
    let mut files = vec![DATA_FILE.to_string(), INPUT_FILE.to_string(), LOG_FILE.to_string()];
    files.extend(MESH_FILES.iter().map(|f| f.to_string()));
    for f in [PAIR_DUMP, WALL_DUMP, ATOM_DUMP] {
        if e.keep_dumps {
            files.push(f.to_string());
        } else {
            let _ = std::fs::remove_file(dir.join(f));
        }
    }
    progress(1.0);
    let n = deck.plan.atoms.len() as u64;
    let duration = log.steps as f64 * deck.plan.dt;
    // dem_elements divides collision counts by (mean particles × evaluations × dt): give it the run duration.
    let dt_tally = duration / walls.tally.evaluations.max(1) as f64;
    let wall = t0.elapsed().as_secs_f64();
    let ps = |t: f64| if t > 0.0 { (n * log.steps) as f64 / t } else { 0.0 };
    let stats = DemStats {
        steps: log.steps,
        particles: n,
        dt_s: deck.plan.dt,
        rayleigh_time_s: s.rayleigh_time,
        contact_time_s: s.contact_time,
        shear_rate_per_s: 0.0,
        wall_time_s: wall,
        particle_steps_per_s: ps(wall),
        events,
        contacts_ended: contacts.pair_ended,
        open_at_end: contacts.open_at_end,
        neighbor_builds: log.neighbor_builds,
        threads: log.procs as usize,
        stopped_by_sink: contacts.stopped_by_sink,
    };
    Ok(ExternalOutput {
        output: DemOutput {
            elements: Some(kneading::elements_table(&walls, dt_tally)),
            element_exposure: kneading::element_exposure(&walls),
            liquid: crate::dem::liquid_state::to_table(&[]),
            wetted_particles: 0,
            observables: crate::dem::observe::to_table(&rows),
            stats,
            domain_volume_m3: walls.free_volume,
            duration_s: duration,
            particles_per_class: s.particles_per_class.clone(),
        },
        command,
        engine_loop_time_s: log.loop_time_s,
        engine_particle_steps_per_s: ps(log.loop_time_s),
        convert_time_s: convert_time,
        files,
    })
}
