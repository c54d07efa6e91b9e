//! Map sections: the PBM state over size × porosity (`pbm_state`: the outlet's solid mass map and the porosity
//! distribution along the screw at the final time) and the kernel table over class pairs (`kernel_table`: the
//! collision-frequency coefficient C_ab, uncovered pairs in grey, so the map is also the coverage map).
use super::ReportError;
use super::heatmap::{HeatMap, render_heatmap_svg};
use super::plot::{LineChart, Scale, Series, render_svg};
use super::sections::{Section, col};
use crate::io::{Column, TableData};
use std::fmt::Write as _;

/// Cells holding less than this share of the outlet's solid are drawn grey (round-off contents would otherwise
/// stretch the colour scale over 60 decades).
const MAP_FLOOR: f64 = 1e-6;

/// Solid-equivalent diameter (µm) of a solid volume (m³).
fn diameter_um(v: f64) -> f64 {
    (6.0 * v / std::f64::consts::PI).cbrt() * 1e6
}

/// `pbm_state`: the outlet's solid mass fraction over (solid-equivalent diameter, porosity) at the final time, and
/// the mass distribution over porosity in every compartment at that time.
pub fn state_section(stage: &str, t: &TableData) -> Result<Section, ReportError> {
    let mut s = Section::default();
    let time = col(t, "time_s", Column::as_f64)?;
    let comp = col(t, "compartment", Column::as_u32)?;
    let size = col(t, "size_bin", Column::as_u32)?;
    let pbin = col(t, "porosity_bin", Column::as_u32)?;
    let number = col(t, "number", Column::as_f64)?;
    let vsol = col(t, "solid_volume_m3", Column::as_f64)?;
    let (vlo, vhi) = (
        col(t, "volume_lower_m3", Column::as_f64)?,
        col(t, "volume_upper_m3", Column::as_f64)?,
    );
    let (plo, phi) = (
        col(t, "porosity_lower", Column::as_f64)?,
        col(t, "porosity_upper", Column::as_f64)?,
    );
    if t.rows() == 0 {
        return Ok(s);
    }
    let t_end = time.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let n_comp = comp.iter().copied().max().unwrap_or(1);
    let (ns, np) = (
        size.iter().copied().max().unwrap_or(0) as usize + 1,
        pbin.iter().copied().max().unwrap_or(0) as usize + 1,
    );
    let rows: Vec<usize> = (0..t.rows()).filter(|&k| time[k] == t_end).collect();
    // Bin edges from the rows (size cell 0 starts at 0: its lower edge is drawn one grid ratio below its upper).
    let mut x_edges = vec![f64::NAN; ns + 1];
    let mut y_edges = vec![f64::NAN; np + 1];
    for &k in &rows {
        let (i, p) = (size[k] as usize, pbin[k] as usize);
        x_edges[i] = diameter_um(vlo[k]);
        x_edges[i + 1] = diameter_um(vhi[k]);
        y_edges[p] = plo[k];
        y_edges[p + 1] = phi[k];
    }
    if ns > 1 && x_edges[0] <= 0.0 {
        x_edges[0] = x_edges[1] * x_edges[1] / x_edges[2];
    }
    if x_edges.iter().chain(&y_edges).any(|e| !e.is_finite()) {
        return Err(ReportError::Input {
            table: "pbm_state".into(),
            message: format!("incomplete grid at t = {t_end} s"),
        });
    }
    let solid = |k: usize| number[k].max(0.0) * vsol[k];
    let outlet: f64 = rows.iter().filter(|&&k| comp[k] == n_comp).map(|&k| solid(k)).sum();
    let mut values = vec![0.0; ns * np];
    for &k in rows.iter().filter(|&&k| comp[k] == n_comp) {
        values[pbin[k] as usize * ns + size[k] as usize] += if outlet > 0.0 { solid(k) / outlet } else { 0.0 };
    }
    let _ = writeln!(s.markdown, "## Size × porosity (`pbm_state` from stage `{stage}`)\n");
    let map = HeatMap {
        title: format!("outlet (compartment {n_comp}) solid mass at t = {t_end} s"),
        x_label: "solid-equivalent diameter [µm]".into(),
        y_label: "porosity [-]".into(),
        x_edges,
        x_scale: Scale::Log,
        y_edges: y_edges.clone(),
        values: values
            .iter()
            .map(|&v| if v >= MAP_FLOOR { v } else { f64::NAN })
            .collect(),
        colour_label: "mass fraction [-]".into(),
        log_colour: true,
        integer_ticks: false,
    };
    let file = format!("{stage}_size_porosity.svg");
    s.files
        .push((file.clone(), render_heatmap_svg(&map, 620, 420)?.into_bytes()));
    let _ = writeln!(
        s.markdown,
        "![size × porosity map]({file})\n\nShare of the outlet's solid mass in each size cell and porosity bin at the \
         final time (log colour scale; cells below 1e-6 of it grey).\n"
    );
    // Porosity distribution per compartment.
    let mids: Vec<f64> = (0..np).map(|p| 0.5 * (y_edges[p] + y_edges[p + 1])).collect();
    let series: Vec<Series> = (1..=n_comp)
        .filter_map(|c| {
            let mut m = vec![0.0; np];
            for &k in rows.iter().filter(|&&k| comp[k] == c) {
                m[pbin[k] as usize] += solid(k);
            }
            let total: f64 = m.iter().sum();
            (total > 0.0).then(|| Series {
                label: format!("compartment {c}"),
                points: mids.iter().zip(&m).map(|(x, v)| (*x, v / total)).collect(),
            })
        })
        .collect();
    let chart = LineChart {
        title: format!("porosity distribution along the screw at t = {t_end} s"),
        x_label: "porosity (bin mid-point) [-]".into(),
        y_label: "solid mass fraction [-]".into(),
        x_scale: Scale::Linear,
        y_scale: Scale::Linear,
        series,
        markers: np < 4,
        overlay: Vec::new(),
        bands: Vec::new(),
    };
    let file = format!("{stage}_porosity_distribution.svg");
    s.files.push((file.clone(), render_svg(&chart, 720, 420)?.into_bytes()));
    let _ = writeln!(
        s.markdown,
        "![porosity distribution]({file})\n\nSolid mass per porosity bin in each compartment at the final time.\n"
    );
    Ok(s)
}

