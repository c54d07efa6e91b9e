//! The coupling loop against a table source that needs no DEM: what the drift metrics compare with after a refresh.
use super::refresh::SizeDistribution;
use super::*;
use crate::io::Column;
use crate::tables::{ClassGrid, KernelTable};

/// A source that returns the same analytic table at every refresh and reports a DEM population far from any PBM
/// population (all solid in the largest size cell), as a mass-aware sample that over-samples large granules does.
struct BiasedSource {
    table: KernelTable,
    reference: SizeDistribution,
    calls: u32,
}

impl TableSource for BiasedSource {
    fn rebuild(&mut self, _dem: DemConfig, _edges: &[f64]) -> Result<Rebuilt, CouplingError> {
        self.calls += 1;
        Ok(Rebuilt {
            tables: vec![self.table.clone()],
            state: state(&format!("refresh-{}", self.calls), self.reference.clone()),
            particle_steps: 1,
            wall_s: 0.0,
            build_wall_s: 0.0,
            reused: false,
        })
    }
}

fn state(key: &str, reference: SizeDistribution) -> DemState {
    DemState {
        dem_key: key.to_string(),
        reference,
        particles: 500,
        axial: Vec::new(),
    }
}

/// A three-compartment wet-granulation PBM on a mechanistic (table-driven) aggregation kernel, 6 s of process.
fn params(mode: &str) -> CoupledParams {
    toml::from_str(&format!(
        r#"
[pbm]
transport = "series"
output_times_s = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
feed = {{ model = "lognormal", solid_volume_m3 = 2.78e-6, median_diameter_m = 3.5e-4, geometric_std = 1.25, porosity = 0.45, liquid_to_solid = 0.1 }}
initial = {{ model = "none" }}
aggregation = {{ model = "mechanistic", beta0 = 2.0e-4, restitution = 0.2, asperity_height_m = 5.0e-6 }}
grid = {{ min_volume_m3 = 2.0e-12, ratio = 2.0, n_size = 12, porosity_edges = [0.3, 0.4, 0.5, 0.6] }}
[[pbm.compartments]]
residence_time_s = 2.0
holdup_volume_m3 = 2.5e-5
[[pbm.compartments]]
residence_time_s = 2.0
holdup_volume_m3 = 2.5e-5
[refresh]
mode = "{mode}"
check_interval_s = 1.0
max_l1_distance = 0.5
max_d50_shift = 10.0
max_refreshes = 5
"#
    ))
    .expect("test parameters parse")
}

/// After a refresh the drift metrics compare the PBM with the population the refresh sampled, not with the DEM
/// sample: a source whose DEM population is far from the PBM's (L1 ≈ 2) fires the first check only, and the next
/// check sees only the PBM's own drift over one interval. (Before this was fixed, every check refreshed.)
#[test]
fn drift_after_a_refresh_is_measured_from_the_sampled_pbm_population() {
    let p = params("drift");
    let edges = crate::pbm::size_edges(&p.pbm);
    let grid = ClassGrid {
        volume_edges_m3: vec![1e-13, 1e-11, 1e-9, 1e-6],
        porosity_edges: vec![0.1, 0.4, 0.7],
    };
    let table = KernelTable::uniform(grid, 1e-9, 10.0, 1.0);
    let last = edges.len() - 2;
    let biased = SizeDistribution::from_cells(&edges, [(last, 1e-9, 0.45)]);
    let mut source = BiasedSource {
        table: table.clone(),
        reference: biased.clone(),
        calls: 0,
    };
    let run = simulate(
        &p,
        vec![table],
        &[None],
        &DemConfig::default(),
        state("first", biased),
        &mut source,
        &|_| {},
    )
    .unwrap();
    let log = &run.refresh_log;
    let Some(Column::F64(l1)) = log.col("l1_distance") else {
        panic!("refresh_log has l1_distance")
    };
    let Some(Column::Str(trigger)) = log.col("trigger") else {
        panic!("refresh_log has trigger")
    };
    assert!(
        l1[0] > 1.5,
        "the first check sees the biased DEM population: L1 = {}",
        l1[0]
    );
    assert_eq!(trigger[0], "distance");
    assert_eq!(
        run.refreshes, 1,
        "only the first check refreshes; triggers {trigger:?}, L1 {l1:?}"
    );
    assert!(
        l1[1..].iter().all(|&d| d < 0.3),
        "later checks measure the PBM's own drift since the refresh: {l1:?}"
    );
}

/// The population of a sheared-box configuration as the library sees it: number densities that fill the box's
/// solid fraction (`Σ n_i (π/6) d_i³ = φ`) in the configured number fractions, the Sauter mean `d32`, and wet
/// when any class carries surface liquid, the magnitude of the shear rate; a kneading-zone scene and an unsheared
/// box are refused.
#[test]
fn a_library_reads_the_population_of_a_sheared_box_configuration() {
    let mut dem = DemConfig::default();
    let crate::dem::SceneConfig::ShearBox(b) = &mut dem.scene else {
        panic!("the default scene is a sheared box");
    };
    b.solid_fraction = 0.3;
    let class = |d: f64, x: f64, l: f64| crate::dem::ParticleClass {
        diameter_m: d,
        number_fraction: x,
        porosity: 0.4,
        liquid_m3: l,
        ..Default::default()
    };
    dem.particles.classes = vec![class(4e-4, 0.75, 0.0), class(8e-4, 0.25, 1e-12)];
    let (env, dens) = super::library::population_of(&dem).unwrap();
    let sphere = |d: f64| std::f64::consts::PI / 6.0 * d.powi(3);
    let phi: f64 = dens
        .iter()
        .zip([4e-4, 8e-4])
        .map(|(c, d)| c.number_per_m3 * sphere(d))
        .sum();
    assert!((phi - 0.3).abs() < 1e-12, "{phi}");
    assert!((dens[0].number_per_m3 / dens[1].number_per_m3 - 3.0).abs() < 1e-12);
    assert!((dens[1].solid_volume_m3 - 0.6 * sphere(8e-4)).abs() < 1e-24);
    let d32 = (0.75 * 4e-4f64.powi(3) + 0.25 * 8e-4f64.powi(3)) / (0.75 * 4e-4f64.powi(2) + 0.25 * 8e-4f64.powi(2));
    assert!((env.d32_m / d32 - 1.0).abs() < 1e-12);
    assert!(env.wet);
    let mut kneading = dem.clone();
    kneading.scene = crate::dem::SceneConfig::KneadingZone(Default::default());
    assert!(matches!(
        super::library::population_of(&kneading),
        Err(CouplingError::LibraryScene)
    ));
    // The shear rate: its magnitude, and a box that is not sheared is refused.
    let with_rate = |per_s: f64| {
        let mut d = dem.clone();
        if let crate::dem::SceneConfig::ShearBox(b) = &mut d.scene {
            b.shear = crate::dem::ShearRate::Rate { per_s };
        }
        d
    };
    assert_eq!(
        super::library::population_of(&with_rate(-150.0)).unwrap().0.shear_per_s,
        150.0
    );
    assert!(matches!(
        super::library::population_of(&with_rate(0.0)),
        Err(CouplingError::LibraryShear { .. })
    ));
}
