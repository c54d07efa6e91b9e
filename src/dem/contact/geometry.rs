//! [`ContactGeometry`]: everything a contact law needs about one pair at one instant, computed once from the
//! minimum-image branch vector and relative velocities and then passed immutably to every sub-model.
//!
//! Conventions: the unit normal `n` points from `j` to `i`; the overlap is δ = r_i + r_j − |x_i − x_j| (S2 eq. 3,
//! with the sign typo of the printed equation corrected, model.md §6.1); the relative velocity of the contact
//! point is v_ij = v_i − v_j − (r_i ω_i + r_j ω_j) × n (full radii as lever arms, as LAMMPS/LIGGGHTS), split into
//! the scalar normal part v_n = v_ij · n (negative while approaching) and the tangential vector v_t = v_ij − v_n n.
use crate::dem::vec3::Vec3;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactGeometry {
    /// Unit normal from j to i.
    pub normal: Vec3,
    /// Centre distance |x_i − x_j| (m).
    pub distance: f64,
    /// Normal overlap δ (m); negative when the surfaces are apart.
    pub overlap: f64,
    pub radius_i: f64,
    pub radius_j: f64,
    /// Normal relative velocity v_ij · n (m/s), negative while approaching.
    pub v_n: f64,
    /// Tangential relative velocity of the contact point (m/s).
    pub v_t: Vec3,
    /// Relative angular velocity ω_i − ω_j (rad/s).
    pub omega_rel: Vec3,
}

impl ContactGeometry {
    /// Builds the geometry from the branch vector `b = x_i − x_j` (minimum image), the relative centre velocity
    /// `dv = v_i − v_j` (image-corrected) and both angular velocities. Returns `None` for coincident centres.
    pub fn new(b: Vec3, dv: Vec3, omega_i: Vec3, omega_j: Vec3, radius_i: f64, radius_j: f64) -> Option<Self> {
        let distance = b.norm();
        if distance <= 0.0 || !distance.is_finite() {
            return None;
        }
        let normal = b / distance;
        let v_rel = dv - (omega_i * radius_i + omega_j * radius_j).cross(normal);
        let v_n = v_rel.dot(normal);
        let v_t = v_rel - normal * v_n;
        Some(Self {
            normal,
            distance,
            overlap: radius_i + radius_j - distance,
            radius_i,
            radius_j,
            v_n,
            v_t,
            omega_rel: omega_i - omega_j,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn rolling_without_slip_has_zero_tangential_contact_velocity() {
        // Sphere i (r = 1) on top of j (r = 1, at rest), n = +y. Rolling along +x: v = ω × r with ω along −z.
        let g = ContactGeometry::new(
            Vec3::new(0.0, 1.9, 0.0),
            Vec3::new(2.0, 0.0, 0.0),
            Vec3::new(0.0, 0.0, -2.0),
            Vec3::ZERO,
            1.0,
            1.0,
        )
        .unwrap();
        assert!((g.overlap - 0.1).abs() < 1e-15);
        assert_eq!(g.v_n, 0.0);
        assert!(g.v_t.norm() < 1e-15, "v_t = {:?}", g.v_t);
    }
}