/// `kernel_table`: log C_ab over the flattened class pairs (a, b), symmetric, uncovered pairs grey.
pub fn kernel_section(stage: &str, t: &TableData) -> Result<Section, ReportError> {
    let mut s = Section::default();
    let (a, b) = (col(t, "class_a", Column::as_u32)?, col(t, "class_b", Column::as_u32)?);
    let coeff = col(t, "collision_coeff_m3_s", Column::as_f64)?;
    let covered = col(t, "covered", Column::as_bool)?;
    if t.rows() == 0 {
        return Ok(s);
    }
    let n = a.iter().chain(b).copied().max().unwrap_or(0) as usize + 1;
    let mut values = vec![f64::NAN; n * n];
    let mut n_covered = 0;
    for k in 0..t.rows() {
        let v = if covered[k] && coeff[k] > 0.0 {
            n_covered += 1;
            coeff[k]
        } else {
            f64::NAN
        };
        let (i, j) = (a[k] as usize, b[k] as usize);
        values[i * n + j] = v;
        values[j * n + i] = v;
    }
    let edges: Vec<f64> = (0..=n).map(|i| i as f64 - 0.5).collect();
    let map = HeatMap {
        title: "collision-frequency coefficient C_ab".into(),
        x_label: "class a (size-major: size × n_porosity + porosity)".into(),
        y_label: "class b".into(),
        x_edges: edges.clone(),
        x_scale: Scale::Linear,
        y_edges: edges,
        values,
        colour_label: "C_ab [m³/s]".into(),
        log_colour: true,
        integer_ticks: true,
    };
    let file = format!("{stage}_kernel_map.svg");
    s.files
        .push((file.clone(), render_heatmap_svg(&map, 560, 480)?.into_bytes()));
    let _ = writeln!(
        s.markdown,
        "![kernel map]({file})\n\nC_ab of stage `{stage}` over the class pairs ({n_covered} of {} pairs covered; \
         grey: not covered — the PBM reads the fitted fallback there).\n",
        t.rows()
    );
    Ok(s)
}

