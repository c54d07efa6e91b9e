//! The exponent fits of the environment library ([`super::library`], module docs there): Poisson maximum
//! likelihood of the collision-coefficient exponents `k_C` and count-weighted least squares of the impact-speed
//! exponents `k_u` over the environment coordinates `(ln d32, ln h/d, ln γ̇)`, within the wet and the dry runs.
use crate::tables::KernelTable;

/// Number of environment coordinates: `ln d32`, `ln h/d`, `ln γ̇`.
pub const N_COORDS: usize = 3;

/// Search interval of a coefficient exponent.
const K_RANGE: (f64, f64) = (-3.0, 5.0);
/// Index of the median among the stored quantiles.
const MEDIAN: usize = (crate::tables::N_QUANTILES - 1) / 2;

type Vector = [f64; N_COORDS];
type Matrix = [[f64; N_COORDS]; N_COORDS];

/// `k · x`.
pub fn dot(k: Vector, x: Vector) -> f64 {
    k.iter().zip(x).map(|(a, b)| a * b).sum()
}

/// What the fits need of one library run: its wetness group, environment coordinates and table.
pub struct FitRun<'a> {
    pub wet: bool,
    pub x: Vector,
    pub table: &'a KernelTable,
}

/// The runs of each wetness group.
fn groups<'r, 'a>(runs: &'r [FitRun<'a>]) -> impl Iterator<Item = Vec<&'r FitRun<'a>>> {
    [false, true]
        .into_iter()
        .map(move |wet| runs.iter().filter(|r| r.wet == wet).collect::<Vec<_>>())
        .filter(|g| !g.is_empty())
}

/// Which coordinates vary within some group (the others cannot be fitted).
pub fn active_coords(runs: &[FitRun]) -> [bool; N_COORDS] {
    let mut active = [false; N_COORDS];
    for g in groups(runs) {
        for (j, a) in active.iter_mut().enumerate() {
            let (lo, hi) = g
                .iter()
                .map(|r| r.x[j])
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| (l.min(v), h.max(v)));
            *a |= hi - lo > 1e-9;
        }
    }
    active
}

/// Profile Poisson log-likelihood of the coefficient exponents `k` (constants dropped): per group and pair,
/// `Σ_r n_r k · x_r − (Σ_r n_r) ln Σ_r E_r exp(k · x_r)`.
fn coeff_loglik(runs: &[FitRun], k: Vector) -> f64 {
    let mut ll = 0.0;
    for group in groups(runs) {
        for p in 0..group[0].table.pairs.len() {
            let (mut n_tot, mut s_tot, mut lin) = (0.0, 0.0, 0.0);
            for r in &group {
                let x = &r.table.pairs[p];
                if x.exposure_s_per_m3 <= 0.0 {
                    continue;
                }
                let kx = dot(k, r.x);
                n_tot += x.count as f64;
                lin += x.count as f64 * kx;
                s_tot += x.exposure_s_per_m3 * kx.exp();
            }
            if n_tot > 0.0 {
                ll += lin - n_tot * s_tot.ln();
            }
        }
    }
    ll
}

/// Golden-section minimum of `f` on `[a, b]` (to 1e-8).
fn golden(f: impl Fn(f64) -> f64, (mut a, mut b): (f64, f64)) -> f64 {
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let (mut c, mut d) = (b - g * (b - a), a + g * (b - a));
    let (mut fc, mut fd) = (f(c), f(d));
    while b - a > 1e-8 {
        if fc < fd {
            (b, d, fd) = (d, c, fc);
            c = b - g * (b - a);
            fc = f(c);
        } else {
            (a, c, fc) = (c, d, fd);
            d = a + g * (b - a);
            fd = f(d);
        }
    }
    0.5 * (a + b)
}

