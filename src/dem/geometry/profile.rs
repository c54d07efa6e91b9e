//! Exact signed distance of the bilobal (n = 2) self-wiping Erdmenger profile (Booy 1978, "Geometry of fully
//! wiped twin-screw equipment", Polym. Eng. Sci. 18; Erdmenger's construction), in the screw's own frame with
//! the tips on the ±x axis.
//!
//! With outer radius R_o (equal to the barrel bore radius), centre distance a and root radius R_i = a − R_o, the
//! flank angle is ψ = arccos(a / 2R_o) and the tip angle α = π/2 − 2ψ (needs √2 R_o < a < 2 R_o). In the first
//! quadrant the boundary is a tip arc (centre 0, radius R_o, polar angle 0 … α/2), a flank arc of radius a
//! centred on the tip circle at C₁ = R_o(−sin α/2, −cos α/2) (the path of the partner's tip edge: co-rotating
//! screws translate relative to each other) and a root arc (centre 0, radius R_i, polar angle π/2 − α/2 … π/2);
//! the other quadrants follow by reflection in both axes. The profile is convex; the distance is the minimum
//! over the three arcs of the first-quadrant fold (exact), the sign comes from the polar inside test.

/// One circular arc: centre, radius and its two end points (the arc is the short one between them).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Arc {
    c: [f64; 2],
    rho: f64,
    e0: [f64; 2],
    e1: [f64; 2],
}

fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}
fn cross(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}
fn norm(a: [f64; 2]) -> f64 {
    super::len2(a[0], a[1])
}

impl Arc {
    /// Closest point of the arc to `p`.
    fn closest(&self, p: [f64; 2]) -> [f64; 2] {
        let u = sub(p, self.c);
        let (w0, w1) = (sub(self.e0, self.c), sub(self.e1, self.c));
        let s = cross(w0, w1).signum();
        let lu = norm(u);
        if lu > 0.0 && cross(w0, u) * s >= 0.0 && cross(u, w1) * s >= 0.0 {
            [self.c[0] + u[0] / lu * self.rho, self.c[1] + u[1] / lu * self.rho]
        } else if norm(sub(p, self.e0)) <= norm(sub(p, self.e1)) {
            self.e0
        } else {
            self.e1
        }
    }
}

/// The first-quadrant boundary: tip arc (centre 0, radius `ro`) from the +x axis to `tip_end`, flank arc (centre
/// `c1`, radius `a`) to `root_start`, root arc (centre 0, radius `ri`) to the +y axis.
fn first_quadrant_arcs(ro: f64, a: f64, ri: f64, c1: [f64; 2], tip_end: [f64; 2], root_start: [f64; 2]) -> [Arc; 3] {
    [
        Arc {
            c: [0.0, 0.0],
            rho: ro,
            e0: [ro, 0.0],
            e1: tip_end,
        },
        Arc {
            c: c1,
            rho: a,
            e0: tip_end,
            e1: root_start,
        },
        Arc {
            c: [0.0, 0.0],
            rho: ri,
            e0: root_start,
            e1: [0.0, ri],
        },
    ]
}

/// The bilobal Erdmenger profile.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BilobalProfile {
    pub outer_radius: f64,
    pub centre_distance: f64,
    pub root_radius: f64,
    /// Tip angle α (rad).
    pub tip_angle: f64,
    arcs: [Arc; 3],
    flank_centre: [f64; 2],
}

