//! Rendering of the S2 shear-box study ([`crate::studies::s2`]): seed-mean Z̄_b and V_bf with their 90 % bands
//! against strain per sweep (S2 Figs. 5–7), the shear-rate regime map, start/end pictures of the base case (like
//! S2 figs. 2 and 4) and `s2_study.md`.
use std::fmt::Write as _;
use std::path::Path;

use super::ReportError;
use super::pictures::{RENDER_WIDTH, shear_box_pictures};
use super::plot::{LineChart, Scale, Series, render_svg};
use super::render::write_png;
use crate::dem::contact::mixing::{effective_youngs, hooke_stiffness};
use crate::dem::snapshot::StartEnd;
use crate::dem::{BridgeModel, DemConfig, MikamiBridge, SceneConfig};
use crate::studies::s2::stats::{Band, Check, Status, fmt};
use crate::studies::s2::{Case, S2Results, S2StudyParams, SHEAR_RATE, SOLID_FRACTION};

fn write(dir: &Path, file: &str, text: &str) -> Result<(), ReportError> {
    let path = dir.join(file);
    crate::core::atomic::write_atomic(&path, text.as_bytes()).map_err(|source| ReportError::Fs {
        path: path.clone(),
        action: "write",
        source,
    })
}

/// Writes the plots and `s2_study.md` into `dir`, with the base-case `pictures` (their Markdown section and the
/// files already in `dir`, from [`base_pictures`]); returns the file names, `s2_study.md` first.
pub fn render(
    dir: &Path,
    p: &S2StudyParams,
    r: &S2Results,
    pictures: (String, Vec<String>),
) -> Result<Vec<String>, ReportError> {
    let mut files = Vec::new();
    for (title, members) in r.sweeps.iter().filter(|(t, m)| t != SHEAR_RATE && !m.is_empty()) {
        for (what, label) in [("z", "bridges per particle Z_b"), ("v", "bridge liquid fraction V_bf")] {
            let mut series = Vec::new();
            let mut bands = Vec::new();
            for (lab, k) in members {
                let res = &r.results[*k];
                let strain = res.strain();
                let pick = |s: &crate::studies::s2::SeedRun| -> Vec<f64> {
                    if what == "z" { s.z.clone() } else { s.v.clone() }
                };
                let per: Vec<Vec<f64>> = res.seeds.iter().map(pick).collect();
                let b: Vec<Band> = (0..strain.len())
                    .map(|s| Band::of(&per.iter().map(|x| x[s]).collect::<Vec<_>>()))
                    .collect();
                series.push(Series {
                    label: lab.clone(),
                    points: strain.iter().zip(&b).map(|(&g, b)| (g, b.mean)).collect(),
                });
                bands.push(strain.iter().zip(&b).map(|(&g, b)| (g, b.lo(), b.hi())).collect());
            }
            let chart = LineChart {
                title: format!("{label}, {title} sweep ({} seeds, 90 % bands)", p.seeds.len()),
                x_label: "shear strain since t_0".into(),
                y_label: label.into(),
                x_scale: Scale::Linear,
                y_scale: Scale::Linear,
                series,
                markers: false,
                bands,
                overlay: Vec::new(),
            };
            let file = format!("s2_{title}_{what}.svg");
            write(dir, &file, &render_svg(&chart, 720, 440)?)?;
            files.push(file);
        }
    }
    if r.regime.len() >= 2 {
        let band = |f: &dyn Fn(&crate::studies::s2::RegimeRow) -> Band| -> Vec<(f64, f64, f64)> {
            r.regime
                .iter()
                .map(|row| (row.rate, f(row).lo(), f(row).hi()))
                .collect()
        };
        let chart = LineChart {
            title: "regime map: plateau Z_b against shear rate".into(),
            x_label: "shear rate (1/s)".into(),
            y_label: "plateau Z_b".into(),
            x_scale: Scale::Log,
            y_scale: Scale::Linear,
            series: vec![Series {
                label: "Z_b (seed mean)".into(),
                points: r.regime.iter().map(|row| (row.rate, row.z.mean)).collect(),
            }],
            markers: false,
            bands: vec![band(&|row| row.z)],
            overlay: vec![Series {
                label: String::new(),
                points: r.regime.iter().map(|row| (row.rate, row.z.mean)).collect(),
            }],
        };
        write(dir, "s2_regime.svg", &render_svg(&chart, 720, 440)?)?;
        files.push("s2_regime.svg".into());
    }
    let mut md = markdown(p, r, &files);
    md.push_str(&pictures.0);
    files.extend(pictures.1);
    write(dir, "s2_study.md", &md)?;
    files.insert(0, "s2_study.md".to_string());
    Ok(files)
}

