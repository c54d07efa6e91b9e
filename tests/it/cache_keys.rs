//! Cache keys follow the code (issue 16 §4): editing a library module changes the keys of exactly the stages whose
//! code reaches it (and, through their keys, everything downstream), and nothing else.
use granflow::core::code::{SOURCES, SourceTree, component_of_module};
use granflow::pipeline::plan::stage_key_with_code;
use std::collections::BTreeMap;
use std::path::Path;

/// Keys of every stage of `file` with code fingerprints taken from `tree`.
fn keys(file: &str, tree: &SourceTree) -> BTreeMap<String, String> {
    let spec = granflow::pipeline::spec::load(Path::new(env!("CARGO_MANIFEST_DIR")).join(file).as_path())
        .expect("shipped pipeline parses");
    let mut keys: BTreeMap<String, String> = BTreeMap::new();
    while keys.len() < spec.stages.len() {
        for s in &spec.stages {
            if keys.contains_key(&s.name) || !s.inputs.iter().all(|i| keys.contains_key(i)) {
                continue;
            }
            let inputs: Vec<String> = s.inputs.iter().map(|i| keys[i].clone()).collect();
            let refs: Vec<&str> = inputs.iter().map(String::as_str).collect();
            let code = tree.fingerprint(&component_of_module(s.params.module()));
            keys.insert(s.name.clone(), stage_key_with_code(&s.params, &refs, &code));
        }
    }
    keys
}

/// The embedded sources with the first top-level constant of `module` changed (or, if it has none, one added to
/// its first file).
fn with_constant_changed(module: &str) -> SourceTree {
    let in_module = |p: &str| {
        (p.starts_with(&format!("{module}/")) || p == format!("{module}.rs")) && !granflow::core::code::is_test_file(p)
    };
    let is_const = |l: &&str| l.starts_with("const ") || l.starts_with("pub const ");
    let target = SOURCES
        .iter()
        .find(|(p, t)| in_module(p) && t.lines().any(|l| is_const(&l)))
        .or_else(|| SOURCES.iter().find(|(p, _)| in_module(p)))
        .map(|(p, _)| *p)
        .expect("module has files");
    SourceTree::from_files(SOURCES.iter().map(|(p, t)| {
        let mut text = t.to_string();
        if *p == target {
            text = match t.lines().find(|l| is_const(l)) {
                Some(line) => t.replacen(line, &line.replacen(" = ", " = 1 + ", 1), 1),
                None => format!("{t}\nconst GRANFLOW_PROBE: u32 = 1;\n"),
            };
        }
        (p.to_string(), text)
    }))
}

fn changed(a: &BTreeMap<String, String>, b: &BTreeMap<String, String>) -> Vec<String> {
    a.iter().filter(|(k, v)| b[*k] != **v).map(|(k, _)| k.clone()).collect()
}

#[test]
fn editing_a_module_invalidates_exactly_the_stages_that_depend_on_it() {
    let base_tree = SourceTree::from_files(SOURCES.iter().map(|(p, t)| (p.to_string(), t.to_string())));
    let file = "pipelines/tsg_coupled.toml";
    let base = keys(file, &base_tree);
    assert_eq!(base, keys(file, &base_tree), "keys are deterministic");
    let names: Vec<String> = base.keys().cloned().collect();
    let all_but =
        |skip: &[&str]| -> Vec<String> { names.iter().filter(|n| !skip.contains(&n.as_str())).cloned().collect() };
    // The PBM: only the coupled PBM and the report that reads it re-run; hours of DEM and the tables stay.
    assert_eq!(
        changed(&base, &keys(file, &with_constant_changed("pbm"))),
        all_but(&["dem", "tables_kneading", "tables_conveying"])
    );
    // The tables: everything from the aggregation on; the DEM stays.
    assert_eq!(
        changed(&base, &keys(file, &with_constant_changed("tables"))),
        all_but(&["dem"])
    );
    // The DEM engine: everything.
    assert_eq!(changed(&base, &keys(file, &with_constant_changed("dem"))), names);
    // The report's study tables: nothing upstream of the report (the DEM's renders use `report/render` only).
    let report = changed(&base, &keys(file, &with_constant_changed("report/studies")));
    assert_eq!(report, vec!["report".to_string()]);
}
