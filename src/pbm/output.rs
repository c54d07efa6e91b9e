//! Builds the `pbm_state` and `pbm_summary` tables from a solution.
//!
//! Size quantiles d10/d50/d90 are of the envelope-volume-weighted distribution of the envelope diameter
//! d = (6(s + P)/π)^{1/3} (solid plus pore volume P = l_int + g of the cell's mean granule), interpolated linearly
//! in the cumulative weight over cells sorted by d.
use super::grid::{pore_liquid, porosity};
use super::invariants::{accumulated, balance_errors, scales};
use super::layout::{LOST, NUMBER, OUT, SOLID};
use super::problem::Problem;
use super::schema::{PBM_STATE, PBM_SUMMARY};
use super::sources::POROSITY_CAP;
use super::steps::Solution;
use crate::io::{Column, TableData};
use std::f64::consts::PI;

pub fn state_table(p: &Problem, sol: &Solution) -> TableData {
    let l = p.layout;
    let g = &p.grid;
    let np = g.n_porosity();
    let rows = sol.times.len() * l.n_comp * l.k;
    let (mut t, mut comp, mut sb, mut pb) = (
        Vec::with_capacity(rows),
        Vec::with_capacity(rows),
        Vec::with_capacity(rows),
        Vec::with_capacity(rows),
    );
    let (mut sv, mut eps, mut num, mut liq, mut gas) = (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut ds, mut de, mut vlo, mut vhi, mut plo, mut phi) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (time, y) in sol.times.iter().zip(&sol.states) {
        for c in 0..l.n_comp {
            let yc = &y[l.comp(c)];
            for k in 0..l.k {
                let (i, q) = (k / np, k % np);
                let (f, lq, gs) = (yc[3 * k], yc[3 * k + 1], yc[3 * k + 2]);
                t.push(*time);
                comp.push(c as u32 + 1);
                sb.push(i as u32);
                pb.push(q as u32);
                sv.push(g.pivots[i]);
                let e = if f > 0.0 {
                    porosity(f * g.pivots[i], lq, gs, p.sg)
                } else {
                    g.porosity_mid[q]
                };
                eps.push(e);
                ds.push((6.0 * g.pivots[i] / PI).cbrt());
                de.push((6.0 * g.pivots[i] / (PI * (1.0 - e.min(POROSITY_CAP)))).cbrt());
                vlo.push(g.edges[i]);
                vhi.push(g.edges[i + 1]);
                plo.push(g.porosity_edges[q]);
                phi.push(g.porosity_edges[q + 1]);
                // The solver keeps round-off-sized negatives inside its tolerance (clipping would break the
                // balances); the table shows them as empty.
                num.push(f.max(0.0));
                liq.push(lq.max(0.0));
                gas.push(gs.max(0.0));
            }
        }
    }
    TableData::named(
        &PBM_STATE,
        vec![
            ("time_s", Column::F64(t)),
            ("compartment", Column::U32(comp)),
            ("size_bin", Column::U32(sb)),
            ("porosity_bin", Column::U32(pb)),
            ("solid_volume_m3", Column::F64(sv)),
            ("porosity", Column::F64(eps)),
            ("number", Column::F64(num)),
            ("liquid_m3", Column::F64(liq)),
            ("gas_m3", Column::F64(gas)),
            ("diameter_solid_m", Column::F64(ds)),
            ("diameter_envelope_m", Column::F64(de)),
            ("volume_lower_m3", Column::F64(vlo)),
            ("volume_upper_m3", Column::F64(vhi)),
            ("porosity_lower", Column::F64(plo)),
            ("porosity_upper", Column::F64(phi)),
        ],
    )
    .expect("the writer names every schema column once")
}

