//! Paths named in pipeline files (input tables, STL files, report directories) are resolved relative to the
//! project directory and may not escape it: `..` components, absolute paths outside the project and symlinks
//! pointing outside are refused with a configuration error naming the key.
use super::error::PipelineError;
use std::path::{Component, Path, PathBuf};

/// Resolves `value` (from key `key` of pipeline file `file`) inside `project`.
pub fn resolve_in_project(file: &Path, project: &Path, key: &str, value: &str) -> Result<PathBuf, PipelineError> {
    let refuse = |why: &str| {
        PipelineError::config(
            file,
            key,
            format!(
                "path `{value}` {why} (paths must stay inside the project {})",
                project.display()
            ),
        )
    };
    if value.trim().is_empty() {
        return Err(refuse("is empty"));
    }
    let p = Path::new(value);
    if p.components().any(|c| matches!(c, Component::ParentDir)) {
        return Err(refuse("contains `..`"));
    }
    let project = std::fs::canonicalize(project).unwrap_or_else(|_| project.to_path_buf());
    let joined = if p.is_absolute() {
        p.to_path_buf()
    } else {
        project.join(p)
    };
    if !joined.starts_with(&project) {
        return Err(refuse("is outside the project"));
    }
    // Follow symlinks of the longest existing prefix: the real location must be inside the project too.
    let mut existing = joined.clone();
    let mut rest = Vec::new();
    while !existing.exists() {
        match (existing.file_name().map(|n| n.to_os_string()), existing.parent()) {
            (Some(name), Some(parent)) => {
                rest.push(name);
                existing = parent.to_path_buf();
            }
            _ => break,
        }
    }
    let real = std::fs::canonicalize(&existing).unwrap_or(existing);
    if !real.starts_with(&project) {
        return Err(refuse("resolves (through a symlink) outside the project"));
    }
    Ok(rest.into_iter().rev().fold(real, |acc, n| acc.join(n)))
}

/// The project directory of a pipeline file: the parent of its `pipelines/` folder, else its own folder.
pub fn project_dir(file: &Path) -> PathBuf {
    let abs = std::fs::canonicalize(file).unwrap_or_else(|_| file.to_path_buf());
    let parent = abs.parent().map(Path::to_path_buf).unwrap_or_default();
    if parent.file_name().is_some_and(|n| n == "pipelines") {
        parent.parent().map(Path::to_path_buf).unwrap_or(parent)
    } else {
        parent
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn refuses_escapes_and_accepts_inside_paths() {
        let d = tempfile::tempdir().unwrap();
        let proj = d.path().join("proj");
        std::fs::create_dir_all(proj.join("data")).unwrap();
        let f = proj.join("pipelines/p.toml");
        assert!(resolve_in_project(&f, &proj, "k", "data/x.parquet").is_ok());
        assert!(resolve_in_project(&f, &proj, "k", "../x").is_err());
        assert!(resolve_in_project(&f, &proj, "k", "/etc/passwd").is_err());
        assert!(resolve_in_project(&f, &proj, "k", "").is_err());
        std::os::unix::fs::symlink(d.path(), proj.join("link")).unwrap();
        let e = resolve_in_project(&f, &proj, "stages.t.params.path", "link/secret").unwrap_err();
        assert!(
            e.to_string().contains("symlink") && e.to_string().contains("stages.t.params.path"),
            "{e}"
        );
    }
}
