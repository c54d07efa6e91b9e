//! The `[scene]` table of a pipeline file: what is simulated, which decides the stages and mechanisms a build
//! needs. Kept apart from [`super::spec`] (which parses whole files through the stage registry) so that stages
//! can read it without reaching the registry.
use serde::{Deserialize, Serialize};

/// What the scene simulates; used to leave out stages and mechanisms the scene does not need.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum SceneKind {
    /// A sheared periodic box (S2 §2.3.1).
    ShearBox,
    /// The kneading zone of a twin-screw granulator (S2 §2.3.2).
    KneadingZone,
    /// PBM studies from existing kernel tables: no DEM is planned.
    TablesOnly,
    /// No particle scene (analytic PBM benchmarks, runner tests).
    #[default]
    None,
}

/// The `[scene]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SceneSpec {
    pub kind: SceneKind,
    /// Wet granulation: liquid bridges in DEM, liquid addition in the PBM.
    pub liquid: bool,
    /// Granule breakage is modelled.
    pub breakage: bool,
    pub description: String,
}

impl Default for SceneSpec {
    fn default() -> Self {
        Self {
            kind: SceneKind::None,
            liquid: true,
            breakage: true,
            description: String::new(),
        }
    }
}
