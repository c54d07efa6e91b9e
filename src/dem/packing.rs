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
}
