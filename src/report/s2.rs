//! Rendering of the S2 shear-box study ([`crate::studies::s2`]): Z̄_b and V_bf against strain per sweep (S2 Figs.
//! 5–7), start/end pictures of the base case (like S2 figs. 2 and 4) and `s2_study.md`.
use std::fmt::Write as _;
use std::path::Path;

use super::ReportError;
use super::pictures::{RENDER_WIDTH, shear_box_pictures};
use super::plot::{LineChart, Scale, Series, render_svg};
use super::render::write_png;
use crate::dem::snapshot::StartEnd;
use crate::dem::{BridgeModel, MikamiBridge, SceneConfig};
use crate::studies::s2::{Case, CaseResult, S2Results, S2StudyParams, Trend};

/// Writes the plots, the pictures and `s2_study.md` into `dir`; returns the file names, `s2_study.md` first.
pub fn render(dir: &Path, p: &S2StudyParams, r: &S2Results) -> Result<Vec<String>, ReportError> {
    let (cases, sweeps, results, trends) = (&r.cases, &r.sweeps, &r.results, &r.trends);
    // Plots: Z̄_b and V_bf against strain per sweep (S2 Figs. 5–7).
    let mut files = Vec::new();
    for (title, members) in sweeps {
        for (what, label) in [("z", "bridges per particle Z_b"), ("v", "bridge liquid fraction V_bf")] {
            let series = members
                .iter()
                .map(|(lab, k)| Series {
                    label: lab.clone(),
                    points: results[*k]
                        .strain
                        .iter()
                        .zip(if what == "z" { &results[*k].z } else { &results[*k].v })
                        .map(|(&a, &b)| (a, b))
                        .collect(),
                })
                .collect();
            let chart = LineChart {
                title: format!("{label}, {title} sweep"),
                x_label: "shear strain".into(),
                y_label: label.into(),
                x_scale: Scale::Linear,
                y_scale: Scale::Linear,
                series,
                markers: false,
                overlay: Vec::new(),
            };
            let svg = render_svg(&chart, 720, 440)?;
            let file = format!("s2_{title}_{what}.svg");
            let path = dir.join(&file);
            crate::core::atomic::write_atomic(&path, svg.as_bytes()).map_err(|source| ReportError::Fs {
                path: path.clone(),
                action: "write",
                source,
            })?;
            files.push(file);
        }
    }
    let pictures = base_pictures(dir, r.base.map(|k| &cases[k]), &r.frames)?;
    let mut md = markdown(p, cases, results, trends, &files);
    md.push_str(&pictures.0);
    files.extend(pictures.1);
    let md_path = dir.join("s2_study.md");
    crate::core::atomic::write_atomic(&md_path, md.as_bytes()).map_err(|source| ReportError::Fs {
        path: md_path.clone(),
        action: "write",
        source,
    })?;
    files.insert(0, "s2_study.md".to_string());
    Ok(files)
}

