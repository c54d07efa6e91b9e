//! Fingerprints of the code behind each pipeline stage, so that a code change changes exactly the cache keys of
//! the stages it can affect (issue 16 §4), and the crate's module graph, which the layering test checks.
//!
//! `build.rs` embeds every `src/**/*.rs` file. A file belongs to a *component*: a top-level module (`dem`, `pbm`,
//! `tables`, …) or, under `pipeline/stages/` and `report/`, one sub-module (`pipeline/stages/coupled`,
//! `report/render`). A component's direct
//! dependencies are the components its code names (`crate::pbm`, `crate::pipeline::stages::dem`, and between stage
//! modules `super::aggregate`). Its fingerprint hashes the code of its transitive closure, so editing `pbm` changes
//! the keys of the `pbm` and `coupled_pbm` stages but not of `dem` (which never reaches `pbm`).
//!
//! What is hashed is the *normalised* code: lines trimmed, blank and `//` comment lines (doc comments included)
//! dropped, and `#[cfg(test)]` modules left out, so rewording a comment or editing a test keeps hours of cached DEM
//! valid. The pipeline runner itself (`pipeline` outside `stages/`, `cli`) is not part of any fingerprint: it
//! orchestrates and does not compute table contents. Dependency versions are not either (`Cargo.lock`); a
//! dependency upgrade that changes outputs must bump the stage's version.
use std::collections::{BTreeMap, BTreeSet};
use std::sync::OnceLock;

include!(concat!(env!("OUT_DIR"), "/sources.rs"));

/// Components that orchestrate rather than compute; dependencies on them are not followed.
const RUNNER: &[&str] = &["pipeline", "cli"];

/// A set of source files with their module graph.
#[derive(Debug, Clone)]
pub struct SourceTree {
    /// component → (path → normalised code), non-test files only.
    code: BTreeMap<String, BTreeMap<String, String>>,
    /// component → components it names directly (itself excluded).
    deps: BTreeMap<String, BTreeSet<String>>,
}

/// Modules whose sub-modules are components of their own (directory, component of its `mod.rs`): one per stage,
/// and one per report part, so that the DEM stage's renders depend on `report/render` but not on the study
/// tables of `report/studies`.
const SPLIT: &[(&str, &str)] = &[("pipeline/stages", "pipeline"), ("report", "report")];

/// The component a file (path relative to `src/`) belongs to; `None` for the crate roots.
pub fn component_of(path: &str) -> Option<String> {
    let p = path.strip_suffix(".rs")?;
    if p == "lib" || p == "main" {
        return None;
    }
    for (dir, mod_comp) in SPLIT {
        if p == format!("{dir}/mod") {
            return Some((*mod_comp).to_string());
        }
        if let Some(rest) = p.strip_prefix(&format!("{dir}/")) {
            return Some(format!("{dir}/{}", rest.split('/').next().unwrap_or(rest)));
        }
    }
    p.split('/').next().map(str::to_string)
}

/// Test-only files: `tests.rs`, `tests_*.rs`, or anything under a `tests/` directory.
pub fn is_test_file(path: &str) -> bool {
    path.split('/').any(|seg| {
        let s = seg.strip_suffix(".rs").unwrap_or(seg);
        s == "tests" || s.starts_with("tests_")
    })
}

/// Trimmed lines without blanks, `//` comments and `#[cfg(test)]` modules (see the module doc).
pub fn normalise(text: &str) -> String {
    let lines: Vec<&str> = text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with("//"))
        .collect();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    while i < lines.len() {
        let l = lines[i];
        if l == "#[cfg(test)]" && i + 1 < lines.len() && lines[i + 1].starts_with("mod ") {
            let decl = lines[i + 1];
            i += 2;
            if decl.ends_with('{') {
                // Skip to the brace that closes the inline test module.
                let mut depth = 1i64;
                while i < lines.len() && depth > 0 {
                    depth += lines[i].matches('{').count() as i64 - lines[i].matches('}').count() as i64;
                    i += 1;
                }
            }
            continue;
        }
        out.push_str(l);
        out.push('\n');
        i += 1;
    }
    out
}

