//! Plan before executing: resolve the stage DAG, keep only what the requested targets need (and what the scene
//! needs), compute every stage's cache key and decide fresh or stale, with the reason.
//!
//! Cache key of a stage (blake3, `core::hash`; [`stage_key`]): domain tag, stage kind and version, the fingerprint
//! of the code that computes it (`core::code`: its module and every library module it reaches, so editing the PBM
//! re-runs PBM stages but keeps cached DEM), every parameter (each stage's `CacheKey` impl destructures its
//! parameters exhaustively), the keys of its needed inputs in declared order, the names and versions of the schemas
//! it writes, and the crate version. Thread count is not part of the key: outputs are bit-identical for any thread
//! count.
use super::error::PipelineError;
pub use super::key::{stage_key, stage_key_with_code};
use super::spec::PipelineSpec;
use super::store::{BuildRecord, Store};

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    Fresh,
    Stale,
}

#[derive(Debug, Clone, PartialEq)]
pub struct PlanNode {
    pub name: String,
    pub kind: &'static str,
    pub key: String,
    /// Inputs this stage reads in this plan (declared inputs minus those the scene does not need).
    pub inputs: Vec<String>,
    pub status: Status,
    pub reason: String,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// Needed stages in execution (topological) order.
    pub nodes: Vec<PlanNode>,
    /// Stages of the file that are not planned, with the reason.
    pub skipped: Vec<(String, String)>,
    pub targets: Vec<String>,
}

impl Plan {
    pub fn node(&self, name: &str) -> Option<&PlanNode> {
        self.nodes.iter().find(|n| n.name == name)
    }
    pub fn stale(&self) -> impl Iterator<Item = &PlanNode> {
        self.nodes.iter().filter(|n| n.status == Status::Stale)
    }

    /// Human-readable plan (`pipeline build --explain`, `pipeline status`).
    pub fn explain(&self) -> String {
        let mut s = String::new();
        let w = self.nodes.iter().map(|n| n.name.len()).max().unwrap_or(5).max(5);
        let _ = writeln!(s, "plan for target(s) {}:", self.targets.join(", "));
        for n in &self.nodes {
            let st = match n.status {
                Status::Fresh => "fresh",
                Status::Stale => "STALE",
            };
            let inputs = if n.inputs.is_empty() {
                String::new()
            } else {
                format!(" <- {}", n.inputs.join(", "))
            };
            let _ = writeln!(s, "  {st}  {:w$}  {:<15} key {}{inputs}", n.name, n.kind, &n.key[..16]);
            let _ = writeln!(s, "         {:w$}  {}", "", n.reason);
        }
        for (name, why) in &self.skipped {
            let _ = writeln!(s, "  skip   {name:w$}  {why}");
        }
        let stale = self.stale().count();
        let _ = writeln!(s, "{stale} of {} planned stage(s) to run", self.nodes.len());
        s
    }
}

/// Topological order of all stages, or the cycle.
fn topo_order(spec: &PipelineSpec) -> Result<Vec<usize>, PipelineError> {
    let idx: BTreeMap<&str, usize> = spec
        .stages
        .iter()
        .enumerate()
        .map(|(i, s)| (s.name.as_str(), i))
        .collect();
    let mut state = vec![0u8; spec.stages.len()]; // 0 new, 1 on stack, 2 done
    let mut order = Vec::new();
    let mut stack: Vec<usize> = Vec::new();
    fn visit(
        i: usize,
        spec: &PipelineSpec,
        idx: &BTreeMap<&str, usize>,
        state: &mut [u8],
        stack: &mut Vec<usize>,
        order: &mut Vec<usize>,
    ) -> Result<(), Vec<String>> {
        match state[i] {
            2 => return Ok(()),
            1 => {
                let start = stack.iter().position(|&s| s == i).unwrap_or(0);
                let mut cyc: Vec<String> = stack[start..].iter().map(|&s| spec.stages[s].name.clone()).collect();
                cyc.push(spec.stages[i].name.clone());
                return Err(cyc);
            }
            _ => {}
        }
        state[i] = 1;
        stack.push(i);
        for input in &spec.stages[i].inputs {
            if let Some(&j) = idx.get(input.as_str()) {
                visit(j, spec, idx, state, stack, order)?;
            }
        }
        stack.pop();
        state[i] = 2;
        order.push(i);
        Ok(())
    }
    for i in 0..spec.stages.len() {
        visit(i, spec, &idx, &mut state, &mut stack, &mut order).map_err(|cycle| PipelineError::Cycle {
            file: spec.file.clone(),
            cycle,
        })?;
    }
    Ok(order)
}

/// Default targets: stages that no other stage reads.
pub fn default_targets(spec: &PipelineSpec) -> Vec<String> {
    let used: BTreeSet<&str> = spec
        .stages
        .iter()
        .flat_map(|s| s.inputs.iter().map(String::as_str))
        .collect();
    spec.stages
        .iter()
        .filter(|s| !used.contains(s.name.as_str()))
        .map(|s| s.name.clone())
        .collect()
}

