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
        self.cmd_in(&self.store())
    }
    /// The binary in this directory with its store at `store`.
    pub fn cmd_in(&self, store: &Path) -> Command {
        let mut c = Command::new(env!("CARGO_BIN_EXE_pipeline"));
        c.current_dir(self.path())
            .env_remove("GRANFLOW_STORE")
            .env_remove("RUST_LOG")
            .arg("--store")
            .arg(store);
        c
    }
    pub fn run(&self, args: &[&str]) -> Run {
        self.run_in(&self.store(), args)
    }
    /// `pipeline query FILE SQL --format csv`, as rows of fields (header dropped); the query must succeed.
    pub fn query_rows(&self, file: &str, sql: &str) -> Vec<Vec<String>> {
        let r = self.run(&["query", file, sql, "--format", "csv"]);
        r.ok();
        r.stdout
            .lines()
            .skip(1)
            .map(|l| l.split(',').map(str::to_string).collect())
            .collect()
    }
    pub fn run_in(&self, store: &Path, args: &[&str]) -> Run {
        let out = self.cmd_in(store).args(args).output().expect("binary runs");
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

/// The bytes of output table `table` of the last build of `file`, located through `outputs --json`.
pub fn table_bytes(t: &TestDir, file: &str, table: &str) -> Vec<u8> {
    let out = t.run(&["outputs", file, "--json"]);
    out.ok();
    let rows: serde_json::Value = serde_json::from_str(&out.stdout).unwrap();
    let row = rows
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["table"] == table)
        .unwrap_or_else(|| panic!("no {table}"));
    std::fs::read(row["path"].as_str().unwrap()).unwrap()
}

/// What a build killed with SIGKILL had printed, and whether the kill landed while it was still running.
pub struct Killed {
    pub stderr: String,
    pub interrupted: bool,
}

impl Killed {
    /// Stages the killed build reported as finished (`[k/n] NAME done in …`).
    pub fn finished(&self) -> Vec<String> {
        self.stderr
            .lines()
            .filter(|l| l.contains(" done in "))
            .filter_map(|l| l.split_whitespace().nth(1).map(str::to_string))
            .collect()
    }
}

/// Starts `pipeline build file`, waits until stage `stage` has logged `running` on stderr and `ready(store)`
/// holds, then kills the process with SIGKILL (`Child::kill`) and collects its stderr.
pub fn kill_build_during(t: &TestDir, file: &Path, stage: &str, ready: &dyn Fn(&Path) -> bool) -> Killed {
    use std::io::BufRead;
    use std::time::{Duration, Instant};
    let mut child = t
        .cmd()
        .args(["build", file.to_str().unwrap()])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("binary starts");
    let (tx, rx) = std::sync::mpsc::channel::<String>();
    let pipe = child.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        for line in std::io::BufReader::new(pipe).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    let marker = format!("] {stage} (");
    let deadline = Instant::now() + Duration::from_secs(60);
    let mut stderr = String::new();
    let mut running = false;
    loop {
        while let Ok(line) = rx.try_recv() {
            running |= line.contains(&marker) && line.contains(") running");
            stderr.push_str(&line);
            stderr.push('\n');
        }
        if running && ready(&t.store()) {
            break;
        }
        if let Ok(Some(_)) = child.try_wait() {
            break;
        }
        assert!(Instant::now() < deadline, "stage `{stage}` never started:\n{stderr}");
        std::thread::sleep(Duration::from_millis(2));
    }
    let interrupted = child.try_wait().ok().flatten().is_none();
    let _ = child.kill();
    child.wait().unwrap();
    reader.join().unwrap();
    stderr.extend(rx.try_iter().map(|l| l + "\n"));
    Killed { stderr, interrupted }
}

/// True when the store has a stage working directory (`tmp/<key>-<pid>-<n>/`) with at least one file in it.
pub fn tmp_has_files(store: &Path) -> bool {
    std::fs::read_dir(store.join("tmp"))
        .map(|d| {
            d.flatten()
                .any(|e| e.path().is_dir() && std::fs::read_dir(e.path()).map(|x| x.count() > 0).unwrap_or(false))
        })
        .unwrap_or(false)
}

/// Kill -9 during stage `stage`, then rebuild: the kill must land mid-stage, leave no manifest-less entry, the
/// stages that had finished must be reused (and reported as fresh), the rest re-run, the working directory be
/// cleaned and every table in `tables` be byte-identical to an uninterrupted build. Returns the resumed run.
pub fn assert_kill_and_resume(text: &str, stage: &str, tables: &[&str], ready: &dyn Fn(&Path) -> bool) -> Run {
    let reference = TestDir::new();
    let fr = reference.pipeline("p.toml", text);
    let full = reference.run(&["build", fr.to_str().unwrap()]);
    full.ok();

    let t = TestDir::new();
    let f = t.pipeline("p.toml", text);
    let fs = f.to_str().unwrap();
    let killed = kill_build_during(&t, &f, stage, ready);
    assert!(
        killed.interrupted,
        "the build finished before the kill; make `{stage}` longer:\n{}",
        killed.stderr
    );
    let finished = killed.finished();
    assert!(
        !finished.iter().any(|s| s == stage),
        "{stage} had finished:\n{}",
        killed.stderr
    );
    assert!(
        manifestless(&t.store()).is_empty(),
        "no manifest-less entry may be left readable"
    );
    // Only complete entries are listed and readable after the kill.
    if !finished.is_empty() {
        let listed = t.run(&["outputs", fs, "--json"]);
        listed.ok();
        let rows: serde_json::Value = serde_json::from_str(&listed.stdout).unwrap();
        for r in rows.as_array().unwrap() {
            assert!(
                finished.iter().any(|s| r["stage"] == s.as_str()),
                "output of an unfinished stage is listed: {r}"
            );
            let p = r["path"].as_str().unwrap();
            assert!(
                std::fs::metadata(p).is_ok_and(|m| m.len() > 0),
                "{p} is missing or empty"
            );
        }
    }
    let resumed = t.run(&["build", fs]);
    resumed.ok();
    let expected: Vec<String> = full.ran().into_iter().filter(|s| !finished.contains(s)).collect();
    assert_eq!(resumed.ran(), expected, "finished stages are reused, the rest re-run");
    assert!(
        resumed.stdout.contains(&format!("{} fresh (reused)", finished.len())),
        "{}",
        resumed.stdout
    );
    let leftovers = std::fs::read_dir(t.store().join("tmp")).map(|d| d.count()).unwrap_or(0);
    assert_eq!(leftovers, 0, "the killed build's working directory is cleaned up");
    for table in tables {
        let x = table_bytes(&reference, fr.to_str().unwrap(), table);
        let y = table_bytes(&t, fs, table);
        assert!(x.len() > 100, "{table} is empty");
        assert!(
            x == y,
            "{table} after an interrupted build differs from an uninterrupted build"
        );
    }
    resumed
}
