//! Synthetic `collision_events` with known rates, for the aggregation's tests and the `pipeline bench aggregate`
//! benchmark (issue #7).
//!
//! Event building blocks ([`pp_event`], [`wall_event`], [`poisson_times`]) place granules well inside a chosen
//! class of a [`ClassGrid`] (1 % margin from every edge), so the expected class of every partner is known.
//! [`write_synthetic`] streams `N` events to Parquet with bounded memory (one row group at a time through
//! [`ParquetSink`]): a fraction `wall_fraction` of particle–wall impacts spread evenly over the classes, the rest
//! particle–particle collisions between classes `a ≤ b` with probability `w_ab / Σ w`, `w_ab = 1 + s_a + s_b`
//! ([`pair_weight`], `s` the size class), first-touch times uniform on `[0, T)` (a Poisson process conditioned on
//! its count), log-normal normal speeds `u = u_50 exp(σ Z)` and a fraction `bridge_fraction` of bridge-forming
//! collisions with volumes uniform on `[1e-14, 3e-14]` m³. The expected window count of pair `(a, b)` is therefore
//! `μ_ab = N (1 − f_wall) w_ab / Σ w` ([`SyntheticSpec::expected_pair_count`]).
use crate::events::parquet::ParquetSink;
use crate::events::{CollisionEvent, EventSink, EventsError};
use crate::tables::{ClassGrid, FOUR_THIRDS_PI, TableError};
use std::path::Path;

/// SplitMix64: a small deterministic generator for synthetic data.
#[derive(Debug, Clone)]
pub struct Rng(pub u64);

impl Rng {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }
    /// Standard normal (Box–Muller, one of the pair).
    pub fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform();
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

/// Radius and porosity of a random granule well inside class `c` (1 % margin from every edge).
pub fn granule(rng: &mut Rng, g: &ClassGrid, c: usize) -> (f64, f64) {
    let (s, p) = g.class_parts(c);
    let (vlo, vhi) = (g.volume_edges_m3[s], g.volume_edges_m3[s + 1]);
    let (plo, phi) = (g.porosity_edges[p], g.porosity_edges[p + 1]);
    let v = vlo + (vhi - vlo) * rng.range(0.01, 0.99);
    let eps = plo + (phi - plo) * rng.range(0.01, 0.99);
    ((v / (FOUR_THIRDS_PI * (1.0 - eps))).cbrt(), eps)
}

/// A particle–particle collision between classes `a` and `b` (in random order) at time `t` and normal speed
/// `speed`; the DEM's own class fields are set to 99 (the aggregation must ignore them).
pub fn pp_event(rng: &mut Rng, g: &ClassGrid, a: usize, b: usize, t: f64, speed: f64) -> CollisionEvent {
    let (a, b) = if rng.uniform() < 0.5 { (a, b) } else { (b, a) };
    let (ri, ei) = granule(rng, g, a);
    let (rj, ej) = granule(rng, g, b);
    CollisionEvent {
        i: rng.next_u64() % 1000,
        j: rng.next_u64() % 1000,
        radius_i: ri,
        radius_j: rj,
        porosity_i: ei,
        porosity_j: ej,
        size_class_i: 99,
        t_first: t,
        v_n_first: speed,
        ..Default::default()
    }
}

/// A particle–wall impact of a particle of class `c`.
pub fn wall_event(rng: &mut Rng, g: &ClassGrid, c: usize, t: f64, speed: f64) -> CollisionEvent {
    let (ri, ei) = granule(rng, g, c);
    CollisionEvent {
        wall: true,
        radius_i: ri,
        porosity_i: ei,
        t_first: t,
        v_n_first: speed,
        ..Default::default()
    }
}

/// Arrival times of a Poisson process of rate `rate` on `[t0, t1)`.
pub fn poisson_times(rng: &mut Rng, rate: f64, t0: f64, t1: f64) -> Vec<f64> {
    let mut out = Vec::new();
    let mut t = t0;
    loop {
        t += -(1.0 - rng.uniform()).ln() / rate;
        if t >= t1 {
            return out;
        }
        out.push(t);
    }
}

/// Relative weight of pair `(a, b)` in [`write_synthetic`]: `1 + s_a + s_b` with `s` the size class.
pub fn pair_weight(g: &ClassGrid, a: usize, b: usize) -> f64 {
    (1 + g.class_parts(a).0 + g.class_parts(b).0) as f64
}