/// Resolves the plan for `targets` (empty = default targets), forcing the stages in `force` to re-run.
pub fn plan(spec: &PipelineSpec, store: &Store, targets: &[String], force: &[String]) -> Result<Plan, PipelineError> {
    let order = topo_order(spec)?;
    let known = spec.stage_names();
    for name in targets.iter().chain(force) {
        if spec.stage(name).is_none() {
            return Err(PipelineError::UnknownStage {
                file: spec.file.clone(),
                name: name.clone(),
                known,
            });
        }
    }
    let targets = if targets.is_empty() {
        default_targets(spec)
    } else {
        targets.to_vec()
    };

    // Needed stages: walk back from the targets along the inputs each stage needs in this scene.
    let mut needed: BTreeSet<String> = BTreeSet::new();
    let mut not_needed: BTreeMap<String, String> = BTreeMap::new();
    let mut needed_inputs: BTreeMap<String, Vec<String>> = BTreeMap::new();
    let mut todo: Vec<String> = targets.clone();
    while let Some(name) = todo.pop() {
        if !needed.insert(name.clone()) {
            continue;
        }
        let s = spec.stage(&name).expect("checked");
        let mut ins = Vec::new();
        for input in &s.inputs {
            let ik = spec.stage(input).expect("checked").params.kind();
            match s.params.needs_input(ik, &spec.scene) {
                Ok(()) => {
                    ins.push(input.clone());
                    todo.push(input.clone());
                }
                Err(why) => {
                    not_needed
                        .entry(input.clone())
                        .or_insert(format!("not needed by `{name}`: {why}"));
                }
            }
        }
        needed_inputs.insert(name, ins);
    }

    let previous = store.read_record(&spec.file).unwrap_or_default();
    let mut keys: BTreeMap<String, String> = BTreeMap::new();
    let mut nodes = Vec::new();
    for &i in &order {
        let s = &spec.stages[i];
        if !needed.contains(&s.name) {
            continue;
        }
        let inputs = needed_inputs.remove(&s.name).unwrap_or_default();
        let input_keys: Vec<&str> = inputs.iter().map(|i| keys[i].as_str()).collect();
        let key = stage_key(&s.params, &input_keys);
        keys.insert(s.name.clone(), key.clone());
        let (status, reason) = if force.contains(&s.name) {
            (Status::Stale, "forced with --force".to_string())
        } else if store.lookup(&key).is_some() {
            (
                Status::Fresh,
                "output in store matches parameters and inputs".to_string(),
            )
        } else {
            (
                Status::Stale,
                stale_reason(spec, &previous, &s.name, &key, &inputs, &keys, store),
            )
        };
        nodes.push(PlanNode {
            name: s.name.clone(),
            kind: s.params.kind(),
            key,
            inputs,
            status,
            reason,
        });
    }
    let skipped = spec
        .stages
        .iter()
        .filter(|s| !needed.contains(&s.name))
        .map(|s| {
            let why = not_needed
                .get(&s.name)
                .cloned()
                .unwrap_or_else(|| "not needed for the requested target(s)".into());
            (s.name.clone(), why)
        })
        .collect();
    Ok(Plan {
        nodes,
        skipped,
        targets,
    })
}

fn stale_reason(
    spec: &PipelineSpec,
    prev: &BuildRecord,
    name: &str,
    key: &str,
    inputs: &[String],
    keys: &BTreeMap<String, String>,
    store: &Store,
) -> String {
    if store.is_incomplete(key) {
        return "an interrupted earlier run left an incomplete output; re-running".into();
    }
    let Some(old) = prev.stages.get(name) else {
        return "never built".into();
    };
    if old.key == key {
        return "output missing from the store (cleaned or removed); re-running".into();
    }
    let s = spec.stage(name).expect("exists");
    let mut changed = Vec::new();
    if old.kind != s.params.kind() {
        changed.push(format!("kind {} -> {}", old.kind, s.params.kind()));
    }
    let diffs = json_diff(&old.params, &s.params.params_json());
    if !diffs.is_empty() {
        changed.push(format!("parameters changed: {}", diffs.join(", ")));
    }
    let changed_inputs: Vec<&str> = inputs
        .iter()
        .filter(|i| prev.stages.get(*i).map(|r| &r.key) != keys.get(*i))
        .map(String::as_str)
        .collect();
    if !changed_inputs.is_empty() {
        changed.push(format!("input(s) changed: {}", changed_inputs.join(", ")));
    }
    if old.inputs != inputs {
        changed.push(format!(
            "inputs now [{}] (were [{}])",
            inputs.join(", "),
            old.inputs.join(", ")
        ));
    }
    if changed.is_empty() {
        "the code it depends on changed (or its stage, schema or crate version)".into()
    } else {
        changed.join("; ")
    }
}

/// Dotted paths at which two JSON values differ.
pub fn json_diff(a: &serde_json::Value, b: &serde_json::Value) -> Vec<String> {
    fn walk(a: &serde_json::Value, b: &serde_json::Value, path: &str, out: &mut Vec<String>) {
        use serde_json::Value::Object;
        match (a, b) {
            (Object(x), Object(y)) => {
                let keys: BTreeSet<&String> = x.keys().chain(y.keys()).collect();
                for k in keys {
                    let p = if path.is_empty() {
                        k.clone()
                    } else {
                        format!("{path}.{k}")
                    };
                    match (x.get(k), y.get(k)) {
                        (Some(u), Some(v)) => walk(u, v, &p, out),
                        _ => out.push(p),
                    }
                }
            }
            _ if a != b => out.push(if path.is_empty() {
                "(all)".into()
            } else {
                path.to_string()
            }),
            _ => {}
        }
    }
    let mut out = Vec::new();
    walk(a, b, "", &mut out);
    out
}
