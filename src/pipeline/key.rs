//! Cache keys: what a stage's key is computed from ([`Work`]) and the one key function that planned stages and
//! nested entries (refresh DEM runs, re-aggregations, S2 study runs) share, so equal work shares one entry.
use crate::core::hash::KeyHasher;
use crate::core::schema::TableSchema;

/// One unit of cacheable work: kind, version, code fingerprint, output schemas and parameters. The registry's
/// `StageParams` implements it for planned stages; `stage::StageWork` for a nested entry that a stage keys with
/// another stage kind's parameters (e.g. a refresh DEM run keyed exactly like a `dem` stage).
pub trait Work {
    fn kind(&self) -> &'static str;
    /// Bumped whenever the outputs change for the same parameters and code.
    fn version(&self) -> u32;
    /// Fingerprint of the code that computes the outputs (`core::code`).
    fn code_fingerprint(&self) -> String;
    /// Schemas of the tables written (their names and versions are part of the key).
    fn output_schemas(&self) -> Vec<&'static TableSchema>;
    /// The parameters as JSON (recorded in the manifest).
    fn params_json(&self) -> serde_json::Value;
    /// Adds the parameters to a key.
    fn hash_params(&self, h: &mut KeyHasher);
}

/// The cache key of a stage with these parameters reading inputs with these keys (in declared order). Planned
/// stages and nested entries (refresh DEM runs, re-aggregations) both use it, so equal work shares one entry.
pub fn stage_key(params: &dyn Work, input_keys: &[&str]) -> String {
    stage_key_with_code(params, input_keys, &params.code_fingerprint())
}

/// [`stage_key`] with the code fingerprint given (tests substitute edited source trees).
pub fn stage_key_with_code(params: &dyn Work, input_keys: &[&str], code: &str) -> String {
    let mut h = KeyHasher::new();
    h.field("domain", "granflow.stage.v2")
        .field("kind", params.kind())
        .field("stage_version", &params.version())
        .field("crate_version", env!("CARGO_PKG_VERSION"))
        .field("code", code);
    for schema in params.output_schemas() {
        h.field("schema", &(schema.name, schema.version));
    }
    params.hash_params(&mut h);
    for input in input_keys {
        h.field("input", input);
    }
    h.finish().short()
}
