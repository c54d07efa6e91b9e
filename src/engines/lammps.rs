//! LAMMPS input deck for the dry Lees–Edwards shear box, and the run (issue 10).
//!
//! **Same scene, same initial state.** granflow builds its own initial state (`setup::build`: jittered FCC
//! packing, linear shear profile + Gaussian noise, same seed) and writes it as a LAMMPS `atom_style sphere` data
//! file, so both engines start from identical positions and velocities. Per-particle density is m/V with
//! granflow's mass m = ρ_p (1 − ε) V + ρ_l L.
//!
//! **Axes.** granflow: x gradient, y spanwise, z flow, u = γ (x − L_x/2) ẑ, sliding planes normal to x. A LAMMPS
//! triclinic box has edge vectors a = (l_x, 0, 0), b = (xy, l_y, 0), c = (xz, yz, l_z), so a flow along X with
//! gradient along Y is the tilt `xy`. The mapping is the cyclic (proper) rotation
//! X_L = z_g (flow), Y_L = x_g (gradient), Z_L = y_g (spanwise); `fix deform 1 xy erate γ remap v flip yes`
//! then shears the box at engineering rate γ (d(xy)/dt = γ l_y), `remap v` adds ∓γ l_y to v_X of atoms crossing
//! the Y faces (Lees–Edwards), `comm_modify vel yes` gives ghosts the shifted velocity, and `flip yes` re-maps
//! the box when |xy| > l_x/2 (equivalent lattice). Results are mapped back with x_g = Y_L, y_g = Z_L, z_g = X_L.
//!
//! **Same contact law.** For every pair of particle types (one type per distinct radius/mass/modulus, i.e.
//! per class) the coefficients come from granflow's own code (`MaterialLaw::pair`, `NormalModel::evaluate`,
//! `DampingModel::evaluate`): k_n = 16/15 √R* Y* (15 m* V²/(16 √R* Y*))^{1/5} (LIGGGHTS `model hooke`),
//! k_t = k_n, η_n = η_t = −2β √(m* k_n), β = ln e/√(ln²e + π²) (inverse of S2 eq. 6). LAMMPS:
//! `pair_coeff I J hooke k_n η_n damping velocity tangential linear_history k_t x_γt μ`, where `damping
//! velocity` makes F_damp = −η_n v_n with η_n in N·s/m (not scaled by m*) and the tangential dashpot is
//! x_γt·η_n (x_γt = 1, or 0 without tangential damping). The Coulomb limit uses the total normal force
//! |k_n δ − η_n v_n| on both sides; the tangential history is projected into the tangent plane with its length
//! kept on both sides. One difference remains: when sliding, LAMMPS caps the *total* trial force (spring +
//! dashpot) at μ|F_n|, granflow the spring force alone (LIGGGHTS `tangential history`). Same Δt, same skin
//! (`neighbor`, checked every step), velocity-Verlet `fix nve/sphere` on both sides.
//!
//! **Output.** `compute pair/local dist force fx fy fz p1 p2 p3 p4 p10 p11 p12 cutoff radius` (p1–p3 the
//! tangential force on atom 1, p4 its magnitude, p10–p12 the branch vector x_1 − x_2, all checked on the 2021
//! build) with `compute property/local patom1 patom2 cutoff radius`, written by `dump local` every
//! `dump_every` steps; a per-atom `dump custom` (id radius mass x v ω) at the `output_interval_s` steps feeds
//! `dem_observables`. All floats are written with `%.17g`.
use super::convert::{self, AtomInfo, ConvertPlan, PairLaw};
use super::{ExternalEngine, ExternalError, ExternalOutput, process};
use crate::dem::config::{DemConfig, SceneConfig, TangentialModel};
use crate::dem::contact::ParticleProps;
use crate::dem::setup::Setup;
use crate::dem::{DemOutput, DemStats};
use crate::events::{EventSink, NullSink};
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

pub const DATA_FILE: &str = "data.granflow";
pub const INPUT_FILE: &str = "in.granflow";
pub const LOG_FILE: &str = "log.lammps";
pub const CONTACT_DUMP: &str = "contacts.dump";
pub const ATOM_DUMP: &str = "atoms.dump";

