//! Start/end pictures of the S2 study's base case (like S2 figs. 2 and 4: the wetting zone at the start and the
//! liquid spread into bridges at the end): side (x–y) and front (z–y) views coloured by surface liquid, one
//! shared colour range, rendered with [`crate::report::render`].
use std::fmt::Write as _;
use std::path::Path;

use super::Case;
use crate::dem::snapshot::StartEnd;
use crate::pipeline::error::StageError;
use crate::pipeline::stages::dem_pictures::{RENDER_WIDTH, shear_box_pictures};
use crate::report::render::write_png;

/// Writes `s2_base_{start,end}_{side,front}.png` into `dir`; returns the Markdown section and the file names
/// (nothing when the base case was not captured).
pub fn base_pictures(dir: &Path, case: Option<&Case>, frames: &StartEnd) -> Result<(String, Vec<String>), StageError> {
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