/// Weighted quantile of `(value, weight)` pairs (positive values): each cell's weight is centred on its value and
/// the cumulative weight is interpolated linearly in ln(value) between neighbouring centres (clamped to the
/// smallest and largest value outside them), so the quantile moves continuously with the state. Cells holding
/// less than 1e-9 of the total weight are left out: they cannot move the cumulative weight, but as interpolation
/// neighbours their values (round-off contents of nearly empty cells, e.g. envelope diameters from G/F → ∞) made
/// the stiff bench case's outlet d50 jump by 10 %.
fn quantile(items: &mut Vec<(f64, f64)>, q: f64) -> f64 {
    let total: f64 = items.iter().map(|x| x.1.max(0.0)).sum();
    if !(total > 0.0) || items.is_empty() {
        return f64::NAN;
    }
    items.retain(|x| x.1 > 1e-9 * total);
    items.sort_by(|a, b| a.0.total_cmp(&b.0));
    let total: f64 = items.iter().map(|x| x.1).sum();
    let target = q * total;
    let mut acc = 0.0;
    let mut prev: Option<(f64, f64)> = None;
    for &(v, w) in items.iter() {
        let w = w.max(0.0);
        let centre = acc + 0.5 * w;
        if centre >= target {
            return match prev {
                None => v,
                Some((pv, pc)) if centre > pc => {
                    let s = (target - pc) / (centre - pc);
                    (pv.ln() + s * (v.ln() - pv.ln())).exp()
                }
                Some(_) => v,
            };
        }
        prev = Some((v, centre));
        acc += w;
    }
    items.last().map_or(f64::NAN, |x| x.0)
}

/// (envelope diameter, envelope volume) of every populated cell of one compartment's unknowns `yc`. The
/// per-granule pore volume is capped at porosity [`POROSITY_CAP`], as the mechanisms see it: a nearly empty
/// cell holding round-off gas (G/F → ∞) would otherwise enter the quantiles as huge granules weighted by that gas.
fn envelope_distribution(p: &Problem, yc: &[f64]) -> Vec<(f64, f64)> {
    let np = p.grid.n_porosity();
    let mut dist = Vec::with_capacity(p.layout.k);
    let cap = POROSITY_CAP / (1.0 - POROSITY_CAP);
    for k in 0..p.layout.k {
        let x = p.grid.pivots[k / np];
        let (f, lq, gs) = (yc[3 * k], yc[3 * k + 1], yc[3 * k + 2]);
        if f > 0.0 {
            let li = pore_liquid(lq, gs, p.sg);
            let v_env = x + ((li + gs.max(0.0)) / f).min(cap * x);
            dist.push(((6.0 * v_env / PI).cbrt(), f * v_env));
        }
    }
    dist
}

/// `[collision-rate share, solid share]` of compartment `c` evaluated on kernel-table fallbacks: pairs weighted
/// by `C_ab F_a F_b` (½ for `a = b`), cells by their solid `F v`; zeros without a table.
fn surrogate_shares(p: &Problem, c: usize, yc: &[f64]) -> [f64; 2] {
    let Some(field) = p.of_comp.get(c).and_then(|&i| p.fields.get(i)) else {
        return [0.0; 2];
    };
    let np = p.grid.n_porosity();
    let f: Vec<f64> = (0..p.layout.k).map(|k| yc[3 * k].max(0.0)).collect();
    let (mut rate, mut rate_sur, mut mass, mut mass_sur) = (0.0, 0.0, 0.0, 0.0);
    for a in (0..f.len()).filter(|&a| f[a] > 0.0) {
        let m = f[a] * p.grid.pivots[a / np];
        mass += m;
        if !field.cell_measured(a) {
            mass_sur += m;
        }
        for b in (a..f.len()).filter(|&b| f[b] > 0.0) {
            let w = field.coeff(a, b) * f[a] * f[b] * if a == b { 0.5 } else { 1.0 };
            rate += w;
            if !field.pair_measured(a, b) {
                rate_sur += w;
            }
        }
    }
    let share = |x: f64, tot: f64| if tot > 0.0 { x / tot } else { 0.0 };
    [share(rate_sur, rate), share(mass_sur, mass)]
}

