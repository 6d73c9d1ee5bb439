//! The removal walk by directory fd: every directory is opened relative to its parent's fd
//! with `O_NOFOLLOW | O_DIRECTORY` and checked with `fstat` on the opened fd, its entries are
//! listed from that fd and inspected with `fstatat(AT_SYMLINK_NOFOLLOW)`, and every name is
//! removed with `unlinkat` on the fd of the directory that holds it. No path is resolved
//! twice, so swapping a directory for a symlink between a check and the descent (e.g. with
//! `renameat2(RENAME_EXCHANGE)`) makes the walk unlink the link, never enter its target.
use std::ffi::{CStr, CString};
use std::io::{self, Read};
use std::os::fd::{AsFd, AsRawFd, BorrowedFd, FromRawFd, IntoRawFd, OwnedFd};
use std::os::unix::ffi::OsStrExt;
use std::path::Path;

/// Deeper trees than this are not iceoryx2's: leave them rather than recurse without end.
pub(super) const MAX_DEPTH: usize = 16;

/// Flags of every directory open: never a link, never anything but a directory.
const DIR_FLAGS: libc::c_int =
    libc::O_RDONLY | libc::O_DIRECTORY | libc::O_NOFOLLOW | libc::O_CLOEXEC;

/// The fields of a `stat` the walk checks.
#[derive(Debug, Clone, Copy)]
pub(super) struct Stat {
    /// Device of the file system holding the inode.
    pub dev: u64,
    /// Owner.
    pub uid: u32,
    /// Type and permission bits.
    pub mode: u32,
}

impl Stat {
    fn of(st: &libc::stat) -> Stat {
        Stat {
            dev: st.st_dev,
            uid: st.st_uid,
            mode: st.st_mode,
        }
    }

    /// A directory (never true of a symlink: stats here do not follow links).
    pub fn is_dir(&self) -> bool {
        self.mode & libc::S_IFMT == libc::S_IFDIR
    }

    /// A regular file.
    pub fn is_file(&self) -> bool {
        self.mode & libc::S_IFMT == libc::S_IFREG
    }
}

/// `Err(errno)` if `rc` is -1, else `Ok(rc)`.
fn check(rc: libc::c_int) -> io::Result<libc::c_int> {
    if rc == -1 {
        Err(io::Error::last_os_error())
    } else {
        Ok(rc)
    }
}

/// Owns the fd a successful open returned.
fn owned(fd: libc::c_int) -> io::Result<OwnedFd> {
    let fd = check(fd)?;
    // SAFETY: `fd` was just returned by a successful open and nothing else owns it.
    #[allow(unsafe_code)]
    let fd = unsafe { OwnedFd::from_raw_fd(fd) };
    Ok(fd)
}

/// Opens the directory at `path` itself (its last component must not be a symlink).
pub(super) fn open_dir(path: &Path) -> io::Result<OwnedFd> {
    let c = CString::new(path.as_os_str().as_bytes())?;
    // SAFETY: `c` is a valid NUL-terminated string; open(2) has no other precondition.
    #[allow(unsafe_code)]
    let fd = unsafe { libc::open(c.as_ptr(), DIR_FLAGS) };
    owned(fd)
}

/// Opens the directory `name` of `dir`, never through a symlink: ELOOP or ENOTDIR if `name`
/// is not (or no longer) a directory.
pub(super) fn open_dir_at(dir: BorrowedFd<'_>, name: &CStr) -> io::Result<OwnedFd> {
    // SAFETY: `dir` is an open fd and `name` a valid NUL-terminated string.
    #[allow(unsafe_code)]
    let fd = unsafe { libc::openat(dir.as_raw_fd(), name.as_ptr(), DIR_FLAGS) };
    owned(fd)
}

/// Up to `limit` bytes of the regular file `name` of `dir`, opened without following a
/// symlink and without blocking (a FIFO swapped in cannot hang the caller).
pub(super) fn read_file_at(dir: BorrowedFd<'_>, name: &CStr, limit: u64) -> io::Result<String> {
    let flags =
        libc::O_RDONLY | libc::O_NOFOLLOW | libc::O_CLOEXEC | libc::O_NONBLOCK | libc::O_NOCTTY;
    // SAFETY: `dir` is an open fd and `name` a valid NUL-terminated string.
    #[allow(unsafe_code)]
    let fd = owned(unsafe { libc::openat(dir.as_raw_fd(), name.as_ptr(), flags) })?;
    let st = fstat(fd.as_fd())?;
    if !st.is_file() {
        return Err(io::Error::other("not a regular file"));
    }
    let mut s = String::new();
    std::fs::File::from(fd).take(limit).read_to_string(&mut s)?;
    Ok(s)
}

/// `fstat` of an open fd.
pub(super) fn fstat(fd: BorrowedFd<'_>) -> io::Result<Stat> {
    let mut st = std::mem::MaybeUninit::<libc::stat>::uninit();
    // SAFETY: `fd` is open and `st` points to writable memory of a `struct stat`.
    #[allow(unsafe_code)]
    check(unsafe { libc::fstat(fd.as_raw_fd(), st.as_mut_ptr()) })?;
    // SAFETY: fstat succeeded, so it filled in `st`.
    #[allow(unsafe_code)]
    let st = unsafe { st.assume_init() };
    Ok(Stat::of(&st))
}

