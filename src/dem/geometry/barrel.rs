//! Figure-eight barrel: the union of two discs of radius R_b centred on the screw axes; the free space is inside.
//! Exact distance to the union's boundary: for each circle, the radial projection if it lies on the boundary
//! (outside the other disc), else the nearer cusp (the circles' intersection points).
use super::{SurfacePoint, len2};
use crate::dem::vec3::Vec3;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Barrel {
    pub axes: [[f64; 2]; 2],
    pub radius: f64,
    /// Cusps (x, y) where the two bores intersect.
    pub cusps: [[f64; 2]; 2],
}

impl Barrel {
    pub fn new(axes: [[f64; 2]; 2], radius: f64) -> Self {
        let mx = 0.5 * (axes[0][0] + axes[1][0]);
        let half = 0.5 * (axes[1][0] - axes[0][0]);
        let h = (radius * radius - half * half).max(0.0).sqrt();
        let y = axes[0][1];
        Self {
            axes,
            radius,
            cusps: [[mx, y + h], [mx, y - h]],
        }
    }

    /// Free-space distance to the barrel wall (positive inside the bore) with the normal into the bore.
    pub fn query(&self, x: Vec3, reach: f64) -> Option<SurfacePoint> {
        self.query_bounded(x, reach).ok()
    }

    /// [`Self::query`], with a lower bound on the distance to the wall in place of `None`: max over the bores of
    /// R_b − ρ_k. A point at depth R_b − ρ_k inside bore k is at least that far from the union's boundary, since no
    /// boundary point lies inside either open disc.
    #[allow(clippy::needless_range_loop)] // k indexes both axes and rho, 1 − k the other bore
    pub fn query_bounded(&self, x: Vec3, reach: f64) -> Result<SurfacePoint, f64> {
        let rho: [f64; 2] = self.axes.map(|c| len2(x.x - c[0], x.y - c[1]));
        let bound = (self.radius - rho[0]).max(self.radius - rho[1]);
        // Deep inside either bore: farther than `reach` from every boundary arc.
        if rho.iter().any(|&r| r < self.radius - reach) {
            return Err(bound);
        }
        let inside = rho.iter().any(|&r| r < self.radius);
        let mut best: Option<(f64, Vec3, Vec3)> = None; // (distance ≥ 0, point, normal into the bore)
        for k in 0..2 {
            let c = self.axes[k];
            let o = self.axes[1 - k];
            if rho[k] <= 0.0 {
                continue;
            }
            let (ux, uy) = ((x.x - c[0]) / rho[k], (x.y - c[1]) / rho[k]);
            let p = [c[0] + ux * self.radius, c[1] + uy * self.radius];
            let on_boundary = len2(p[0] - o[0], p[1] - o[1]) >= self.radius;
            let cand = if on_boundary {
                let d = (self.radius - rho[k]).abs();
                (d, Vec3::new(p[0], p[1], x.z), Vec3::new(-ux, -uy, 0.0))
            } else {
                let q = self
                    .cusps
                    .iter()
                    .min_by(|a, b| len2(x.x - a[0], x.y - a[1]).total_cmp(&len2(x.x - b[0], x.y - b[1])))
                    .copied()
                    .unwrap_or(self.cusps[0]);
                let d = len2(x.x - q[0], x.y - q[1]);
                let n = if d > 0.0 {
                    Vec3::new((x.x - q[0]) / d, (x.y - q[1]) / d, 0.0)
                } else {
                    Vec3::new(0.0, if q[1] > c[1] { -1.0 } else { 1.0 }, 0.0)
                };
                (d, Vec3::new(q[0], q[1], x.z), n)
            };
            if best.is_none_or(|b| cand.0 < b.0) {
                best = Some(cand);
            }
        }
        let Some((d, point, mut normal)) = best else {
            return Err(bound);
        };
        let distance = if inside { d } else { -d };
        if !inside && d > 0.0 {
            // Escaped: the normal still points from the wall into the bore, i.e. from x towards the surface.
            normal = (point - x) / d;
        }
        if distance > reach {
            return Err(bound);
        }
        Ok(SurfacePoint {
            distance,
            normal,
            point,
            velocity: Vec3::ZERO,
        })
    }
}