/// The inverse of the symmetric sub-block of `a` on the `active` coordinates (Gauss–Jordan with partial pivoting
/// over rows; columns keep their order), zero elsewhere; `Err(j)` names a coordinate `j` the block cannot resolve:
/// its pivot vanishes (it is, to round-off, a combination of the coordinates before it) or its inverse diagonal
/// is not positive.
fn inverse_active(a: &Matrix, active: [bool; N_COORDS]) -> Result<Matrix, usize> {
    let idx: Vec<usize> = (0..N_COORDS).filter(|&j| active[j]).collect();
    let n = idx.len();
    let mut m: Vec<Vec<f64>> = idx
        .iter()
        .map(|&i| {
            let mut row: Vec<f64> = idx.iter().map(|&j| a[i][j]).collect();
            row.extend((0..n).map(|j| f64::from(u8::from(idx[j] == i))));
            row
        })
        .collect();
    let scale = idx.iter().map(|&i| a[i][i].abs()).fold(0.0, f64::max);
    for c in 0..n {
        let p = (c..n)
            .max_by(|&x, &y| m[x][c].abs().total_cmp(&m[y][c].abs()))
            .unwrap_or(c);
        let resolved = m[p][c].abs() > 1e-12 * scale;
        if !resolved {
            return Err(idx[c]);
        }
        m.swap(c, p);
        let pivot = m[c][c];
        m[c].iter_mut().for_each(|v| *v /= pivot);
        for r in (0..n).filter(|&r| r != c) {
            let f = m[r][c];
            let pivot_row = m[c].clone();
            m[r].iter_mut().zip(&pivot_row).for_each(|(v, p)| *v -= f * p);
        }
    }
    let mut inv = [[0.0; N_COORDS]; N_COORDS];
    for (r, &i) in idx.iter().enumerate() {
        for (c, &j) in idx.iter().enumerate() {
            inv[i][j] = m[r][n + c];
        }
        if inv[i][i] <= 0.0 {
            return Err(i);
        }
    }
    Ok(inv)
}

/// [`inverse_active`], dropping each coordinate it cannot resolve until the rest can be inverted; returns the
/// inverse and the coordinates kept.
fn inverse_resolvable(a: &Matrix, active: [bool; N_COORDS]) -> (Matrix, [bool; N_COORDS]) {
    let mut kept = active;
    loop {
        match inverse_active(a, kept) {
            Ok(inv) => return (inv, kept),
            Err(j) => kept[j] = false,
        }
    }
}

/// Maximum-likelihood `k_C` over the active coordinates (coordinate-wise golden sections on the concave profile
/// likelihood until no exponent moves by 1e-7; inactive ones 0) and standard errors from the inverse observed
/// information (NaN for inactive coordinates or a singular information).
pub fn fit_coeff_exponents(runs: &[FitRun], active: [bool; N_COORDS]) -> (Vector, Vector) {
    let f = |k: Vector| -coeff_loglik(runs, k);
    let mut k = [0.0; N_COORDS];
    for _ in 0..100 {
        let before = k;
        for j in (0..N_COORDS).filter(|&j| active[j]) {
            k[j] = golden(
                |v| {
                    let mut t = k;
                    t[j] = v;
                    f(t)
                },
                K_RANGE,
            );
        }
        if (0..N_COORDS).all(|j| (k[j] - before[j]).abs() < 1e-7) {
            break;
        }
    }
    // Observed information by central differences.
    let h = 1e-3;
    let at = |d: &[(usize, f64)]| {
        let mut t = k;
        d.iter().for_each(|(j, x)| t[*j] += x);
        f(t)
    };
    let f0 = at(&[]);
    let info: Matrix = std::array::from_fn(|i| {
        std::array::from_fn(|j| {
            if i == j {
                (at(&[(i, h)]) - 2.0 * f0 + at(&[(i, -h)])) / (h * h)
            } else {
                (at(&[(i, h), (j, h)]) - at(&[(i, h), (j, -h)]) - at(&[(i, -h), (j, h)]) + at(&[(i, -h), (j, -h)]))
                    / (4.0 * h * h)
            }
        })
    });
    // A coordinate the information cannot resolve (collinear with others over the runs) gets no standard error.
    let (inv, kept) = inverse_resolvable(&info, active);
    let se = std::array::from_fn(|j| if kept[j] { inv[j][j].sqrt() } else { f64::NAN });
    (k, se)
}