/// `refresh_log`: the drift metrics at every check against process time, with the checks that refreshed the DEM
/// marked — the refresh timeline.
pub fn refresh_section(stage: &str, t: &TableData) -> Result<Section, ReportError> {
    let mut s = Section::default();
    let time = col(t, "time_s", Column::as_f64)?;
    let refreshed = col(t, "refreshed", Column::as_bool)?;
    if t.rows() == 0 {
        return Ok(s);
    }
    let metrics = [
        ("outside_mass_fraction", "solid mass outside coverage"),
        ("l1_distance", "L1 distance of the size distribution"),
        ("d50_shift", "relative d50 shift"),
        ("porosity_shift", "mean-porosity shift"),
    ];
    let mut series = Vec::new();
    for (name, label) in metrics {
        let v = col(t, name, Column::as_f64)?;
        series.push(Series {
            label: label.into(),
            points: time.iter().zip(v).map(|(x, y)| (*x, *y)).collect(),
        });
    }
    let l1 = col(t, "l1_distance", Column::as_f64)?;
    let marks: Vec<(f64, f64)> = (0..t.rows())
        .filter(|&k| refreshed[k])
        .map(|k| (time[k], l1[k]))
        .collect();
    let n_refresh = marks.len();
    let chart = LineChart {
        title: "refresh timeline: drift at each check".into(),
        x_label: "process time [s]".into(),
        y_label: "drift metric [-]".into(),
        x_scale: Scale::Linear,
        y_scale: Scale::Linear,
        series,
        markers: false,
        // Overlay k takes the colour of series k: the marks sit on the L1 curve (series 1) in its colour.
        overlay: vec![
            Series {
                label: String::new(),
                points: Vec::new(),
            },
            Series {
                label: "DEM refreshed (on the L1 curve)".into(),
                points: marks,
            },
        ],
        bands: Vec::new(),
    };
    let file = format!("{stage}_refresh_timeline.svg");
    s.files.push((file.clone(), render_svg(&chart, 720, 420)?.into_bytes()));
    let _ = writeln!(
        s.markdown,
        "![refresh timeline]({file})\n\nDrift of the PBM from the population its kernel table was built from, at \
         every check of stage `{stage}`; {n_refresh} of {} checks refreshed the DEM.\n",
        t.rows()
    );
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pbm::schema::PBM_STATE;

    /// A 2-compartment, 3-size, 2-porosity state: the map has one rectangle per cell and the porosity plot one
    /// series per compartment with mass fractions summing to 1.
    #[test]
    fn state_section_maps_the_outlet() {
        let mut cols: Vec<Vec<f64>> = vec![Vec::new(); 12];
        let (mut comp, mut size, mut pb) = (Vec::new(), Vec::new(), Vec::new());
        for c in 1..=2u32 {
            for i in 0..3u32 {
                for p in 0..2u32 {
                    let v = 1e-12 * 2f64.powi(i as i32);
                    comp.push(c);
                    size.push(i);
                    pb.push(p);
                    let row = [
                        10.0,
                        v,
                        0.2 + 0.4 * p as f64,
                        (1 + i + p) as f64,
                        0.0,
                        0.0,
                        0.0,
                        0.0,
                        if i == 0 { 0.0 } else { v / 1.5 },
                        v * 1.5,
                        0.4 * p as f64,
                        0.4 * (p + 1) as f64,
                    ];
                    for (k, x) in row.iter().enumerate() {
                        cols[k].push(*x);
                    }
                }
            }
        }
        let f = |k: usize| Column::F64(cols[k].clone());
        let t = TableData::named(
            &PBM_STATE,
            vec![
                ("time_s", f(0)),
                ("compartment", Column::U32(comp)),
                ("size_bin", Column::U32(size)),
                ("porosity_bin", Column::U32(pb)),
                ("solid_volume_m3", f(1)),
                ("porosity", f(2)),
                ("number", f(3)),
                ("liquid_m3", f(4)),
                ("gas_m3", f(5)),
                ("diameter_solid_m", f(6)),
                ("diameter_envelope_m", f(7)),
                ("volume_lower_m3", f(8)),
                ("volume_upper_m3", f(9)),
                ("porosity_lower", f(10)),
                ("porosity_upper", f(11)),
            ],
        )
        .expect("the writer names every schema column once");
        t.validate().expect("valid pbm_state");
        let s = state_section("pbm", &t).expect("section");
        assert_eq!(s.files.len(), 2);
        let map = String::from_utf8(s.files[0].1.clone()).expect("utf8");
        assert!(map.matches("<rect").count() >= 6 + 64, "6 cells and the colour bar");
        let por = String::from_utf8(s.files[1].1.clone()).expect("utf8");
        assert!(por.contains("compartment 1") && por.contains("compartment 2"));
    }

    /// The kernel map of a written 8-class table: one cell per class pair (64) plus the colour bar, integer class
    /// ticks 0…7, and the caption counts the covered pairs.
    #[test]
    fn kernel_section_maps_every_pair() {
        let dir = tempfile::tempdir().expect("tempdir");
        let grid = crate::tables::ClassGrid {
            volume_edges_m3: (0..=4).map(|k| 5e-16 * 3f64.powi(k)).collect(),
            porosity_edges: vec![0.15, 0.3, 0.45],
        };
        let t = crate::tables::KernelTable::uniform(grid, 1.2e-9, 17.3, 2.1);
        crate::tables::io::write_kernel_table(dir.path(), &t).expect("write");
        let data = crate::io::read_table(
            &dir.path().join("kernel_table.parquet"),
            &crate::tables::schema::KERNEL_TABLE,
        )
        .expect("read");
        let s = kernel_section("tables", &data).expect("section");
        let svg = String::from_utf8(s.files[0].1.clone()).expect("utf8");
        assert!(
            svg.matches("<rect").count() >= 64 + 64,
            "64 pair cells and the colour bar"
        );
        let labels: Vec<String> = svg
            .split("<text")
            .skip(1)
            .filter_map(|t| t.split('>').nth(1))
            .map(|t| t.trim_end_matches("</text").trim().to_string())
            .collect();
        for k in 0..8 {
            assert!(labels.iter().any(|l| l == &k.to_string()), "class tick {k}: {labels:?}");
        }
        assert!(
            labels
                .iter()
                .all(|l| !l.contains('.') || l.contains('e') || l.len() < 8),
            "{labels:?}"
        );
        assert!(s.markdown.contains(&format!("of {} pairs covered", t.pairs.len())));
    }

    /// The refresh timeline draws the four drift metrics and marks exactly the refreshing checks.
    #[test]
    fn refresh_timeline_marks_the_refreshes() {
        let f = |v: [f64; 3]| Column::F64(v.to_vec());
        let t = TableData::named(
            &crate::coupling::refresh_log::REFRESH_LOG,
            vec![
                ("time_s", f([3.0, 6.0, 9.0])),
                ("refresh", Column::U32(vec![1, 1, 2])),
                (
                    "trigger",
                    Column::Str(vec!["coverage".into(), "none".into(), "distance".into()]),
                ),
                ("outside_number_fraction", f([0.3, 0.01, 0.02])),
                ("outside_mass_fraction", f([0.2, 0.01, 0.02])),
                ("l1_distance", f([0.6, 0.2, 0.7])),
                ("d50_solid_m", f([4e-4, 5e-4, 6e-4])),
                ("d50_shift", f([0.1, 0.05, 0.3])),
                ("porosity_shift", f([0.01, 0.0, 0.02])),
                ("refreshed", Column::Bool(vec![true, false, true])),
                ("dem_key", Column::Str(vec!["a".into(), "a".into(), "b".into()])),
                ("dem_particles", Column::U64(vec![500, 500, 600])),
                ("dem_particle_steps", Column::U64(vec![0, 0, 0])),
                ("dem_reused", Column::Bool(vec![false, false, false])),
            ],
        )
        .expect("refresh_log");
        let s = refresh_section("pbm", &t).expect("section");
        let svg = String::from_utf8(s.files[0].1.clone()).expect("utf8");
        for label in [
            "solid mass outside coverage",
            "L1 distance",
            "relative d50 shift",
            "mean-porosity shift",
        ] {
            assert!(svg.contains(label), "legend has {label}");
        }
        assert!(s.markdown.contains("2 of 3 checks refreshed the DEM"), "{}", s.markdown);
        // Two refresh marks on the plot and one in the legend.
        assert_eq!(svg.matches("<circle").count(), 3, "refresh marks");
    }
}
