//! Pipeline files (`pipelines/*.toml`) → [`PipelineSpec`].
//!
//! ```toml
//! [pipeline]                # optional
//! name = "quickstart"
//! description = "…"
//!
//! [scene]                   # what is simulated; decides which stages and mechanisms are needed
//! kind = "shear_box"        # shear_box | kneading_zone | tables_only | none
//! liquid = true
//! breakage = true
//!
//! [process]                 # optional: feed, L/S, screw speed and screw elements (see `crate::process`);
//! feed_rate_kg_h = 10.0     # the stages' feed, compartments, DEM section and fill derive from it
//!
//! [stages.dem]              # one table per stage; the key is the stage name
//! kind = "dem"              # the stage kind (see `registry`)
//! inputs = []               # names of the stages whose outputs this one reads
//! [stages.dem.params]       # kind-specific parameters (unknown keys are errors)
//! ```
//! Every error names the file, the dotted key path and what is allowed.
use super::error::PipelineError;
use super::params::de;
use super::registry::StageParams;
pub use super::scene::{SceneKind, SceneSpec};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The `[pipeline]` table.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PipelineMeta {
    /// Display name (default: the file stem).
    pub name: String,
    pub description: String,
}

/// One stage as written in the file.
#[derive(Debug, Clone, PartialEq)]
pub struct StageSpec {
    pub name: String,
    pub kind: String,
    pub inputs: Vec<String>,
    pub params: StageParams,
    pub description: String,
}

/// A parsed, validated pipeline file.
#[derive(Debug, Clone, PartialEq)]
pub struct PipelineSpec {
    pub file: PathBuf,
    pub meta: PipelineMeta,
    pub scene: SceneSpec,
    /// The `[process]` block's derivation, when the file has one (already applied to `stages`).
    pub process: Option<super::process::ProcessOutcome>,
    /// Stages in file order (BTreeMap order of names would hide the author's order; we keep the file's).
    pub stages: Vec<StageSpec>,
}

impl PipelineSpec {
    pub fn stage(&self, name: &str) -> Option<&StageSpec> {
        self.stages.iter().find(|s| s.name == name)
    }
    pub fn stage_names(&self) -> Vec<String> {
        self.stages.iter().map(|s| s.name.clone()).collect()
    }
}

/// Reads and validates a pipeline file.
pub fn load(file: &Path) -> Result<PipelineSpec, PipelineError> {
    let text = std::fs::read_to_string(file)
        .map_err(|e| PipelineError::config(file, "", format!("cannot read pipeline file: {e}")))?;
    parse(file, &text)
}

/// Parses pipeline text (`file` is used in messages and to resolve relative paths).
pub fn parse(file: &Path, text: &str) -> Result<PipelineSpec, PipelineError> {
    let table: toml::Table = toml::from_str(text)
        .map_err(|e| PipelineError::config(file, "", format!("malformed TOML: {}", e.to_string().trim())))?;
    for key in table.keys() {
        if !matches!(key.as_str(), "pipeline" | "scene" | "process" | "stages") {
            return Err(PipelineError::config(
                file,
                key,
                "unknown top-level key (allowed: pipeline, scene, process, stages)",
            ));
        }
    }
    let mut meta: PipelineMeta = match table.get("pipeline") {
        Some(v) => de(file, "pipeline", v.clone())?,
        None => PipelineMeta::default(),
    };
    if meta.name.is_empty() {
        meta.name = file
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
    }
    let scene: SceneSpec = match table.get("scene") {
        Some(v) => de(file, "scene", v.clone())?,
        None => SceneSpec::default(),
    };
    let Some(stages_v) = table.get("stages") else {
        return Err(PipelineError::config(
            file,
            "stages",
            "missing: a pipeline needs at least one [stages.NAME] table",
        ));
    };
    let Some(stages_t) = stages_v.as_table() else {
        return Err(PipelineError::config(
            file,
            "stages",
            "must be a table of stages ([stages.NAME])",
        ));
    };
    if stages_t.is_empty() {
        return Err(PipelineError::config(file, "stages", "must define at least one stage"));
    }
    let order = file_order(text, stages_t);
    let mut stages_t = stages_t.clone();
    let process = match table.get("process") {
        Some(v) => {
            let p: crate::process::ProcessSpec = de(file, "process", v.clone())?;
            let kz = scene.kind == SceneKind::KneadingZone;
            Some(super::process::apply(file, &p, kz, &mut stages_t)?)
        }
        None => None,
    };
    let mut stages = Vec::new();
    for name in order {
        let v = &stages_t[&name];
        stages.push(parse_stage(file, &name, v)?);
    }
    let spec = PipelineSpec {
        file: file.to_path_buf(),
        meta,
        scene,
        process,
        stages,
    };
    check_inputs(&spec)?;
    Ok(spec)
}