pub fn summary_table(p: &Problem, sol: &Solution, t_end: f64) -> TableData {
    let l = p.layout;
    let g = &p.grid;
    let np = g.n_porosity();
    let sc = scales(p, t_end);
    // The f64 columns, by name, in the order of the row below.
    let mut cols: Vec<(&str, Vec<f64>)> = vec![("", Vec::new()); 21];
    let (mut comp, mut prog): (Vec<u32>, Vec<[u64; 4]>) = (Vec::new(), Vec::new());
    for ((time, y), pr) in sol.times.iter().zip(&sol.states).zip(&sol.progress) {
        let err = balance_errors(p, y, &sc);
        let lost = accumulated(p, y, LOST);
        let out = accumulated(p, y, OUT);
        for c in 0..l.n_comp {
            let yc = &y[l.comp(c)];
            let (mut m, mut pore, mut env, mut lsum, mut surf, mut lint) = ([0.0; 3], 0.0, 0.0, 0.0, 0.0, 0.0);
            let mut dist = envelope_distribution(p, yc);
            let sur = surrogate_shares(p, c, yc);
            for k in 0..l.k {
                let x = g.pivots[k / np];
                let (f, lq, gs) = (yc[3 * k], yc[3 * k + 1], yc[3 * k + 2]);
                m[0] += f;
                m[1] += f * x;
                m[2] += f * x * x;
                let li = pore_liquid(lq, gs, p.sg);
                pore += li + gs.max(0.0);
                env += f * x + li + gs.max(0.0);
                lsum += lq;
                lint += li;
                surf += (lq - li).max(0.0);
            }
            let moisture = {
                let (ms, ml) = (m[1] * p.densities.0, lsum.max(0.0) * p.densities.1);
                if ms + ml > 0.0 { 100.0 * ml / (ms + ml) } else { 0.0 }
            };
            let row = [
                ("time_s", *time),
                ("m0", m[0]),
                ("m1_m3", m[1]),
                ("m2_m6", m[2]),
                ("d10_envelope_m", quantile(&mut dist, 0.1)),
                ("d50_envelope_m", quantile(&mut dist, 0.5)),
                ("d90_envelope_m", quantile(&mut dist, 0.9)),
                ("mean_porosity", if env > 0.0 { pore / env } else { 0.0 }),
                ("mean_liquid_m3", if m[0] > 0.0 { lsum / m[0] } else { 0.0 }),
                ("moisture_percent_ww", moisture),
                ("surface_liquid_m3", surf),
                ("pore_liquid_m3", lint),
                ("number_error", err[0]),
                ("solid_error", err[1]),
                ("liquid_error", err[2]),
                ("gas_error", err[3]),
                ("lost_number", lost[NUMBER]),
                ("lost_solid_m3", lost[SOLID]),
                ("outflow_solid_m3", out[SOLID]),
                ("surrogate_collision_fraction", sur[0]),
                ("surrogate_mass_fraction", sur[1]),
            ];
            for (k, (name, x)) in row.into_iter().enumerate() {
                cols[k].0 = name;
                cols[k].1.push(x);
            }
            comp.push(c as u32 + 1);
            prog.push(*pr);
        }
    }
    let mut columns: Vec<(&str, Column)> = cols.into_iter().map(|(name, v)| (name, Column::F64(v))).collect();
    columns.push(("compartment", Column::U32(comp)));
    for (q, name) in ["steps", "rejections", "newton_iterations", "lu_factorisations"]
        .into_iter()
        .enumerate()
    {
        columns.push((name, Column::U64(prog.iter().map(|p| p[q]).collect())));
    }
    if sol.times.is_empty() {
        return TableData::empty(&PBM_SUMMARY);
    }
    TableData::named(&PBM_SUMMARY, columns).expect("the writer names every schema column once")
}