impl BilobalProfile {
    /// `None` unless √2 R_o < a < 2 R_o (positive tip angle and root radius).
    pub fn new(outer_radius: f64, centre_distance: f64) -> Option<Self> {
        let (ro, a) = (outer_radius, centre_distance);
        if !(ro > 0.0 && a > std::f64::consts::SQRT_2 * ro && a < 2.0 * ro) {
            return None;
        }
        let psi = (a / (2.0 * ro)).acos();
        let alpha = std::f64::consts::FRAC_PI_2 - 2.0 * psi;
        let ri = a - ro;
        let (s, c) = (0.5 * alpha).sin_cos();
        let tip_end = [ro * c, ro * s];
        let root_start = [ri * s, ri * c];
        let c1 = [-ro * s, -ro * c];
        let arcs = first_quadrant_arcs(ro, a, ri, c1, tip_end, root_start);
        Some(Self {
            outer_radius: ro,
            centre_distance: a,
            root_radius: ri,
            tip_angle: alpha,
            arcs,
            flank_centre: c1,
        })
    }

    fn inside_q1(&self, p: [f64; 2]) -> bool {
        let th = p[1].atan2(p[0]);
        let r = norm(p);
        if th <= 0.5 * self.tip_angle {
            r < self.outer_radius
        } else if th >= std::f64::consts::FRAC_PI_2 - 0.5 * self.tip_angle {
            r < self.root_radius
        } else {
            norm(sub(p, self.flank_centre)) < self.centre_distance
        }
    }

    /// Signed distance (negative inside the solid) and the outward unit normal at the closest boundary point.
    pub fn distance(&self, x: f64, y: f64) -> (f64, [f64; 2]) {
        let (sx, sy) = (if x < 0.0 { -1.0 } else { 1.0 }, if y < 0.0 { -1.0 } else { 1.0 });
        let p = [x.abs(), y.abs()];
        let mut best = (f64::INFINITY, [0.0, 0.0], 0usize);
        for (k, arc) in self.arcs.iter().enumerate() {
            let cp = arc.closest(p);
            let d = norm(sub(p, cp));
            if d < best.0 {
                best = (d, cp, k);
            }
        }
        let (d, cp, k) = best;
        let inside = self.inside_q1(p);
        let mut n = if d > 1e-12 * self.outer_radius {
            let v = sub(p, cp);
            let s = if inside { -1.0 } else { 1.0 };
            [s * v[0] / d, s * v[1] / d]
        } else {
            let v = sub(p, self.arcs[k].c);
            let l = norm(v).max(f64::MIN_POSITIVE);
            [v[0] / l, v[1] / l]
        };
        n = [n[0] * sx, n[1] * sy];
        (if inside { -d } else { d }, n)
    }

    /// Cross-section area by the polar integral ½∮ r² dθ of the boundary (numerical, 4 × 2000 steps).
    pub fn area(&self) -> f64 {
        let m = 2000;
        let mut a = 0.0;
        for k in 0..m {
            let th = (k as f64 + 0.5) / m as f64 * std::f64::consts::FRAC_PI_2;
            // Bisection for the boundary radius along the ray.
            let (mut lo, mut hi) = (0.0, self.outer_radius * 1.0001);
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if self.inside_q1([mid * th.cos(), mid * th.sin()]) {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            a += 0.5 * lo * lo * std::f64::consts::FRAC_PI_2 / m as f64;
        }
        4.0 * a
    }
}

/// A screw's cross-section: the Erdmenger profile offset inward by the tip clearance c, i.e. the same arc centres
/// with radii R_o − c, a − c and R_i − c, the flank and root arcs still tangent, and a tip corner where the offset
/// tip and flank circles meet. Its signed distance is exact on both sides. Inside, it is the profile's distance
/// plus c (the inner distance of a convex set erodes exactly). Outside, it is the distance to the offset arcs: the
/// profile's distance plus c is only a lower bound there, short near the tip corners (Erdmenger tips are edges).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScrewSection {
    pub profile: BilobalProfile,
    pub clearance: f64,
    arcs: [Arc; 3],
}