/// The conversion plan plus the two text files of a LAMMPS run.
#[derive(Debug, Clone)]
pub struct Deck {
    pub plan: ConvertPlan,
    pub data: String,
    pub input: String,
}

/// Builds the deck for a validated configuration and its granflow setup.
pub fn deck(cfg: &DemConfig, s: &Setup, e: &ExternalEngine) -> Result<Deck, ExternalError> {
    // Only the shear box exists. A kneading-zone scene (mesh walls) will need `fix wall/gran` or
    // `fix surface/global`, which this LAMMPS version lacks for STL: refuse it here with
    // ExternalError::Unsupported when the scene variant is added (this irrefutable pattern then stops compiling).
    if let SceneConfig::KneadingZone(_) = &cfg.scene {
        return Err(ExternalError::Unsupported {
            engine: "lammps",
            what: "the kneading-zone scene on LAMMPS (mesh walls need LIGGGHTS `fix mesh/surface`, not implemented)"
                .into(),
        });
    }
    let w = &s.world;
    let p = &w.particles;
    let n = p.len();
    // Types: one per distinct (radius, mass, modulus).
    let mut types: Vec<(f64, f64, f64)> = Vec::new();
    let mut atoms = Vec::with_capacity(n);
    for i in 0..n {
        let key = (p.radius[i], p.inv_mass[i], p.youngs[i]);
        let ty = match types.iter().position(|t| *t == key) {
            Some(k) => k,
            None => {
                types.push(key);
                types.len() - 1
            }
        };
        atoms.push(AtomInfo {
            ty,
            radius: p.radius[i],
            mass: 1.0 / p.inv_mass[i],
            size_class: p.size_class[i],
            porosity_class: p.porosity_class[i],
            porosity: p.porosity[i],
            liquid: p.liquid[i],
        });
    }
    let nt = types.len();
    let v_char = cfg.material.characteristic_velocity_m_s;
    let mut laws = Vec::with_capacity(nt * nt);
    for a in &types {
        for b in &types {
            let props = |t: &(f64, f64, f64)| ParticleProps {
                radius: t.0,
                inv_mass: t.1,
                youngs: t.2,
                liquid: 0.0,
            };
            let c = w.law.pair(&props(a), &props(b), v_char);
            let el = w.model.normal.evaluate(&c, 0.0);
            let dmp = w.model.damping.evaluate(&c, &el, 0.0);
            let (history, friction, eta_t) = match w.model.tangential {
                TangentialModel::None => (false, 0.0, 0.0),
                TangentialModel::History { tangential_damping } => {
                    (true, c.friction, if tangential_damping { dmp.eta_t } else { 0.0 })
                }
            };
            laws.push(PairLaw {
                k_n: el.k_n,
                eta_n: dmp.eta_n,
                k_t: if history { el.k_t } else { 0.0 },
                eta_t,
                friction,
                contact_distance: a.0 + b.0,
            });
        }
    }
    let l = w.bx.length;
    let lbox = [l.z, l.x, l.y];
    let out_every = {
        let raw = (cfg.output_interval_s / s.world.dt).round().max(1.0) as u64;
        raw.div_ceil(e.dump_every) * e.dump_every
    };
    let plan = ConvertPlan {
        dt: w.dt,
        dump_every: e.dump_every,
        out_every,
        steps: s.steps,
        shear_rate: s.shear_rate,
        box_lammps: lbox,
        volume: w.bx.volume(),
        atoms,
        ntypes: nt,
        laws,
        events: cfg.events,
    };

    // Data file.
    let mut data = String::new();
    let _ = writeln!(
        data,
        "granflow shear box (X = flow z, Y = gradient x, Z = spanwise y)\n"
    );
    let _ = writeln!(data, "{n} atoms\n{nt} atom types\n");
    let _ = writeln!(
        data,
        "0 {:e} xlo xhi\n0 {:e} ylo yhi\n0 {:e} zlo zhi",
        lbox[0], lbox[1], lbox[2]
    );
    let _ = writeln!(data, "0 0 0 xy xz yz\n\nAtoms # sphere\n");
    for i in 0..n {
        let a = &plan.atoms[i];
        let d = 2.0 * a.radius;
        let rho = a.mass / (std::f64::consts::PI / 6.0 * d * d * d);
        let x = p.x[i];
        let _ = writeln!(
            data,
            "{} {} {:e} {:e} {:e} {:e} {:e}",
            i + 1,
            a.ty + 1,
            d,
            rho,
            x.z,
            x.x,
            x.y
        );
    }
    let _ = writeln!(data, "\nVelocities\n");
    for i in 0..n {
        let (v, o) = (p.v[i], p.omega[i]);
        let _ = writeln!(
            data,
            "{} {:e} {:e} {:e} {:e} {:e} {:e}",
            i + 1,
            v.z,
            v.x,
            v.y,
            o.z,
            o.x,
            o.y
        );
    }

    // Input script.
    let d_max = 2.0 * p.radius.iter().copied().fold(0.0, f64::max);
    let skin = cfg.skin_fraction * d_max;
    let mut s_in = String::new();
    let _ = writeln!(
        s_in,
        "# granflow-generated LAMMPS input: dry Lees-Edwards shear box (see src/dem/external/lammps.rs)"
    );
    let _ = writeln!(
        s_in,
        "units si\natom_style sphere\ndimension 3\nboundary p p p\ncomm_modify vel yes"
    );
    let _ = writeln!(s_in, "read_data {DATA_FILE}");
    let _ = writeln!(s_in, "pair_style granular");
    for a in 0..nt {
        for b in a..nt {
            let law = &plan.laws[a * nt + b];
            let tang = if law.k_t > 0.0 || law.friction > 0.0 {
                let x_gt = if law.eta_n > 0.0 { law.eta_t / law.eta_n } else { 0.0 };
                format!("linear_history {:e} {:e} {:e}", law.k_t, x_gt, law.friction)
            } else {
                "linear_nohistory 0 0".to_string()
            };
            let _ = writeln!(
                s_in,
                "pair_coeff {} {} hooke {:e} {:e} damping velocity tangential {tang}",
                a + 1,
                b + 1,
                law.k_n,
                law.eta_n
            );
        }
    }
    let _ = writeln!(s_in, "neighbor {skin:e} bin\nneigh_modify delay 0 every 1 check yes");
    let _ = writeln!(s_in, "timestep {:e}", plan.dt);
    let _ = writeln!(s_in, "fix integrate all nve/sphere");
    let _ = writeln!(
        s_in,
        "fix shear all deform 1 xy erate {:e} remap v flip yes",
        plan.shear_rate
    );
    let _ = writeln!(
        s_in,
        "compute pl all pair/local dist force fx fy fz p1 p2 p3 p4 p10 p11 p12 cutoff radius"
    );
    let _ = writeln!(s_in, "compute pp all property/local patom1 patom2 cutoff radius");
    let _ = writeln!(
        s_in,
        "dump contacts all local {} {CONTACT_DUMP} c_pp[1] c_pp[2] c_pl[*]",
        plan.dump_every
    );
    let _ = writeln!(s_in, "dump_modify contacts format float %.17g");
    let _ = writeln!(
        s_in,
        "dump atoms all custom {} {ATOM_DUMP} id radius mass x y z vx vy vz omegax omegay omegaz",
        plan.out_every
    );
    let _ = writeln!(s_in, "dump_modify atoms format float %.17g sort id");
    let _ = writeln!(s_in, "thermo_style custom step atoms ke\nthermo {}", plan.out_every);
    let _ = writeln!(s_in, "run {}", plan.steps);
    Ok(Deck {
        plan,
        data,
        input: s_in,
    })
}

