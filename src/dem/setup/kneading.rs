//! Builds the kneading-zone world (Issue 6; S2 §2.3.2): geometry from the parameters (or STL), the free volume,
//! the particle count N = φ V_free / ⟨v⟩ with classes apportioned by number fraction (`particles.classes`, the
//! PBM's current distribution), time step (S2 eq. 15) with the contact-time check for particle pairs and
//! particle–wall contacts, and a jittered FCC packing restricted to sites with wall clearance. The periodic box
//! is 2.2 × the barrel's extent in x and y (so minimum images never wrap there) and L in z.
use super::{Setup, binary_contact_time};
use crate::dem::boundary::LeesEdwardsBox;
use crate::dem::config::{DemConfig, RunLength};
use crate::dem::error::DemError;
use crate::dem::geometry::{KneadingZoneConfig, TriMesh, TsgGeometry, WALLS, WallSource};
use crate::dem::integrate::rayleigh_time;
use crate::dem::particles::{ParticleSpec, Particles};
use crate::dem::rng::Rng;
use crate::dem::schema::DEM_ELEMENTS;
use crate::dem::vec3::Vec3;
use crate::dem::walls::WallSet;
use crate::dem::world::World;
use crate::events::EventSink;
use crate::io::{Column, TableData};

/// Box lengths (x, y) and barrel centre for a geometry config.
pub fn box_layout(kz: &KneadingZoneConfig) -> (f64, f64, [f64; 2]) {
    let w = kz.centre_distance_m + 2.0 * kz.barrel_radius_m;
    let h = 2.0 * kz.barrel_radius_m;
    let (lx, ly) = (2.2 * w, 2.2 * h);
    (lx, ly, [0.5 * lx, 0.5 * ly])
}

/// Geometry (analytic, or with STL walls loaded).
pub fn geometry(kz: &KneadingZoneConfig) -> Result<TsgGeometry, DemError> {
    let (_, _, centre) = box_layout(kz);
    let mut g = TsgGeometry::new(kz, centre).ok_or_else(|| {
        DemError::InvalidConfig(vec![crate::core::ConfigIssue {
            path: "scene.centre_distance_m".into(),
            message: "no bilobal self-wiping profile for these dimensions".into(),
        }])
    })?;
    if let WallSource::Stl {
        barrel,
        screw_a,
        screw_b,
    } = &kz.walls
    {
        let read = |p: &str| {
            TriMesh::read(p).map_err(|e| {
                DemError::InvalidConfig(vec![crate::core::ConfigIssue {
                    path: "scene.walls".into(),
                    message: e.to_string(),
                }])
            })
        };
        g.meshes = Some(Box::new([read(barrel)?, read(screw_a)?, read(screw_b)?]));
    }
    Ok(g)
}

