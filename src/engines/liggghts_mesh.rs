//! The kneading-zone walls as triangle meshes for LIGGGHTS `fix mesh/surface` (issue 19 item 5), in the lab frame
//! at t = 0 (`geometry/mod.rs`: screw k's section at height z is the Erdmenger profile, offset inward by the tip
//! clearance, rotated by θ_k(z) = φ_k + φ(z)).
//!
//! * **Barrel:** the figure-eight outline (`snapshot::surface::barrel_outline`) extruded over the periodic section
//!   [0, L]; no end caps (the section is periodic in z).
//! * **Screws:** each segment's side surface is the section polygon ([`screw_polygon`], refined at the tip
//!   corners to a chord error of [`CHORD_TOLERANCE_M`]) swept
//!   in layers of at most [`MAX_LAYER_M`] and 5° of twist. At every segment face the step between two staggered
//!   discs is a cap: the face of the lower segment, triangulated on a polar grid of [`CAP_RINGS`] rings about the
//!   screw axis (the polygon is star-shaped about it), keeping the triangles whose centroid lies outside the
//!   section of the segment on the other side of the face (the periodic neighbour at z = 0 and L). The exposed
//!   step is thus resolved to one polar cell (≤ 0.6 mm at D = 25 mm); the embedded engine's analytic walls are
//!   exact there.
//! * Small triangles everywhere: LIGGGHTS 3.8 aborts in `RegionNeighborList::hasOverlapWith` ("assertion
//!   failed", no message printed before `MPI_Abort`) when a mesh has triangles large against its bounding box.
//!
//! Facets wind so that their right-hand normal points into the free space (LIGGGHTS ignores the winding; granflow's
//! own STL walls need it, which is how the meshes are checked against the analytic walls in the tests).
use crate::dem::geometry::{TriMesh, TsgGeometry, WALLS};
use crate::dem::snapshot::surface::barrel_outline;
use crate::dem::vec3::Vec3;
use std::fmt::Write as _;

/// Largest distance between a polygon chord and the screw surface it spans (m).
pub const CHORD_TOLERANCE_M: f64 = 2e-6;
/// Shortest polygon edge the refinement makes (m): LIGGGHTS 3.8 refuses triangles whose smallest angle is below
/// its `curvature` (0.256°), and a layer is up to [`MAX_LAYER_M`] tall.
pub const MIN_EDGE_M: f64 = 20e-6;
/// Rays of the starting polygon, refined to [`CHORD_TOLERANCE_M`].
pub const PROFILE_RAYS: usize = 96;

