//! [`DemError`]: everything the DEM stage can fail with, as structured variants.
use crate::core::ConfigIssue;

#[derive(Debug, thiserror::Error)]
pub enum DemError {
    #[error("invalid DEM configuration: {}", .0.iter().map(|i| i.to_string()).collect::<Vec<_>>().join("; "))]
    InvalidConfig(Vec<ConfigIssue>),
    #[error("normal model `{normal}` cannot be combined with damping model `{damping}`")]
    IncompatibleModels {
        normal: &'static str,
        damping: &'static str,
    },
    #[error(
        "time step {dt:e} s resolves the binary contact time {contact_time:e} s with only {ratio:.1} steps \
         (need >= {required}); lower dt_fraction"
    )]
    TimeStepTooCoarse {
        dt: f64,
        contact_time: f64,
        ratio: f64,
        required: f64,
    },
    #[error(
        "cannot place {particles} particles without overlap: the densest lattice fitting the box gives only \
         {sites} sites with spacing {spacing:e} m for the largest diameter {diameter:e} m"
    )]
    PackingInfeasible {
        particles: usize,
        sites: usize,
        spacing: f64,
        diameter: f64,
    },
    #[error(
        "cannot place {particles} particles without overlap by random sequential addition: {placed} placed, the \
         next (diameter {diameter:e} m) found no free position in {attempts} attempts; lower the solid fraction \
         or the size spread"
    )]
    RandomPackingFailed {
        particles: usize,
        placed: usize,
        diameter: f64,
        attempts: usize,
    },
    #[error("the box length {length:e} m along axis {axis} is shorter than twice the neighbour cutoff {cutoff:e} m")]
    BoxTooSmall { axis: usize, length: f64, cutoff: f64 },
    #[error("non-finite state at step {step} (particle {particle}): the time step is too large or overlaps diverged")]
    NonFinite { step: u64, particle: u64 },
    #[error("checkpoint: {problem}")]
    Checkpoint { problem: String },
    #[error(transparent)]
    Events(#[from] crate::events::EventsError),
}

#[cfg(test)]
mod tests {
    #[test]
    fn error_is_send_sync() {
        fn assert_send_sync<T: Send + Sync + 'static>() {}
        assert_send_sync::<super::DemError>();
    }
}
