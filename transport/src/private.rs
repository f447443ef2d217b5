//! Directories only this user may use: where the runtime keeps its lock files, the children's
//! reports and traces, and where iceoryx2 keeps its node and service files. A directory another
//! user made (or a link planted where it should be) could let them feed a run a report, read its
//! traces, or block it.

use std::os::unix::fs::{DirBuilderExt, MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};

/// The current user's id.
pub fn uid() -> u32 {
    // SAFETY: getuid has no preconditions and cannot fail.
    unsafe { libc::getuid() }
}

/// Makes `dir` (mode 0700) if it does not exist, its parents as needed; if it exists, it must be
/// a directory — not a link — owned by this user that nobody else may write to (no group or
/// other write bit: iceoryx2 makes its own root 0750). Returns why not, naming the directory.
pub fn private_dir(dir: &Path) -> Result<(), String> {
    match std::fs::symlink_metadata(dir) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            if let Some(parent) = dir.parent() {
                std::fs::create_dir_all(parent)
                    .map_err(|e| format!("{}: {e}", parent.display()))?;
            }
            match std::fs::DirBuilder::new().mode(0o700).create(dir) {
                Ok(()) => Ok(()),
                // Made by another process of ours meanwhile: checked below like any other.
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => check(dir),
                Err(e) => Err(format!("{}: {e}", dir.display())),
            }
            .and_then(|()| check(dir))
        }
        Err(e) => Err(format!("{}: {e}", dir.display())),
        Ok(_) => check(dir),
    }
}

fn check(dir: &Path) -> Result<(), String> {
    let m = std::fs::symlink_metadata(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let refuse = |why: String| {
        Err(format!(
            "{}: {why}; a forkflow directory must be this user's own (remove it, or set XDG_RUNTIME_DIR)",
            dir.display()
        ))
    };
    if m.file_type().is_symlink() {
        return refuse("a symbolic link, not a directory".into());
    }
    if !m.is_dir() {
        return refuse("not a directory".into());
    }
    if m.uid() != uid() {
        return refuse(format!("owned by user {}, not {}", m.uid(), uid()));
    }
    let mode = m.permissions().mode() & 0o777;
    if mode & 0o022 != 0 {
        return refuse(format!("mode {mode:o}: others may write to it"));
    }
    Ok(())
}

/// This user's private directory for forkflow's runtime files: `$XDG_RUNTIME_DIR/forkflow` when
/// the session has one, else `forkflow-<uid>` in the temporary directory; made and checked
/// ([`private_dir`]).
pub fn runtime_dir() -> Result<PathBuf, String> {
    let dir = match std::env::var_os("XDG_RUNTIME_DIR").filter(|d| !d.is_empty()) {
        Some(d) => PathBuf::from(d).join("forkflow"),
        None => std::env::temp_dir().join(format!("forkflow-{}", uid())),
    };
    private_dir(&dir)?;
    Ok(dir)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_private_dir_is_made_closed_and_one_open_to_others_or_a_link_is_refused() {
        let base = std::env::temp_dir().join(format!("ff-private-test-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&base);
        let dir = base.join("a");
        private_dir(&dir).unwrap();
        let mode = std::fs::metadata(&dir).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o700);
        // Again: it exists and is fine.
        private_dir(&dir).unwrap();
        // Readable by the group: taken; writable by it: refused, saying so.
        std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o750)).unwrap();
        private_dir(&dir).unwrap();
        std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o770)).unwrap();
        let e = private_dir(&dir).unwrap_err();
        assert!(e.contains("mode 770: others may write to it"), "{e}");
        // A link where the directory should be: refused, even to a good directory.
        std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700)).unwrap();
        let link = base.join("b");
        std::os::unix::fs::symlink(&dir, &link).unwrap();
        let e = private_dir(&link).unwrap_err();
        assert!(e.contains("symbolic link"), "{e}");
        // A file.
        let file = base.join("c");
        std::fs::write(&file, b"x").unwrap();
        assert!(private_dir(&file).unwrap_err().contains("not a directory"));
        let _ = std::fs::remove_dir_all(&base);
    }
}
