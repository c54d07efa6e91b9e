//! Contact table entries and their lifecycle: **begin** at first touch (pair coefficients derived, first-touch
//! kinematics recorded), **update** every step (history, maxima), **end** when the contact law says it is no
//! longer active — for dry contacts at separation, for bridged ones at the bridge's rupture
//! (`ContactModel::liveness`; the bridge state lives in the contact's `ContactHistory`). Each ended contact becomes
//! one [`CollisionEvent`] (architecture convention 5). The bookkeeping is identical whether or not a sink listens,
//! so events never change the trajectory.
use super::contact::{ContactGeometry, ContactHistory, PairCoefficients};
use super::particles::Particles;
use crate::events::{CollisionEvent, ElementKind};

/// One live contact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    pub coeffs: PairCoefficients,
    pub history: ContactHistory,
    /// Interpolated time of first touch (s).
    pub t_first: f64,
    /// Normal approach speed at first touch (m/s, positive approaching).
    pub v_n_first: f64,
    /// Tangential relative speed of the contact point at first touch (m/s).
    pub v_t_first: f64,
    pub liquid_i: f64,
    pub liquid_j: f64,
    /// Flow-direction (z) coordinate of the contact point at first touch (m).
    pub axial_position: f64,
    pub max_overlap: f64,
    pub max_force_n: f64,
}

/// How a contact ended in this step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ending {
    /// Interpolated time of separation (s).
    pub t_end: f64,
    /// Normal separation speed (m/s, positive receding).
    pub v_n_sep: f64,
    pub bridge_ruptured: bool,
}

/// Time at which a linearly moving surface gap crossed zero within the last step: `t − min(|gap|/speed, dt)`.
pub fn crossing_time(t: f64, dt: f64, gap: f64, speed: f64) -> f64 {
    if speed > 0.0 {
        t - (gap.abs() / speed).min(dt)
    } else {
        t
    }
}

impl Contact {
    /// A new contact detected at time `t` (end of the step) with geometry `g`.
    #[allow(clippy::too_many_arguments)] // the first-touch record needs the pair, the clock and the store
    pub fn begin(
        coeffs: PairCoefficients,
        g: &ContactGeometry,
        t: f64,
        dt: f64,
        p: &Particles,
        i: usize,
        j: usize,
        lz: f64,
    ) -> Self {
        let approach = -g.v_n;
        let contact_z = p.x[i].z - g.normal.z * (g.radius_i - 0.5 * g.overlap);
        Self {
            coeffs,
            history: ContactHistory::default(),
            t_first: crossing_time(t, dt, g.overlap, approach),
            v_n_first: approach,
            v_t_first: g.v_t.norm(),
            liquid_i: p.liquid[i],
            liquid_j: p.liquid[j],
            axial_position: contact_z.rem_euclid(lz),
            max_overlap: 0.0,
            max_force_n: 0.0,
        }
    }

    pub fn observe(&mut self, overlap: f64, f_n: f64) {
        self.max_overlap = self.max_overlap.max(overlap);
        self.max_force_n = self.max_force_n.max(f_n.abs());
    }

    /// The collision-event row of this contact between particles `i` and `j` (store indices).
    pub fn event(&self, p: &Particles, i: usize, j: usize, end: &Ending, open_at_end: bool) -> CollisionEvent {
        CollisionEvent {
            i: p.id[i],
            j: p.id[j],
            wall: false,
            radius_i: p.radius[i],
            radius_j: p.radius[j],
            size_class_i: p.size_class[i],
            size_class_j: p.size_class[j],
            porosity_class_i: p.porosity_class[i],
            porosity_class_j: p.porosity_class[j],
            porosity_i: p.porosity[i],
            porosity_j: p.porosity[j],
            liquid_i: self.liquid_i,
            liquid_j: self.liquid_j,
            t_first: self.t_first,
            duration: end.t_end - self.t_first,
            v_n_first: self.v_n_first,
            v_t_first: self.v_t_first,
            v_n_sep: end.v_n_sep,
            max_overlap: self.max_overlap,
            max_force_n: self.max_force_n,
            bridge_formed: self.history.bridge_formed,
            bridge_ruptured: end.bridge_ruptured,
            bridge_volume: self.history.bridge_volume,
            axial_position: self.axial_position,
            element: ElementKind::None,
            open_at_end,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn crossing_time_interpolates_within_the_step() {
        assert!((crossing_time(1.0, 0.1, 0.02, 0.4) - 0.95).abs() < 1e-15);
        assert_eq!(crossing_time(1.0, 0.1, 1.0, 0.4), 0.9, "clamped to the step start");
        assert_eq!(crossing_time(1.0, 0.1, 0.02, 0.0), 1.0);
    }
}
