//! Executes a plan: runs stale stages in order inside the store's working directories, commits each output
//! atomically, and records the build after every stage so an interrupted build resumes where it stopped.
use super::error::{PipelineError, StageError};
use super::manifest::{InputRef, Manifest, now_unix};
use super::paths::project_dir;
use super::plan::{Plan, Status};
use super::spec::PipelineSpec;
use super::stage::{InputArtifact, StageCtx};
use super::store::{StageRecord, Store};
use std::io::IsTerminal;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

/// How a stage that ran went.
#[derive(Debug, Clone, PartialEq)]
pub struct StageRun {
    pub stage: String,
    pub kind: &'static str,
    pub wall_time_s: f64,
}

/// Runs every stale stage of `plan`. `threads` = 0 uses all cores.
pub fn execute(
    spec: &PipelineSpec,
    plan: &Plan,
    store: &Store,
    threads: usize,
) -> Result<Vec<StageRun>, PipelineError> {
    let pool = crate::core::par::pool(threads);
    let threads_used = pool.current_num_threads();
    let project = project_dir(&spec.file);
    let mut record = store.read_record(&spec.file).unwrap_or_default();
    // Stages removed from (or renamed in) the file are no longer part of its latest build: `outputs`, `query`
    // and `export` must not show their tables.
    record.stages.retain(|name, _| spec.stage(name).is_some());
    record.file = spec.file.display().to_string();
    record.pipeline = spec.meta.name.clone();
    let total = plan.stale().count();
    let mut runs = Vec::new();
    let mut done = 0;
    for node in &plan.nodes {
        let stage = spec.stage(&node.name).expect("planned stages exist");
        let stage_record = StageRecord {
            kind: node.kind.to_string(),
            key: node.key.clone(),
            params: stage.params.params_json(),
            inputs: node.inputs.clone(),
        };
        if node.status == Status::Fresh {
            record.stages.insert(node.name.clone(), stage_record);
            continue;
        }
        done += 1;
        let inputs: Vec<InputArtifact> = node
            .inputs
            .iter()
            .map(|i| {
                let n = plan.node(i).expect("inputs are planned");
                let manifest = store.lookup(&n.key).expect("inputs complete before their consumers");
                InputArtifact {
                    stage: i.clone(),
                    kind: n.kind.to_string(),
                    dir: store.entry_dir(&n.key),
                    manifest,
                }
            })
            .collect();
        let entry = store.begin(&node.key)?;
        eprintln!(
            "[{done}/{total}] {} ({}) running — key {}",
            node.name,
            node.kind,
            &node.key[..16]
        );
        tracing::info!(stage = %node.name, key = %node.key, reason = %node.reason, "running stage");
        let progress = Progress::new(&node.name);
        let report = |f: f64| progress.set(f);
        let ctx = StageCtx {
            pipeline: &spec.meta.name,
            stage: &node.name,
            key: &node.key,
            out_dir: &entry.dir,
            inputs: &inputs,
            scene: &spec.scene,
            threads: threads_used,
            project_dir: &project,
            progress: &report,
            store,
            schema_by_name: super::registry::schema_by_name,
        };
        let t0 = Instant::now();
        let result: Result<_, StageError> = pool.install(|| stage.params.run(&ctx));
        progress.finish();
        let outputs = match result {
            Ok(o) => o,
            Err(source) => {
                let _ = std::fs::remove_dir_all(&entry.dir);
                store.write_record(&spec.file, &record)?;
                return Err(PipelineError::Stage {
                    stage: node.name.clone(),
                    kind: node.kind,
                    source: Box::new(source),
                });
            }
        };
        let wall = t0.elapsed().as_secs_f64();
        let manifest = Manifest {
            key: node.key.clone(),
            stage: node.name.clone(),
            kind: node.kind.to_string(),
            stage_version: stage.params.version(),
            crate_version: env!("CARGO_PKG_VERSION").to_string(),
            params: stage.params.params_json(),
            inputs: inputs
                .iter()
                .map(|i| InputRef {
                    stage: i.stage.clone(),
                    key: i.manifest.key.clone(),
                })
                .collect(),
            wall_time_s: wall,
            created_unix_s: now_unix(),
            outputs,
        };
        store.commit(entry, &manifest)?;
        record.stages.insert(node.name.clone(), stage_record);
        record.updated_unix_s = now_unix();
        store.write_record(&spec.file, &record)?;
        eprintln!("[{done}/{total}] {} done in {wall:.2} s", node.name);
        runs.push(StageRun {
            stage: node.name.clone(),
            kind: node.kind,
            wall_time_s: wall,
        });
    }
    record.updated_unix_s = now_unix();
    store.write_record(&spec.file, &record)?;
    Ok(runs)
}

/// Progress display: an indicatif bar when stderr is a terminal, otherwise a log line every 10 %.
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    name: String,
    last_decile: AtomicU64,
}

impl Progress {
    fn new(name: &str) -> Self {
        let bar = std::io::stderr().is_terminal().then(|| {
            let b = indicatif::ProgressBar::new(1000);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "  {msg:12} [{bar:40}] {percent:>3}% {elapsed_precise} eta {eta}",
                )
                .expect("valid template")
                .progress_chars("=> "),
            );
            b.set_message(name.to_string());
            b
        });
        Self {
            bar,
            name: name.to_string(),
            last_decile: AtomicU64::new(0),
        }
    }
    fn set(&self, fraction: f64) {
        let f = fraction.clamp(0.0, 1.0);
        if let Some(b) = &self.bar {
            b.set_position((f * 1000.0) as u64);
        } else {
            let d = (f * 10.0).floor() as u64;
            if d > self.last_decile.fetch_max(d, Ordering::Relaxed) && d < 10 {
                eprintln!("  {} {}%", self.name, d * 10);
            }
        }
    }
    fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}