/// (total, pre-shear) one-thread compute of the runs, each shared pre-shear counted once (s).
fn compute_s(r: &S2Results) -> (f64, f64) {
    let mut states: Vec<(u64, u64, u64)> = Vec::new();
    let (mut wet, mut pre) = (0.0, 0.0);
    for (c, res) in r.cases.iter().zip(&r.results) {
        for s in &res.seeds {
            wet += s.wall_s;
            let key = (c.solid_fraction.to_bits(), c.rate.to_bits(), s.seed);
            if !states.contains(&key) {
                states.push(key);
                pre += s.pre_wall_s;
            }
        }
    }
    (wet + pre, pre)
}

fn pm(b: &Band) -> String {
    format!("{} ± {}", fmt(b.mean), fmt(b.half))
}

fn markdown(p: &S2StudyParams, r: &S2Results, files: &[String]) -> String {
    let mut md = String::new();
    let main_reading = p.reading().label();
    let main: Vec<_> = r.trends.iter().filter(|t| t.reading == main_reading).collect();
    let count = |s: Status| main.iter().filter(|t| t.status == s).count();
    let _ = writeln!(md, "# S2 wet shear-box study\n");
    let _ = writeln!(
        md,
        "Reproduction of the S2 Lees–Edwards shear-box sweeps (S2 §3.1, Figs. 5–7) with granflow's embedded wet \
         DEM: Mikami capillary bridges, Mohan model-C filling (S2 eq. 7–9, t_ref with r_eff = 2 r_i r_j/(r_i + \
         r_j)), Lian rupture at (1 + θ/2) V_b^(1/3), liquid returned 50/50 at rupture.\n\n**Result: {} of {} \
         trends hold beyond their 90 % bands, {} fail, {} are inconclusive** ({}; {} seeds per case). The runs \
         took {:.0} s of one-thread compute ({:.0} s of it for the shared dry pre-shears), timed when each was \
         computed; this build took {:.0} s of wall time on {} threads (stored runs are reused).\n",
        count(Status::Holds),
        main.len(),
        count(Status::Fails),
        count(Status::Inconclusive),
        main_reading,
        p.seeds.len(),
        compute_s(r).0,
        compute_s(r).1,
        r.wall_s,
        rayon::current_num_threads()
    );
    let _ = writeln!(md, "## Set-up\n");
    let pre: Vec<_> = r.results.iter().flat_map(|c| &c.seeds).map(|s| s.pre).collect();
    let pre_strain = Band::of(&pre.iter().map(|x| x.strain).collect::<Vec<_>>());
    let stationary = pre.iter().filter(|x| x.stationary).count();
    if p.pre_shear {
        let o = &p.pre_shear_options;
        let _ = writeln!(
            md,
            "- **Start (t_0).** Each box (φ, shear rate, seed) is first sheared *dry* from a jittered lattice in \
             chunks of {} strain until two consecutive chunks agree within {:.0} % on the mean collision rate and \
             the mean granular temperature (at least {}, at most {} strain). t_0 is the instant the wetting zone \
             is then applied to that developed flow: every particle inside the slab receives its liquid, and every \
             contact already touching a wet particle becomes a bridge. Time and strain are counted from t_0. Dry \
             strain sheared: {} (seed-mean band over all runs); {} of {} runs reached the tolerance.",
            o.chunk_strain,
            100.0 * o.tolerance,
            o.min_strain,
            o.max_strain,
            pm(&pre_strain),
            stationary,
            pre.len()
        );
    } else {
        let _ = writeln!(
            md,
            "- **Start (t_0).** Wetted at t = 0 on the jittered lattice (no pre-shear)."
        );
    }
    let dt = r.results.first().and_then(|c| c.seeds.first()).map_or(0.0, |s| s.dt);
    let _ = writeln!(
        md,
        "- **Seeds and bands.** Every case runs at seeds {:?} for {} strain units after t_0 ({} samples). Each \
         criterion is a set of checks on per-seed statistics; a check holds when the whole 90 % Student-t band of \
         the seed mean lies on the right side of its threshold, fails when the whole band lies on the wrong side, \
         and is inconclusive otherwise. A trend holds when all its checks hold.\n- **Time step.** Δt = {} × the \
         Rayleigh time (S2 eq. 15) with the {} modulus: Δt = {:.3e} s.",
        p.seeds,
        p.strain,
        p.samples,
        p.base.dt_fraction,
        match p.base.rayleigh_modulus {
            crate::dem::RayleighModulus::Youngs => "Young's",
            crate::dem::RayleighModulus::Shear => "shear (G = E/(2(1 + ν)), as eq. 15 is written)",
        },
        dt
    );
    if let Some((_, phi)) = r.sweeps.iter().find(|(t, m)| t == SOLID_FRACTION && !m.is_empty()) {
        let _ = writeln!(
            md,
            "- **What t_0 holds.** The contacts touching at t_0 are the only ones that can start as bridges:\n\n  | \
             case | coordination number at t_0 | Z_b(t_0) | Z_b at the first sample (strain {}) |\n  |---|---|---|---|",
            fmt(p.strain / p.samples.max(1) as f64)
        );
        for (lab, k) in phi {
            let res = &r.results[*k];
            let b = |f: &dyn Fn(&crate::studies::s2::SeedRun) -> f64| {
                pm(&Band::of(&res.seeds.iter().map(f).collect::<Vec<_>>()))
            };
            let _ = writeln!(
                md,
                "  | {lab} | {} | {} | {} |",
                b(&|s| s.coordination[0]),
                b(&|s| s.z[0]),
                b(&|s| s.z.get(1).copied().unwrap_or(0.0))
            );
        }
        let _ = writeln!(md);
    }
    let bridge = match p.base.liquid.bridge {
        BridgeModel::Mikami(m) => m,
        BridgeModel::None => MikamiBridge::default(),
    };
    let SceneConfig::ShearBox(b) = &p.base.scene else {
        unreachable!("validate() requires a shear-box base scene")
    };
    let (k_n, gamma_star) = hooke_gamma_star(&p.base, p.shear_rate_per_s);
    let _ = writeln!(
        md,
        "- **Stiffness and regime.** Young's modulus {:.3e} Pa (S2 Table 1: 3.45e9 Pa); the Hooke stiffness LIGGGHTS \
         derives from it at the characteristic velocity {} m/s is k_n = {} N/m, so γ* = γ d_p^(3/2)/√(k_n/ρ_p) \
         (S2 eq. 14) = {} at {} 1/s. S2 runs at γ* = 1 (the soft regime, γ* > 0.1), which with this stiffness \
         needs γ = {:.3e} 1/s.",
        p.base.material.youngs_modulus_pa,
        p.base.material.characteristic_velocity_m_s,
        fmt(k_n),
        fmt(gamma_star),
        p.shear_rate_per_s,
        p.shear_rate_per_s / gamma_star,
    );
    let _ = writeln!(
        md,
        "- **Parameters S2 leaves out.** Particle density {} kg/m³ (α-lactose monohydrate); surface tension {} N/m, \
         viscosity {} Pa s (water); contact angle {} rad; c_f = {}; viscous bridge force: {}. Shear rate {} 1/s set \
         directly (S2 gives γ* only); \"higher shear\" = {} × \
         that. Box {} × {} × {} d_p (quasi-2-D). Film: Table 1's h_0/r_eff = 1e-2 contradicts Q_lod (it would give \
         L = 0.03 V_p); eq. 10 is used. The WZ sweep keeps Q_lod × WZ (the total liquid of a one-off wetting; for a \
         source, the liquid the zone holds, not the liquid it adds): Q_lod = {:e} × {} / WZ.\n- \
         **Wetting-zone reading.** {} (the options are the slab normal to x, the shear gradient, or to z, the \
         flow; and a one-off wetting or a zone held at its liquid content).\n",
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
        p.reference_loading,
        p.reference_width_dp,
        main_reading
    );
    let _ = writeln!(
        md,
        "## Trends (model.md §6.4)\n\n| trend | reading | S2 reports | criterion | checks: seed mean ± 90 % half-width | status |\n|---|---|---|---|---|---|"
    );
    for t in &r.trends {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | **{}** |",
            t.id,
            t.reading,
            t.s2,
            t.criterion,
            t.checks.iter().map(|c| c.describe()).collect::<Vec<_>>().join("<br>"),
            t.status.name()
        );
    }
    if !r.regime.is_empty() {
        let _ = writeln!(
            md,
            "\n## Regime map (reference φ, Q_lod, WZ)\n\nPlateau = mean over the last third of the first {} strain \
             units. W_rup = ∫ F_cap ds from contact to the Lian rupture distance for the median bridge; the ratio \
             W_rup / (½ m* (γ d)²) above 1 means collisions cannot pull bridges apart (capillary regime), below 1 \
             the flow breaks them (inertial regime).\n\n| shear rate (1/s) | plateau Z_b | plateau V_bf | median V_b \
             (m³) | W_rup / ½m*(γd)² | rupture speed (m/s) | γ d (m/s) | Z_b above previous rate, equal strain | \
             same, equal time |\n|---|---|---|---|---|---|---|---|---|",
            p.shear_rate_sweep_strain
        );
        for row in &r.regime {
            let _ = writeln!(
                md,
                "| {} | {} | {} | {:.3e} | {} | {:.3} | {:.3} | {} | {} |",
                row.rate,
                pm(&row.z),
                pm(&row.v),
                row.bridge_volume.mean,
                pm(&row.work_ratio),
                row.critical_speed,
                row.shear_speed,
                status_of(&row.rise_from_previous),
                status_of(&row.rise_at_equal_time),
            );
        }
        let _ = writeln!(md, "\n{}", t8_reading(r));
    }
    let _ = writeln!(
        md,
        "\n## Cases\n\n| case | particles | wetted | seeds | steps | wall time, all seeds (s) | Z_b end | V_bf end |\n|---|---|---|---|---|---|---|---|"
    );
    for (c, res) in r.cases.iter().zip(&r.results) {
        let end =
            |f: &dyn Fn(&crate::studies::s2::SeedRun) -> f64| Band::of(&res.seeds.iter().map(f).collect::<Vec<_>>());
        let s0 = res.seeds.first();
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {:.0} | {} | {} |",
            c.name,
            s0.map_or(0, |s| s.particles),
            s0.map_or(0, |s| s.wetted),
            res.seeds.len(),
            s0.map_or(0, |s| s.steps),
            res.seeds.iter().map(|s| s.wall_s).sum::<f64>(),
            pm(&end(&|s| s.z.last().copied().unwrap_or(0.0))),
            pm(&end(&|s| s.v.last().copied().unwrap_or(0.0))),
        );
    }
    let _ = writeln!(md, "\n## Plots\n");
    for f in files {
        let _ = writeln!(md, "![{f}]({f})\n");
    }
    md
}

