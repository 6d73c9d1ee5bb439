//! The agent's filesystem view (in its own mount namespace): a fresh tmpfs root holding
//! only the host paths it was given (read-only unless writable), a private /tmp, its own
//! /dev with the harmless devices and /dev/shm, and a /proc of its own pid namespace. The
//! root is then pivoted to, and the host's tree detached: no home, no run folder, no
//! scenario files, no other agent's /tmp.
use std::ffi::CString;
use std::os::fd::{AsRawFd, OwnedFd};
use std::os::unix::fs::{symlink, FileTypeExt};
use std::path::{Path, PathBuf};

use crate::Bind;

/// Where the new root is staged (covered by a tmpfs in this namespace only; host paths
/// beneath it are opened first, so binding them still works).
const STAGE: &str = "/tmp";

/// Devices the agent may use.
const DEVICES: &[&str] = &["null", "zero", "full", "random", "urandom", "tty"];

fn c(path: &Path) -> Result<CString, String> {
    CString::new(path.as_os_str().as_encoded_bytes())
        .map_err(|_| format!("{}: a path with a NUL byte", path.display()))
}

fn errno(what: &str, path: &Path) -> String {
    format!(
        "{what} {}: {}",
        path.display(),
        std::io::Error::last_os_error()
    )
}

fn mount(
    source: Option<&Path>,
    target: &Path,
    fstype: Option<&str>,
    flags: libc::c_ulong,
    data: Option<&str>,
) -> Result<(), String> {
    let source = source.map(c).transpose()?;
    let target_c = c(target)?;
    let fstype = fstype.map(|t| CString::new(t).expect("no NUL in a literal"));
    let data = data.map(|d| CString::new(d).expect("no NUL in a literal"));
    let ptr = |o: &Option<CString>| o.as_ref().map_or(std::ptr::null(), |s| s.as_ptr());
    // SAFETY: every pointer is a valid NUL-terminated string or null, as mount(2) allows.
    #[allow(unsafe_code)]
    let rc = unsafe {
        libc::mount(
            ptr(&source),
            target_c.as_ptr(),
            ptr(&fstype),
            flags,
            ptr(&data).cast(),
        )
    };
    if rc == 0 {
        Ok(())
    } else {
        Err(errno("mount", target))
    }
}

/// `struct mount_attr` of mount_setattr(2).
#[repr(C)]
struct MountAttr {
    attr_set: u64,
    attr_clr: u64,
    propagation: u64,
    userns_fd: u64,
}

const MOUNT_ATTR_RDONLY: u64 = 0x1;
const AT_RECURSIVE: libc::c_int = 0x8000;

/// Makes the mount at `target` (and with `recursive` every mount beneath) read-only,
/// keeping its other flags (a user namespace may not clear the host's nosuid or nodev).
fn read_only(target: &Path, recursive: bool) -> Result<(), String> {
    let path = c(target)?;
    let attr = MountAttr {
        attr_set: MOUNT_ATTR_RDONLY,
        attr_clr: 0,
        propagation: 0,
        userns_fd: 0,
    };
    let flags = if recursive { AT_RECURSIVE } else { 0 };
    // SAFETY: `path` is NUL-terminated and `attr` a valid mount_attr of the size passed.
    #[allow(unsafe_code)]
    let rc = unsafe {
        libc::syscall(
            libc::SYS_mount_setattr,
            libc::AT_FDCWD,
            path.as_ptr(),
            flags,
            &attr as *const MountAttr,
            std::mem::size_of::<MountAttr>(),
        )
    };
    if rc == 0 {
        Ok(())
    } else {
        Err(errno("read-only remount of", target))
    }
}

/// A host path to put in the view: its descriptor (opened before anything is covered) or,
/// for a symlink such as merged-usr's `/bin`, its target.
enum Source {
    Tree { fd: OwnedFd, dir: bool },
    Link(PathBuf),
}

fn open_source(path: &Path) -> Result<Option<Source>, String> {
    let Ok(meta) = std::fs::symlink_metadata(path) else {
        return Ok(None); // not on this host (/lib32, a venv that is gone): nothing to show
    };
    if meta.file_type().is_symlink() && path.parent() == Some(Path::new("/")) {
        let target = std::fs::read_link(path).map_err(|e| format!("{}: {e}", path.display()))?;
        return Ok(Some(Source::Link(target)));
    }
    let file = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags_path()
        .open(path)
        .map_err(|e| format!("open {}: {e}", path.display()))?;
    let dir = std::fs::metadata(path).map(|m| m.is_dir()).unwrap_or(false);
    Ok(Some(Source::Tree {
        fd: OwnedFd::from(file),
        dir,
    }))
}

/// `O_PATH` opening: no read permission needed, nothing read.
trait PathOpen {
    fn custom_flags_path(&mut self) -> &mut Self;
}

impl PathOpen for std::fs::OpenOptions {
    fn custom_flags_path(&mut self) -> &mut Self {
        use std::os::unix::fs::OpenOptionsExt;
        self.custom_flags(libc::O_PATH | libc::O_CLOEXEC)
    }
}

fn under(root: &Path, path: &Path) -> PathBuf {
    root.join(path.strip_prefix("/").unwrap_or(path))
}

