//! Pictures of a `dem` stage run (Issue 12): the [`FrameObserver`] that writes ParaView snapshots (`snapshots/`:
//! `particles_<step>.vtp`, `bridges_<step>.vtp`, `walls.vtp` or `walls_<step>.vtp` for moving screws, and one
//! `.pvd` collection per kind) and the start/end PNG renders (`renders/`, with `renders.md` stating what each
//! picture shows and its colour range). Every file is written atomically; observing only reads the world, so
//! the trajectory (and the collision events) is the same with or without pictures.
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::ReportError;
use super::render::{Disc, Picture, box_views, write_png};
use crate::core::atomic::write_atomic;
use crate::dem::snapshot::{Frame, FrameObserver, Scheduler, SnapshotSchedule, surface, vtk};
use crate::dem::world::World;

/// Sub-directory of the stage output holding the VTK snapshots.
pub const SNAPSHOT_DIR: &str = "snapshots";
/// Sub-directory of the stage output holding the PNG renders.
pub const RENDER_DIR: &str = "renders";
/// Width of the rendered pictures (px).
pub const RENDER_WIDTH: u32 = 800;

fn write(path: &Path, bytes: &[u8]) -> Result<(), ReportError> {
    write_atomic(path, bytes).map_err(|source| ReportError::Fs {
        path: path.to_path_buf(),
        action: "write",
        source,
    })
}

fn create_dir(path: &Path) -> Result<(), ReportError> {
    std::fs::create_dir_all(path).map_err(|source| ReportError::Fs {
        path: path.to_path_buf(),
        action: "create",
        source,
    })
}

/// A captured state for a render: the frame and, for the kneading zone, the cross-section outline.
#[derive(Debug, Clone)]
pub struct RenderFrame {
    pub frame: Frame,
    /// (outline polylines in x–y, section height z_c) for the kneading zone; `None` for the shear box.
    pub section: Option<(Vec<Vec<[f64; 2]>>, f64)>,
}

impl RenderFrame {
    pub fn capture(w: &World) -> Self {
        let frame = Frame::capture(w);
        let section = w.walls.as_deref().map(|ws| {
            let z = 0.5 * ws.geometry.length;
            (surface::section_outline(&ws.geometry, z, w.time), z)
        });
        Self { frame, section }
    }
}

/// Writes snapshots on the schedule and keeps the start/end states for renders.
pub struct PictureWriter {
    dir: PathBuf,
    scheduler: Scheduler,
    snapshot_due: bool,
    renders: bool,
    moving_walls: bool,
    particles: Vec<(f64, String)>,
    bridges: Vec<(f64, String)>,
    walls: Vec<(f64, String)>,
    /// Files written, relative to the stage output directory.
    pub files: Vec<String>,
    pub start: Option<RenderFrame>,
    pub end: Option<RenderFrame>,
}

impl PictureWriter {
    /// A writer for the run of `cfg` into the stage directory `dir`; `None` when neither snapshots nor renders
    /// are asked for.
    pub fn new(cfg: &crate::dem::DemConfig, dir: &Path) -> Result<Option<Self>, ReportError> {
        if cfg.snapshots == SnapshotSchedule::None && !cfg.renders {
            return Ok(None);
        }
        if cfg.snapshots != SnapshotSchedule::None {
            create_dir(&dir.join(SNAPSHOT_DIR))?;
        }
        Ok(Some(Self {
            dir: dir.to_path_buf(),
            scheduler: Scheduler::new(&cfg.snapshots),
            snapshot_due: false,
            renders: cfg.renders,
            moving_walls: cfg.scene.walls_move(),
            particles: vec![],
            bridges: vec![],
            walls: vec![],
            files: vec![],
            start: None,
            end: None,
        }))
    }

    fn put(&mut self, name: String, text: &str) -> Result<(), ReportError> {
        write(&self.dir.join(SNAPSHOT_DIR).join(&name), text.as_bytes())?;
        self.files.push(format!("{SNAPSHOT_DIR}/{name}"));
        Ok(())
    }

    fn snapshot(&mut self, w: &World) -> Result<(), ReportError> {
        let f = Frame::capture(w);
        let (step, t) = (f.step, f.time);
        let name = format!("particles_{step:010}.vtp");
        self.put(name.clone(), &vtk::particles(&f).to_xml())?;
        self.particles.push((t, name));
        let name = format!("bridges_{step:010}.vtp");
        self.put(name.clone(), &vtk::bridges(&f).to_xml())?;
        self.bridges.push((t, name));
        if self.moving_walls || self.walls.is_empty() {
            let name = if self.moving_walls {
                format!("walls_{step:010}.vtp")
            } else {
                "walls.vtp".to_string()
            };
            self.put(name.clone(), &surface::walls(w).to_xml())?;
            self.walls.push((t, name));
        }
        Ok(())
    }

