//! Twin-screw granulator geometry (Issue 6; S2 §2.3.2): a figure-eight barrel (two intersecting cylinders of
//! radius R_b with axes a apart) and two co-rotating self-wiping bilobal screws built from kneading discs and
//! helical conveying elements, as exact (or documented first-order) signed distances, plus STL surfaces.
//!
//! Frame: screw axes parallel to z at (x_c ∓ a/2, y_c); the section is periodic in z with length L = Σ element
//! lengths. Screw k's cross-section at height z and time t is the Erdmenger profile ([`profile`]) rotated by
//! θ_k(z, t) = ω t + φ_k + φ(z), φ_A = 0, φ_B = π/2 (self-wiping phase for n = 2), φ(z) the element angle: disc
//! j of a kneading block sits at φ₀ − j·stagger; a conveying element twists as φ₀ − 2π (z − z₀)/pitch (both
//! convey toward +z for ω > 0). Walls: 0 barrel, 1 screw A, 2 screw B. Every query returns the distance from a
//! point in the free space to the wall surface, the unit normal pointing from the wall into the free space, the
//! surface point and the wall velocity there, ω ẑ × (x_s − c_k) for the screws (0 for the barrel).
//!
//! Kneading discs are exact capped extrusions; the union of the discs is the minimum of their distances (exact
//! outside the solid). For the helical conveying flights the cross-section distance s(q) is corrected to first
//! order by the gradient of f(x, y, z) = s(R(−θ(z)) (x, y)): d ≈ f/|∇f|, ∂f/∂z = (dθ/dz) ∇s · (q_y, −q_x); this
//! is exact on the surface and accurate to O(d²κ) within the contact range (d ≤ one particle radius).
pub mod barrel;
pub mod config;
pub mod profile;
pub mod stl;

pub use barrel::Barrel;
pub use config::{KneadingZoneConfig, ScrewElement, WallSource};
pub use profile::BilobalProfile;
pub use stl::TriMesh;

use super::vec3::Vec3;
use crate::events::ElementKind;

/// Number of walls of the kneading zone (barrel, screw A, screw B).
pub const WALLS: usize = 3;

/// Result of a wall query.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfacePoint {
    /// Distance from the query point to the surface, positive in the free space (m).
    pub distance: f64,
    /// Unit normal from the wall into the free space.
    pub normal: Vec3,
    /// Closest surface point (m), lab frame.
    pub point: Vec3,
    /// Wall velocity at `point` (m/s).
    pub velocity: Vec3,
}

/// An axial piece of one screw with a single angle law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    pub z0: f64,
    pub z1: f64,
    /// Profile angle at z0 (rad).
    pub angle0: f64,
    /// dθ/dz (rad/m): 0 for discs.
    pub twist: f64,
    pub element: usize,
}

/// One element's axial span and type.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ElementSpan {
    pub z0: f64,
    pub z1: f64,
    pub kind: ElementKind,
}

/// √(x² + y²) by a plain square root. libm's `hypot` (overflow-safe and correctly rounded since glibc 2.35) took
/// 41 % of a kneading-zone run's time in the wall queries; lengths here are of order metres to micrometres, far
/// from overflow, and the plain form is within an ulp.
#[inline]
pub(crate) fn len2(x: f64, y: f64) -> f64 {
    (x * x + y * y).sqrt()
}

fn rot(x: f64, y: f64, th: f64) -> (f64, f64) {
    let (s, c) = th.sin_cos();
    (c * x - s * y, s * x + c * y)
}

/// The full kneading-zone geometry.
#[derive(Debug, Clone)]
pub struct TsgGeometry {
    pub barrel: Barrel,
    pub profile: BilobalProfile,
    /// Tip clearance c = R_b − D/2: the screw surface is the profile offset inward by c.
    pub clearance: f64,
    /// Screw axes (x, y).
    pub axes: [[f64; 2]; 2],
    pub phases: [f64; 2],
    pub omega: f64,
    pub length: f64,
    pub segments: Vec<Segment>,
    pub elements: Vec<ElementSpan>,
    /// STL surfaces replacing the analytic walls (same wall order).
    pub meshes: Option<Box<[TriMesh; WALLS]>>,
}