fn make_mount_point(target: &Path, dir: bool) -> Result<(), String> {
    if dir {
        std::fs::create_dir_all(target).map_err(|e| format!("mkdir {}: {e}", target.display()))
    } else {
        if let Some(parent) = target.parent() {
            std::fs::create_dir_all(parent)
                .map_err(|e| format!("mkdir {}: {e}", parent.display()))?;
        }
        if !target.exists() {
            std::fs::File::create(target)
                .map_err(|e| format!("create {}: {e}", target.display()))?;
        }
        Ok(())
    }
}

/// Builds the view and pivots into it. `own_proc`: mount a /proc of this process's own
/// pid namespace (else the host's /proc is bound, which shows every process).
pub fn enter(binds: &[Bind], cwd: &Path, own_proc: bool) -> Result<(), String> {
    mount(
        None,
        Path::new("/"),
        None,
        libc::MS_REC | libc::MS_PRIVATE,
        None,
    )?;
    // Parents before children, so a bind beneath another lands on top of it.
    let mut binds: Vec<&Bind> = binds.iter().collect();
    binds.sort_by_key(|b| b.path.components().count());
    let mut sources = Vec::new();
    for b in binds {
        if let Some(s) = open_source(b.host())? {
            sources.push((b, s));
        }
    }
    let root = Path::new(STAGE);
    mount(
        Some(Path::new("tmpfs")),
        root,
        Some("tmpfs"),
        libc::MS_NOSUID | libc::MS_NODEV,
        Some("mode=0755,size=16m"),
    )?;
    let tmp = under(root, Path::new("/tmp"));
    make_mount_point(&tmp, true)?;
    mount(
        Some(Path::new("tmpfs")),
        &tmp,
        Some("tmpfs"),
        libc::MS_NOSUID | libc::MS_NODEV,
        Some("mode=1777,size=256m"),
    )?;
    let dev = under(root, Path::new("/dev"));
    make_mount_point(&dev, true)?;
    mount(
        Some(Path::new("tmpfs")),
        &dev,
        Some("tmpfs"),
        libc::MS_NOSUID,
        Some("mode=0755,size=64k"),
    )?;
    for name in DEVICES {
        let host = Path::new("/dev").join(name);
        let is_device = std::fs::metadata(&host)
            .map(|m| m.file_type().is_char_device())
            .unwrap_or(false);
        if !is_device {
            continue;
        }
        let target = dev.join(name);
        make_mount_point(&target, false)?;
        mount(Some(&host), &target, None, libc::MS_BIND, None)?;
    }
    for (name, to) in [
        ("fd", "/proc/self/fd"),
        ("stdin", "/proc/self/fd/0"),
        ("stdout", "/proc/self/fd/1"),
        ("stderr", "/proc/self/fd/2"),
    ] {
        symlink(to, dev.join(name)).map_err(|e| format!("symlink /dev/{name}: {e}"))?;
    }
    let proc_dir = under(root, Path::new("/proc"));
    make_mount_point(&proc_dir, true)?;
    if own_proc {
        mount(
            Some(Path::new("proc")),
            &proc_dir,
            Some("proc"),
            libc::MS_NOSUID | libc::MS_NODEV | libc::MS_NOEXEC,
            None,
        )?;
    } else {
        mount(
            Some(Path::new("/proc")),
            &proc_dir,
            None,
            libc::MS_BIND | libc::MS_REC,
            None,
        )?;
    }
    for (bind, source) in &sources {
        let target = under(root, &bind.path);
        match source {
            Source::Link(to) => {
                if let Some(parent) = target.parent() {
                    std::fs::create_dir_all(parent).map_err(|e| e.to_string())?;
                }
                symlink(to, &target)
                    .map_err(|e| format!("symlink {}: {e}", bind.path.display()))?;
            }
            Source::Tree { fd, dir } => {
                make_mount_point(&target, *dir)?;
                let from = PathBuf::from(format!("/proc/self/fd/{}", fd.as_raw_fd()));
                mount(
                    Some(&from),
                    &target,
                    None,
                    libc::MS_BIND | libc::MS_REC,
                    None,
                )?;
                if !bind.writable {
                    read_only(&target, true)?;
                }
            }
        }
    }
    make_mount_point(&under(root, cwd), true)?;
    drop(sources);
    pivot(root)?;
    read_only(Path::new("/"), false)
}

/// `pivot_root(".", ".")` from inside the new root, then the old root is detached.
fn pivot(root: &Path) -> Result<(), String> {
    std::env::set_current_dir(root).map_err(|e| format!("chdir {}: {e}", root.display()))?;
    let dot = c(Path::new("."))?;
    // SAFETY: both arguments are the NUL-terminated ".".
    #[allow(unsafe_code)]
    let rc = unsafe { libc::syscall(libc::SYS_pivot_root, dot.as_ptr(), dot.as_ptr()) };
    if rc != 0 {
        return Err(errno("pivot_root to", root));
    }
    // SAFETY: "." is NUL-terminated; MNT_DETACH unmounts the old root stacked on it.
    #[allow(unsafe_code)]
    let rc = unsafe { libc::umount2(dot.as_ptr(), libc::MNT_DETACH) };
    if rc != 0 {
        return Err(errno("detach the host root from", root));
    }
    std::env::set_current_dir("/").map_err(|e| format!("chdir /: {e}"))
}