/// Figures parsed from `log.lammps`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LogSummary {
    pub loop_time_s: f64,
    pub procs: u64,
    pub steps: u64,
    pub atoms: u64,
    pub neighbor_builds: u64,
}

/// Parses "Loop time of T on P procs for S steps with N atoms" and "Neighbor list builds = B".
pub fn parse_log(text: &str) -> Option<LogSummary> {
    let mut s = LogSummary::default();
    let mut found = false;
    for line in text.lines() {
        if let Some(rest) = line.strip_prefix("Loop time of ") {
            let w: Vec<&str> = rest.split_whitespace().collect();
            // T on P procs for S steps with N atoms
            if w.len() >= 9 {
                s.loop_time_s = w[0].parse().ok()?;
                s.procs = w[2].parse().ok()?;
                s.steps = w[5].parse().ok()?;
                // LIGGGHTS appends ", finish time …" to the atom count.
                s.atoms = w[8].trim_end_matches(',').parse().ok()?;
                found = true;
            }
        } else if let Some(rest) = line.strip_prefix("Neighbor list builds = ") {
            s.neighbor_builds = rest.trim().parse().unwrap_or(0);
        }
    }
    found.then_some(s)
}

/// Writes the deck into `dir`, runs LAMMPS and converts its dumps.
pub fn run(
    cfg: &DemConfig,
    e: &ExternalEngine,
    dir: &Path,
    sink: &mut dyn EventSink,
    progress: &mut dyn FnMut(f64),
) -> Result<ExternalOutput, ExternalError> {
    let t0 = Instant::now();
    let s = super::prepare(cfg, e)?;
    let exe = process::find_executable(if e.executable.is_empty() { "lmp" } else { &e.executable })?;
    let deck = deck(cfg, &s, e)?;
    std::fs::create_dir_all(dir).map_err(ExternalError::fs(dir, "create"))?;
    for (name, text) in [(DATA_FILE, &deck.data), (INPUT_FILE, &deck.input)] {
        let path = dir.join(name);
        std::fs::write(&path, text).map_err(ExternalError::fs(&path, "write"))?;
    }
    let args: Vec<String> = ["-in", INPUT_FILE, "-log", LOG_FILE, "-nocite"]
        .iter()
        .map(|a| a.to_string())
        .collect();
    let argv = process::command_line(e, &exe, &args)?;
    let command = argv.join(" ");
    progress(0.02);
    process::run(&argv, dir)?;
    progress(0.7);
    let log_path = dir.join(LOG_FILE);
    let log_text = std::fs::read_to_string(&log_path).map_err(ExternalError::fs(&log_path, "read"))?;
    let log = parse_log(&log_text).ok_or_else(|| ExternalError::Failed {
        command: command.clone(),
        status: "no \"Loop time\" line in log.lammps".into(),
        tail: process::tail(&log_path, 15),
    })?;

    let tc = Instant::now();
    let mut null = NullSink::default();
    let target: &mut dyn EventSink = if cfg.events { &mut *sink } else { &mut null };
    let contacts = convert::contacts(&deck.plan, &dir.join(CONTACT_DUMP), target)?;
    let rows = convert::observables(&deck.plan, &dir.join(ATOM_DUMP), &contacts)?;
    let events = if cfg.events {
        sink.finish()?
    } else {
        sink.finish()?;
        0
    };
    let convert_time = tc.elapsed().as_secs_f64();
    let mut files = vec![DATA_FILE.to_string(), INPUT_FILE.to_string(), LOG_FILE.to_string()];
    for f in [CONTACT_DUMP, ATOM_DUMP] {
        if e.keep_dumps {
            files.push(f.to_string());
        } else {
            let _ = std::fs::remove_file(dir.join(f));
        }
    }
    progress(1.0);
    let n = deck.plan.atoms.len() as u64;
    let wall = t0.elapsed().as_secs_f64();
    let ps = |t: f64| if t > 0.0 { (n * log.steps) as f64 / t } else { 0.0 };
    let stats = DemStats {
        steps: log.steps,
        particles: n,
        dt_s: deck.plan.dt,
        rayleigh_time_s: s.rayleigh_time,
        contact_time_s: s.contact_time,
        shear_rate_per_s: s.shear_rate,
        wall_time_s: wall,
        particle_steps_per_s: ps(wall),
        events,
        contacts_ended: contacts.ended,
        open_at_end: contacts.open_at_end,
        neighbor_builds: log.neighbor_builds,
        threads: log.procs as usize,
        stopped_by_sink: contacts.stopped_by_sink,
    };
    Ok(ExternalOutput {
        output: DemOutput {
            elements: None,
            element_exposure: Vec::new(),
            liquid: crate::dem::liquid_state::to_table(&[]),
            wetted_particles: 0,
            observables: crate::dem::observe::to_table(&rows),
            stats,
            domain_volume_m3: deck.plan.volume,
            duration_s: log.steps as f64 * deck.plan.dt,
            particles_per_class: s.particles_per_class.clone(),
        },
        command,
        engine_loop_time_s: log.loop_time_s,
        engine_particle_steps_per_s: ps(log.loop_time_s),
        convert_time_s: convert_time,
        files,
    })
}