/// Radius of the screw surface (the Erdmenger profile offset inward by the clearance) along the ray at polar
/// angle `phi` of the screw frame, by bisection of s(q) + c = 0 (as `snapshot::surface::screw_polygon`).
fn surface_radius(g: &TsgGeometry, phi: f64) -> f64 {
    let (dx, dy) = (phi.cos(), phi.sin());
    let (mut lo, mut hi) = (0.0, g.profile.outer_radius);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if g.profile.distance(mid * dx, mid * dy).0 + g.clearance < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The screw section polygon (screw frame, counter-clockwise): [`PROFILE_RAYS`] equal angles, each interval
/// bisected until the surface point at its mid-angle lies within [`CHORD_TOLERANCE_M`] of the chord (or the edge
/// is shorter than 2 × [`MIN_EDGE_M`]), which brackets the corners where the tip arcs meet the flanks.
pub fn screw_polygon(g: &TsgGeometry) -> Vec<[f64; 2]> {
    let point = |phi: f64| {
        let r = surface_radius(g, phi);
        [r * phi.cos(), r * phi.sin()]
    };
    fn refine(g: &dyn Fn(f64) -> [f64; 2], a: f64, b: f64, depth: u32, out: &mut Vec<[f64; 2]>) {
        let (pa, pb, m) = (g(a), g(b), 0.5 * (a + b));
        let pm = g(m);
        let (ex, ey) = (pb[0] - pa[0], pb[1] - pa[1]);
        let len = ex.hypot(ey);
        let off = ((pm[0] - pa[0]) * ey - (pm[1] - pa[1]) * ex).abs() / len.max(1e-300);
        if depth < 10 && off > CHORD_TOLERANCE_M && len > 2.0 * MIN_EDGE_M {
            refine(g, a, m, depth + 1, out);
            refine(g, m, b, depth + 1, out);
        } else {
            out.push(pa);
        }
    }
    let mut out = Vec::new();
    let step = std::f64::consts::TAU / PROFILE_RAYS as f64;
    for k in 0..PROFILE_RAYS {
        refine(&point, k as f64 * step, (k + 1) as f64 * step, 0, &mut out);
    }
    out
}

/// Largest axial layer height of the extruded surfaces (m).
pub const MAX_LAYER_M: f64 = 1.25e-3;
/// Rings of the polar grid of a screw-segment face.
pub const CAP_RINGS: usize = 12;

fn rot(p: [f64; 2], th: f64) -> [f64; 2] {
    let (s, c) = th.sin_cos();
    [c * p[0] - s * p[1], s * p[0] + c * p[1]]
}

/// Axial layer positions of [z0, z1] for a sweep turning by `turn` radians.
fn layers(z0: f64, z1: f64, turn: f64) -> Vec<f64> {
    let by_height = ((z1 - z0) / MAX_LAYER_M - 1e-9).ceil();
    let by_angle = (turn.abs() / 5f64.to_radians() - 1e-9).ceil();
    let m = by_height.max(by_angle).max(1.0) as usize;
    (0..=m).map(|q| z0 + (z1 - z0) * q as f64 / m as f64).collect()
}

/// Side quads between consecutive closed rings; `outward` = the normal points away from the ring's inside.
fn sweep(tris: &mut Vec<[Vec3; 3]>, rings: &[(f64, Vec<[f64; 2]>)], outward: bool) {
    for w in rings.windows(2) {
        let ((za, ra), (zb, rb)) = (&w[0], &w[1]);
        let m = ra.len();
        for k in 0..m {
            let k1 = (k + 1) % m;
            let a = Vec3::new(ra[k][0], ra[k][1], *za);
            let b = Vec3::new(ra[k1][0], ra[k1][1], *za);
            let a2 = Vec3::new(rb[k][0], rb[k][1], *zb);
            let b2 = Vec3::new(rb[k1][0], rb[k1][1], *zb);
            if outward {
                tris.push([a, b, b2]);
                tris.push([a, b2, a2]);
            } else {
                tris.push([a, b2, b]);
                tris.push([a, a2, b2]);
            }
        }
    }
}

/// Profile angle of screw `k`'s segment `s` at height `z` (t = 0).
fn angle(g: &TsgGeometry, k: usize, s: usize, z: f64) -> f64 {
    let seg = &g.segments[s];
    g.phases[k] + seg.angle0 + seg.twist * (z - seg.z0)
}

/// Whether the lab point (x, y) lies inside screw `k`'s section of segment `s` at height `z` (t = 0).
fn inside_section(g: &TsgGeometry, k: usize, s: usize, z: f64, x: f64, y: f64) -> bool {
    let c = g.axes[k];
    let q = rot([x - c[0], y - c[1]], -angle(g, k, s, z));
    g.profile.distance(q[0], q[1]).0 + g.clearance < 0.0
}

/// The face of segment `s` at height `z_face` (its top when `top`), minus the section of segment `other` at
/// height `z_other` on the far side of the face.
fn cap(g: &TsgGeometry, k: usize, s: usize, top: bool, z_face: f64, other: usize, z_other: f64) -> Vec<[Vec3; 3]> {
    let poly = screw_polygon(g);
    let c = g.axes[k];
    let th = angle(g, k, s, z_face);
    let m = poly.len();
    let point = |q: usize, j: usize| {
        let f = q as f64 / CAP_RINGS as f64;
        let r = rot([f * poly[j % m][0], f * poly[j % m][1]], th);
        Vec3::new(c[0] + r[0], c[1] + r[1], z_face)
    };
    let mut out = Vec::new();
    for q in 0..CAP_RINGS {
        for j in 0..m {
            let (a, b, b2, a2) = (point(q, j), point(q, j + 1), point(q + 1, j + 1), point(q + 1, j));
            let mut cand = vec![[a, a2, b2]];
            if q > 0 {
                cand.push([a, b2, b]);
            }
            for t in cand {
                let cen = (t[0] + t[1] + t[2]) * (1.0 / 3.0);
                if inside_section(g, k, other, z_other, cen.x, cen.y) {
                    continue;
                }
                // (a, a2, b2) winds with its normal along +z (radial × tangential).
                out.push(if top { t } else { [t[0], t[2], t[1]] });
            }
        }
    }
    out
}

/// The three wall meshes (barrel, screw A, screw B) of the kneading-zone geometry (analytic walls).
pub fn wall_meshes(g: &TsgGeometry) -> [TriMesh; WALLS] {
    let ring = barrel_outline(g);
    let ring = &ring[..ring.len() - 1];
    let mut barrel = Vec::new();
    let zs = layers(0.0, g.length, 0.0);
    let rings: Vec<(f64, Vec<[f64; 2]>)> = zs.iter().map(|&z| (z, ring.to_vec())).collect();
    sweep(&mut barrel, &rings, false);

    let poly = screw_polygon(g);
    let ns = g.segments.len();
    let screw = |k: usize| {
        let c = g.axes[k];
        let mut tris = Vec::new();
        for (s, seg) in g.segments.iter().enumerate() {
            let rings: Vec<(f64, Vec<[f64; 2]>)> = layers(seg.z0, seg.z1, seg.twist * (seg.z1 - seg.z0))
                .into_iter()
                .map(|z| {
                    let th = angle(g, k, s, z);
                    let r = poly
                        .iter()
                        .map(|p| {
                            let q = rot(*p, th);
                            [c[0] + q[0], c[1] + q[1]]
                        })
                        .collect();
                    (z, r)
                })
                .collect();
            sweep(&mut tris, &rings, true);
            // Top face against the next segment (the first one at z = 0 past the periodic end).
            let (next, z_next) = if s + 1 < ns {
                (s + 1, seg.z1)
            } else {
                (0, g.segments[0].z0)
            };
            tris.extend(cap(g, k, s, true, seg.z1, next, z_next));
            let (prev, z_prev) = if s > 0 {
                (s - 1, seg.z0)
            } else {
                (ns - 1, g.segments[ns - 1].z1)
            };
            tris.extend(cap(g, k, s, false, seg.z0, prev, z_prev));
        }
        TriMesh::from_triangles(tris)
    };
    [TriMesh::from_triangles(barrel), screw(0), screw(1)]
}

/// ASCII STL text of a mesh (LIGGGHTS 3.8 reads ASCII STL), coordinates with 17 significant digits.
pub fn ascii_stl(m: &TriMesh, name: &str) -> String {
    let mut s = String::with_capacity(m.tris.len() * 260);
    let _ = writeln!(s, "solid {name}");
    for t in &m.tris {
        let n = (t[1] - t[0]).cross(t[2] - t[0]);
        let l = n.norm();
        let n = if l > 0.0 { n * (1.0 / l) } else { Vec3::ZERO };
        let _ = writeln!(s, "facet normal {:e} {:e} {:e}\nouter loop", n.x, n.y, n.z);
        for v in t {
            let _ = writeln!(s, "vertex {:.17e} {:.17e} {:.17e}", v.x, v.y, v.z);
        }
        let _ = writeln!(s, "endloop\nendfacet");
    }
    let _ = writeln!(s, "endsolid {name}");
    s
}