impl ScrewSection {
    /// The profile offset inward by `clearance` (0 ≤ c < R_i).
    pub fn new(profile: BilobalProfile, clearance: f64) -> Self {
        let c = clearance;
        let (ro, a, ri) = (
            profile.outer_radius - c,
            profile.centre_distance - c,
            profile.root_radius - c,
        );
        let c1 = profile.flank_centre;
        let l = norm(c1);
        // Intersection of |p| = ro and |p − c1| = a in the first quadrant: along e = c1/l at x, across at ±h.
        let x = (ro * ro - a * a + l * l) / (2.0 * l);
        let h = (ro * ro - x * x).max(0.0).sqrt();
        let (e, en) = ([c1[0] / l, c1[1] / l], [-c1[1] / l, c1[0] / l]);
        let tip_end = [
            [x * e[0] + h * en[0], x * e[1] + h * en[1]],
            [x * e[0] - h * en[0], x * e[1] - h * en[1]],
        ]
        .into_iter()
        .find(|p| p[0] >= 0.0 && p[1] >= 0.0)
        .unwrap_or(profile.arcs[0].e1);
        let root_start = [-ri * e[0], -ri * e[1]];
        let arcs = first_quadrant_arcs(ro, a, ri, c1, tip_end, root_start);
        Self {
            profile,
            clearance,
            arcs,
        }
    }

    /// Inside test in the first quadrant: the rays through the tip corner and the flank–root tangent point split
    /// it into the tip, flank and root sectors (sign tests of cross products, no angles).
    fn inside_q1(&self, p: [f64; 2]) -> bool {
        let [tip, flank, root] = &self.arcs;
        if cross(tip.e1, p) <= 0.0 {
            norm(p) < tip.rho
        } else if cross(root.e0, p) >= 0.0 {
            norm(p) < root.rho
        } else {
            norm(sub(p, flank.c)) < flank.rho
        }
    }

