//! The content-addressed store (`.granflow/` by default).
//!
//! ```text
//! objects/<key>/            one completed stage output; manifest.json is written last and marks it complete
//! tmp/<key>-<pid>-<n>/      a stage's working directory while it runs (same filesystem, so rename is atomic)
//! builds/<pipeline-id>.json the latest build of each pipeline file: stage → key (what `outputs`/`query` read)
//! ```
//! A stage writes into `tmp/`, every file is fsynced, the directory is renamed to `objects/<key>` and only then
//! is `manifest.json` written (atomically). An entry without a manifest is never read and is removed by the next
//! build, so a killed build loses nothing that completed and resumes where it stopped.
use super::error::{PipelineError, store_err};
use super::manifest::Manifest;
use crate::core::atomic::{sync_dir, sync_tree, write_atomic};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};

pub const MANIFEST: &str = "manifest.json";

#[derive(Debug, Clone)]
pub struct Store {
    root: PathBuf,
}

/// A stage's working directory, not yet visible to readers.
#[derive(Debug)]
pub struct TempEntry {
    pub key: String,
    pub dir: PathBuf,
}

/// The per-stage part of a build record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageRecord {
    pub kind: String,
    pub key: String,
    pub params: serde_json::Value,
    pub inputs: Vec<String>,
}

/// The latest build of one pipeline file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct BuildRecord {
    pub file: String,
    pub pipeline: String,
    pub updated_unix_s: u64,
    pub stages: BTreeMap<String, StageRecord>,
}

impl Store {
    /// Opens (creating if needed) a store at `root`.
    pub fn open(root: &Path) -> Result<Self, PipelineError> {
        for sub in ["objects", "tmp", "builds"] {
            let d = root.join(sub);
            fs::create_dir_all(&d).map_err(store_err(&d, "create directory"))?;
        }
        let probe = root.join("tmp").join(format!(".probe-{}", std::process::id()));
        fs::write(&probe, b"").map_err(store_err(&root.join("tmp"), "write to (is the store writable?)"))?;
        let _ = fs::remove_file(&probe);
        Ok(Self {
            root: root.to_path_buf(),
        })
    }

    pub fn root(&self) -> &Path {
        &self.root
    }

    pub fn entry_dir(&self, key: &str) -> PathBuf {
        self.root.join("objects").join(key)
    }

    /// The manifest of a complete entry (`None` if absent or incomplete, or if a listed file is missing).
    pub fn lookup(&self, key: &str) -> Option<Manifest> {
        let dir = self.entry_dir(key);
        let text = fs::read_to_string(dir.join(MANIFEST)).ok()?;
        let m: Manifest = serde_json::from_str(&text).ok()?;
        if m.key != key {
            return None;
        }
        let all_present = m
            .outputs
            .tables
            .iter()
            .map(|t| &t.file)
            .chain(&m.outputs.files)
            .all(|f| dir.join(f).is_file());
        all_present.then_some(m)
    }

    /// True when an entry directory exists but has no valid manifest (an interrupted commit).
    pub fn is_incomplete(&self, key: &str) -> bool {
        self.entry_dir(key).exists() && self.lookup(key).is_none()
    }

    /// Creates a fresh working directory for `key`.
    pub fn begin(&self, key: &str) -> Result<TempEntry, PipelineError> {
        use std::sync::atomic::{AtomicU64, Ordering};
        static N: AtomicU64 = AtomicU64::new(0);
        let n = N.fetch_add(1, Ordering::Relaxed);
        let dir = self.root.join("tmp").join(format!("{key}-{}-{n}", std::process::id()));
        if dir.exists() {
            fs::remove_dir_all(&dir).map_err(store_err(&dir, "remove stale directory"))?;
        }
        fs::create_dir_all(&dir).map_err(store_err(&dir, "create directory"))?;
        Ok(TempEntry {
            key: key.to_string(),
            dir,
        })
    }

    /// Publishes a finished working directory under its key, then writes the manifest last. On failure (e.g. a
    /// full disk) nothing half-published is left: the working directory and any manifest-less entry are removed.
    pub fn commit(&self, entry: TempEntry, manifest: &Manifest) -> Result<PathBuf, PipelineError> {
        let target = self.entry_dir(&entry.key);
        let result = self.publish(&entry, &target, manifest);
        if result.is_err() {
            let _ = fs::remove_dir_all(&entry.dir);
            if target.exists() && self.lookup(&entry.key).is_none() {
                let _ = fs::remove_dir_all(&target);
            }
        }
        result.map(|()| target)
    }

