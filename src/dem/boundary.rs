//! Lees–Edwards sheared periodic box (Lees & Edwards 1972; S2 §2.3.1).
//!
//! Convention (model.md §6.3): x is the shear-gradient direction (the sliding planes are normal to x), y the
//! spanwise/vorticity direction, z the flow direction; the imposed mean flow is u = γ (x − L_x/2) ẑ. The periodic
//! image across the upper x face is displaced by the accumulated offset s = γ L_x t (mod L_z) along z and moves
//! γ L_x faster: image(x, y, z, v) = (x + L_x, y, z + s, v + γ L_x ẑ). A particle leaving through x = L_x
//! re-enters at x − L_x with z − s and v_z − γ L_x (and the reverse through x = 0); y and z are plainly periodic.
use super::vec3::Vec3;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LeesEdwardsBox {
    /// Box lengths (m).
    pub length: Vec3,
    /// Shear rate γ (1/s).
    pub shear_rate: f64,
    /// Current image offset s ∈ [0, L_z) (m).
    pub offset: f64,
}

/// x mod l in [0, l), robust to rounding of tiny negative values. A value already in [0, l) is returned as is
/// (what `rem_euclid` returns for it, without the `fmod` call).
#[inline]
fn wrap(x: f64, l: f64) -> f64 {
    if x >= 0.0 && x < l {
        return x;
    }
    let w = x.rem_euclid(l);
    if w >= l { 0.0 } else { w }
}

/// `d − l·round(d/l)`, skipping the division and the `round` call when |d| < l/2 (where the rounded ratio is ±0
/// and `d` is returned unchanged: `d − l·(±0) = d` for every `d` but −0, which the difference of two wrapped
/// coordinates does not produce). `l/2` is exact, so the test differs from |fl(d/l)| < ½ only for |d| within
/// 2⁻⁵⁴ l of l/2, where both images lie half a box away.
#[inline]
fn nearest_image(d: f64, l: f64) -> f64 {
    if d.abs() < 0.5 * l { d } else { d - l * (d / l).round() }
}

impl LeesEdwardsBox {
    pub fn new(length: Vec3, shear_rate: f64) -> Self {
        Self {
            length,
            shear_rate,
            offset: 0.0,
        }
    }

    pub fn volume(&self) -> f64 {
        self.length.x * self.length.y * self.length.z
    }

    /// Velocity difference between the images across the x faces, γ L_x (m/s).
    pub fn image_velocity(&self) -> f64 {
        self.shear_rate * self.length.x
    }

    /// Mean (imposed) flow velocity at position `x`.
    pub fn mean_flow(&self, x: Vec3) -> Vec3 {
        Vec3::new(0.0, 0.0, self.shear_rate * (x.x - 0.5 * self.length.x))
    }

    /// Advances the image offset by γ L_x Δt.
    pub fn advance(&mut self, dt: f64) {
        self.offset = wrap(self.offset + self.image_velocity() * dt, self.length.z);
    }

    /// Maps a position (and its velocity) back into the primary box.
    pub fn wrap_particle(&self, x: &mut Vec3, v: &mut Vec3) {
        let l = self.length;
        if x.x >= l.x {
            x.x -= l.x;
            x.z -= self.offset;
            v.z -= self.image_velocity();
        } else if x.x < 0.0 {
            x.x += l.x;
            x.z += self.offset;
            v.z += self.image_velocity();
        }
        x.x = wrap(x.x, l.x);
        x.y = wrap(x.y, l.y);
        x.z = wrap(x.z, l.z);
    }

    /// Minimum-image branch vector x_i − x_j and the matching relative-velocity correction (added to v_i − v_j).
    /// Valid when interaction distances are below half of every box length.
    #[inline]
    pub fn min_image(&self, xi: Vec3, xj: Vec3) -> (Vec3, Vec3) {
        let l = self.length;
        let mut d = xi - xj;
        let mut dv = Vec3::ZERO;
        if d.x > 0.5 * l.x {
            d.x -= l.x;
            d.z -= self.offset;
            dv.z -= self.image_velocity();
        } else if d.x < -0.5 * l.x {
            d.x += l.x;
            d.z += self.offset;
            dv.z += self.image_velocity();
        }
        d.y = nearest_image(d.y, l.y);
        d.z = nearest_image(d.z, l.z);
        (d, dv)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crossing_the_shear_plane_shifts_position_and_velocity() {
        let mut b = LeesEdwardsBox::new(Vec3::new(1.0, 1.0, 2.0), 3.0);
        b.advance(0.1); // offset = 3 · 1 · 0.1 = 0.3
        assert!((b.offset - 0.3).abs() < 1e-15);
        let mut x = Vec3::new(1.05, 0.5, 0.1);
        let mut v = Vec3::new(1.0, 0.0, 1.5);
        let peculiar = v.z - b.mean_flow(x).z;
        b.wrap_particle(&mut x, &mut v);
        assert!((x.x - 0.05).abs() < 1e-15);
        assert!((x.z - (0.1 - 0.3 + 2.0)).abs() < 1e-15);
        assert!((v.z - (1.5 - 3.0)).abs() < 1e-15);
        // The velocity relative to the mean flow is unchanged by the crossing.
        assert!((v.z - b.mean_flow(x).z - peculiar).abs() < 1e-14);
    }

    #[test]
    fn min_image_pairs_across_the_shear_plane() {
        let mut b = LeesEdwardsBox::new(Vec3::new(1.0, 1.0, 2.0), 3.0);
        b.advance(0.1);
        // j near the top at z = 0.5; its lower image is at (x − 1, z − 0.3). i near the bottom at z = 0.2.
        let xi = Vec3::new(0.02, 0.5, 0.2);
        let xj = Vec3::new(0.98, 0.5, 0.5);
        let (d, dv) = b.min_image(xi, xj);
        assert!((d.x - 0.04).abs() < 1e-15 && (d.z - 0.0).abs() < 1e-15, "{d:?}");
        assert!((dv.z - 3.0).abs() < 1e-15);
    }
}
