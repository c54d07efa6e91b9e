use super::*;

/// Allowed direct dependencies of each library layer (data flow dem → events → tables → pbm → coupling → studies
/// → report; `pipeline` and `cli` on top). Tables read collision events, never the engine, so a LAMMPS dump converted to events
/// aggregates the same way. A new top-level module must be added here, which forces the decision.
const LAYERS: &[(&str, &[&str])] = &[
    ("core", &[]),
    ("io", &["core"]),
    ("events", &["core", "io"]),
    // One size-distribution module (CDF, quantiles, L1, errors against a reference).
    ("psd", &["core", "io"]),
    ("dem", &["core", "io", "events"]),
    // External engines (LAMMPS, LIGGGHTS) run the DEM's scenes and convert their dumps to events.
    ("engines", &["core", "io", "events", "dem"]),
    ("tables", &["core", "io", "events"]),
    ("pbm", &["core", "io", "events", "tables"]),
    // The coupling loop drives the DEM and the PBM; it never touches the store (the pipeline implements its
    // `TableSource`).
    ("coupling", &["core", "io", "psd", "events", "dem", "tables", "pbm"]),
    // Studies: typed results of sweeps over the engines and models.
    (
        "studies",
        &["core", "io", "psd", "events", "dem", "tables", "pbm", "coupling"],
    ),
    // Calibration fits the PBM's free constants on kernel tables (the DEM's generator for its resampling).
    ("calibration", &["core", "io", "dem", "tables", "pbm"]),
    // The `[process]` block: a process description → PBM compartments and the DEM's kneading-zone section.
    ("process", &["core", "dem", "pbm"]),
    // Reports render DEM scenes (snapshots, start/end pictures), tables and study results.
    (
        "report",
        &[
            "core", "io", "psd", "events", "dem", "tables", "pbm", "coupling", "studies", "process",
        ],
    ),
    (
        "pipeline",
        &[
            "core",
            "io",
            "psd",
            "events",
            "dem",
            "engines",
            "tables",
            "pbm",
            "coupling",
            "studies",
            "report",
            "calibration",
            "process",
        ],
    ),
    (
        "cli",
        &[
            "core",
            "io",
            "psd",
            "events",
            "dem",
            "engines",
            "tables",
            "pbm",
            "coupling",
            "studies",
            "report",
            "calibration",
            "pipeline",
            "process",
        ],
    ),
];

#[test]
fn library_layers_import_only_downstream_of_the_data_flow() {
    let tree = SourceTree::embedded();
    let mut wrong = Vec::new();
    for comp in tree.components() {
        // Stage modules live in the pipeline layer.
        let layer = comp.split('/').next().unwrap_or(comp);
        let Some((_, allowed)) = LAYERS.iter().find(|(l, _)| *l == layer) else {
            wrong.push(format!("`{comp}` is not in the layer table of core/code/tests.rs"));
            continue;
        };
        for dep in tree.direct_deps(comp) {
            let dep_layer = dep.split('/').next().unwrap_or(&dep);
            if dep_layer != layer && !allowed.contains(&dep_layer) {
                wrong.push(format!("`{comp}` imports `{dep}`"));
            }
        }
    }
    assert!(wrong.is_empty(), "layering violations:\n{}", wrong.join("\n"));
}

#[test]
fn the_embedded_tree_sees_the_modules_and_their_imports() {
    let tree = SourceTree::embedded();
    for c in [
        "core",
        "dem",
        "events",
        "tables",
        "pbm",
        "pipeline/stages/dem",
        "pipeline/stages/coupled",
    ] {
        assert!(tree.components().any(|x| x == c), "component {c} missing");
    }
    assert!(tree.direct_deps("dem").contains("events"));
    assert!(
        tree.direct_deps("pipeline/stages/coupled")
            .contains("pipeline/stages/aggregate")
    );
    let dem_stage = tree.closure("pipeline/stages/dem");
    assert!(dem_stage.contains("dem") && !dem_stage.contains("pbm"), "{dem_stage:?}");
    assert!(
        !dem_stage.contains("pipeline"),
        "the runner is not followed: {dem_stage:?}"
    );
    assert!(tree.closure("pipeline/stages/coupled").contains("pbm"));
    assert_eq!(
        component_of_module("granflow::pipeline::stages::s2_study::trends"),
        "pipeline/stages/s2_study"
    );
    assert_eq!(component_of_module("granflow::pbm::bdf"), "pbm");
    assert_eq!(
        component_of_module("granflow::pipeline::stages::dem"),
        "pipeline/stages/dem"
    );
    assert_eq!(component_of("report/render/svg.rs").as_deref(), Some("report/render"));
    assert_eq!(component_of("report/mod.rs").as_deref(), Some("report"));
    assert!(
        dem_stage.contains("report/render") && !dem_stage.contains("report/studies"),
        "{dem_stage:?}"
    );
    assert_eq!(component_of("dem/contact/mod.rs").as_deref(), Some("dem"));
    assert!(is_test_file("pbm/tests_solver.rs") && is_test_file("engines/tests.rs"));
}