    fn publish(&self, entry: &TempEntry, target: &Path, manifest: &Manifest) -> Result<(), PipelineError> {
        sync_tree(&entry.dir).map_err(store_err(&entry.dir, "fsync"))?;
        if target.exists() {
            // A forced re-run or an incomplete leftover: move it aside first so the rename below is atomic.
            let trash = self
                .root
                .join("tmp")
                .join(format!("trash-{}-{}", entry.key, std::process::id()));
            fs::rename(target, &trash).map_err(store_err(target, "move aside"))?;
            fs::remove_dir_all(&trash).map_err(store_err(&trash, "remove"))?;
        }
        fs::rename(&entry.dir, target).map_err(store_err(target, "rename into place"))?;
        sync_dir(&self.root.join("objects")).map_err(store_err(target, "fsync"))?;
        let json = serde_json::to_vec_pretty(manifest).expect("manifest serialises");
        write_atomic(&target.join(MANIFEST), &json).map_err(store_err(target, "write manifest"))
    }

    /// Removes entries without a manifest and working directories of processes that are no longer running.
    /// Returns how many directories were removed.
    pub fn remove_incomplete(&self) -> Result<usize, PipelineError> {
        let mut removed = 0;
        let objects = self.root.join("objects");
        for e in fs::read_dir(&objects).map_err(store_err(&objects, "list"))?.flatten() {
            let key = e.file_name().to_string_lossy().into_owned();
            if e.path().is_dir() && self.lookup(&key).is_none() {
                fs::remove_dir_all(e.path()).map_err(store_err(&e.path(), "remove incomplete entry"))?;
                removed += 1;
            }
        }
        let tmp = self.root.join("tmp");
        for e in fs::read_dir(&tmp).map_err(store_err(&tmp, "list"))?.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            let pid = name.rsplit('-').nth(1).and_then(|p| p.parse::<u32>().ok());
            let alive = pid.is_some_and(|p| p == std::process::id() || Path::new(&format!("/proc/{p}")).exists());
            if !alive {
                let p = e.path();
                let r = if p.is_dir() {
                    fs::remove_dir_all(&p)
                } else {
                    fs::remove_file(&p)
                };
                r.map_err(store_err(&p, "remove leftover"))?;
                removed += 1;
            }
        }
        Ok(removed)
    }

    /// Id of a pipeline file in `builds/`: its stem plus a hash of its canonical path.
    pub fn pipeline_id(file: &Path) -> String {
        let canon = fs::canonicalize(file).unwrap_or_else(|_| file.to_path_buf());
        let h = blake3::hash(canon.to_string_lossy().as_bytes()).to_hex();
        let stem = file
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        format!("{stem}-{}", &h[..12])
    }

    fn record_path(&self, file: &Path) -> PathBuf {
        self.root
            .join("builds")
            .join(format!("{}.json", Self::pipeline_id(file)))
    }

    pub fn read_record(&self, file: &Path) -> Option<BuildRecord> {
        serde_json::from_str(&fs::read_to_string(self.record_path(file)).ok()?).ok()
    }

    pub fn write_record(&self, file: &Path, record: &BuildRecord) -> Result<(), PipelineError> {
        let p = self.record_path(file);
        let json = serde_json::to_vec_pretty(record).expect("record serialises");
        write_atomic(&p, &json).map_err(store_err(&p, "write build record"))
    }

    /// Removes every entry not referenced by any build record. Returns (removed, kept).
    pub fn clean_unreferenced(&self) -> Result<(usize, usize), PipelineError> {
        self.remove_incomplete()?;
        let builds = self.root.join("builds");
        let mut keep = std::collections::BTreeSet::new();
        for e in fs::read_dir(&builds).map_err(store_err(&builds, "list"))?.flatten() {
            if let Ok(text) = fs::read_to_string(e.path())
                && let Ok(r) = serde_json::from_str::<BuildRecord>(&text)
            {
                keep.extend(r.stages.into_values().map(|s| s.key));
            }
        }
        // Nested entries (e.g. DEM refreshes of a coupled PBM) are kept with the entry that used them.
        let mut todo: Vec<String> = keep.iter().cloned().collect();
        while let Some(k) = todo.pop() {
            if let Some(m) = self.lookup(&k) {
                for n in m.outputs.nested {
                    if keep.insert(n.clone()) {
                        todo.push(n);
                    }
                }
            }
        }
        let objects = self.root.join("objects");
        let (mut removed, mut kept) = (0, 0);
        for e in fs::read_dir(&objects).map_err(store_err(&objects, "list"))?.flatten() {
            let key = e.file_name().to_string_lossy().into_owned();
            if keep.contains(&key) {
                kept += 1;
            } else {
                fs::remove_dir_all(e.path()).map_err(store_err(&e.path(), "remove"))?;
                removed += 1;
            }
        }
        Ok((removed, kept))
    }
}