pub fn build(config: &DemConfig, kz: &KneadingZoneConfig, sink: &mut dyn EventSink) -> Result<Setup, DemError> {
    let (pc, mc) = (&config.particles, &config.material);
    // Particle–particle liquid bridges (S2 §2.2) act as in the shear box; walls carry no liquid.
    let (model, law) = super::contact_law(config)?;
    let geom = geometry(kz)?;
    let (lx, ly, _) = box_layout(kz);
    let length = Vec3::new(lx, ly, geom.length);
    // At mid-height of the first segment (at a face the cross-sections of two staggered discs would overlap).
    let free_area = geom.free_area(0.5 * (geom.segments[0].z0 + geom.segments[0].z1), 0.1e-3);
    let free_volume = free_area * geom.length;

    let classes = &pc.classes;
    let counts = super::class_counts(classes, kz.solid_fraction * free_volume);
    let n: usize = counts.iter().sum();
    let specs = super::class_specs(pc, mc);

    // Time step (S2 eq. 15) and the contact-time check over particle pairs and particle–wall contacts.
    let r_min = specs.iter().map(|s| s.radius).fold(f64::INFINITY, f64::min);
    let e_min = specs.iter().map(|s| s.youngs).fold(kz.wall_youngs_modulus_pa, f64::min);
    let dt_r = rayleigh_time(
        r_min,
        pc.density_kg_m3,
        config.rayleigh_modulus.of(e_min, mc.poisson_ratio),
        mc.poisson_ratio,
    );
    let dt = config.dt_fraction * dt_r;
    let probe = WallSet::new(geom.clone(), kz.wall_youngs_modulus_pa, 0, free_volume);
    let v_c = mc.characteristic_velocity_m_s;
    let (present, mut t_c) = super::pair_contact_time(model, &law, &specs, &counts, v_c);
    for a in &present {
        t_c = t_c.min(binary_contact_time(model, &probe.coefficients(&law, a, v_c), v_c));
    }
    super::check_steps_per_contact(t_c, dt, config.min_steps_per_contact)?;

    // Packing: FCC sites (nearest distance ≥ 1.01 d_max) tiling z periodically, kept where every wall is at
    // least 0.55 d_max away at t = 0; a random subset of N, jittered.
    let mut rng = Rng::seed(config.seed);
    let d_max = 2.0 * specs.iter().map(|s| s.radius).fold(0.0, f64::max);
    let a = 1.01 * d_max * std::f64::consts::SQRT_2;
    let mz = ((geom.length / a).floor() as usize).max(1);
    let az = geom.length / mz as f64;
    let rb = kz.barrel_radius_m;
    let (x0, y0) = (geom.axes[0][0] - rb, geom.axes[0][1] - rb);
    let (mx, my) = (
        ((geom.axes[1][0] + rb - x0) / a).ceil() as usize,
        ((2.0 * rb) / a).ceil() as usize,
    );
    const BASIS: [[f64; 3]; 4] = [
        [0.25, 0.25, 0.25],
        [0.75, 0.75, 0.25],
        [0.75, 0.25, 0.75],
        [0.25, 0.75, 0.75],
    ];
    let clearance = 0.51 * d_max;
    let jitter = 0.45 * (az.min(a) / std::f64::consts::SQRT_2 - d_max).max(0.0);
    let mut sites = Vec::new();
    for i in 0..mx {
        for j in 0..my {
            for k in 0..mz {
                for b in BASIS {
                    let x = Vec3::new(
                        x0 + (i as f64 + b[0]) * a,
                        y0 + (j as f64 + b[1]) * a,
                        (k as f64 + b[2]) * az,
                    );
                    if geom.free_distance(x, 0.0) >= clearance + jitter * 3f64.sqrt() {
                        sites.push(x);
                    }
                }
            }
        }
    }
    // Where the lattice cannot hold the sample (wide size distributions: its sites are sized by the largest
    // diameter), random sequential addition, largest first, with the same wall clearance per particle.
    let lattice = sites.len() >= n;
    if lattice {
        for k in 0..n {
            let r = k + rng.below(sites.len() - k);
            sites.swap(k, r);
        }
    }
    let mut class_of: Vec<usize> = counts
        .iter()
        .enumerate()
        .flat_map(|(k, &c)| std::iter::repeat_n(k, c))
        .collect();
    for k in (1..class_of.len()).rev() {
        let r = rng.below(k + 1);
        class_of.swap(k, r);
    }
    if !lattice {
        let radii: Vec<f64> = class_of.iter().map(|&k| specs[k].radius).collect();
        let (lo, len) = (
            Vec3::new(x0, y0, 0.0),
            Vec3::new(geom.axes[1][0] + rb - x0, 2.0 * rb, geom.length),
        );
        let accepts = |x: Vec3, r: f64| geom.free_distance(x, 0.0) >= 1.02 * r;
        sites = crate::dem::packing::random_sequential(lo, len, [false, false, true], &radii, &mut rng, accepts)?;
    }
    let bx = LeesEdwardsBox::new(length, 0.0);
    let mut particles = Particles::default();
    for (id, (x, &k)) in sites[..n].iter().zip(&class_of).enumerate() {
        let mut x = *x;
        if lattice {
            x += Vec3::new(
                rng.range(-jitter, jitter),
                rng.range(-jitter, jitter),
                rng.range(-jitter, jitter),
            );
        }
        x.z = x.z.rem_euclid(geom.length);
        let v = Vec3::new(rng.normal(), rng.normal(), rng.normal()) * kz.initial_noise_m_s;
        particles.push(
            ParticleSpec {
                id: id as u64,
                ..specs[k]
            },
            x,
            v,
            Vec3::ZERO,
        );
    }

    let steps = match config.run {
        RunLength::Steps { steps } => steps,
        RunLength::Time { duration_s } => (duration_s / dt).ceil() as u64,
        RunLength::Strain { .. } => 0,
    };
    let skin = config.skin_fraction * d_max;
    let mut world = World::new(particles, bx, model, law, skin, dt, rng, sink)?;
    world.gravity = Vec3::from_array(kz.gravity_m_s2);
    let ids_class: Vec<u32> = class_of.iter().map(|&k| k as u32).collect();
    let mut ws =
        Box::new(WallSet::new(geom, kz.wall_youngs_modulus_pa, n, free_volume).with_classes(ids_class, counts.len()));
    crate::dem::walls::apply(
        &mut ws,
        &mut world.particles,
        &world.model,
        &world.law,
        0.0,
        dt,
        sink,
        config.events,
    )?;
    // The initial evaluation does not count towards the element time averages.
    ws.tally.sum_vz.iter_mut().for_each(|x| *x = 0.0);
    ws.tally.particle_samples.iter_mut().for_each(|x| *x = 0);
    ws.tally.class_samples.iter_mut().for_each(|x| *x = 0);
    ws.tally.evaluations = 0;
    debug_assert_eq!(ws.slots.len(), WALLS * n);
    world.walls = Some(ws);
    Ok(Setup {
        wetted: 0,
        world,
        shear_rate: 0.0,
        rayleigh_time: dt_r,
        contact_time: t_c,
        steps,
        particles_per_class: counts.iter().map(|&c| c as f64).collect(),
    })
}

