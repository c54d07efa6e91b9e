//! Hermetic helpers: a fresh directory per test, the binary run with its store forced inside it.
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub struct TestDir {
    pub dir: tempfile::TempDir,
}

impl TestDir {
    pub fn new() -> Self {
        let dir = tempfile::tempdir().expect("temp dir");
        std::fs::create_dir_all(dir.path().join("pipelines")).unwrap();
        Self { dir }
    }
    pub fn path(&self) -> &Path {
        self.dir.path()
    }
    pub fn store(&self) -> PathBuf {
        self.path().join(".granflow")
    }
    /// Writes `pipelines/<name>` and returns its path.
    pub fn pipeline(&self, name: &str, text: &str) -> PathBuf {
        let p = self.path().join("pipelines").join(name);
        std::fs::write(&p, text).unwrap();
        p
    }
    pub fn cmd(&self) -> Command {
        let mut c = Command::new(env!("CARGO_BIN_EXE_pipeline"));
        c.current_dir(self.path())
            .env_remove("GRANFLOW_STORE")
            .env_remove("RUST_LOG")
            .arg("--store")
            .arg(self.store());
        c
    }
    pub fn run(&self, args: &[&str]) -> Run {
        let out = self.cmd().args(args).output().expect("binary runs");
        Run::from(out)
    }
}

pub struct Run {
    pub code: i32,
    pub stdout: String,
    pub stderr: String,
}

impl From<Output> for Run {
    fn from(o: Output) -> Self {
        Self {
            code: o.status.code().unwrap_or(-1),
            stdout: String::from_utf8_lossy(&o.stdout).into_owned(),
            stderr: String::from_utf8_lossy(&o.stderr).into_owned(),
        }
    }
}

impl Run {
    #[track_caller]
    pub fn ok(&self) -> &Self {
        assert_eq!(
            self.code, 0,
            "expected success\nstdout:\n{}\nstderr:\n{}",
            self.stdout, self.stderr
        );
        self
    }
    /// Stage names reported as run (`[k/n] NAME (kind) running`).
    pub fn ran(&self) -> Vec<String> {
        self.stderr
            .lines()
            .filter(|l| l.contains(") running"))
            .filter_map(|l| l.split_whitespace().nth(1).map(str::to_string))
            .collect()
    }
}

/// Every directory in the store's `objects/` that has no manifest (must never be read).
pub fn manifestless(store: &Path) -> Vec<PathBuf> {
    let Ok(rd) = std::fs::read_dir(store.join("objects")) else {
        return vec![];
    };
    rd.flatten()
        .map(|e| e.path())
        .filter(|p| !p.join("manifest.json").exists())
        .collect()
}
