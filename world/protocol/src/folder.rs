//! A drone's folder on the host: created by the world before any agent starts, with the
//! alias of a confined layout (`protocol::DroneLayout::alias`).
use std::io;
use std::path::Path;

/// Creates a drone folder (mode 0700) if it is missing.
pub fn create_folder(folder: &Path) -> io::Result<()> {
    use std::os::unix::fs::DirBuilderExt;
    std::fs::DirBuilder::new()
        .recursive(true)
        .mode(0o700)
        .create(folder)
}

/// Creates the folder `path` (its parent must exist) with mode 0700 exactly: the mode is set
/// again after creation, since the umask may have narrowed it. True when it was made; an
/// existing folder is left as it is (its owner checks it).
pub fn create_private_folder(path: &Path) -> io::Result<bool> {
    use std::os::unix::fs::{DirBuilderExt, PermissionsExt};
    match std::fs::DirBuilder::new().mode(0o700).create(path) {
        Ok(()) => {
            std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o700))?;
            Ok(true)
        }
        Err(e) if e.kind() == io::ErrorKind::AlreadyExists => Ok(false),
        Err(e) => Err(e),
    }
}

/// Creates the symlink `link` → `target` (`protocol::DroneLayout::alias`) and its parent
/// folders; an existing link (a restarted world's) is kept.
pub fn create_alias(link: &Path, target: &str) -> io::Result<()> {
    if let Some(parent) = link.parent() {
        create_folder(parent)?;
    }
    match std::os::unix::fs::symlink(target, link) {
        Err(e) if e.kind() == io::ErrorKind::AlreadyExists => Ok(()),
        other => other,
    }
}