/// "holds" / "fails" / "inconclusive", or "–" without a check.
fn status_of(c: &Option<Check>) -> String {
    c.as_ref().map_or("–".to_string(), |c| c.status.name().to_string())
}

/// Where S2's T8 statement holds along the regime map and where it reverses, at equal strain and at equal time.
fn t8_reading(r: &S2Results) -> String {
    let one = |equal_time: bool| {
        let mut holds = Vec::new();
        let mut reverses = Vec::new();
        let mut open = Vec::new();
        for w in r.regime.windows(2) {
            let check = if equal_time {
                &w[1].rise_at_equal_time
            } else {
                &w[1].rise_from_previous
            };
            let Some(c) = check else { continue };
            let span = format!(
                "{} → {} 1/s (W_rup/½m*(γd)² {} → {}; {})",
                w[0].rate,
                w[1].rate,
                fmt(w[0].work_ratio.mean),
                fmt(w[1].work_ratio.mean),
                c.describe()
            );
            match c.status {
                Status::Holds => holds.push(span),
                Status::Fails => reverses.push(span),
                Status::Inconclusive => open.push(span),
            }
        }
        let list = |v: &[String]| if v.is_empty() { "none".to_string() } else { v.join("; ") };
        format!(
            "holds beyond the band for {}; reverses for {}; inconclusive for {}",
            list(&holds),
            list(&reverses),
            list(&open)
        )
    };
    format!(
        "**T8 along the map** (\"higher shear raises Z_b\"). At equal strain: {}.\n\nAt equal time (the higher rate \
         has sheared r₂/r₁ times as far; S2's text speaks of shearing time, its axes carry no units): {}.",
        one(false),
        one(true)
    )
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
    for (tag, f, when) in [("start", a, "t_0 (the wetting instant)"), ("end", b, "end")] {
        let [side, front] = shear_box_pictures(f, max, RENDER_WIDTH);
        for (view, p) in [("side", side), ("front", front)] {
            let name = format!("s2_base_{tag}_{view}.png");
            let (w, h) = write_png(&dir.join(&name), &p)?;
            let _ = writeln!(
                md,
                "![{name}]({name})\n\n{when}, {view} view, t = {:.3e} s (step {}; counted from the start of the run, dry pre-shear included), {w} × {h} px; {}\n",
                f.time,
                f.step,
                p.scale_bar_label()
            );
            files.push(name);
        }
    }
    Ok((md, files))
}