/// Identifiers named right after `prefix` in `code` (`prefix::name` or `prefix::{a, b::c}`).
fn names_after(code: &str, prefix: &str) -> BTreeSet<String> {
    let ident = |s: &str| -> String {
        s.chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
            .collect()
    };
    let mut out = BTreeSet::new();
    for (at, _) in code.match_indices(prefix) {
        let rest = &code[at + prefix.len()..];
        if let Some(group) = rest.strip_prefix('{') {
            let end = group.find('}').unwrap_or(group.len());
            for item in group[..end].split(',') {
                let name = ident(item.trim());
                if !name.is_empty() {
                    out.insert(name);
                }
            }
        } else {
            let name = ident(rest);
            if !name.is_empty() {
                out.insert(name);
            }
        }
    }
    out
}

impl SourceTree {
    /// The sources this binary was built from.
    pub fn embedded() -> &'static SourceTree {
        static TREE: OnceLock<SourceTree> = OnceLock::new();
        TREE.get_or_init(|| SourceTree::from_files(SOURCES.iter().map(|(p, t)| (p.to_string(), t.to_string()))))
    }

    /// A tree from (path relative to `src/`, text) pairs (tests build modified copies of the embedded one).
    pub fn from_files(files: impl IntoIterator<Item = (String, String)>) -> Self {
        let mut code: BTreeMap<String, BTreeMap<String, String>> = BTreeMap::new();
        for (path, text) in files {
            let Some(comp) = component_of(&path) else { continue };
            if is_test_file(&path) {
                continue;
            }
            code.entry(comp).or_default().insert(path, normalise(&text));
        }
        let mut deps: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
        for (comp, files) in &code {
            let mut d = BTreeSet::new();
            for text in files.values() {
                // Top-level modules; split modules resolve to their parts below.
                d.extend(names_after(text, "crate::").into_iter().filter(|t| t != "report"));
                for (dir, mod_comp) in SPLIT {
                    let path = format!("crate::{}::", dir.replace('/', "::"));
                    for x in names_after(text, &path) {
                        let part = format!("{dir}/{x}");
                        d.insert(if code.contains_key(&part) {
                            part
                        } else {
                            (*mod_comp).to_string()
                        });
                    }
                    if comp.starts_with(&format!("{dir}/")) {
                        for x in names_after(text, "super::") {
                            let part = format!("{dir}/{x}");
                            if code.contains_key(&part) {
                                d.insert(part);
                            }
                        }
                    }
                }
            }
            // A split module's `mod.rs` (re-exports, shared types) stands for all of its parts.
            for (dir, mod_comp) in SPLIT {
                if comp == mod_comp {
                    d.extend(code.keys().filter(|c| c.starts_with(&format!("{dir}/"))).cloned());
                }
            }
            d.remove(comp);
            d.retain(|c| code.contains_key(c));
            deps.insert(comp.clone(), d);
        }
        SourceTree { code, deps }
    }

    pub fn components(&self) -> impl Iterator<Item = &str> {
        self.code.keys().map(String::as_str)
    }

    /// Components `component` names directly.
    pub fn direct_deps(&self, component: &str) -> BTreeSet<String> {
        self.deps.get(component).cloned().unwrap_or_default()
    }

    /// `component` and everything it reaches, not following into the runner (`pipeline`, `cli`).
    pub fn closure(&self, component: &str) -> BTreeSet<String> {
        let mut seen = BTreeSet::new();
        let mut todo = vec![component.to_string()];
        while let Some(c) = todo.pop() {
            if seen.insert(c.clone()) {
                todo.extend(
                    self.direct_deps(&c)
                        .into_iter()
                        .filter(|d| !RUNNER.contains(&d.as_str())),
                );
            }
        }
        seen
    }

    /// blake3 over the normalised code of the closure of `component` (32 hex digits).
    pub fn fingerprint(&self, component: &str) -> String {
        let mut h = blake3::Hasher::new();
        h.update(b"granflow.code.v1;");
        for comp in self.closure(component) {
            for (path, text) in self.code.get(&comp).into_iter().flatten() {
                h.update(path.as_bytes());
                h.update(&(text.len() as u64).to_le_bytes());
                h.update(text.as_bytes());
            }
        }
        h.finalize().to_hex()[..32].to_string()
    }
}

/// Fingerprint of part of a component: the closure of the components of `modules` (module paths as
/// `module_path!()` gives them) plus the normalised code of the single `files` (paths relative to `src/`), for
/// cached work computed by a few files of a larger component (the S2 study's runs are computed by
/// `studies/s2/run.rs` and `studies/s2/params.rs` on top of `dem`, not by its trend and report code).
pub fn fingerprint_of_parts(modules: &[&str], files: &[&str]) -> String {
    let comps: Vec<String> = modules.iter().map(|m| component_of_module(m)).collect();
    let comps: Vec<&str> = comps.iter().map(String::as_str).collect();
    SourceTree::embedded().fingerprint_parts(&comps, files)
}

