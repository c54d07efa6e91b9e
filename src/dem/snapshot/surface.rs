//! Wall geometry for pictures: the `walls_<step>.vtp` surface of a scene and the outline of a kneading-zone
//! cross-section.
//!
//! * Shear box: the 12 edges of the periodic box as line cells.
//! * Kneading zone, analytic walls: the figure-eight barrel extruded over the section length, and each screw
//!   segment as its cross-section polygon extruded (discs) or swept in angular slices of ≤ 5° (conveying flights),
//!   with end caps. The screw polygon is the Erdmenger profile offset inward by the tip clearance c, found along
//!   each ray by bisection of s(q) + c = 0 (s the profile's signed distance, geometry/profile.rs); a screw at
//!   height z and time t is rotated by θ = ω t + φ_k + φ(z) (geometry/mod.rs).
//! * STL walls: their triangles, the screws rotated by ω t about their axes (the body frame of `query_mesh`).
//!
//! Cell array `wall`: 0 barrel, 1 screw A, 2 screw B (-1 for the shear-box outline).
use super::vtk::{CellKind, DataArray, PolyData};
use crate::dem::geometry::{TsgGeometry, WALLS};
use crate::dem::vec3::Vec3;
use crate::dem::world::World;

/// Vertices of the screw cross-section polygon (screw frame, counter-clockwise).
pub const PROFILE_VERTICES: usize = 96;
/// Vertices per bore arc of the barrel outline.
pub const BARREL_VERTICES: usize = 96;

fn rot(x: f64, y: f64, th: f64) -> [f64; 2] {
    let (s, c) = th.sin_cos();
    [c * x - s * y, s * x + c * y]
}