#[test]
fn comments_tests_and_indentation_do_not_change_the_code_that_is_hashed() {
    let a = "/// doc\nfn f() -> u32 {\n    1 // one\n}\n\n#[cfg(test)]\nmod tests {\n    #[test]\n    fn t() { assert!(true); }\n}\nconst X: u32 = 2;\n";
    let b = "/// other words\nfn f() -> u32 {\n  1 // one\n}\n#[cfg(test)]\nmod tests {\n    #[test]\n    fn t() { assert!(false); }\n}\nconst X: u32 = 2;\n";
    assert_eq!(normalise(a), normalise(b));
    assert!(
        normalise(a).contains("const X: u32 = 2;"),
        "code after the test module is kept"
    );
    let c = a.replace("= 2;", "= 3;");
    assert_ne!(normalise(a), normalise(&c));
}

#[test]
fn the_s2_run_fingerprint_covers_the_dem_and_the_run_files_only() {
    let files: Vec<(String, String)> = SOURCES.iter().map(|(p, t)| (p.to_string(), t.to_string())).collect();
    let parts = |tree: &SourceTree| tree.fingerprint_parts(&["dem"], &["studies/s2/run.rs", "studies/s2/params.rs"]);
    let edit = |target: &str| -> SourceTree {
        SourceTree::from_files(files.iter().map(|(p, t)| {
            (
                p.clone(),
                if p == target {
                    format!("{t}\nconst EDITED: u32 = 1;\n")
                } else {
                    t.clone()
                },
            )
        }))
    };
    let base = parts(&SourceTree::from_files(files.clone()));
    assert_eq!(
        parts(&edit("studies/s2/trends.rs")),
        base,
        "trend code does not key the runs"
    );
    assert_eq!(parts(&edit("report/s2.rs")), base, "report code does not key the runs");
    assert_ne!(parts(&edit("studies/s2/run.rs")), base);
    assert_ne!(parts(&edit("studies/s2/params.rs")), base);
    assert_ne!(parts(&edit("dem/world.rs")), base);
}

#[test]
fn a_changed_constant_changes_exactly_the_fingerprints_that_reach_it() {
    let files: Vec<(String, String)> = SOURCES.iter().map(|(p, t)| (p.to_string(), t.to_string())).collect();
    let base = SourceTree::from_files(files.clone());
    // Change the first constant of a non-test pbm file, and separately reword a doc comment.
    let edit = |target: &str, f: &dyn Fn(&str) -> String| -> SourceTree {
        SourceTree::from_files(
            files
                .iter()
                .map(|(p, t)| (p.clone(), if p == target { f(t) } else { t.clone() })),
        )
    };
    let const_edit = |t: &str| -> String {
        let line = t
            .lines()
            .find(|l| l.trim_start().starts_with("const ") || l.trim_start().starts_with("pub const "));
        let line = line.expect("a constant in the file");
        t.replacen(line, &line.replacen(" = ", " = 1 + ", 1), 1)
    };
    let pbm_file = files
        .iter()
        .map(|(p, _)| p.as_str())
        .find(|p| {
            p.starts_with("pbm/") && !is_test_file(p) && {
                let t = &files.iter().find(|(q, _)| q == p).expect("listed").1;
                t.lines()
                    .any(|l| l.trim_start().starts_with("const ") || l.trim_start().starts_with("pub const "))
            }
        })
        .expect("a pbm file with a constant");
    let changed = edit(pbm_file, &const_edit);
    for comp in base.components() {
        let reaches = base.closure(comp).contains("pbm");
        assert_eq!(
            base.fingerprint(comp) != changed.fingerprint(comp),
            reaches,
            "{comp} (reaches pbm: {reaches}) after editing {pbm_file}"
        );
    }
    let docs = edit(pbm_file, &|t: &str| format!("//! A reworded module comment.\n{t}"));
    for comp in base.components() {
        assert_eq!(base.fingerprint(comp), docs.fingerprint(comp), "{comp}");
    }
}

/// Import cycles between sub-modules that are known debt (issue 16 §3): none is left, and no new one may come.
/// A cycle that cannot be avoided would be listed here with the reason.
const KNOWN_CYCLES: &[(&str, &[&str])] = &[];

#[test]
fn no_new_import_cycles_between_sub_modules() {
    let mut found = Vec::new();
    for module in [
        "core",
        "io",
        "psd",
        "events",
        "dem",
        "engines",
        "tables",
        "pbm",
        "coupling",
        "studies",
        "report",
        "pipeline",
        "cli",
        "calibration",
    ] {
        for group in module_cycles(SOURCES, module) {
            found.push(format!("{module}: {}", group.join(" <-> ")));
        }
    }
    let known: Vec<String> = KNOWN_CYCLES
        .iter()
        .map(|(m, g)| format!("{m}: {}", g.join(" <-> ")))
        .collect();
    assert_eq!(
        found, known,
        "import cycles between sub-modules (left: found, right: KNOWN_CYCLES)"
    );
}

#[test]
fn cycles_are_found_in_a_small_tree() {
    let files = [
        ("m/a.rs", "use super::b::X;\n"),
        ("m/b.rs", "use crate::m::a::Y;\n"),
        ("m/c/mod.rs", "use super::super::a::Z;\n"),
        ("m/d.rs", "#[cfg(test)]\nmod tests {\n use super::c::W;\n}\n"),
    ];
    assert_eq!(module_cycles(&files, "m"), vec![vec!["a".to_string(), "b".to_string()]]);
}