/// Count-weighted within-(group, class) least squares of `ln(median impact speed)` on the active coordinates,
/// over classes with at least `min_count` impacts, and the coordinates fitted: a coordinate without spread among
/// those classes, or collinear with the ones before it, is dropped (exponent 0) and the rest fitted.
pub fn fit_speed_exponents(runs: &[FitRun], active: [bool; N_COORDS], min_count: u64) -> (Vector, [bool; N_COORDS]) {
    let (mut sxx, mut sxy) = ([[0.0; N_COORDS]; N_COORDS], [0.0; N_COORDS]);
    for group in groups(runs) {
        for c in 0..group[0].table.classes.len() {
            let pts: Vec<(f64, Vector, f64)> = group
                .iter()
                .filter_map(|r| {
                    let x = &r.table.classes[c];
                    let med = x.speed_quantiles_m_s.get(MEDIAN).copied().unwrap_or(0.0);
                    (x.impact_count >= min_count && med > 0.0).then(|| (x.impact_count as f64, r.x, med.ln()))
                })
                .collect();
            let w: f64 = pts.iter().map(|p| p.0).sum();
            if pts.len() < 2 || w <= 0.0 {
                continue;
            }
            let xm: Vector = std::array::from_fn(|j| pts.iter().map(|p| p.0 * p.1[j]).sum::<f64>() / w);
            let ym = pts.iter().map(|p| p.0 * p.2).sum::<f64>() / w;
            for (wt, x, y) in &pts {
                let dx: Vector = std::array::from_fn(|j| x[j] - xm[j]);
                for i in 0..N_COORDS {
                    sxy[i] += wt * dx[i] * (y - ym);
                    for j in 0..N_COORDS {
                        sxx[i][j] += wt * dx[i] * dx[j];
                    }
                }
            }
        }
    }
    let usable: [bool; N_COORDS] = std::array::from_fn(|j| active[j] && sxx[j][j] > 1e-12);
    let (inv, kept) = inverse_resolvable(&sxx, usable);
    (
        std::array::from_fn(|i| (0..N_COORDS).map(|j| inv[i][j] * sxy[j]).sum()),
        kept,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_inverse_of_an_active_block_is_exact_and_zero_elsewhere() {
        let a = [[4.0, 1.0, 9.0], [1.0, 3.0, 9.0], [9.0, 9.0, 9.0]];
        let inv = inverse_active(&a, [true, true, false]).unwrap();
        // [[4, 1], [1, 3]]⁻¹ = [[3, −1], [−1, 4]] / 11.
        let want = [[3.0 / 11.0, -1.0 / 11.0], [-1.0 / 11.0, 4.0 / 11.0]];
        for i in 0..2 {
            for j in 0..2 {
                assert!((inv[i][j] - want[i][j]).abs() < 1e-15, "{inv:?}");
            }
            assert_eq!(inv[i][2], 0.0);
            assert_eq!(inv[2][i], 0.0);
        }
        // The second coordinate repeats the first: it is the one named, and dropping it leaves the first.
        let collinear = [[1.0, 1.0, 0.0], [1.0, 1.0, 0.0], [0.0, 0.0, 2.0]];
        assert_eq!(inverse_active(&collinear, [true, true, true]), Err(1));
        let (inv, kept) = inverse_resolvable(&collinear, [true, true, true]);
        assert_eq!(kept, [true, false, true]);
        assert_eq!((inv[0][0], inv[2][2], inv[1][1]), (1.0, 0.5, 0.0));
        assert_eq!(inverse_active(&a, [false; 3]), Ok([[0.0; 3]; 3]));
    }
}
