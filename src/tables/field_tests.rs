use super::*;
use crate::tables::surrogate::fit;
use crate::tables::{ClassGrid, KernelTable};

/// Quantile shape (median 1) shared by every pair and class of the synthetic table.
fn shape() -> Vec<f64> {
    (0..N_QUANTILES)
        .map(|k| {
            let p = k as f64 / (N_QUANTILES - 1) as f64;
            (0.3 + 1.4 * p) * (0.3 + 1.4 * p) / (1.0 * 1.0)
        })
        .collect()
}

fn pair_median(va: f64, vb: f64) -> f64 {
    40.0 * (va.cbrt() + vb.cbrt())
}

fn class_freq(v: f64) -> f64 {
    7e4 * v.powf(0.3)
}

/// Power-law table: `C = 3e-3 (v_a + v_b)^0.7`, pair speed medians ∝ `d_a + d_b`, class impact frequency ∝
/// `v^0.3`, class speed medians ∝ `d`, every speed distribution of one shape; the last size column uncovered.
fn table() -> KernelTable {
    let grid = ClassGrid {
        volume_edges_m3: (0..=8).map(|k| 1e-12 * 2f64.powi(k)).collect(),
        porosity_edges: vec![0.2, 0.35, 0.5],
    };
    let mut t = KernelTable::uniform(grid, 1.0, 1.0, 1.0);
    let n = t.grid.n_classes();
    let sh = shape();
    let scaled = |m: f64| sh.iter().map(|x| x * m).collect::<Vec<_>>();
    for a in 0..n {
        for b in a..n {
            let [va, _, vb, _] = representative_point(&t, a, b);
            let k = t.pair_index(a, b);
            t.pairs[k].collision_coeff_m3_s = 3e-3 * (va + vb).powf(0.7);
            t.pairs[k].speed_quantiles_m_s = scaled(pair_median(va, vb));
            let last = |c: usize| t.grid.class_parts(c).0 == 7;
            if last(a) || last(b) {
                t.pairs[k].covered = false;
                t.pairs[k].collision_coeff_m3_s = 0.0;
                t.pairs[k].speed_quantiles_m_s = vec![0.0; N_QUANTILES];
            }
        }
    }
    for c in 0..n {
        let [v, ..] = representative_point(&t, c, c);
        let s = &mut t.classes[c];
        s.impact_freq_per_s = class_freq(v);
        s.speed_quantiles_m_s = scaled(20.0 * v.cbrt());
        if t.grid.class_parts(c).0 == 7 {
            s.covered = false;
            s.impact_freq_per_s = 0.0;
        }
    }
    t.surrogate = fit(&t, 5, crate::tables::surrogate::DEFAULT_DIAMETER_EXPONENT);
    t
}

#[test]
fn covered_entries_are_measured_and_the_rest_follow_the_fitted_power_laws() {
    let t = table();
    let g = &t.grid;
    // Cells: inside & covered (class 0 and 5), the uncovered last size column, and two far outside the grid.
    let points = [
        (g.volume_center(0), 0.3),
        (g.volume_center(5), 0.45),
        (g.volume_center(7), 0.3),
        (1e-9, 0.3),
        (3e-13, 0.25),
    ];
    let f = KernelField::resolve(&t, &points).unwrap();
    assert_eq!(f.cells_outside, 2);
    assert!(f.pair_measured(0, 1));
    assert_eq!(f.coeff(0, 1), t.collision_coeff(0, g.class(5, 1)));
    for (a, b) in [(0, 2), (2, 2), (0, 3), (3, 4), (3, 3), (4, 4)] {
        assert!(!f.pair_measured(a, b));
        let (va, vb) = (points[a].0, points[b].0);
        let want = 3e-3 * (va + vb).powf(0.7);
        assert!(
            (f.coeff(a, b) / want - 1.0).abs() < 1e-8,
            "C({a},{b}) = {} vs {want}",
            f.coeff(a, b)
        );
        // The speed CDF is the pooled shape at the fitted median: exact here.
        let m = pair_median(va, vb);
        for x in [0.2, 0.5, 1.0, 1.5] {
            let want = quantile_cdf(&shape(), x);
            let got = f.speed_cdf(a, b, x * m);
            assert!((got - want).abs() < 1e-8, "Ψ({a},{b}) at {x}: {got} vs {want}");
        }
    }
    for (c, &(v, _)) in points.iter().enumerate().skip(2) {
        assert!(!f.cell_measured(c));
        assert!((f.impact_freq(c) / class_freq(v) - 1.0).abs() < 1e-8);
        let m = 20.0 * v.cbrt();
        assert!((f.impact_exceed(c, m) - (1.0 - quantile_cdf(&shape(), 1.0))).abs() < 1e-8);
    }
    assert!(f.cell_measured(0) && f.cell_measured(1));
    let q = f.quality;
    assert!(q.coeff_cv_rmse_ln.unwrap() < 1e-8 && q.pair_speed_cv_rmse_ln.unwrap() < 1e-8);
    assert!(q.impact_freq_cv_rmse_ln.unwrap() < 1e-8 && q.impact_speed_cv_rmse_ln.unwrap() < 1e-8);
}

#[test]
fn every_rate_is_positive_on_a_grid_wider_than_the_table() {
    let t = table();
    let points: Vec<(f64, f64)> = (0..30)
        .flat_map(|i| [0.05, 0.3, 0.7].map(move |e| (1e-14 * 1.5f64.powi(i), e)))
        .collect();
    let f = KernelField::resolve(&t, &points).unwrap();
    for a in 0..points.len() {
        assert!(f.impact_freq(a) > 0.0 && f.impact_exceed(a, 0.0) > 0.99);
        for b in a..points.len() {
            assert!(f.coeff(a, b) > 0.0, "C({a},{b}) = 0");
            assert!(f.speed_cdf(a, b, 1e3) > 0.99, "no speed distribution at ({a},{b})");
        }
    }
}

#[test]
fn cells_without_a_fallback_are_named() {
    let mut t = table();
    t.surrogate = SurrogateState::Off;
    let inside = (t.grid.volume_center(0), 0.3);
    // Covered cells only: no fallback needed.
    assert!(KernelField::resolve(&t, &[inside]).is_ok());
    let e = KernelField::resolve(&t, &[inside, (1e-9, 0.3)]).unwrap_err();
    let msg = e.to_string();
    assert!(matches!(e, TableError::NoFallback { cells: 2, .. }), "{msg}");
    assert!(msg.contains("1.000e-9") && msg.contains("disabled"), "{msg}");
}
