//! The one publisher of reports: copies a stage's report files from its store entry to
//! `<project>/reports/<pipeline>/`, replacing the previous copy atomically (temp directory, fsync, rename), so a
//! reader never sees a half-written report and an interrupted build leaves the old one in place.
use super::ReportError;
use std::path::{Path, PathBuf};

fn fs_err(path: &Path, action: &'static str) -> impl FnOnce(std::io::Error) -> ReportError {
    let path = path.to_path_buf();
    move |source| ReportError::Fs { path, action, source }
}

/// Publishes `names` (paths relative to `from`, e.g. `report.md`, `plots/a.svg`) to `reports_dir/name/`; returns
/// the published directory.
pub fn publish(from: &Path, names: &[String], reports_dir: &Path, name: &str) -> Result<PathBuf, ReportError> {
    std::fs::create_dir_all(reports_dir).map_err(fs_err(reports_dir, "create"))?;
    let target = reports_dir.join(name);
    let tmp = reports_dir.join(format!(".{name}.tmp-{}", std::process::id()));
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).map_err(fs_err(&tmp, "remove"))?;
    }
    std::fs::create_dir_all(&tmp).map_err(fs_err(&tmp, "create"))?;
    for n in names {
        let dest = tmp.join(n);
        if let Some(parent) = dest.parent() {
            std::fs::create_dir_all(parent).map_err(fs_err(parent, "create"))?;
        }
        std::fs::copy(from.join(n), &dest).map_err(fs_err(&dest, "copy report file to"))?;
    }
    crate::core::atomic::sync_tree(&tmp).map_err(fs_err(&tmp, "fsync"))?;
    if target.exists() {
        let old = reports_dir.join(format!(".{name}.old-{}", std::process::id()));
        std::fs::rename(&target, &old).map_err(fs_err(&target, "move aside"))?;
        std::fs::rename(&tmp, &target).map_err(fs_err(&target, "rename into place"))?;
        std::fs::remove_dir_all(&old).map_err(fs_err(&old, "remove"))?;
    } else {
        std::fs::rename(&tmp, &target).map_err(fs_err(&target, "rename into place"))?;
    }
    Ok(target)
}

#[cfg(test)]
mod tests {
    #[test]
    fn publishing_replaces_the_whole_previous_copy() {
        let d = tempfile::tempdir().unwrap();
        let (src, reports) = (d.path().join("entry"), d.path().join("reports"));
        std::fs::create_dir_all(src.join("sub")).unwrap();
        std::fs::write(src.join("a.md"), "one").unwrap();
        std::fs::write(src.join("sub/b.svg"), "<svg/>").unwrap();
        let names = vec!["a.md".to_string(), "sub/b.svg".to_string()];
        let out = super::publish(&src, &names, &reports, "p").unwrap();
        assert_eq!(std::fs::read_to_string(out.join("sub/b.svg")).unwrap(), "<svg/>");
        std::fs::write(src.join("a.md"), "two").unwrap();
        super::publish(&src, &names[..1], &reports, "p").unwrap();
        assert_eq!(std::fs::read_to_string(out.join("a.md")).unwrap(), "two");
        assert!(!out.join("sub/b.svg").exists(), "files of the previous copy are gone");
        let leftovers: Vec<_> = std::fs::read_dir(&reports)
            .unwrap()
            .flatten()
            .map(|e| e.file_name())
            .collect();
        assert_eq!(leftovers, vec![std::ffi::OsString::from("p")]);
    }
}