    /// Signed distance (negative inside the screw) and the outward unit normal at the closest boundary point.
    pub fn distance(&self, x: f64, y: f64) -> (f64, [f64; 2]) {
        let p = [x.abs(), y.abs()];
        if self.inside_q1(p) {
            let (d0, n0) = self.profile.distance(x, y);
            return (d0 + self.clearance, n0);
        }
        let mut best = (f64::INFINITY, [0.0, 0.0]);
        for arc in &self.arcs {
            let cp = arc.closest(p);
            let d = norm(sub(p, cp));
            if d < best.0 {
                best = (d, cp);
            }
        }
        let (d, cp) = best;
        if d <= 1e-12 * self.profile.outer_radius {
            return (d, self.profile.distance(x, y).1);
        }
        let (sx, sy) = (if x < 0.0 { -1.0 } else { 1.0 }, if y < 0.0 { -1.0 } else { 1.0 });
        (d, [sx * (p[0] - cp[0]) / d, sy * (p[1] - cp[1]) / d])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn profile_is_continuous_and_self_wiping() {
        let (ro, a) = (12.75e-3, 20e-3);
        let p = BilobalProfile::new(ro, a).unwrap();
        // Tip, root, and distances along the axes.
        assert!((p.distance(ro + 1e-3, 0.0).0 - 1e-3).abs() < 1e-12);
        assert!((p.distance(0.0, p.root_radius + 1e-3).0 - 1e-3).abs() < 1e-12);
        assert!((p.distance(0.0, 0.0).0 + p.root_radius).abs() < 1e-12);
        // Arc end points coincide (continuous boundary).
        for w in p.arcs.windows(2) {
            assert!(norm(sub(w[0].e1, w[1].e0)) < 1e-15);
        }
        // Self-wiping: the partner (centre at (a, 0), rotated by π/2 + θ while this one is rotated by θ) always
        // touches with zero gap. Sample the gap as the minimum over partner boundary points of this SDF.
        for step in 0..24 {
            let th = step as f64 * std::f64::consts::PI / 24.0;
            let mut gap = f64::INFINITY;
            for k in 0..4000 {
                let phi = k as f64 / 4000.0 * std::f64::consts::TAU;
                // Boundary point of the partner in its frame: bisection along the ray.
                let (mut lo, mut hi) = (0.0, ro * 1.001);
                for _ in 0..50 {
                    let mid = 0.5 * (lo + hi);
                    if p.distance(mid * phi.cos(), mid * phi.sin()).0 < 0.0 {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                let ang = phi + th + std::f64::consts::FRAC_PI_2;
                let wx = a + lo * ang.cos();
                let wy = lo * ang.sin();
                // Into this screw's frame (rotated by th).
                let (s, c) = th.sin_cos();
                let (lx, ly) = (c * wx + s * wy, -s * wx + c * wy);
                gap = gap.min(p.distance(lx, ly).0);
            }
            // Touching: no interpenetration, and a gap within the sampling error — the partner's tip corners
            // (Erdmenger tips are edges) are sampled every ~17 µm of perimeter, so the gap is ≤ ~17 µm · sin(corner).
            assert!(gap > -1e-12 && gap < 1e-5, "theta {th}: gap {gap:e}");
        }
    }

    /// The section distance against a brute-force distance to the polygon through 40 000 boundary points of the
    /// offset profile (found by bisection of the profile's distance along rays: the offset boundary is its level
    /// set −c), for points outside within 1 mm; and the profile's distance plus c, for the record.
    #[test]
    fn screw_section_distance_is_exact_outside_the_offset_profile() {
        let (ro, a, c) = (12.5e-3, 20e-3, 0.25e-3);
        let p = BilobalProfile::new(ro, a).unwrap();
        let sec = ScrewSection::new(p, c);
        let m = 40_000;
        let boundary: Vec<[f64; 2]> = (0..m)
            .map(|k| {
                let phi = (k as f64 + 0.5) / m as f64 * std::f64::consts::TAU;
                let (mut lo, mut hi) = (0.0, ro);
                for _ in 0..60 {
                    let mid = 0.5 * (lo + hi);
                    if p.distance(mid * phi.cos(), mid * phi.sin()).0 + c < 0.0 {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                [lo * phi.cos(), lo * phi.sin()]
            })
            .collect();
        let (mut worst, mut worst_plus_c, mut worst_normal) = (0.0f64, 0.0f64, 0.0f64);
        let mut seed = 7u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut checked = 0;
        while checked < 3000 {
            let (r, phi) = (rnd() * (ro + 1e-3), rnd() * std::f64::consts::TAU);
            let q = [r * phi.cos(), r * phi.sin()];
            let (d, n) = sec.distance(q[0], q[1]);
            if !(d > 0.0 && d < 1e-3) {
                continue;
            }
            let exact = (0..m)
                .map(|k| {
                    let (b0, b1) = (boundary[k], boundary[(k + 1) % m]);
                    let (e, w) = (sub(b1, b0), sub(q, b0));
                    let t = ((w[0] * e[0] + w[1] * e[1]) / (e[0] * e[0] + e[1] * e[1])).clamp(0.0, 1.0);
                    norm(sub(w, [t * e[0], t * e[1]]))
                })
                .fold(f64::INFINITY, f64::min);
            worst = worst.max((d - exact).abs());
            worst_plus_c = worst_plus_c.max((p.distance(q[0], q[1]).0 + c - exact).abs());
            // The closest point q − d n lies on the offset boundary.
            let s = [q[0] - d * n[0], q[1] - d * n[1]];
            worst_normal = worst_normal.max((p.distance(s[0], s[1]).0 + c).abs());
            checked += 1;
        }
        eprintln!(
            "screw section: max |d − d_exact| = {worst:e} m (profile distance + c: {worst_plus_c:e} m), max \
             |d_profile(closest point) + c| = {worst_normal:e} m"
        );
        // Ray samples 2 µm apart cut the tip corner (a turn of ψ ≈ 0.6 rad) by up to ~2 µm·ψ/4: the brute force
        // itself is that far off there; elsewhere its edges are within 2e-9 m of the boundary.
        assert!(worst < 1e-6, "{worst:e}");
        assert!(worst_normal < 1e-9, "{worst_normal:e}");
    }
}