/// The screw surface polygon in the screw frame: radius along each ray where s + c = 0.
pub fn screw_polygon(g: &TsgGeometry) -> Vec<[f64; 2]> {
    (0..PROFILE_VERTICES)
        .map(|k| {
            let phi = std::f64::consts::TAU * k as f64 / PROFILE_VERTICES as f64;
            let (dx, dy) = (phi.cos(), phi.sin());
            let (mut lo, mut hi) = (0.0, g.profile.outer_radius);
            for _ in 0..50 {
                let mid = 0.5 * (lo + hi);
                if g.profile.distance(mid * dx, mid * dy).0 + g.clearance < 0.0 {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            let r = 0.5 * (lo + hi);
            [r * dx, r * dy]
        })
        .collect()
}

/// Closed figure-eight outline of the barrel (lab x, y), counter-clockwise, first point = last point.
pub fn barrel_outline(g: &TsgGeometry) -> Vec<[f64; 2]> {
    let b = &g.barrel;
    let [c0, c1] = b.axes;
    let half = 0.5 * (c1[0] - c0[0]);
    let t = (b.radius * b.radius - half * half).max(0.0).sqrt().atan2(half);
    let mut out = Vec::with_capacity(2 * BARREL_VERTICES + 1);
    let arc = |c: [f64; 2], a0: f64, a1: f64, out: &mut Vec<[f64; 2]>| {
        for k in 0..BARREL_VERTICES {
            let a = a0 + (a1 - a0) * k as f64 / BARREL_VERTICES as f64;
            out.push([c[0] + b.radius * a.cos(), c[1] + b.radius * a.sin()]);
        }
    };
    let pi = std::f64::consts::PI;
    arc(c0, t, std::f64::consts::TAU - t, &mut out);
    arc(c1, -(pi - t), pi - t, &mut out);
    out.push(out[0]);
    out
}

/// Rotation angle of screw `k` (0 = A) at height `z` and time `t`.
pub fn screw_angle(g: &TsgGeometry, k: usize, z: f64, t: f64) -> f64 {
    let z = z.rem_euclid(g.length);
    let s = g
        .segments
        .iter()
        .find(|s| z < s.z1)
        .or(g.segments.last())
        .copied()
        .unwrap_or(crate::dem::geometry::Segment {
            z0: 0.0,
            z1: g.length,
            angle0: 0.0,
            twist: 0.0,
            element: 0,
        });
    g.omega * t + g.phases[k] + s.angle0 + s.twist * (z.clamp(s.z0, s.z1) - s.z0)
}

/// Outline polylines of the cross-section at height `z`, time `t` (lab x, y): the barrel and both screws for
/// analytic walls, the plane cuts of the triangles (segments) for STL walls.
pub fn section_outline(g: &TsgGeometry, z: f64, t: f64) -> Vec<Vec<[f64; 2]>> {
    if let Some(m) = &g.meshes {
        let mut out = Vec::new();
        for (w, mesh) in m.iter().enumerate() {
            for tri in &mesh.tris {
                let tri = tri.map(|p| mesh_to_lab(g, w, p, t));
                if let Some(seg) = plane_cut(&tri, z) {
                    out.push(seg.to_vec());
                }
            }
        }
        return out;
    }
    let poly = screw_polygon(g);
    let mut out = vec![barrel_outline(g)];
    for k in 0..2 {
        let th = screw_angle(g, k, z, t);
        let c = g.axes[k];
        let mut ring: Vec<[f64; 2]> = poly
            .iter()
            .map(|q| {
                let r = rot(q[0], q[1], th);
                [c[0] + r[0], c[1] + r[1]]
            })
            .collect();
        ring.push(ring[0]);
        out.push(ring);
    }
    out
}

fn mesh_to_lab(g: &TsgGeometry, w: usize, p: Vec3, t: f64) -> Vec3 {
    if w == 0 {
        return p;
    }
    let c = g.axes[w - 1];
    let r = rot(p.x - c[0], p.y - c[1], g.omega * t);
    Vec3::new(c[0] + r[0], c[1] + r[1], p.z)
}

/// Segment where the plane z = `z` cuts triangle `tri` (x, y), if it does.
fn plane_cut(tri: &[Vec3; 3], z: f64) -> Option<[[f64; 2]; 2]> {
    let mut pts = Vec::with_capacity(2);
    for k in 0..3 {
        let (a, b) = (tri[k], tri[(k + 1) % 3]);
        let (da, db) = (a.z - z, b.z - z);
        if (da < 0.0) != (db < 0.0) {
            let s = da / (da - db);
            pts.push([a.x + s * (b.x - a.x), a.y + s * (b.y - a.y)]);
        }
    }
    (pts.len() == 2).then(|| [pts[0], pts[1]])
}

/// The wall surface of the world's scene at its current time.
pub fn walls(w: &World) -> PolyData {
    let Some(ws) = w.walls.as_deref() else {
        return box_outline(w.bx.length.to_array(), w.time);
    };
    let g = &ws.geometry;
    let mut pd = PolyData {
        time: w.time,
        points: vec![],
        kind: CellKind::Polys,
        cells: vec![],
        point_data: vec![],
        cell_data: vec![],
    };
    let mut wall_id: Vec<i64> = Vec::new();
    if let Some(m) = &g.meshes {
        for (k, mesh) in m.iter().enumerate().take(WALLS) {
            for tri in &mesh.tris {
                let base = pd.points.len();
                pd.points.extend(tri.map(|p| mesh_to_lab(g, k, p, w.time).to_array()));
                pd.cells.push(vec![base, base + 1, base + 2]);
                wall_id.push(k as i64);
            }
        }
    } else {
        let ring = barrel_outline(g);
        let ring = &ring[..ring.len() - 1];
        extrude(
            &mut pd,
            &mut wall_id,
            0,
            &[(0.0, ring.to_vec()), (g.length, ring.to_vec())],
            false,
        );
        let poly = screw_polygon(g);
        for k in 0..2 {
            let c = g.axes[k];
            for s in &g.segments {
                let turns = (s.twist * (s.z1 - s.z0)).abs() / 5f64.to_radians();
                let slices = (turns - 1e-9).ceil().max(1.0) as usize;
                let layers: Vec<(f64, Vec<[f64; 2]>)> = (0..=slices)
                    .map(|q| {
                        let z = s.z0 + (s.z1 - s.z0) * q as f64 / slices as f64;
                        let th = g.omega * w.time + g.phases[k] + s.angle0 + s.twist * (z - s.z0);
                        let ring = poly
                            .iter()
                            .map(|p| {
                                let r = rot(p[0], p[1], th);
                                [c[0] + r[0], c[1] + r[1]]
                            })
                            .collect();
                        (z, ring)
                    })
                    .collect();
                extrude(&mut pd, &mut wall_id, k as i64 + 1, &layers, true);
            }
        }
    }
    pd.cell_data.push(DataArray::int("wall", wall_id));
    pd
}

/// Side quads between consecutive closed rings (and the two end caps when `caps`).
fn extrude(pd: &mut PolyData, wall_id: &mut Vec<i64>, wall: i64, layers: &[(f64, Vec<[f64; 2]>)], caps: bool) {
    let base = pd.points.len();
    let m = layers.first().map_or(0, |l| l.1.len());
    for (z, ring) in layers {
        pd.points.extend(ring.iter().map(|p| [p[0], p[1], *z]));
    }
    for l in 0..layers.len().saturating_sub(1) {
        for k in 0..m {
            let (a, b) = (base + l * m + k, base + l * m + (k + 1) % m);
            pd.cells.push(vec![a, b, b + m, a + m]);
            wall_id.push(wall);
        }
    }
    if caps && m > 2 && layers.len() > 1 {
        pd.cells.push((0..m).rev().map(|k| base + k).collect());
        let top = base + (layers.len() - 1) * m;
        pd.cells.push((0..m).map(|k| top + k).collect());
        wall_id.extend([wall, wall]);
    }
}

/// The 12 edges of the box [0, L] as line cells.
pub fn box_outline(l: [f64; 3], time: f64) -> PolyData {
    let points: Vec<[f64; 3]> = (0..8)
        .map(|c| {
            [
                if c & 1 == 1 { l[0] } else { 0.0 },
                if c & 2 == 2 { l[1] } else { 0.0 },
                if c & 4 == 4 { l[2] } else { 0.0 },
            ]
        })
        .collect();
    let mut cells = Vec::new();
    for a in 0..8usize {
        for bit in [1usize, 2, 4] {
            if a & bit == 0 {
                cells.push(vec![a, a | bit]);
            }
        }
    }
    PolyData {
        time,
        points,
        kind: CellKind::Lines,
        cell_data: vec![DataArray::int("wall", vec![-1; cells.len()])],
        cells,
        point_data: vec![],
    }
}