/// The Hooke stiffness of two equal base particles as LIGGGHTS derives it from E, ν and the characteristic
/// velocity (the law `dem::setup::shear_rate` uses), and the dimensionless shear rate of S2 eq. 14,
/// γ* = γ d_p^{3/2}/√(k_n/ρ_p), at `rate` (1/s).
fn hooke_gamma_star(base: &DemConfig, rate: f64) -> (f64, f64) {
    let (p, m) = (&base.particles, &base.material);
    let d = p.diameter_m;
    let mass = p.density_kg_m3 * std::f64::consts::PI / 6.0 * d * d * d;
    let y = effective_youngs(m.youngs_modulus_pa, m.youngs_modulus_pa, m.poisson_ratio);
    let k_n = hooke_stiffness(y, 0.25 * d, 0.5 * mass, m.characteristic_velocity_m_s);
    (k_n, rate * d.powf(1.5) / (k_n / p.density_kg_m3).sqrt())
}

#[cfg(test)]
mod tests {
    use super::hooke_gamma_star;

    /// The report's γ* is the inverse of the engine's γ*-to-rate conversion: the S2 preset (γ* = 1, Table 1
    /// stiffness) reads back as γ* = 1, and a 1e4× softer material (k_n ∝ E^{4/5}) at the same rate as 1e4^{2/5}.
    #[test]
    fn gamma_star_reads_back_the_engine_conversion() {
        let mut c = crate::dem::shear_box_dry_s2();
        let rate = crate::dem::setup::shear_rate(&c);
        let (k, g) = hooke_gamma_star(&c, rate);
        assert!((g - 1.0).abs() < 1e-12, "γ* = {g}");
        assert!((5e4..1e5).contains(&k), "k_n = {k:e}");
        c.material.youngs_modulus_pa *= 1e-4;
        let (_, soft) = hooke_gamma_star(&c, rate);
        assert!((soft / 1e4f64.powf(0.4) - 1.0).abs() < 1e-9, "γ* = {soft}");
    }
}