impl SourceTree {
    /// blake3 over the fingerprints of `components` and the normalised code of `files` (see
    /// [`fingerprint_of_parts`]).
    pub fn fingerprint_parts(&self, components: &[&str], files: &[&str]) -> String {
        let mut h = blake3::Hasher::new();
        h.update(b"granflow.code.parts.v1;");
        for c in components {
            h.update(self.fingerprint(c).as_bytes());
        }
        for f in files {
            let text = component_of(f).and_then(|c| self.code.get(&c)).and_then(|c| c.get(*f));
            h.update(f.as_bytes());
            match text {
                Some(t) => {
                    h.update(&(t.len() as u64).to_le_bytes());
                    h.update(t.as_bytes());
                }
                None => {
                    h.update(b"<missing>");
                }
            }
        }
        h.finalize().to_hex()[..32].to_string()
    }
}

/// Fingerprint of the code of the module at `module_path` (as `module_path!()` gives it, e.g.
/// `granflow::pipeline::stages::dem`) in the embedded sources; memoised.
pub fn fingerprint_of_module(module_path: &str) -> String {
    static CACHE: OnceLock<std::sync::Mutex<BTreeMap<String, String>>> = OnceLock::new();
    let comp = component_of_module(module_path);
    let cache = CACHE.get_or_init(Default::default);
    if let Some(f) = cache.lock().expect("not poisoned").get(&comp) {
        return f.clone();
    }
    let f = SourceTree::embedded().fingerprint(&comp);
    cache.lock().expect("not poisoned").insert(comp, f.clone());
    f
}

/// The component of a module path (`granflow::pipeline::stages::s2_study::trends` → `pipeline/stages/s2_study`).
pub fn component_of_module(module_path: &str) -> String {
    let path: Vec<&str> = module_path.split("::").skip(1).collect();
    let joined = path.join("/");
    component_of(&format!("{joined}.rs")).unwrap_or_default()
}

#[cfg(test)]
mod tests;

/// Groups of sub-modules of `module` (its direct children: `dem/contact/…` is `contact`) that import each other
/// in a cycle (strongly connected components of more than one child), each sorted, from the non-test files of
/// `files`. An import is `crate::<module>::<child>`, or `super::<child>` in a file directly under the module,
/// or `super::super::<child>` one level deeper.
pub fn module_cycles(files: &[(&str, &str)], module: &str) -> Vec<Vec<String>> {
    let prefix = format!("{module}/");
    let child_of = |path: &str| -> Option<(String, usize)> {
        let rest = path.strip_prefix(&prefix)?;
        let depth = rest.matches('/').count();
        let first = rest.split('/').next()?.trim_end_matches(".rs").to_string();
        (first != "mod" && !is_test_file(path)).then_some((first, depth))
    };
    let mut children: BTreeSet<String> = BTreeSet::new();
    for (p, _) in files {
        if let Some((c, _)) = child_of(p) {
            children.insert(c);
        }
    }
    let mut edges: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (p, text) in files {
        let Some((from, depth)) = child_of(p) else { continue };
        let code = normalise(text);
        let mut to = names_after(&code, &format!("crate::{module}::"));
        match depth {
            0 => to.extend(names_after(&code, "super::")),
            1 => to.extend(names_after(&code, "super::super::")),
            _ => {}
        }
        to.retain(|c| children.contains(c) && *c != from);
        edges.entry(from).or_default().extend(to);
    }
    // Strongly connected components by mutual reachability (the graphs are small).
    let reach = |a: &str| -> BTreeSet<String> {
        let mut seen = BTreeSet::new();
        let mut todo = vec![a.to_string()];
        while let Some(c) = todo.pop() {
            for d in edges.get(&c).into_iter().flatten() {
                if seen.insert(d.clone()) {
                    todo.push(d.clone());
                }
            }
        }
        seen
    };
    let reaches: BTreeMap<&String, BTreeSet<String>> = children.iter().map(|c| (c, reach(c))).collect();
    let mut out: Vec<Vec<String>> = Vec::new();
    for c in &children {
        if out.iter().any(|g| g.contains(c)) || !reaches[c].contains(c) {
            continue;
        }
        let group: Vec<String> = children
            .iter()
            .filter(|d| reaches[c].contains(*d) && reaches[*d].contains(c))
            .cloned()
            .collect();
        out.push(group);
    }
    out
}
