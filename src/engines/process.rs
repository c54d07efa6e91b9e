//! Locating and running an engine executable: PATH search, the optional `mpirun` wrapper (with
//! `--allow-run-as-root` when running as root), and errors that carry the command line and the output tail.
use super::{ExternalEngine, ExternalError};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// Resolves `program` (a path, or a name searched on PATH) to an executable file.
pub fn find_executable(program: &str) -> Result<PathBuf, ExternalError> {
    let path = std::env::var("PATH").unwrap_or_default();
    let not_found = || ExternalError::NotFound {
        program: program.to_string(),
        path: path.clone(),
    };
    if program.contains('/') {
        let p = PathBuf::from(program);
        return if p.is_file() { Ok(p) } else { Err(not_found()) };
    }
    std::env::split_paths(&path)
        .map(|d| d.join(program))
        .find(|p| p.is_file())
        .ok_or_else(not_found)
}

/// Whether this process runs as root (Open MPI refuses to start as root without `--allow-run-as-root`).
fn running_as_root() -> bool {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("Uid:"))
                .and_then(|l| l.split_whitespace().nth(1).map(|u| u == "0"))
        })
        .unwrap_or(false)
}

/// The argv that runs `exe args…` with `e.mpi_procs` processes.
pub fn command_line(e: &ExternalEngine, exe: &Path, args: &[String]) -> Result<Vec<String>, ExternalError> {
    let mut argv = Vec::new();
    if e.mpi_procs > 1 {
        argv.push(find_executable(&e.mpirun)?.display().to_string());
        if running_as_root() && !e.mpirun_args.iter().any(|a| a == "--allow-run-as-root") {
            argv.push("--allow-run-as-root".into());
        }
        argv.extend(e.mpirun_args.iter().cloned());
        argv.push("-np".into());
        argv.push(e.mpi_procs.to_string());
    }
    argv.push(exe.display().to_string());
    argv.extend(args.iter().cloned());
    Ok(argv)
}

/// Last `n` lines of a text file (empty when unreadable).
pub fn tail(path: &Path, n: usize) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let lines: Vec<&str> = text.lines().collect();
    lines[lines.len().saturating_sub(n)..].join("\n")
}

/// Runs `argv` in `dir` with stdout/stderr captured to `stdout.txt`/`stderr.txt` there; a non-zero exit becomes
/// [`ExternalError::Failed`] with the tail of both streams.
pub fn run(argv: &[String], dir: &Path) -> Result<(), ExternalError> {
    let command = argv.join(" ");
    let out_path = dir.join("stdout.txt");
    let err_path = dir.join("stderr.txt");
    let out = std::fs::File::create(&out_path).map_err(ExternalError::fs(&out_path, "create"))?;
    let err = std::fs::File::create(&err_path).map_err(ExternalError::fs(&err_path, "create"))?;
    let (prog, rest) = argv.split_first().ok_or_else(|| ExternalError::Unsupported {
        engine: "external",
        what: "empty command line".into(),
    })?;
    let status = Command::new(prog)
        .args(rest)
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(out)
        .stderr(err)
        .status()
        .map_err(|source| ExternalError::Spawn {
            command: command.clone(),
            source,
        })?;
    if !status.success() {
        let mut t = tail(&out_path, 15);
        let e = tail(&err_path, 15);
        if !e.is_empty() {
            t.push_str("\n--- stderr ---\n");
            t.push_str(&e);
        }
        return Err(ExternalError::Failed {
            command,
            status: status.to_string(),
            tail: t,
        });
    }
    Ok(())
}