/// `fstatat` of the entry `name` of `dir`, not following a symlink.
pub(super) fn fstatat(dir: BorrowedFd<'_>, name: &CStr) -> io::Result<Stat> {
    let mut st = std::mem::MaybeUninit::<libc::stat>::uninit();
    // SAFETY: `dir` is open, `name` NUL-terminated, `st` writable memory of a `struct stat`.
    #[allow(unsafe_code)]
    check(unsafe {
        libc::fstatat(
            dir.as_raw_fd(),
            name.as_ptr(),
            st.as_mut_ptr(),
            libc::AT_SYMLINK_NOFOLLOW,
        )
    })?;
    // SAFETY: fstatat succeeded, so it filled in `st`.
    #[allow(unsafe_code)]
    let st = unsafe { st.assume_init() };
    Ok(Stat::of(&st))
}

/// Removes the name `name` from `dir`: an empty directory with `dir_entry`, anything else
/// (a symlink is the link itself) without. Never resolves `name` beyond `dir`.
fn unlinkat(dir: BorrowedFd<'_>, name: &CStr, dir_entry: bool) -> io::Result<()> {
    let flags = if dir_entry { libc::AT_REMOVEDIR } else { 0 };
    // SAFETY: `dir` is open and `name` a valid NUL-terminated string.
    #[allow(unsafe_code)]
    check(unsafe { libc::unlinkat(dir.as_raw_fd(), name.as_ptr(), flags) }).map(|_| ())
}

/// The names in the directory `dir` (without `.` and `..`), read through a duplicate of it.
pub(super) fn list(dir: BorrowedFd<'_>) -> io::Result<Vec<CString>> {
    let dup = dir.try_clone_to_owned()?;
    // SAFETY: `dup` is an open directory fd; on success the stream owns it (closedir closes
    // it), so ownership is released to it only then.
    #[allow(unsafe_code)]
    let stream = unsafe { libc::fdopendir(dup.as_raw_fd()) };
    if stream.is_null() {
        return Err(io::Error::last_os_error());
    }
    let _ = dup.into_raw_fd();
    let mut names = Vec::new();
    // SAFETY: `stream` is a valid DIR*; the duplicate shares the offset of `dir`, so start
    // from the beginning whatever was read before.
    #[allow(unsafe_code)]
    unsafe {
        libc::rewinddir(stream)
    };
    loop {
        // SAFETY: `stream` is a valid DIR* used by this thread only; the entry it returns
        // stays valid until the next readdir or closedir, and is copied out before either.
        #[allow(unsafe_code)]
        let name = unsafe {
            let entry = libc::readdir(stream);
            if entry.is_null() {
                break;
            }
            CStr::from_ptr((*entry).d_name.as_ptr()).to_owned()
        };
        if name.as_bytes() != b"." && name.as_bytes() != b".." {
            names.push(name);
        }
    }
    // SAFETY: `stream` is valid and not used after this; closedir also closes `dup`.
    #[allow(unsafe_code)]
    unsafe {
        libc::closedir(stream)
    };
    Ok(names)
}

/// A removal of entries owned by `uid` on the file system `dev` (the runs root's).
#[derive(Debug, Clone, Copy)]
pub(super) struct Walk {
    /// The only owner whose entries are removed.
    pub uid: u32,
    /// The only file system a directory is descended on.
    pub dev: u64,
}

impl Walk {
    /// Removes the entry `name` of `dir` (at `depth` below the run directory, which is 0)
    /// without following symlinks: a directory is opened by fd, emptied entry by entry and
    /// removed; anything else, a symlink included, is unlinked. Entries of another user are
    /// left, and so is every directory above them, and so are directories at `MAX_DEPTH` or
    /// on another file system.
    pub fn remove(&self, dir: BorrowedFd<'_>, name: &CStr, depth: usize) {
        let Ok(st) = fstatat(dir, name) else {
            return;
        };
        if st.uid != self.uid {
            return;
        }
        if !st.is_dir() {
            let _ = unlinkat(dir, name, false);
            return;
        }
        if depth >= MAX_DEPTH {
            return;
        }
        let sub = match open_dir_at(dir, name) {
            Ok(sub) => sub,
            // Swapped for a symlink or a file since fstatat: remove that, never descend.
            Err(e) if matches!(e.raw_os_error(), Some(libc::ELOOP | libc::ENOTDIR)) => {
                self.unlink_non_dir(dir, name);
                return;
            }
            Err(_) => return,
        };
        // The checks hold for the directory the fd is open on, whatever `name` is now.
        match fstat(sub.as_fd()) {
            Ok(s) if s.is_dir() && s.uid == self.uid && s.dev == self.dev => {}
            _ => return,
        }
        if let Ok(names) = list(sub.as_fd()) {
            for child in &names {
                self.remove(sub.as_fd(), child, depth + 1);
            }
        }
        drop(sub);
        // Fails (and leaves it) if `name` is no longer an empty directory.
        let _ = unlinkat(dir, name, true);
    }

    /// Unlinks `name` of `dir` if it is (still) not a directory and is owned by `uid`.
    fn unlink_non_dir(&self, dir: BorrowedFd<'_>, name: &CStr) {
        if fstatat(dir, name).is_ok_and(|s| !s.is_dir() && s.uid == self.uid) {
            let _ = unlinkat(dir, name, false);
        }
    }
}
