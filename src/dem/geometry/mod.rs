//! Twin-screw granulator geometry (Issue 6; S2 §2.3.2): a figure-eight barrel (two intersecting cylinders of
//! radius R_b with axes a apart) and two co-rotating self-wiping bilobal screws built from kneading discs and
//! helical conveying elements, as signed distances exact outside the solid, plus STL surfaces.
//!
//! Frame: screw axes parallel to z at (x_c ∓ a/2, y_c); the section is periodic in z with length L = Σ element
//! lengths. Screw k's cross-section at height z and time t is the Erdmenger profile ([`profile`]) rotated by
//! θ_k(z, t) = ω t + φ_k + φ(z), φ_A = 0, φ_B = π/2 (self-wiping phase for n = 2), φ(z) the element angle: disc
//! j of a kneading block sits at φ₀ − j·stagger; a conveying element twists as φ₀ − 2π (z − z₀)/pitch (both
//! convey toward +z for ω > 0). Walls: 0 barrel, 1 screw A, 2 screw B. Every query returns the distance from a
//! point in the free space to the wall surface, the unit normal pointing from the wall into the free space, the
//! surface point and the wall velocity there, ω ẑ × (x_s − c_k) for the screws (0 for the barrel).
//!
//! Kneading discs are exact capped extrusions of the screw section ([`ScrewSection`], the profile offset inward by
//! the tip clearance); the union of the discs is the minimum of their distances (exact outside the solid). For the
//! helical conveying flights the distance outside the solid is the exact minimum over the slices z′ of
//! √(s⁺(z′)² + (z − z′)²), found by a scan and regula falsi; inside (a penetration) it is the first-order s/|∇f| of
//! f(x, y, z) = s(R(−θ(z)) (x, y)), ∂f/∂z = (dθ/dz) ∇s · (q_y, −q_x), exact on the surface.
pub mod barrel;
pub mod config;
pub mod profile;
pub mod stl;

pub use barrel::Barrel;
pub use config::{KneadingZoneConfig, ScrewElement, WallSource};
pub use profile::{BilobalProfile, ScrewSection};
pub use stl::TriMesh;

use super::vec3::Vec3;
use crate::events::ElementKind;

/// Scan intervals, regula-falsi iterations and bracket tolerance of the helical flight distance
/// ([`TsgGeometry::flight_distance`]).
const FLIGHT_SCAN: usize = 8;
const FLIGHT_ITERATIONS: usize = 40;
const FLIGHT_TOLERANCE_M: f64 = 1e-12;