    /// Writes the `.pvd` collections and the renders; returns every file written (relative paths).
    pub fn finish(mut self) -> Result<Vec<String>, ReportError> {
        if !self.particles.is_empty() {
            for (kind, list) in [
                ("particles", self.particles.clone()),
                ("bridges", self.bridges.clone()),
                ("walls", self.walls.clone()),
            ] {
                self.put(format!("{kind}.pvd"), &vtk::collection(&list))?;
            }
        }
        if self.renders
            && let (Some(a), Some(b)) = (self.start.take(), self.end.take())
        {
            let rdir = self.dir.join(RENDER_DIR);
            create_dir(&rdir)?;
            for f in render_pair(&rdir, &a, &b)? {
                self.files.push(format!("{RENDER_DIR}/{f}"));
            }
        }
        Ok(self.files)
    }
}

impl FrameObserver for PictureWriter {
    type Error = ReportError;
    fn wants(&mut self, step: u64, time: f64, dt: f64, last: bool) -> bool {
        self.snapshot_due = self.scheduler.due(step, time, dt, last);
        self.snapshot_due || (self.renders && (step == 0 || last))
    }
    fn observe(&mut self, w: &World) -> Result<(), ReportError> {
        if self.snapshot_due {
            self.snapshot(w)?;
        }
        if self.renders {
            if self.start.is_none() {
                self.start = Some(RenderFrame::capture(w));
            } else {
                self.end = Some(RenderFrame::capture(w));
            }
        }
        Ok(())
    }
}

/// Largest value of `f` over both frames (for a shared colour range).
fn max_of(a: &Frame, b: &Frame, f: impl Fn(&Frame) -> &Vec<f64>) -> f64 {
    f(a).iter().chain(f(b)).copied().fold(0.0, f64::max)
}

/// Side and front views of a shear-box frame coloured by surface liquid in `[0, max_liquid]`.
pub fn shear_box_pictures(f: &Frame, max_liquid: f64, width: u32) -> [Picture; 2] {
    box_views(&f.x, &f.radius, &f.liquid, f.box_length, (0.0, max_liquid), width)
}

/// Cross-section of a kneading-zone frame: particles with |z − z_c| < one largest diameter (periodic in z),
/// viewed along −z, coloured by bridge liquid Σ ½ V_b in `[0, max]`, with the section outline at z_c.
pub fn section_picture(rf: &RenderFrame, max: f64, width: u32) -> Option<Picture> {
    let (outline, zc) = rf.section.as_ref()?;
    let f = &rf.frame;
    let half = 2.0 * f.radius.iter().copied().fold(0.0, f64::max);
    let lz = f.box_length[2];
    let discs = (0..f.len())
        .filter_map(|i| {
            let mut dz = (f.x[i][2] - zc).rem_euclid(lz);
            if dz > 0.5 * lz {
                dz -= lz;
            }
            (dz.abs() < half).then_some(Disc {
                u: f.x[i][0],
                v: f.x[i][1],
                depth: half - dz,
                radius: f.radius[i],
                value: f.bridge_liquid[i],
            })
        })
        .collect();
    let pts = outline.iter().flatten();
    let (mut b, pad) = (
        [f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY],
        half,
    );
    for p in pts {
        b = [b[0].min(p[0]), b[1].max(p[0]), b[2].min(p[1]), b[3].max(p[1])];
    }
    if !b.iter().all(|x| x.is_finite()) {
        return None;
    }
    Some(Picture {
        width,
        bounds: [b[0] - pad, b[1] + pad, b[2] - pad, b[3] + pad],
        discs,
        outlines: outline.clone(),
        value_range: (0.0, max),
    })
}

