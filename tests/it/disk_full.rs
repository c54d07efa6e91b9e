//! A full disk under the store: every build either succeeds or stops with a clean error (exit code 1, message
//! naming a path in the store and the OS error, no panic) and leaves no partial entry; once space is freed the
//! build resumes to outputs byte-identical to a build on an ordinary disk.
//!
//! The disk is a small tmpfs mounted inside the test's temp dir (needs root / CAP_SYS_ADMIN). Where mounting is
//! not permitted the test prints why and returns.
use crate::util::{TestDir, manifestless};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Two chained test stages writing ~20k rows each (tens of KiB of Parquet).
const TWO_STAGES: &str = r#"
[stages.a]
kind = "test_values"
params = { rows = 20000, value = 1.0 }
[stages.b]
kind = "test_values"
inputs = ["a"]
params = { rows = 30000, value = 2.0 }
"#;

/// A tmpfs mount, lazily unmounted on drop (also when the test fails).
struct Tmpfs(PathBuf);

impl Tmpfs {
    fn mount(dir: &Path, size: &str) -> Result<Self, String> {
        std::fs::create_dir_all(dir).map_err(|e| e.to_string())?;
        let out = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
            .arg(dir)
            .output()
            .map_err(|e| format!("cannot run mount: {e}"))?;
        if !out.status.success() {
            return Err(String::from_utf8_lossy(&out.stderr).trim().to_string());
        }
        Ok(Self(dir.to_path_buf()))
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg("-l").arg(&self.0).status();
    }
}

/// Fills the filesystem of `path` with one file until the disk is full; returns its length.
fn fill(path: &Path) -> u64 {
    let mut f = std::fs::File::create(path).unwrap();
    let chunk = vec![0u8; 4096];
    let mut len = 0u64;
    while f.write_all(&chunk).is_ok() {
        len += chunk.len() as u64;
    }
    let _ = f.sync_all();
    f.set_len(len).unwrap();
    len
}

#[test]
fn a_full_disk_gives_a_clean_error_and_no_partial_entry() {
    let t = TestDir::new();
    let disk = t.path().join("disk");
    let _mount = match Tmpfs::mount(&disk, "2m") {
        Ok(m) => m,
        Err(why) => {
            eprintln!("SKIPPED a_full_disk_gives_a_clean_error_and_no_partial_entry: cannot mount a tmpfs: {why}");
            return;
        }
    };
    let reference = TestDir::new();
    let fr = reference.pipeline("p.toml", TWO_STAGES);
    reference.run(&["build", fr.to_str().unwrap()]).ok();

    let f = t.pipeline("p.toml", TWO_STAGES);
    let fs = f.to_str().unwrap();
    let store = disk.join("store");
    let build = || t.run_in(&store, &["build", fs]);
    let filler = disk.join("filler");
    let full = fill(&filler);
    // Free the disk 4 KiB (one tmpfs page) at a time: the builds fail at every point of writing — store
    // creation, Parquet data, fsync/rename, manifest, build record — until one succeeds.
    let (mut failures, mut free) = (0, 0u64);
    let mut causes = std::collections::BTreeSet::<String>::new();
    let done = loop {
        let r = build();
        if r.code == 0 {
            break r;
        }
        failures += 1;
        assert_eq!(
            r.code, 1,
            "free {free} B: a full disk is an execution error\n{}",
            r.stderr
        );
        assert!(!r.stderr.contains("panicked"), "free {free} B: panic\n{}", r.stderr);
        assert!(
            r.stderr.contains(store.to_str().unwrap()) && r.stderr.contains("No space left on device"),
            "free {free} B: the message names the path in the store and the cause\n{}",
            r.stderr
        );
        assert!(
            manifestless(&store).is_empty(),
            "free {free} B: partial entry left in the store"
        );
        // The first `cannot <action>` or `not a readable Parquet file` of the message: where writing failed.
        let first = r.stderr.lines().find(|l| l.starts_with("error:")).unwrap_or_default();
        let cause = first
            .split(": ")
            .find(|p| p.starts_with("cannot ") || p.starts_with("not a readable"));
        causes.insert(cause.unwrap_or(first).to_string());
        let tmp = std::fs::read_dir(store.join("tmp")).map(|d| d.count()).unwrap_or(0);
        assert_eq!(tmp, 0, "free {free} B: working directory left behind\n{}", r.stderr);
        free += 4096;
        assert!(free <= full, "never succeeded");
        std::fs::OpenOptions::new()
            .write(true)
            .open(&filler)
            .unwrap()
            .set_len(full - free)
            .unwrap();
    };
    eprintln!("{failures} builds failed cleanly before the build fit into {free} B of free space; causes: {causes:?}");
    assert!(
        failures >= 5,
        "the sweep must hit the disk limit several times, got {failures}"
    );
    assert!(done.stdout.contains("built"), "{}", done.stdout);
    let x = stage_outputs(&reference, &reference.store(), fr.to_str().unwrap());
    let y = stage_outputs(&t, &store, fs);
    assert_eq!(x.len(), 2);
    assert!(x == y, "outputs differ from a build on an ordinary disk");
}

/// (stage, table, bytes) of every output of the last build.
fn stage_outputs(t: &TestDir, store: &Path, file: &str) -> Vec<(String, String, Vec<u8>)> {
    let out = t.run_in(store, &["outputs", file, "--json"]);
    out.ok();
    let rows: serde_json::Value = serde_json::from_str(&out.stdout).unwrap();
    rows.as_array()
        .unwrap()
        .iter()
        .map(|r| {
            let bytes = std::fs::read(r["path"].as_str().unwrap()).unwrap();
            (r["stage"].to_string(), r["table"].to_string(), bytes)
        })
        .collect()
}
