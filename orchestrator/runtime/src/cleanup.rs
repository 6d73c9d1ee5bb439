//! Removing a run's iceoryx2 files once none of its processes lives, and the leftovers of
//! runs whose orchestrator died (never of live ones).
//!
//! What is guaranteed: cleanup works only inside the per-user runs root
//! (`/dev/shm/ssw-<euid>/`), which must be a real directory (not a symlink) owned by the current
//! user with mode 0700, and is refused otherwise. It never follows a symlink, at any level:
//! the removal walks by directory fd (`fdwalk`), not by path. The runs root is opened with
//! `O_NOFOLLOW` and checked again with `fstat` on the open fd; a run's directory and every
//! directory below it is opened relative to its parent's fd with `openat(O_NOFOLLOW |
//! O_DIRECTORY)` and checked with `fstat` on the new fd (a directory of the current user on
//! the runs root's file system), its entries are listed from that fd and inspected with
//! `fstatat(AT_SYMLINK_NOFOLLOW)`, and each is removed with `unlinkat` on its parent's fd. A
//! symlink is unlinked (the link, never its target) or, as an entry of the runs root, left
//! alone; a directory swapped for a symlink between the `fstatat` and the `openat` fails the
//! open (ELOOP/ENOTDIR) and is unlinked instead. So renaming or exchanging entries under a
//! run while it is removed (`renameat2(RENAME_EXCHANGE)` of a folder and a link) can at worst
//! leave some of the run's files behind, never reach outside the tree. It removes only
//! entries owned by the current user, and in `/dev/shm` only regular files and sockets (a
//! flat drone layout's event sockets) with the run's prefix. Not guaranteed: a process of the
//! same user can still race the owner checks of non-directories inside a run (an entry of
//! another user swapped in after its `fstatat` is unlinked from the run's folder; the 0700
//! root keeps every other user out).
mod fdwalk;
#[cfg(test)]
mod tests;

use std::ffi::{CStr, CString};
use std::os::fd::{AsFd, OwnedFd};
use std::os::unix::fs::{DirBuilderExt, MetadataExt};
use std::path::{Path, PathBuf};

use swarm_world::protocol::{run_prefix, run_root};

use crate::spawn::process_alive;

/// File in a run's iceoryx2 root naming the orchestrator pid that owns the run.
const OWNER_FILE: &str = "owner.pid";

/// The runs root cannot be used safely.
#[derive(Debug, thiserror::Error)]
pub enum RootError {
    /// It could not be created or inspected.
    #[error("cannot use the runs root {path}: {source}")]
    Io {
        /// The root.
        path: PathBuf,
        /// Cause.
        #[source]
        source: std::io::Error,
    },
    /// It exists but another user could change it.
    #[error("refusing the runs root {path}: it is {what}, but must be a directory owned by you (uid {uid}) with mode 0700; remove it (or `chmod 700` it if it is yours) and run again")]
    Unsafe {
        /// The root.
        path: PathBuf,
        /// What is wrong with it.
        what: String,
        /// The current user.
        uid: u32,
    },
}

/// The effective uid of this process.
pub fn current_uid() -> u32 {
    #[allow(unsafe_code)]
    // SAFETY: geteuid has no preconditions and cannot fail.
    unsafe {
        libc::geteuid()
    }
}

/// Where all runs of this user keep their iceoryx2 root paths.
pub fn runs_root() -> PathBuf {
    run_root("x")
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from(format!("/dev/shm/ssw-{}", current_uid())))
}

/// A checked runs root and the shared-memory folder its runs use.
#[derive(Debug, Clone)]
pub struct RunsRoot {
    path: PathBuf,
    shm: PathBuf,
    uid: u32,
}

impl RunsRoot {
    /// Opens `path` (created with mode 0700 if absent) with `shm` as the shared-memory
    /// folder; refuses a root that is not a directory of this user with mode 0700.
    pub fn open(path: &Path, shm: &Path) -> Result<RunsRoot, RootError> {
        let io = |source| RootError::Io {
            path: path.to_path_buf(),
            source,
        };
        swarm_world::protocol::folder::create_private_folder(path).map_err(io)?;
        Self::existing(path, shm)?.ok_or_else(|| io(std::io::ErrorKind::NotFound.into()))
    }

    /// Checks `path` without creating it: `None` if it does not exist.
    pub fn existing(path: &Path, shm: &Path) -> Result<Option<RunsRoot>, RootError> {
        let uid = current_uid();
        let md = match std::fs::symlink_metadata(path) {
            Ok(md) => md,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(source) => {
                return Err(RootError::Io {
                    path: path.to_path_buf(),
                    source,
                })
            }
        };
        let what = if md.file_type().is_symlink() {
            Some("a symlink".to_string())
        } else if !md.is_dir() {
            Some("not a directory".to_string())
        } else if md.uid() != uid {
            Some(format!("owned by uid {}", md.uid()))
        } else if md.mode() & 0o777 != 0o700 {
            Some(format!("of mode {:04o}", md.mode() & 0o777))
        } else {
            None
        };
        match what {
            Some(what) => Err(RootError::Unsafe {
                path: path.to_path_buf(),
                what,
                uid,
            }),
            None => Ok(Some(RunsRoot {
                path: path.to_path_buf(),
                shm: shm.to_path_buf(),
                uid,
            })),
        }
    }

    /// The default root of this user, created if absent.
    pub fn open_default() -> Result<RunsRoot, RootError> {
        Self::open(&runs_root(), Path::new("/dev/shm"))
    }

