//! Typed parameters from TOML: one deserialiser whose errors name the file and the dotted key path, used for
//! the `[pipeline]`/`[scene]` tables and every stage's `[params]`.
use super::error::PipelineError;
use std::path::Path;

/// Deserialises `v` into `T`, reporting errors at `prefix.<inner path>`.
pub fn de<T: serde::de::DeserializeOwned>(file: &Path, prefix: &str, v: toml::Value) -> Result<T, PipelineError> {
    serde_path_to_error::deserialize::<_, T>(v).map_err(|e| {
        let inner = e.path().to_string();
        let path = match (prefix.is_empty(), inner == ".") {
            (true, _) => inner,
            (false, true) => prefix.to_string(),
            (false, false) => format!("{prefix}.{inner}"),
        };
        PipelineError::config(file, path, e.into_inner().to_string())
    })
}