/// Each screw element's free volume and time-averaged particles per DEM class: what normalises a kernel table of
/// that element's events (C_ab = n_ab V_e / (T N_a,e N_b,e), issue 17 §4).
pub fn element_exposure(ws: &WallSet) -> Vec<crate::dem::ElementExposure> {
    let t = &ws.tally;
    let ev = t.evaluations.max(1) as f64;
    let g = &ws.geometry;
    let nc = ws.n_classes;
    g.elements
        .iter()
        .enumerate()
        .map(|(e, el)| {
            // Free cross-section at four stations (midpoints of quarters), on the 0.1 mm raster of the setup.
            let free_volume_m3 = (0..4)
                .map(|q| g.free_area(el.z0 + (q as f64 + 0.5) * 0.25 * (el.z1 - el.z0), 0.1e-3))
                .sum::<f64>()
                * 0.25
                * (el.z1 - el.z0);
            crate::dem::ElementExposure {
                kind: el.kind,
                z_start_m: el.z0,
                z_end_m: el.z1,
                free_volume_m3,
                particles_per_class: (0..nc).map(|k| t.class_samples[e * nc + k] as f64 / ev).collect(),
            }
        })
        .collect()
}

/// The `dem_elements` table from the tallies of a run with time step `dt`.
pub fn elements_table(ws: &WallSet, dt: f64) -> TableData {
    let t = &ws.tally;
    let ev = t.evaluations.max(1) as f64;
    let duration = t.evaluations as f64 * dt;
    let g = &ws.geometry;
    let ne = g.elements.len();
    let mean_n: Vec<f64> = t.particle_samples.iter().map(|&s| s as f64 / ev).collect();
    let mean_v: Vec<f64> = (0..ne)
        .map(|e| {
            if t.particle_samples[e] > 0 {
                t.sum_vz[e] / t.particle_samples[e] as f64
            } else {
                0.0
            }
        })
        .collect();
    let len: Vec<f64> = g.elements.iter().map(|e| e.z1 - e.z0).collect();
    TableData::named(
        &DEM_ELEMENTS,
        vec![
            ("element", Column::U32((0..ne as u32).collect())),
            (
                "kind",
                Column::Str(g.elements.iter().map(|e| e.kind.as_str().to_string()).collect()),
            ),
            ("z_start_m", Column::F64(g.elements.iter().map(|e| e.z0).collect())),
            ("z_end_m", Column::F64(g.elements.iter().map(|e| e.z1).collect())),
            ("mean_particles", Column::F64(mean_n.clone())),
            ("mean_axial_velocity_m_s", Column::F64(mean_v.clone())),
            (
                "residence_time_s",
                Column::F64((0..ne).map(|e| len[e] / mean_v[e]).collect()),
            ),
            ("pp_collisions", Column::U64(t.pp_collisions.clone())),
            ("wall_collisions", Column::U64(t.wall_collisions.clone())),
            (
                "pp_collision_frequency_per_s",
                Column::F64(
                    (0..ne)
                        .map(|e| {
                            let d = mean_n[e] * duration;
                            if d > 0.0 { t.pp_collisions[e] as f64 / d } else { 0.0 }
                        })
                        .collect(),
                ),
            ),
        ],
    )
    .expect("the writer names every schema column once")
}