impl TsgGeometry {
    /// Builds the analytic geometry with the barrel centre at `centre`; `None` if the profile is impossible
    /// (validated beforehand by [`KneadingZoneConfig::validate_into`]).
    pub fn new(c: &KneadingZoneConfig, centre: [f64; 2]) -> Option<Self> {
        let a = c.centre_distance_m;
        let profile = BilobalProfile::new(c.barrel_radius_m, a)?;
        let axes = [[centre[0] - 0.5 * a, centre[1]], [centre[0] + 0.5 * a, centre[1]]];
        let mut segments = Vec::new();
        let mut elements = Vec::new();
        let (mut z, mut angle) = (0.0, 0.0);
        for (k, e) in c.elements.iter().enumerate() {
            let len = e.length();
            match *e {
                ScrewElement::Kneading {
                    discs,
                    disc_thickness_m,
                    stagger_deg,
                } => {
                    let st = stagger_deg.to_radians();
                    for j in 0..discs {
                        let z0 = z + j as f64 * disc_thickness_m;
                        segments.push(Segment {
                            z0,
                            z1: z0 + disc_thickness_m,
                            angle0: angle - j as f64 * st,
                            twist: 0.0,
                            element: k,
                        });
                    }
                    angle -= discs as f64 * st;
                    elements.push(ElementSpan {
                        z0: z,
                        z1: z + len,
                        kind: ElementKind::Kneading,
                    });
                }
                ScrewElement::Conveying { length_m, pitch_m } => {
                    let twist = -std::f64::consts::TAU / pitch_m;
                    segments.push(Segment {
                        z0: z,
                        z1: z + length_m,
                        angle0: angle,
                        twist,
                        element: k,
                    });
                    angle += twist * length_m;
                    elements.push(ElementSpan {
                        z0: z,
                        z1: z + len,
                        kind: ElementKind::Conveying,
                    });
                }
            }
            z += len;
        }
        Some(Self {
            barrel: Barrel::new(axes, c.barrel_radius_m),
            profile,
            clearance: c.barrel_radius_m - 0.5 * c.screw_diameter_m,
            axes,
            phases: [0.0, std::f64::consts::FRAC_PI_2],
            omega: c.omega(),
            length: z,
            segments,
            elements,
            meshes: None,
        })
    }

    /// Element index containing axial position `z` (wrapped into [0, L)).
    pub fn element_at(&self, z: f64) -> usize {
        let z = z.rem_euclid(self.length);
        self.elements
            .iter()
            .position(|e| z < e.z1)
            .unwrap_or(self.elements.len() - 1)
    }

    pub fn element_kind_at(&self, z: f64) -> ElementKind {
        self.elements[self.element_at(z)].kind
    }

    /// Tip radius of the screws, R_b − c = D/2.
    pub fn tip_radius(&self) -> f64 {
        self.profile.outer_radius - self.clearance
    }