/// What [`write_synthetic`] writes (see the module docs for the laws).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SyntheticSpec {
    pub events: u64,
    pub seed: u64,
    /// Window length `T` (s); times are uniform on `[0, T)`.
    pub duration_s: f64,
    pub wall_fraction: f64,
    pub bridge_fraction: f64,
    /// Median `u_50` (m/s) and log-standard deviation `σ` of the log-normal normal speed.
    pub speed_median_m_s: f64,
    pub speed_sigma_ln: f64,
}

impl Default for SyntheticSpec {
    fn default() -> Self {
        Self {
            events: 10_000_000,
            seed: 1,
            duration_s: 1.0,
            wall_fraction: 0.1,
            bridge_fraction: 0.3,
            speed_median_m_s: 0.3,
            speed_sigma_ln: 0.8,
        }
    }
}

impl SyntheticSpec {
    /// Expected number of events of pair `(a, b)`: `N (1 − f_wall) w_ab / Σ w`.
    pub fn expected_pair_count(&self, g: &ClassGrid, a: usize, b: usize) -> f64 {
        let n = g.n_classes();
        let total: f64 = (0..n)
            .flat_map(|x| (x..n).map(move |y| (x, y)))
            .map(|(x, y)| pair_weight(g, x, y))
            .sum();
        self.events as f64 * (1.0 - self.wall_fraction) * pair_weight(g, a, b) / total
    }
}

/// Granules per class drawn once and reused (values repeat, so the Parquet dictionary encoding keeps the file at
/// roughly 30 bytes per event).
const GRANULES_PER_CLASS: usize = 256;

/// Streams `spec.events` events on grid `g` to a `collision_events` Parquet file at `path`. Returns the number of
/// particle–particle and wall events written. Memory is bounded by one row group of the sink.
pub fn write_synthetic(path: &Path, g: &ClassGrid, spec: &SyntheticSpec) -> Result<(u64, u64), TableError> {
    let n = g.n_classes();
    let mut rng = Rng(spec.seed);
    let table: Vec<Vec<(f64, f64)>> = (0..n)
        .map(|c| (0..GRANULES_PER_CLASS).map(|_| granule(&mut rng, g, c)).collect())
        .collect();
    let pairs: Vec<(usize, usize)> = (0..n).flat_map(|a| (a..n).map(move |b| (a, b))).collect();
    let mut cum = Vec::with_capacity(pairs.len());
    let mut acc = 0.0;
    for &(a, b) in &pairs {
        acc += pair_weight(g, a, b);
        cum.push(acc);
    }
    let meta = vec![(
        "synthetic.spec".to_string(),
        serde_json::to_string(spec).unwrap_or_default(),
    )];
    let mut sink = ParquetSink::create(path, &meta).map_err(events_err)?;
    let (mut pp, mut wall) = (0u64, 0u64);
    for _ in 0..spec.events {
        let t = spec.duration_s * rng.uniform();
        let speed = spec.speed_median_m_s * (spec.speed_sigma_ln * rng.normal()).exp();
        let pick = |rng: &mut Rng, c: usize| table[c][(rng.next_u64() % GRANULES_PER_CLASS as u64) as usize];
        let ev = if rng.uniform() < spec.wall_fraction {
            wall += 1;
            let c = (rng.next_u64() % n as u64) as usize;
            let (r, eps) = pick(&mut rng, c);
            CollisionEvent {
                wall: true,
                j: rng.next_u64() % 4,
                radius_i: r,
                porosity_i: eps,
                t_first: t,
                v_n_first: speed,
                ..Default::default()
            }
        } else {
            pp += 1;
            let x = acc * rng.uniform();
            let k = cum.partition_point(|&c| c <= x).min(pairs.len() - 1);
            let (a, b) = pairs[k];
            let (a, b) = if rng.uniform() < 0.5 { (a, b) } else { (b, a) };
            let (ri, ei) = pick(&mut rng, a);
            let (rj, ej) = pick(&mut rng, b);
            let bridge = rng.uniform() < spec.bridge_fraction;
            CollisionEvent {
                i: rng.next_u64() % 100_000,
                j: rng.next_u64() % 100_000,
                radius_i: ri,
                radius_j: rj,
                porosity_i: ei,
                porosity_j: ej,
                t_first: t,
                v_n_first: speed,
                bridge_formed: bridge,
                bridge_volume: if bridge { rng.range(1e-14, 3e-14) } else { 0.0 },
                ..Default::default()
            }
        };
        sink.record(&ev).map_err(events_err)?;
    }
    sink.finish().map_err(events_err)?;
    Ok((pp, wall))
}

fn events_err(e: EventsError) -> TableError {
    match e {
        EventsError::Io(e) => TableError::Io(e),
        e => TableError::Events(e),
    }
}