    /// The root's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Creates the run's root path and marks the run as owned by this process.
    pub fn claim(&self, run_id: &str) -> Result<(), RootError> {
        let dir = self.path.join(run_id);
        let io = |source| RootError::Io {
            path: dir.clone(),
            source,
        };
        match std::fs::DirBuilder::new().mode(0o700).create(&dir) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
            Err(e) => return Err(io(e)),
        }
        if !std::fs::symlink_metadata(&dir).map_err(io)?.is_dir() {
            return Err(io(std::io::Error::other("not a directory")));
        }
        std::fs::write(dir.join(OWNER_FILE), std::process::id().to_string()).map_err(io)
    }

    /// The run's files in the shared-memory folder and its root path.
    pub fn leftovers(&self, run_id: &str) -> Vec<PathBuf> {
        let prefix = run_prefix(run_id);
        let mut found = Vec::new();
        if let Ok(dir) = std::fs::read_dir(&self.shm) {
            for e in dir.flatten() {
                if e.file_name().to_string_lossy().starts_with(&prefix) {
                    found.push(e.path());
                }
            }
        }
        let root = self.path.join(run_id);
        if std::fs::symlink_metadata(&root).is_ok() {
            found.push(root);
        }
        found
    }

    /// Removes every file of the run. Call only when none of its processes is alive.
    pub fn remove_run(&self, run_id: &str) {
        if !valid_run_id(run_id) {
            return;
        }
        let prefix = run_prefix(run_id);
        if let Ok(dir) = std::fs::read_dir(&self.shm) {
            for e in dir.flatten() {
                if !e.file_name().to_string_lossy().starts_with(&prefix) {
                    continue;
                }
                let p = e.path();
                // Only our regular files and sockets (a flat drone layout's event sockets
                // are here: `protocol::DroneLayout`): never a link, a device or another
                // user's segment.
                let ours = std::fs::symlink_metadata(&p).is_ok_and(|m| {
                    use std::os::unix::fs::FileTypeExt;
                    (m.is_file() || m.file_type().is_socket()) && m.uid() == self.uid
                });
                if ours {
                    let _ = std::fs::remove_file(&p);
                }
            }
        }
        let Some((root, dev)) = self.open_fd() else {
            return;
        };
        let Ok(name) = CString::new(run_id) else {
            return;
        };
        let walk = fdwalk::Walk { uid: self.uid, dev };
        walk.remove(root.as_fd(), &name, 0);
    }

    /// The runs root opened as a directory (not through a symlink) and its device, if the
    /// open fd is still a directory of this user with mode 0700.
    fn open_fd(&self) -> Option<(OwnedFd, u64)> {
        let fd = fdwalk::open_dir(&self.path).ok()?;
        let st = fdwalk::fstat(fd.as_fd()).ok()?;
        (st.is_dir() && st.uid == self.uid && st.mode & 0o777 == 0o700).then_some((fd, st.dev))
    }

    /// The pid in `owner.pid` of the run `name` of the open runs root, if `name` is a real
    /// directory of this user and the file a regular one.
    fn owner_pid(&self, root: &OwnedFd, name: &CStr) -> Option<u32> {
        let st = fdwalk::fstatat(root.as_fd(), name).ok()?;
        if !st.is_dir() || st.uid != self.uid {
            return None;
        }
        let run = fdwalk::open_dir_at(root.as_fd(), name).ok()?;
        let st = fdwalk::fstat(run.as_fd()).ok()?;
        if !st.is_dir() || st.uid != self.uid {
            return None;
        }
        let owner = CString::new(OWNER_FILE).expect("no NUL in a literal");
        let text = fdwalk::read_file_at(run.as_fd(), &owner, 64).ok()?;
        text.trim().parse::<u32>().ok()
    }

    /// Removes the files of runs whose orchestrator is dead; returns their ids. Only real
    /// directories of this user with a run id for a name and a regular `owner.pid` count.
    pub fn remove_stale_runs(&self) -> Vec<String> {
        let mut removed = Vec::new();
        let Some((root, _)) = self.open_fd() else {
            return removed;
        };
        let Ok(names) = fdwalk::list(root.as_fd()) else {
            return removed;
        };
        for name in names {
            let Ok(id) = name.to_str() else {
                continue;
            };
            if !valid_run_id(id) {
                continue;
            }
            if let Some(pid) = self.owner_pid(&root, &name) {
                if !process_alive(pid) {
                    self.remove_run(id);
                    removed.push(id.to_string());
                }
            }
        }
        removed
    }
}

/// The characters `protocol::run_config` accepts: nothing that could leave the root.
fn valid_run_id(id: &str) -> bool {
    !id.is_empty()
        && id.len() <= swarm_world::protocol::MAX_RUN_ID_LEN
        && id
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
}

/// Creates the run's root path in the default runs root and marks it as this process's.
pub fn claim(run_id: &str) -> Result<(), RootError> {
    RunsRoot::open_default()?.claim(run_id)
}

/// The run's files in `/dev/shm` and its root path.
pub fn leftovers(run_id: &str) -> Vec<PathBuf> {
    match RunsRoot::existing(&runs_root(), Path::new("/dev/shm")) {
        Ok(Some(root)) => root.leftovers(run_id),
        _ => Vec::new(),
    }
}

/// Removes every file of the run. Call only when none of its processes is alive. Does
/// nothing if the runs root is absent or refused.
pub fn remove_run_files(run_id: &str) {
    if let Ok(Some(root)) = RunsRoot::existing(&runs_root(), Path::new("/dev/shm")) {
        root.remove_run(run_id);
    }
}

/// Removes the files of runs whose orchestrator is dead; returns their ids. An absent
/// runs root has none; a refused one is an error.
pub fn remove_stale_runs() -> Result<Vec<String>, RootError> {
    Ok(RunsRoot::existing(&runs_root(), Path::new("/dev/shm"))?
        .map(|r| r.remove_stale_runs())
        .unwrap_or_default())
}