/// Renders start and end into `dir` (PNG files plus `renders.md`); returns the file names.
pub fn render_pair(dir: &Path, a: &RenderFrame, b: &RenderFrame) -> Result<Vec<String>, ReportError> {
    let mut files = vec![];
    let mut md = String::from("# Renders\n\n");
    let mut png = |name: String, p: &Picture, caption: String, md: &mut String| -> Result<(), ReportError> {
        let (w, h) = write_png(&dir.join(&name), p)?;
        let bar = p.scale_bar_label();
        let _ = writeln!(md, "![{name}]({name})\n\n{caption} ({w} × {h} px; {bar}).\n");
        files.push(name);
        Ok(())
    };
    if a.section.is_some() {
        let max = max_of(&a.frame, &b.frame, |f| &f.bridge_liquid);
        for (tag, rf) in [("start", a), ("end", b)] {
            if let Some(p) = section_picture(rf, max, RENDER_WIDTH) {
                let z = rf.section.as_ref().map_or(0.0, |s| s.1);
                let caption = format!(
                    "Kneading-zone cross-section at z = {z:.4e} m (slab ±2 r_max, viewed along −z), t = {:.4e} s \
                     (step {}): barrel and screw outline in black, particles coloured by bridge liquid Σ ½ V_b \
                     on viridis from 0 (dark purple) to {max:.3e} m³ (yellow){}",
                    rf.frame.time,
                    rf.frame.step,
                    if max > 0.0 {
                        ""
                    } else {
                        "; dry run: every particle at 0"
                    }
                );
                png(format!("{tag}_section.png"), &p, caption, &mut md)?;
            }
        }
    } else {
        let max = max_of(&a.frame, &b.frame, |f| &f.liquid);
        for (tag, rf) in [("start", a), ("end", b)] {
            let [side, front] = shear_box_pictures(&rf.frame, max, RENDER_WIDTH);
            for (view, p, what) in [("side", side, "side view x–y"), ("front", front, "front view z–y")] {
                let caption = format!(
                    "Shear box, {what}, t = {:.4e} s (step {}), {} particles: surface liquid L on viridis from 0 \
                     (dark purple) to {max:.3e} m³ (yellow), drawn back to front",
                    rf.frame.time,
                    rf.frame.step,
                    rf.frame.len()
                );
                png(format!("{tag}_{view}.png"), &p, caption, &mut md)?;
            }
        }
    }
    write(&dir.join("renders.md"), md.as_bytes())?;
    files.insert(0, "renders.md".to_string());
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::{BridgeModel, DemConfig, MikamiBridge, RunLength, SceneConfig, ShearRate, WettingZone};

    /// 10 × 4 × 10 d_p wet box (φ = 0.4, ~300 particles, 2 m/s noise), 4 d_p wetting slab, 200 steps.
    fn tiny(snapshots: SnapshotSchedule, renders: bool) -> DemConfig {
        let mut c = DemConfig {
            snapshots,
            renders,
            run: RunLength::Steps { steps: 200 },
            output_interval_s: 1e-5,
            ..Default::default()
        };
        let SceneConfig::ShearBox(b) = &mut c.scene else {
            unreachable!("shear box")
        };
        (b.length_x_dp, b.length_y_dp, b.length_z_dp) = (10.0, 4.0, 10.0);
        b.shear = ShearRate::Rate { per_s: 1000.0 };
        b.initial_noise_m_s = 2.0;
        c.liquid.bridge = BridgeModel::Mikami(MikamiBridge::default());
        c.liquid.wetting_zone = WettingZone::Slab {
            axis: 0,
            width_dp: 4.0,
            liquid_loading: 7.5e-3,
            supply: Default::default(),
        };
        c
    }

    fn events(dir: &Path) -> crate::io::TableData {
        crate::io::read_table(&dir.join("collision_events.parquet"), &crate::events::COLLISION_EVENTS).unwrap()
    }

    #[test]
    fn stage_snapshots_and_renders_leave_events_bit_identical() {
        let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
        let plain = tiny(SnapshotSchedule::None, false);
        let pics = tiny(SnapshotSchedule::EverySteps { steps: 50 }, true);
        let t = std::time::Instant::now();
        let oa = crate::pipeline::stages::dem::run_into(&plain, a.path(), "k", &|_| {}).unwrap();
        let ob = crate::pipeline::stages::dem::run_into(&pics, b.path(), "k", &|_| {}).unwrap();
        eprintln!("two runs in {:.2} s", t.elapsed().as_secs_f64());
        assert!(oa.files.is_empty());
        let (ea, eb) = (events(a.path()), events(b.path()));
        assert!(ea.rows() > 50, "{} events", ea.rows());
        assert_eq!(ea.columns, eb.columns, "events bit-identical with pictures on");
        assert_eq!(oa.stats["run"]["events"], ob.stats["run"]["events"]);
        // 5 snapshots (steps 0, 50, 100, 150, 200) × (particles, bridges) + walls.vtp + 3 pvd; 4 PNG + renders.md.
        let snaps: Vec<&String> = ob.files.iter().filter(|f| f.starts_with("snapshots/")).collect();
        assert_eq!(snaps.len(), 5 * 2 + 1 + 3, "{snaps:?}");
        let pvd = std::fs::read_to_string(b.path().join("snapshots/particles.pvd")).unwrap();
        let doc = roxmltree::Document::parse(&pvd).unwrap();
        let listed: Vec<&str> = doc
            .descendants()
            .filter(|n| n.has_tag_name("DataSet"))
            .filter_map(|n| n.attribute("file"))
            .collect();
        let on_disk: Vec<String> = snaps
            .iter()
            .filter(|f| f.contains("particles_"))
            .map(|f| f.trim_start_matches("snapshots/").to_string())
            .collect();
        assert_eq!(listed, on_disk, "the pvd lists every particle snapshot in order");
        for f in &ob.files {
            assert!(b.path().join(f).is_file(), "{f} listed but missing");
        }
        let walls = std::fs::read_to_string(b.path().join("snapshots/walls.vtp")).unwrap();
        roxmltree::Document::parse(&walls).unwrap();
        // Renders: PNGs decode with the layout's size and show particles in several colours.
        for name in ["start_side", "end_side", "start_front", "end_front"] {
            let img = image::open(b.path().join(format!("renders/{name}.png")))
                .unwrap()
                .to_rgb8();
            assert_eq!(img.width(), RENDER_WIDTH);
            let distinct: std::collections::BTreeSet<[u8; 3]> = img.pixels().map(|p| p.0).collect();
            let white = img.pixels().filter(|p| p.0 == [255, 255, 255]).count();
            let total = (img.width() * img.height()) as usize;
            let dry = crate::report::render::viridis(0.0);
            let dry_px = img.pixels().filter(|p| p.0 == [dry.0, dry.1, dry.2]).count();
            eprintln!(
                "{name}: {}x{}, {} colours, {:.1} % background, {dry_px} dry pixels",
                img.width(),
                img.height(),
                distinct.len(),
                100.0 * white as f64 / total as f64
            );
            assert!(distinct.len() > 20 && white < total * 3 / 4 && dry_px > total / 20);
            if name == "start_side" {
                // Upper fifth of viridis (from (122, 209, 81) to (253, 231, 37)): green ≥ 200, blue ≤ 90. The
                // colour range ends at the largest L of start and end (a rupture can return more than L₀).
                let wet_px = img.pixels().filter(|p| p.0[1] >= 200 && p.0[2] <= 90).count();
                eprintln!("start_side: {wet_px} wet pixels");
                assert!(wet_px > total / 50, "wetting slab visible at the start: {wet_px} px");
            }
            if let Ok(dir) = std::env::var("GRANFLOW_PICTURES_DIR") {
                std::fs::create_dir_all(&dir).unwrap();
                std::fs::copy(
                    b.path().join(format!("renders/{name}.png")),
                    Path::new(&dir).join(format!("shear_box_{name}.png")),
                )
                .unwrap();
            }
        }
        let md = std::fs::read_to_string(b.path().join("renders/renders.md")).unwrap();
        assert_eq!(md.matches(".png)").count(), 4);
    }

    #[test]
    fn kneading_section_render_shows_outline_and_particles() {
        let doc: toml::Value = toml::from_str(include_str!("../../pipelines/tsg_kneading.toml")).unwrap();
        let mut c: DemConfig = doc["stages"]["dem"]["params"].clone().try_into().unwrap();
        c.validate().unwrap();
        assert!(c.renders && c.snapshots == SnapshotSchedule::EverySteps { steps: 10000 });
        if let SceneConfig::KneadingZone(k) = &mut c.scene {
            k.solid_fraction = 0.15;
        }
        let w = crate::dem::setup::build(&c, &mut crate::events::NullSink::default())
            .unwrap()
            .world;
        let rf = RenderFrame::capture(&w);
        let p = section_picture(&rf, 0.0, RENDER_WIDTH).unwrap();
        let n = p.discs.len();
        assert!(n > 20, "{n} particles in the slab");
        assert_eq!(p.outlines.len(), 3, "barrel and two screws");
        let dir = tempfile::tempdir().unwrap();
        let files = render_pair(dir.path(), &rf, &rf).unwrap();
        assert_eq!(files, ["renders.md", "start_section.png", "end_section.png"]);
        let img = image::open(dir.path().join("start_section.png")).unwrap().to_rgb8();
        if let Ok(d) = std::env::var("GRANFLOW_PICTURES_DIR") {
            std::fs::copy(
                dir.path().join("start_section.png"),
                Path::new(&d).join("kneading_section.png"),
            )
            .unwrap();
        }
        // Pixels of the plot area (the top and bottom margins hold the numbers).
        let (top, bottom) = p.margins();
        let total = (img.width() * (img.height() - top - bottom)) as usize;
        let black = img.pixels().filter(|q| q.0 == [0, 0, 0]).count();
        let dry = crate::report::render::viridis(0.0);
        let dry_px = img.pixels().filter(|q| q.0 == [dry.0, dry.1, dry.2]).count();
        eprintln!(
            "section: {}x{}, {n} particles, {black} outline px, {dry_px} particle px",
            img.width(),
            img.height()
        );
        assert_eq!(img.width(), RENDER_WIDTH);
        assert!(black > 2000 && dry_px > total / 20, "{dry_px} of {total}");
        let md = std::fs::read_to_string(dir.path().join("renders.md")).unwrap();
        assert!(md.contains("dry run"));
    }
}
