//! The DEM → aggregation contract: one [`CollisionEvent`] row per collision (contact lifetime), pushed by the
//! engine into an [`EventSink`] when the contact ends (or at the end of the run for contacts still open, flagged
//! `open_at_end`). The engine knows nothing of files; [`parquet::ParquetSink`] streams events to Parquet with
//! bounded memory. Imports `core` and `io` only.
pub mod parquet;
pub mod schema;

pub use schema::COLLISION_EVENTS;

/// Screw-element tag of an event (where on the screw it happened); `None` for scenes without screws.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ElementKind {
    #[default]
    None,
    Conveying,
    Kneading,
}

impl ElementKind {
    /// The tag as stored in `collision_events.element` and `dem_elements.kind`.
    pub fn as_str(self) -> &'static str {
        match self {
            ElementKind::None => "none",
            ElementKind::Conveying => "conveying",
            ElementKind::Kneading => "kneading",
        }
    }
    /// The kind of a stored tag.
    pub fn parse(tag: &str) -> Option<Self> {
        [ElementKind::None, ElementKind::Conveying, ElementKind::Kneading]
            .into_iter()
            .find(|k| k.as_str() == tag)
    }
}

/// One collision: the whole lifetime of a contact between particle `i` and partner `j` (a particle, or a wall
/// when `wall` is set, in which case `j` is the wall index and the `_j` particle fields are zero).
///
/// Sign conventions: `v_n_first` is the normal approach speed at first touch (positive when approaching),
/// `v_n_sep` the normal separation speed when the contact ends (positive when receding), so the effective
/// restitution of an isolated binary collision is `v_n_sep / v_n_first`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CollisionEvent {
    pub i: u64,
    pub j: u64,
    pub wall: bool,
    pub radius_i: f64,
    pub radius_j: f64,
    pub size_class_i: u32,
    pub size_class_j: u32,
    pub porosity_class_i: u32,
    pub porosity_class_j: u32,
    pub porosity_i: f64,
    pub porosity_j: f64,
    pub liquid_i: f64,
    pub liquid_j: f64,
    pub t_first: f64,
    pub duration: f64,
    pub v_n_first: f64,
    pub v_t_first: f64,
    pub v_n_sep: f64,
    pub max_overlap: f64,
    pub max_force_n: f64,
    pub bridge_formed: bool,
    pub bridge_ruptured: bool,
    pub bridge_volume: f64,
    pub axial_position: f64,
    pub element: ElementKind,
    pub open_at_end: bool,
}

/// What a sink tells the producer after each event.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    Continue,
    Stop,
}

#[derive(Debug, thiserror::Error)]
pub enum EventsError {
    #[error(transparent)]
    Io(#[from] crate::io::IoError),
    #[error("collision-event writer thread: {0}")]
    Writer(String),
}

/// Receives events as the DEM produces them. Implementations must not influence the simulation.
pub trait EventSink {
    fn record(&mut self, event: &CollisionEvent) -> Result<Flow, EventsError>;
    /// Flushes and closes; returns the number of events recorded.
    fn finish(&mut self) -> Result<u64, EventsError>;
}

/// Keeps events in memory (tests, small runs).
#[derive(Debug, Default)]
pub struct VecSink {
    pub events: Vec<CollisionEvent>,
}

impl EventSink for VecSink {
    fn record(&mut self, event: &CollisionEvent) -> Result<Flow, EventsError> {
        self.events.push(event.clone());
        Ok(Flow::Continue)
    }
    fn finish(&mut self) -> Result<u64, EventsError> {
        Ok(self.events.len() as u64)
    }
}

/// Counts and discards events (events "off").
#[derive(Debug, Default)]
pub struct NullSink {
    pub count: u64,
}

impl EventSink for NullSink {
    fn record(&mut self, _event: &CollisionEvent) -> Result<Flow, EventsError> {
        self.count += 1;
        Ok(Flow::Continue)
    }
    fn finish(&mut self) -> Result<u64, EventsError> {
        Ok(self.count)
    }
}
