//! Replays every committed fuzz input on the stable toolchain: the seed corpora (`fuzz/seeds/<target>/`) and the
//! inputs that once crashed a target (`tests/fuzz_regressions/<target>/`). Each must give `Ok` or `Err`, never a
//! panic. The harness is the fuzz crate's own code, so this runs exactly what the fuzzer ran.
#[path = "../../fuzz/src/lib.rs"]
#[allow(dead_code)]
mod harness;

use std::path::{Path, PathBuf};

type Target = fn(&[u8]) -> Result<(), String>;

const TARGETS: [(&str, Target); 3] = [
    ("pipeline_spec", harness::pipeline_spec),
    ("parquet_table", harness::parquet_table),
    ("kernel_table", harness::kernel_table),
];

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn files(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|d| d.flatten().map(|e| e.path()).filter(|p| p.is_file()).collect())
        .unwrap_or_default();
    v.retain(|p| p.file_name().is_some_and(|n| n != ".gitkeep" && n != "README.md"));
    v.sort();
    v
}

/// Runs `f` on every file of `dir`, returning (ok count, err count) or the files that panicked.
fn replay(dir: &Path, f: Target) -> (usize, usize, Vec<String>) {
    let (mut ok, mut err, mut panics) = (0, 0, Vec::new());
    for p in files(dir) {
        let bytes = std::fs::read(&p).unwrap();
        match std::panic::catch_unwind(|| f(&bytes)) {
            Ok(Ok(())) => ok += 1,
            Ok(Err(_)) => err += 1,
            Err(_) => panics.push(p.display().to_string()),
        }
    }
    (ok, err, panics)
}

/// A `parquet_table` seed is named after its schema; its selector byte is re-pointed at that schema's current index
/// in `all_schemas()`, so adding a table does not invalidate the committed seeds.
fn reselect(path: &Path, mut bytes: Vec<u8>) -> Vec<u8> {
    let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("");
    let all = granflow::pipeline::registry::all_schemas();
    if let (Some(i), Some(b)) = (all.iter().position(|s| s.name == stem), bytes.first_mut()) {
        *b = i as u8;
    }
    bytes
}

#[test]
fn seed_corpora_replay_and_read_back() {
    for (name, f) in TARGETS {
        let dir = repo().join("fuzz/seeds").join(name);
        let (mut ok, mut err, mut panics) = (0, 0, Vec::new());
        for p in files(&dir) {
            let raw = std::fs::read(&p).unwrap();
            let bytes = if name == "parquet_table" {
                reselect(&p, raw)
            } else {
                raw
            };
            match std::panic::catch_unwind(|| f(&bytes)) {
                Ok(Ok(())) => ok += 1,
                Ok(Err(e)) => {
                    err += 1;
                    eprintln!("{}: {e}", p.display());
                }
                Err(_) => panics.push(p.display().to_string()),
            }
        }
        assert!(panics.is_empty(), "{name}: seeds panicked: {panics:?}");
        // Seeds are valid inputs written by granflow itself: every one must read back (after a schema version bump,
        // regenerate them: `cargo test --test it -- --ignored write_fuzz_seeds`).
        assert_eq!(err, 0, "{name}: {err} seeds were rejected");
        assert!(ok >= 1, "{name}: no seeds");
    }
}

#[test]
fn committed_crash_inputs_give_errors_not_panics() {
    let mut total = 0;
    for (name, f) in TARGETS {
        let dir = repo().join("tests/fuzz_regressions").join(name);
        let (ok, err, panics) = replay(&dir, f);
        assert!(panics.is_empty(), "{name}: inputs still panic: {panics:?}");
        total += ok + err;
    }
    eprintln!("replayed {total} committed crash inputs");
}

/// Regenerates `fuzz/seeds/` (run with `--ignored` after a schema change, then commit the files).
#[test]
#[ignore]
fn write_fuzz_seeds() {
    let n = harness::write_seeds(&repo(), &repo().join("fuzz/seeds")).unwrap();
    eprintln!("wrote {n} seed files");
}
