//! Compatibility of an external engine with the rest of a DEM configuration: which scenes, contact sub-models
//! and outputs the LAMMPS and LIGGGHTS mappings ([`crate::engines`]) support. It lives where the configuration is
//! composed because it reads several sub-configurations at once; the engine module checks only its own fields.
use super::{
    BridgeModel, DampingModel, DemConfig, NormalModel, RestitutionCorrelation, RollingModel, SceneConfig,
    TangentialModel,
};
use crate::core::{ConfigIssue, Validator};
use crate::dem::engine::{Engine, KNEADING_LAMMPS_REFUSAL, SHEAR_BOX_REFUSAL};

/// Validation issues of the engine choice for a configuration (key paths relative to the stage's params). LAMMPS
/// runs the shear box with the dry Hooke spring–dashpot–slider of S2 (the default contact law); LIGGGHTS runs the
/// dry kneading zone with the Hooke or Hertz law (granflow's laws are LIGGGHTS' own). Other sub-models are refused
/// here rather than silently mapped to a different law.
pub fn validate_engine(cfg: &DemConfig, v: &mut Validator) {
    let Some(e) = cfg.engine.external() else {
        return;
    };
    e.validate(v);
    let kneading = matches!(cfg.scene, SceneConfig::KneadingZone(_));
    match cfg.engine {
        Engine::Liggghts(_) if !kneading => {
            v.push("engine", SHEAR_BOX_REFUSAL);
            return;
        }
        Engine::Lammps(_) if kneading => {
            v.push("engine", KNEADING_LAMMPS_REFUSAL);
            return;
        }
        _ => {}
    }
    let c = &cfg.contact;
    if let Engine::Liggghts(_) = cfg.engine {
        if !matches!(
            (c.normal, c.damping),
            (NormalModel::Hooke, DampingModel::LinearRestitution)
                | (NormalModel::Hertz, DampingModel::HertzRestitution)
        ) {
            v.push(
                "contact.damping",
                "LIGGGHTS pairs `hooke` with `linear_restitution` and `hertz` with `hertz_restitution` (its own \
                 damping laws, which granflow's are)",
            );
        }
        if c.tangential == TangentialModel::None {
            v.push(
                "contact.tangential",
                "the LIGGGHTS mapping runs `tangential history`; `none` has no counterpart",
            );
        }
        if cfg.liquid.bridge != BridgeModel::None {
            v.push(
                "liquid.bridge",
                "liquid bridges are not mapped onto LIGGGHTS: its `cohesion easo/capillary/viscous` has its own \
                 bridge volume, rupture distance and liquid transfer, not granflow's Mikami bridge (S2 §2.2); use \
                 `none` (dry) with engine = \"liggghts\"",
            );
        }
    } else {
        if c.normal != NormalModel::Hooke {
            v.push(
                "contact.normal",
                "the LAMMPS mapping supports only `hooke` (granflow's LIGGGHTS-Hooke law); Hertz would need LAMMPS \
                 `hertz/material` + `damping tsuji`, whose restitution differs (anchors.md §E)",
            );
        }
        if !matches!(c.damping, DampingModel::LinearRestitution | DampingModel::None) {
            v.push(
                "contact.damping",
                "the LAMMPS mapping supports `linear_restitution` or `none`",
            );
        }
    }
    if c.rolling != RollingModel::None {
        v.push(
            "contact.rolling",
            "the external-engine mappings support only `none` rolling resistance",
        );
    }
    if cfg.material.restitution_correlation != RestitutionCorrelation::None {
        v.push(
            "material.restitution_correlation",
            "a velocity-dependent wet restitution has no counterpart in the external engines; use `none`",
        );
    }
}

/// Snapshots and renders read the embedded engine's state, so an external engine refuses them.
pub fn validate_external_outputs(cfg: &DemConfig, v: &mut Validator) {
    if cfg.engine.external().is_none() {
        return;
    }
    if !cfg.snapshots.is_none() {
        v.push(
            "snapshots.model",
            "snapshots need the embedded engine: must be \"none\" with an external engine",
        );
    }
    if cfg.renders {
        v.push(
            "renders",
            "renders need the embedded engine: must be false with an external engine",
        );
    }
}

/// Checks an engine configuration on its own (used by tests and by callers that build configs in code).
pub fn engine_issues(cfg: &DemConfig) -> Vec<ConfigIssue> {
    let mut v = Validator::new();
    validate_engine(cfg, &mut v);
    validate_external_outputs(cfg, &mut v);
    v.finish().err().unwrap_or_default()
}