/// Stage names in the order they appear in the text (toml::Table sorts keys).
fn file_order(text: &str, stages: &toml::Table) -> Vec<String> {
    let mut pos: BTreeMap<usize, String> = BTreeMap::new();
    for name in stages.keys() {
        let needles = [
            format!("[stages.{name}]"),
            format!("[stages.{name}."),
            format!("{name} ="),
        ];
        let p = needles
            .iter()
            .filter_map(|n| text.find(n.as_str()))
            .min()
            .unwrap_or(usize::MAX - pos.len());
        let mut p = p;
        while pos.contains_key(&p) {
            p += 1;
        }
        pos.insert(p, name.clone());
    }
    pos.into_values().collect()
}

fn parse_stage(file: &Path, name: &str, v: &toml::Value) -> Result<StageSpec, PipelineError> {
    let at = format!("stages.{name}");
    if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-') {
        return Err(PipelineError::config(
            file,
            &at,
            "stage names may use only letters, digits, `_` and `-`",
        ));
    }
    let Some(t) = v.as_table() else {
        return Err(PipelineError::config(
            file,
            &at,
            "must be a table with `kind`, `inputs` and `params`",
        ));
    };
    for key in t.keys() {
        if !matches!(key.as_str(), "kind" | "inputs" | "params" | "description") {
            return Err(PipelineError::config(
                file,
                format!("{at}.{key}"),
                "unknown key (allowed: kind, inputs, params, description)",
            ));
        }
    }
    let kind = match t.get("kind") {
        Some(toml::Value::String(s)) => s.clone(),
        Some(_) => return Err(PipelineError::config(file, format!("{at}.kind"), "must be a string")),
        None => {
            return Err(PipelineError::config(
                file,
                format!("{at}.kind"),
                format!("missing (allowed kinds: {})", StageParams::KINDS.join(", ")),
            ));
        }
    };
    let inputs: Vec<String> = match t.get("inputs") {
        Some(v) => de(file, &format!("{at}.inputs"), v.clone())?,
        None => Vec::new(),
    };
    let description: String = match t.get("description") {
        Some(v) => de(file, &format!("{at}.description"), v.clone())?,
        None => String::new(),
    };
    let params_v = t
        .get("params")
        .cloned()
        .unwrap_or_else(|| toml::Value::Table(toml::Table::new()));
    if !params_v.is_table() {
        return Err(PipelineError::config(file, format!("{at}.params"), "must be a table"));
    }
    let params = StageParams::parse(file, &kind, &format!("{at}.params"), params_v)?;
    if let Err(issues) = params.validate() {
        return Err(PipelineError::from_issues(file, &format!("{at}.params."), &issues));
    }
    Ok(StageSpec {
        name: name.to_string(),
        kind,
        inputs,
        params,
        description,
    })
}

fn check_inputs(spec: &PipelineSpec) -> Result<(), PipelineError> {
    for s in &spec.stages {
        for (k, input) in s.inputs.iter().enumerate() {
            if spec.stage(input).is_none() {
                return Err(PipelineError::config(
                    &spec.file,
                    format!("stages.{}.inputs[{k}]", s.name),
                    format!(
                        "names a missing stage `{input}` (stages: {})",
                        spec.stage_names().join(", ")
                    ),
                ));
            }
            if input == &s.name {
                return Err(PipelineError::Cycle {
                    file: spec.file.clone(),
                    cycle: vec![s.name.clone(), s.name.clone()],
                });
            }
        }
        // The number and kinds of the declared inputs.
        let kinds: Vec<&str> = s
            .inputs
            .iter()
            .filter_map(|i| spec.stage(i))
            .map(|x| x.params.kind())
            .collect();
        s.params
            .check_kinds(&kinds)
            .map_err(|msg| PipelineError::config(&spec.file, format!("stages.{}.inputs", s.name), msg))?;
    }
    Ok(())
}