fn markdown(p: &S2StudyParams, cases: &[Case], results: &[CaseResult], trends: &[Trend], files: &[String]) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "# S2 wet shear-box study\n");
    let _ = writeln!(
        md,
        "Reproduction of the S2 Lees–Edwards shear-box sweeps (S2 §3.1, Figs. 5–7) with granflow's embedded wet \
         DEM: Mikami capillary bridges, Mohan model-C filling (S2 eq. 7–9, t_ref with r_eff = 2 r_i r_j/(r_i + \
         r_j)), Lian rupture at (1 + θ/2) V_b^(1/3), liquid returned 50/50, wetting-zone slab (normal to axis {}) \
         with L = Q_lod · V_p per wetted particle (S2 eq. 10). Time axis: shear strain γ t; t_0 = first sample after \
         t = 0. Each case runs {} strain units with {} samples.\n",
        p.wetting_zone_axis, p.strain, p.samples
    );
    let _ = writeln!(md, "## Parameters S2 leaves out (values chosen)\n");
    let bridge = match p.base.liquid.bridge {
        BridgeModel::Mikami(m) => m,
        BridgeModel::None => MikamiBridge::default(),
    };
    let SceneConfig::ShearBox(b) = &p.base.scene else {
        unreachable!("validate() requires a shear-box base scene")
    };
    let _ = writeln!(
        md,
        "- particle density {} kg/m³ (α-lactose monohydrate); surface tension {} N/m, viscosity {} Pa s (water); \
         contact angle {} rad; c_f = {}; viscous bridge force: {}\n- shear rate {} 1/s set directly (S2 eq. 14 with \
         γ* = 1 and the Table 1 stiffness gives γ ≈ 1.9e5 1/s, see pipelines/shear_box_dry.toml); \"higher shear\" \
         = {} × that\n- box {} × {} × {} d_p (quasi-2-D, as the dry pipeline); wetting zone slab normal to axis {} \
         centred in the box\n- film: Table 1's h_0/r_eff = 1e-2 contradicts Q_lod (it would give L = 0.03 V_p); \
         eq. 10 is used, implied film h = L/(π d²) = {:.3e} m at the reference Q_lod\n- the WZ sweep keeps the \
         total liquid: Q_lod = {:e} × {} / WZ\n",
        p.base.particles.density_kg_m3,
        bridge.surface_tension_n_m,
        bridge.viscosity_pa_s,
        bridge.contact_angle_rad,
        bridge.transfer_coefficient,
        bridge.viscous,
        p.shear_rate_per_s,
        p.high_shear_factor,
        b.length_x_dp,
        b.length_y_dp,
        b.length_z_dp,
        p.wetting_zone_axis,
        p.reference_loading * p.base.particles.diameter_m / 6.0,
        p.reference_loading,
        p.reference_width_dp,
    );
    let _ = writeln!(
        md,
        "## Cases\n\n| case | particles | wetted | steps | wall time (s) | Z_b end | V_bf end |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|");
    for (c, r) in cases.iter().zip(results) {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {:.1} | {:.3} | {:.3} |",
            c.name,
            r.particles,
            r.wetted,
            r.steps,
            r.wall_s,
            r.z.last().copied().unwrap_or(0.0),
            r.v.last().copied().unwrap_or(0.0)
        );
    }
    let _ = writeln!(
        md,
        "\n## Trends (model.md §6.4)\n\n| trend | S2 reports | criterion | granflow measured | holds |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|");
    for t in trends {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} |",
            t.id,
            t.s2,
            t.criterion,
            t.measured,
            if t.holds { "yes" } else { "no" }
        );
    }
    let _ = writeln!(md, "\n## Plots\n");
    for f in files {
        let _ = writeln!(md, "![{f}]({f})\n");
    }
    md
}

/// Writes `s2_base_{start,end}_{side,front}.png` into `dir`; returns the Markdown section and the file names
/// (nothing when the base case was not captured).
pub fn base_pictures(dir: &Path, case: Option<&Case>, frames: &StartEnd) -> Result<(String, Vec<String>), ReportError> {
    let (Some(case), Some(a), Some(b)) = (case, frames.start.as_ref(), frames.end.as_ref()) else {
        return Ok((String::new(), vec![]));
    };
    let max = a.liquid.iter().chain(&b.liquid).copied().fold(0.0, f64::max);
    let mut md = String::new();
    let _ = writeln!(
        md,
        "\n## Pictures of the base case\n\nCase `{}`, {} particles. Particles are drawn as discs of their radius, \
         back to front, coloured by their surface liquid L on the viridis scale from 0 (dark purple, dry) to \
         {max:.3e} m³ (yellow); the bar on the right of each picture is that scale. Bridge liquid is not shown \
         (it has left the surfaces: a wetted particle that lost liquid into bridges turns darker). Box outline in \
         black. Side view: x (shear gradient, the wetting slab is normal to it) to the right, y up, looking along \
         −z; front view: z (flow) to the right, y up, looking along +x.\n",
        case.name,
        a.len()
    );
    let mut files = vec![];
    for (tag, f, when) in [("start", a, "start"), ("end", b, "end")] {
        let [side, front] = shear_box_pictures(f, max, RENDER_WIDTH);
        for (view, p) in [("side", side), ("front", front)] {
            let name = format!("s2_base_{tag}_{view}.png");
            let (w, h) = write_png(&dir.join(&name), &p)?;
            let _ = writeln!(
                md,
                "![{name}]({name})\n\n{when}, {view} view, t = {:.3e} s (step {}), {w} × {h} px\n",
                f.time, f.step
            );
            files.push(name);
        }
    }
    Ok((md, files))
}