/// One evaluation of the flight objective at u = z′ − z: (φ, φ′/2, s, lab normal (x, y), ∂s/∂z).
type FlightSample = (f64, f64, f64, [f64; 2], f64);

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
    /// The screw cross-section: `profile` offset inward by `clearance`, with its exact distance.
    pub section: ScrewSection,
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
            section: ScrewSection::new(profile, c.barrel_radius_m - 0.5 * c.screw_diameter_m),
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
        self.query_bounded(w, x, t, reach).ok()
    }

    /// [`Self::query`], with a rigorous lower bound on the distance from `x` to the wall at `t` in place of
    /// `None` (`f64::NEG_INFINITY` where none is known: STL meshes; the barrel's is [`Barrel::query_bounded`]).
    ///
    /// For a screw the bound is on the distance to the whole periodic screw: each disc's distance is exact outside
    /// the solid (a capped extrusion of the exact section distance), a flight within reach is bounded by
    /// [`Self::flight_bound`], a segment farther than `reach` along z by that axial gap, a point beyond the tip
    /// radius by its radial gap, and every other periodic image of a segment lies at least L/2 − (z1 − z0)/2 away
    /// along z ([`Self::image_gap`]).
    pub fn query_bounded(&self, w: usize, x: Vec3, t: f64, reach: f64) -> Result<SurfacePoint, f64> {
        if let Some(m) = &self.meshes {
            return self.query_mesh(&m[w], w, x, t, reach).ok_or(f64::NEG_INFINITY);
        }
        if w == 0 {
            return self.barrel.query_bounded(x, reach);
        }
        let k = w - 1;
        let [cx, cy] = self.axes[k];
        let (rx, ry) = (x.x - cx, x.y - cy);
        let r = len2(rx, ry);
        let radial = r - self.tip_radius();
        if r > self.tip_radius() + reach {
            return Err(radial);
        }
        let mut best: Option<(f64, Vec3)> = None;
        // Lower bound over the segments not measured (axial gaps) and the measured discs (exact distances); the
        // flights and the other periodic images join it only when the wall is out of reach.
        let mut bound = f64::INFINITY;
        let mut flight_in_reach = false;
        for s in &self.segments {
            let (z, dz) = self.nearest_image(s, x.z);
            if dz > reach {
                bound = bound.min(dz);
                continue;
            }
            let found = if s.twist == 0.0 {
                let f = self.disc_distance(s, k, rx, ry, z, dz, t);
                bound = bound.min(f.0);
                f
            } else {
                flight_in_reach = true;
                self.flight_distance(s, k, rx, ry, z, t, reach)
            };
            if best.is_none_or(|(b, _)| found.0 < b) {
                best = Some(found);
            }
        }
        let out_of_reach = |mut bound: f64| {
            bound = bound.min(self.image_gap());
            if flight_in_reach {
                for s in self.segments.iter().filter(|s| s.twist != 0.0) {
                    let (z, dz) = self.nearest_image(s, x.z);
                    if dz <= reach {
                        bound = bound.min(self.flight_bound(s, k, rx, ry, z, dz, t));
                    }
                }
            }
            Err(bound.max(radial))
        };
        let Some((distance, normal)) = best else {
            return out_of_reach(bound);
        };
        if distance > reach {
            return out_of_reach(bound);
        }
        let point = x - normal * distance;
        let velocity = Vec3::new(-self.omega * (point.y - cy), self.omega * (point.x - cx), 0.0);
        Ok(SurfacePoint {
            distance,
            normal,
            point,
            velocity,
        })
    }

    /// The point's z in the periodic image nearest to segment `s` (relative to its midpoint), and its axial gap to the
    /// segment's span (negative inside it).
    fn nearest_image(&self, s: &Segment, z: f64) -> (f64, f64) {
        let mid = 0.5 * (s.z0 + s.z1);
        let z = z - self.length * ((z - mid) / self.length).round();
        (z, (s.z0 - z).max(z - s.z1))
    }

    /// Lower bound on the distance from (rx, ry, z) (relative to screw `k`'s axis) to the flight segment `s`: the
    /// axial gap `dz` outside its span; inside, s(z)/√(1 + τ²ρ²) with s the in-slice signed distance, which is
    /// 1-Lipschitz across the section and changes by at most τρ per unit z at radius ρ. ρ = max(r, tip radius) bounds
    /// the radius along the straight path to the nearest solid point, which lies within the tip radius.
    #[allow(clippy::too_many_arguments)]
    fn flight_bound(&self, s: &Segment, k: usize, rx: f64, ry: f64, z: f64, dz: f64, t: f64) -> f64 {
        if dz > 0.0 {
            return dz;
        }
        let (d, _, _) = self.slice(s, k, rx, ry, z, t);
        let rho = len2(rx, ry).max(self.tip_radius());
        d / (1.0 + (s.twist * rho).powi(2)).sqrt()
    }

    /// Smallest axial distance from a point to any periodic image of a segment other than the nearest one that
    /// [`Self::query`] measures: L/2 − (z1 − z0)/2 over the segments (m).
    pub fn image_gap(&self) -> f64 {
        self.segments
            .iter()
            .map(|s| 0.5 * self.length - 0.5 * (s.z1 - s.z0))
            .fold(f64::INFINITY, f64::min)
    }

    /// How fast the distance from the fixed lab point `x` to wall `w` can change as the wall moves (m/s): |ω| times
    /// the distance of `x` from the screw axis (a rotation by Δθ moves a point at radius r by at most r |Δθ|); 0 for
    /// the barrel.
    pub fn spin_speed(&self, w: usize, x: Vec3) -> f64 {
        if w == 0 {
            return 0.0;
        }
        let [cx, cy] = self.axes[w - 1];
        self.omega.abs() * len2(x.x - cx, x.y - cy)
    }

    /// In-slice signed distance of screw `k`'s section at height `zs` from the point (rx, ry) relative to the
    /// axis: (s, lab-frame unit normal (x, y), ∂s/∂z = (dθ/dz) ∇s · (q_y, −q_x)).
    fn slice(&self, s: &Segment, k: usize, rx: f64, ry: f64, zs: f64, t: f64) -> (f64, [f64; 2], f64) {
        let th = self.omega * t + self.phases[k] + s.angle0 + s.twist * (zs - s.z0);
        let (qx, qy) = rot(rx, ry, -th);
        let (d2, n2) = self.section.distance(qx, qy);
        let (nx, ny) = rot(n2[0], n2[1], th);
        (d2, [nx, ny], s.twist * (n2[0] * qy - n2[1] * qx))
    }

    /// Exact distance to a kneading disc, a capped extrusion: in-section distance d combined with the axial
    /// distance dz to the disc's faces (signed: negative inside).
    #[allow(clippy::too_many_arguments)]
    fn disc_distance(&self, s: &Segment, k: usize, rx: f64, ry: f64, z: f64, dz: f64, t: f64) -> (f64, Vec3) {
        let (d, n, gz) = self.slice(s, k, rx, ry, z.clamp(s.z0, s.z1), t);
        let nrm = Vec3::new(n[0], n[1], gz);
        let sz = if z > s.z1 { 1.0 } else { -1.0 };
        if d > 0.0 && dz > 0.0 {
            let l = len2(d, dz);
            (l, (nrm * d + Vec3::new(0.0, 0.0, sz * dz)) / l)
        } else if dz > d {
            (dz, Vec3::new(0.0, 0.0, sz))
        } else {
            (d, nrm)
        }
    }

    /// Distance to a helical conveying flight over the segment [z0, z1]. Outside the solid it is exact: the
    /// distance to a solid is the minimum over its slices z′ of √(s⁺(z′)² + (z − z′)²), s⁺ the in-slice distance
    /// clamped at 0 (which also covers the flat end faces). In u = z′ − z the minimum lies within |u| ≤ s(z); φ(u) =
    /// s⁺² + u² is C¹ there because the Erdmenger profile is convex, so a scan of [`FLIGHT_SCAN`] intervals brackets
    /// the minimum and regula falsi (Illinois) on φ′ = 2 (s⁺ ∂s/∂z + u) converges it to [`FLIGHT_TOLERANCE_M`].
    /// s is 1-Lipschitz in the section and moves by at most τρ per unit z (τ the twist, ρ the radius), so s(z)/√(1 +
    /// τ²ρ²) is a lower bound: beyond `reach` it is returned as is and no search is made. A first-order correction
    /// s/|∇f| alone (f(x, y, z) = s(R(−θ(z)) (x, y))) is off by up to 0.4 mm near the crest corners at contact
    /// range, where the in-slice field is that of a point. Inside the solid (a penetrating particle) the
    /// first-order signed distance s/|∇f| with normal ∇f/|∇f| is kept; both agree at the surface.
    #[allow(clippy::too_many_arguments)]
    fn flight_distance(&self, s: &Segment, k: usize, rx: f64, ry: f64, z: f64, t: f64, reach: f64) -> (f64, Vec3) {
        let z_in = z.clamp(s.z0, s.z1);
        let (d, n, gz) = self.slice(s, k, rx, ry, z_in, t);
        let first_order = |d: f64, n: [f64; 2], gz: f64| {
            let g = (1.0 + gz * gz).sqrt();
            (d / g, Vec3::new(n[0] / g, n[1] / g, gz / g))
        };
        if z_in == z {
            let lower = d / (1.0 + (s.twist * len2(rx, ry)).powi(2)).sqrt();
            if d <= 0.0 {
                return first_order(d, n, gz);
            }
            if lower > reach {
                return (lower, first_order(d, n, gz).1);
            }
        }
        // φ and φ′/2 at u = z′ − z.
        let eval = |u: f64| {
            let (f, n, g) = self.slice(s, k, rx, ry, z + u, t);
            let fp = f.max(0.0);
            (fp * fp + u * u, fp * g + u, f, n, g)
        };
        let radius = (d.max(0.0).powi(2) + (z_in - z).powi(2)).sqrt();
        let (a, b) = ((z - radius).max(s.z0) - z, (z + radius).min(s.z1) - z);
        let h = (b - a) / FLIGHT_SCAN as f64;
        let mut scan = [(a, eval(a)); FLIGHT_SCAN + 1];
        let mut best = 0;
        for (i, e) in scan.iter_mut().enumerate().skip(1) {
            let u = if i == FLIGHT_SCAN { b } else { a + i as f64 * h };
            *e = (u, eval(u));
        }
        for i in 1..=FLIGHT_SCAN {
            if scan[i].1.0 < scan[best].1.0 {
                best = i;
            }
        }
        let mut at = scan[best];
        // Bracket a zero of φ′ beside the best sample; at an end of [a, b] with φ′ pointing out, the end is the
        // constrained minimum (an end face of the segment or the edge of the search interval).
        let (lo, hi) = if best > 0 && at.1.1 > 0.0 {
            (scan[best - 1], at)
        } else if best < FLIGHT_SCAN && at.1.1 < 0.0 {
            (at, scan[best + 1])
        } else {
            (at, at)
        };
        if lo.1.1 < 0.0 && hi.1.1 > 0.0 {
            at = Self::regula_falsi(&eval, lo, hi);
        } else if lo.0 < hi.0 {
            // No sign change of φ′ between the samples (φ not unimodal there): golden section.
            let (mut l, mut r) = (lo.0, hi.0);
            let ratio = 0.5 * (5f64.sqrt() - 1.0);
            while r - l > FLIGHT_TOLERANCE_M {
                let (c, d) = (r - ratio * (r - l), l + ratio * (r - l));
                if eval(c).0 < eval(d).0 {
                    r = d;
                } else {
                    l = c;
                }
            }
            let e = (0.5 * (l + r), eval(0.5 * (l + r)));
            if e.1.0 < at.1.0 {
                at = e;
            }
        }
        let (u, (phi, _, f, nk, gk)) = at;
        let dist = phi.sqrt();
        if dist == 0.0 {
            return first_order(0.0, nk, gk);
        }
        let f = f.max(0.0);
        (dist, Vec3::new(f * nk[0], f * nk[1], -u) / dist)
    }

    /// Illinois regula falsi on φ′ over a bracket with φ′(lo) < 0 < φ′(hi); returns the better end.
    fn regula_falsi<F>(eval: &F, mut lo: (f64, FlightSample), mut hi: (f64, FlightSample)) -> (f64, FlightSample)
    where
        F: Fn(f64) -> FlightSample,
    {
        let (mut wl, mut wh) = (1.0, 1.0);
        let mut side = 0i8;
        for _ in 0..FLIGHT_ITERATIONS {
            if hi.0 - lo.0 < FLIGHT_TOLERANCE_M {
                break;
            }
            let (dl, dh) = (lo.1.1 * wl, hi.1.1 * wh);
            let u = (lo.0 - dl * (hi.0 - lo.0) / (dh - dl)).clamp(lo.0, hi.0);
            let e = (u, eval(u));
            if e.1.1 == 0.0 {
                return e;
            } else if e.1.1 < 0.0 {
                lo = e;
                wl = 1.0;
                wh = if side == -1 { 0.5 * wh } else { 1.0 };
                side = -1;
            } else {
                hi = e;
                wh = 1.0;
                wl = if side == 1 { 0.5 * wl } else { 1.0 };
                side = 1;
            }
        }
        if lo.1.0 <= hi.1.0 { lo } else { hi }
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