    /// Query of wall `w` at lab point `x`, time `t`; `None` when the wall is certainly farther than `reach`.
    pub fn query(&self, w: usize, x: Vec3, t: f64, reach: f64) -> Option<SurfacePoint> {
        if let Some(m) = &self.meshes {
            return self.query_mesh(&m[w], w, x, t, reach);
        }
        if w == 0 {
            return self.barrel.query(x, reach);
        }
        let k = w - 1;
        let [cx, cy] = self.axes[k];
        let (rx, ry) = (x.x - cx, x.y - cy);
        if len2(rx, ry) > self.tip_radius() + reach {
            return None;
        }
        let mut best: Option<(f64, Vec3)> = None;
        for s in &self.segments {
            // Nearest periodic image of z relative to the segment.
            let mid = 0.5 * (s.z0 + s.z1);
            let z = x.z - self.length * ((x.z - mid) / self.length).round();
            let dz = (s.z0 - z).max(z - s.z1);
            if dz > reach {
                continue;
            }
            let th = self.omega * t + self.phases[k] + s.angle0 + s.twist * (z.clamp(s.z0, s.z1) - s.z0);
            let (qx, qy) = rot(rx, ry, -th);
            let (d2, n2) = self.profile.distance(qx, qy);
            let d2 = d2 + self.clearance;
            let gz = s.twist * (n2[0] * qy - n2[1] * qx);
            let g = (1.0 + gz * gz).sqrt();
            let (nx, ny) = rot(n2[0], n2[1], th);
            let (d, nrm) = (d2 / g, Vec3::new(nx / g, ny / g, gz / g));
            let sz = if z > s.z1 { 1.0 } else { -1.0 };
            let (dist, normal) = if d > 0.0 && dz > 0.0 {
                let l = len2(d, dz);
                (l, (nrm * d + Vec3::new(0.0, 0.0, sz * dz)) / l)
            } else if dz > d {
                (dz, Vec3::new(0.0, 0.0, sz))
            } else {
                (d, nrm)
            };
            if best.is_none_or(|(b, _)| dist < b) {
                best = Some((dist, normal));
            }
        }
        let (distance, normal) = best?;
        if distance > reach {
            return None;
        }
        let point = x - normal * distance;
        let velocity = Vec3::new(-self.omega * (point.y - cy), self.omega * (point.x - cx), 0.0);
        Some(SurfacePoint {
            distance,
            normal,
            point,
            velocity,
        })
    }

    fn query_mesh(&self, m: &TriMesh, w: usize, x: Vec3, t: f64, reach: f64) -> Option<SurfacePoint> {
        // Body frame of a rotating screw: undo the rotation ω t about its axis.
        let (c, th) = if w == 0 {
            ([0.0, 0.0], 0.0)
        } else {
            (self.axes[w - 1], self.omega * t)
        };
        let (bx, by) = rot(x.x - c[0], x.y - c[1], -th);
        let mut best: Option<(f64, Vec3)> = None;
        for shift in [-self.length, 0.0, self.length] {
            let q = Vec3::new(bx + c[0], by + c[1], x.z + shift);
            if let Some((d, n)) = m.signed_distance(q, reach)
                && best.is_none_or(|(b, _)| d < b)
            {
                best = Some((d, n));
            }
        }
        let (distance, nb) = best?;
        let (nx, ny) = rot(nb.x, nb.y, th);
        let normal = Vec3::new(nx, ny, nb.z);
        let point = x - normal * distance;
        let velocity = if w == 0 {
            Vec3::ZERO
        } else {
            Vec3::new(-self.omega * (point.y - c[1]), self.omega * (point.x - c[0]), 0.0)
        };
        Some(SurfacePoint {
            distance,
            normal,
            point,
            velocity,
        })
    }

    /// Minimum over the three walls of the free-space distance at `x` (negative: inside a wall).
    pub fn free_distance(&self, x: Vec3, t: f64) -> f64 {
        (0..WALLS)
            .filter_map(|w| self.query(w, x, t, f64::INFINITY))
            .map(|s| s.distance)
            .fold(f64::INFINITY, f64::min)
    }

    /// Free cross-section area (m²) at z, t by a midpoint grid of spacing `h` over the barrel's bounding box.
    pub fn free_area(&self, z: f64, h: f64) -> f64 {
        let rb = self.barrel.radius;
        let (x0, x1) = (self.axes[0][0] - rb, self.axes[1][0] + rb);
        let (y0, y1) = (self.axes[0][1] - rb, self.axes[0][1] + rb);
        let (nx, ny) = (((x1 - x0) / h).ceil() as usize, ((y1 - y0) / h).ceil() as usize);
        let mut count = 0usize;
        for i in 0..nx {
            for j in 0..ny {
                let x = Vec3::new(x0 + (i as f64 + 0.5) * h, y0 + (j as f64 + 0.5) * h, z);
                if self.free_distance(x, 0.0) > 0.0 {
                    count += 1;
                }
            }
        }
        count as f64 * h * h
    }
}
