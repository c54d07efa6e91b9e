//! Initial packing: particles on a jittered face-centred-cubic lattice that tiles the periodic box.
//!
//! The number of unit cells per axis is chosen so the lattice offers at least N sites with the largest possible
//! cell edges; the nearest-site distance must be at least the largest diameter (otherwise
//! [`DemError::PackingInfeasible`]). N sites are drawn at random, and each particle is displaced uniformly within a
//! cube small enough that no two particles can overlap. This reaches solid fractions up to ~0.6 for monodisperse
//! spheres (FCC limit 0.74); a smaller φ leaves more room for the jitter, i.e. a more random start.
use super::error::DemError;
use super::rng::Rng;
use super::vec3::Vec3;

/// FCC basis in unit-cell coordinates.
const BASIS: [[f64; 3]; 4] = [
    [0.25, 0.25, 0.25],
    [0.75, 0.75, 0.25],
    [0.75, 0.25, 0.75],
    [0.25, 0.75, 0.75],
];

/// `n` non-overlapping positions for spheres of diameter ≤ `d_max` in the box `[0, L)`.
pub fn jittered_fcc(length: Vec3, n: usize, d_max: f64, rng: &mut Rng) -> Result<Vec<Vec3>, DemError> {
    let l = length.to_array();
    let volume = l[0] * l[1] * l[2];
    let a0 = (4.0 * volume / n.max(1) as f64).cbrt();
    let mut m: [usize; 3] = l.map(|x| ((x / a0).floor() as usize).max(1));
    while 4 * m[0] * m[1] * m[2] < n {
        let k = (0..3)
            .max_by(|&a, &b| (l[a] / m[a] as f64).total_cmp(&(l[b] / m[b] as f64)))
            .unwrap_or(0);
        m[k] += 1;
    }
    let spacing_of = |m: [usize; 3]| {
        let a: [f64; 3] = [l[0] / m[0] as f64, l[1] / m[1] as f64, l[2] / m[2] as f64];
        let half_diag = |p: usize, q: usize| 0.5 * (a[p] * a[p] + a[q] * a[q]).sqrt();
        half_diag(0, 1)
            .min(half_diag(0, 2))
            .min(half_diag(1, 2))
            .min(a[0])
            .min(a[1])
            .min(a[2])
    };
    let mut spacing = spacing_of(m);
    if spacing < d_max * (1.0 + 1e-9) {
        // The greedy refinement can over-refine one axis of a thin box (e.g. 20 × 5 × 20 d_p at φ = 0.5); search
        // every cell count that still offers n sites for the largest nearest-site distance.
        let top = l.map(|x| ((x / (d_max / 2f64.sqrt())).floor() as usize).max(1));
        for mx in 1..=top[0] {
            for my in 1..=top[1] {
                for mz in 1..=top[2] {
                    let c = [mx, my, mz];
                    if 4 * mx * my * mz >= n && spacing_of(c) > spacing {
                        (m, spacing) = (c, spacing_of(c));
                    }
                }
            }
        }
    }
    let a: [f64; 3] = [l[0] / m[0] as f64, l[1] / m[1] as f64, l[2] / m[2] as f64];
    let sites = 4 * m[0] * m[1] * m[2];
    if spacing < d_max * (1.0 + 1e-9) {
        return Err(DemError::PackingInfeasible {
            particles: n,
            sites,
            spacing,
            diameter: d_max,
        });
    }
    // Partial Fisher–Yates: the first n entries become a uniform random subset of the sites.
    let mut order: Vec<usize> = (0..sites).collect();
    for k in 0..n {
        let r = k + rng.below(sites - k);
        order.swap(k, r);
    }
    let jitter = 0.999 * (spacing - d_max) / (2.0 * 3f64.sqrt());
    let mut out = Vec::with_capacity(n);
    for &s in &order[..n] {
        let (cell, b) = (s / 4, BASIS[s % 4]);
        let c = [cell / (m[1] * m[2]), (cell / m[2]) % m[1], cell % m[2]];
        let mut x = [0.0; 3];
        for k in 0..3 {
            x[k] = ((c[k] as f64 + b[k]) * a[k] + rng.range(-jitter, jitter)).rem_euclid(l[k]);
        }
        out.push(Vec3::from_array(x));
    }
    Ok(out)
}

/// Attempts per particle of [`random_sequential`] before it gives up.
pub const RSA_ATTEMPTS: usize = 20_000;

/// Random sequential addition (Widom 1966; Feder 1980) of spheres of the given `radii` in the box `[lo, lo + L)`:
/// the largest first (a 10:1 size ratio cannot be placed the other way round at useful fills), each at uniformly
/// random positions until it overlaps no sphere placed before (minimum image along the `periodic` axes) and
/// `accepts(x, r)` (walls) holds. Reaches solid fractions near the polydisperse RSA limit (≈ 0.38 monodisperse,
/// more for wide size distributions); beyond that [`DemError::RandomPackingFailed`] reports how far it got.
/// Returns positions in the order of `radii`.
pub fn random_sequential(
    lo: Vec3,
    length: Vec3,
    periodic: [bool; 3],
    radii: &[f64],
    rng: &mut Rng,
    accepts: impl Fn(Vec3, f64) -> bool,
) -> Result<Vec<Vec3>, DemError> {
    let n = radii.len();
    let r_max = radii.iter().copied().fold(0.0, f64::max);
    let l = length.to_array();
    let o = lo.to_array();
    // Cells of edge ≥ 2 r_max: every overlapping pair sits in neighbouring cells.
    let m: [usize; 3] = l.map(|x| ((x / (2.0 * r_max)).floor() as usize).clamp(1, 256));
    let cell_of = |x: [f64; 3]| -> [usize; 3] {
        std::array::from_fn(|k| {
            ((((x[k] - o[k]) / l[k]) * m[k] as f64).floor() as isize).clamp(0, m[k] as isize - 1) as usize
        })
    };
    let index = |c: [usize; 3]| (c[0] * m[1] + c[1]) * m[2] + c[2];
    let mut cells: Vec<Vec<usize>> = vec![Vec::new(); m[0] * m[1] * m[2]];
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| radii[b].total_cmp(&radii[a]).then(a.cmp(&b)));
    let mut pos = vec![Vec3::ZERO; n];
    for (placed, &i) in order.iter().enumerate() {
        let r = radii[i];
        let mut done = false;
        for _ in 0..RSA_ATTEMPTS {
            let x: [f64; 3] = std::array::from_fn(|k| o[k] + rng.uniform() * l[k]);
            if !accepts(Vec3::from_array(x), r) {
                continue;
            }
            let c = cell_of(x);
            let mut free = true;
            'search: for d0 in -1isize..=1 {
                for d1 in -1isize..=1 {
                    for d2 in -1isize..=1 {
                        let d = [d0, d1, d2];
                        let mut nc = [0usize; 3];
                        for k in 0..3 {
                            let j = c[k] as isize + d[k];
                            let mk = m[k] as isize;
                            if periodic[k] {
                                nc[k] = j.rem_euclid(mk) as usize;
                            } else if (0..mk).contains(&j) {
                                nc[k] = j as usize;
                            } else {
                                continue 'search;
                            }
                        }
                        for &q in &cells[index(nc)] {
                            let y = pos[q].to_array();
                            let mut d2sum = 0.0;
                            for k in 0..3 {
                                let mut dx = x[k] - y[k];
                                if periodic[k] {
                                    dx -= l[k] * (dx / l[k]).round();
                                }
                                d2sum += dx * dx;
                            }
                            let s = r + radii[q];
                            if d2sum < s * s {
                                free = false;
                                break 'search;
                            }
                        }
                    }
                }
            }
            if free {
                pos[i] = Vec3::from_array(x);
                cells[index(c)].push(i);
                done = true;
                break;
            }
        }
        if !done {
            return Err(DemError::RandomPackingFailed {
                particles: n,
                placed,
                diameter: 2.0 * r,
                attempts: RSA_ATTEMPTS,
            });
        }
    }
    Ok(pos)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dense_packing_has_no_overlaps_and_fills_the_box() {
        // φ = 0.55 of unit spheres in a periodic 10 × 6 × 12 box.
        let l = Vec3::new(10.0, 6.0, 12.0);
        let n = (0.55 * l.x * l.y * l.z / (std::f64::consts::PI / 6.0)).round() as usize;
        let x = jittered_fcc(l, n, 1.0, &mut Rng::seed(3)).unwrap();
        assert_eq!(x.len(), n);
        let mut min_d2 = f64::INFINITY;
        for i in 0..n {
            assert!(x[i].x >= 0.0 && x[i].x < l.x && x[i].y < l.y && x[i].z < l.z);
            for j in 0..i {
                let mut d = x[i] - x[j];
                d.x -= l.x * (d.x / l.x).round();
                d.y -= l.y * (d.y / l.y).round();
                d.z -= l.z * (d.z / l.z).round();
                min_d2 = min_d2.min(d.norm2());
            }
        }
        assert!(min_d2 >= 1.0, "closest pair {:.4} < 1 diameter", min_d2.sqrt());
    }

    #[test]
    fn thin_box_at_half_fill_packs_without_overlap() {
        // 20 × 5 × 20 d at φ = 0.5: the greedy cell refinement fails here, the fallback search must not.
        let l = Vec3::new(20.0, 5.0, 20.0);
        let n = (0.5 * 2000.0 / (std::f64::consts::PI / 6.0)).round() as usize;
        let x = jittered_fcc(l, n, 1.0, &mut Rng::seed(3)).unwrap();
        assert_eq!(x.len(), 1910);
        let bx = crate::dem::boundary::LeesEdwardsBox::new(l, 0.0);
        let mut closest = f64::INFINITY;
        for i in 0..n {
            for j in i + 1..n {
                closest = closest.min(bx.min_image(x[i], x[j]).0.norm());
            }
        }
        assert!(closest >= 1.0, "closest pair {closest}");
    }

    #[test]
    fn overfull_box_is_rejected() {
        let l = Vec3::new(5.0, 5.0, 5.0);
        let n = (0.72 * 125.0 / (std::f64::consts::PI / 6.0)) as usize;
        assert!(matches!(
            jittered_fcc(l, n, 1.0, &mut Rng::seed(1)),
            Err(DemError::PackingInfeasible { .. })
        ));
    }

    #[test]
    fn random_sequential_places_a_ten_to_one_mixture_without_overlap() {
        // 12 spheres of 2 mm and 1500 of 0.2 mm at φ ≈ 0.25 in a periodic box.
        let mut radii = vec![1e-3; 12];
        radii.extend(std::iter::repeat_n(1e-4, 1500));
        let v: f64 = radii.iter().map(|r| 4.0 / 3.0 * std::f64::consts::PI * r * r * r).sum();
        let side = (v / 0.25).cbrt();
        let l = Vec3::new(side, side, side);
        let mut rng = Rng::seed(3);
        let x = random_sequential(Vec3::ZERO, l, [true; 3], &radii, &mut rng, |_, _| true).unwrap();
        let la = l.to_array();
        for i in 0..x.len() {
            for j in 0..i {
                let (a, b) = (x[i].to_array(), x[j].to_array());
                let d2: f64 = (0..3)
                    .map(|k| {
                        let d = a[k] - b[k];
                        let d = d - la[k] * (d / la[k]).round();
                        d * d
                    })
                    .sum();
                assert!(d2.sqrt() >= radii[i] + radii[j], "overlap {i} {j}");
            }
        }
        // Walls are honoured: a slab x < side/2 only, at a fill the half box can hold.
        let half = &radii[9..209];
        let y = random_sequential(Vec3::ZERO, l, [false, true, true], half, &mut rng, |p, r| {
            p.x + r <= 0.5 * side && p.x >= r
        })
        .unwrap();
        assert!(y.iter().zip(half).all(|(p, r)| p.x + r <= 0.5 * side && p.x >= *r));
    }

    #[test]
    fn random_sequential_reports_an_overfull_box() {
        let radii = vec![1e-3; 400];
        let side = 8e-3; // φ = 400 · 4.19e-9 / 5.12e-7 ≈ 3.3
        let mut rng = Rng::seed(1);
        let e = random_sequential(
            Vec3::ZERO,
            Vec3::new(side, side, side),
            [true; 3],
            &radii,
            &mut rng,
            |_, _| true,
        );
        assert!(
            matches!(e, Err(DemError::RandomPackingFailed { particles: 400, .. })),
            "{e:?}"
        );
    }
}
