//! The fd walk against links planted in a run's tree and against a folder and a link being
//! exchanged (`renameat2(RENAME_EXCHANGE)`) while the run is removed. Everything happens in
//! fresh folders under the temp dir, never in /dev/shm/ssw-<uid>.
use std::ffi::CString;
use std::os::unix::ffi::OsStrExt;
use std::os::unix::fs::symlink;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;

use super::fdwalk::MAX_DEPTH;
use super::RunsRoot;

/// A fresh folder under the temp dir, removed (with whatever is left in it) on drop.
struct Scratch(PathBuf);

impl Scratch {
    fn new(tag: &str) -> Scratch {
        static N: AtomicUsize = AtomicUsize::new(0);
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos());
        let n = N.fetch_add(1, Ordering::Relaxed);
        let name = format!("ssw-cleanup-{tag}-{}-{n}-{nanos}", std::process::id());
        let path = std::env::temp_dir().join(name);
        std::fs::create_dir(&path).unwrap();
        Scratch(path)
    }

    /// A runs root `ssw` with the shared-memory folder `shm` in it.
    fn root(&self) -> RunsRoot {
        std::fs::create_dir(self.0.join("shm")).unwrap();
        RunsRoot::open(&self.0.join("ssw"), &self.0.join("shm")).expect("fresh root")
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// The files of a victim folder outside every run.
const VICTIM_FILES: [&str; 4] = ["keep", "sub/keep", "sub/deeper/keep", "owner.pid"];

fn victim(dir: &Path) {
    std::fs::create_dir_all(dir.join("sub/deeper")).unwrap();
    for f in VICTIM_FILES {
        std::fs::write(dir.join(f), "keep").unwrap();
    }
}

fn assert_victim(dir: &Path, round: usize) {
    for f in VICTIM_FILES {
        assert_eq!(
            std::fs::read_to_string(dir.join(f)).ok().as_deref(),
            Some("keep"),
            "round {round}: {} was removed through a symlink",
            dir.join(f).display()
        );
    }
}

fn gone(path: &Path) -> bool {
    std::fs::symlink_metadata(path).is_err()
}

#[test]
fn a_tree_of_dirs_files_sockets_and_links_out_is_removed_and_the_link_targets_kept() {
    let tmp = Scratch::new("tree");
    let root = tmp.root();
    let outside = tmp.0.join("victim");
    victim(&outside);
    let run = root.path().join("run1");
    std::fs::create_dir_all(run.join("a/b/c")).unwrap();
    std::fs::write(run.join("owner.pid"), "1").unwrap();
    std::fs::write(run.join("a/f"), "x").unwrap();
    std::fs::write(run.join("a/b/c/deep"), "x").unwrap();
    // A unix socket and a FIFO: unlinked, never opened.
    let listener = std::os::unix::net::UnixListener::bind(run.join("a/sock")).unwrap();
    drop(listener);
    let fifo = CString::new(run.join("a/b/fifo").as_os_str().as_bytes()).unwrap();
    // SAFETY: `fifo` is a valid NUL-terminated path.
    #[allow(unsafe_code)]
    let rc = unsafe { libc::mkfifo(fifo.as_ptr(), 0o600) };
    assert_eq!(rc, 0, "mkfifo: {}", std::io::Error::last_os_error());
    // Links out: to the victim folder, into it, to one of its files, and dangling.
    symlink(&outside, run.join("a/out")).unwrap();
    symlink(outside.join("sub"), run.join("a/b/c/sub-out")).unwrap();
    symlink(outside.join("keep"), run.join("a/b/file-out")).unwrap();
    symlink(tmp.0.join("nowhere"), run.join("dangling")).unwrap();
    // A run "folder" that is itself a link in the runs root: the link goes, not its target.
    symlink(&outside, root.path().join("linkrun")).unwrap();

    root.remove_run("run1");
    root.remove_run("linkrun");

    assert!(gone(&run), "the run's tree is removed");
    assert!(gone(&root.path().join("linkrun")), "a link is unlinked");
    assert!(root.path().is_dir(), "the runs root stays");
    assert_victim(&outside, 0);
}

#[test]
fn trees_deeper_than_the_bound_are_left_not_recursed_without_end() {
    let tmp = Scratch::new("deep");
    let root = tmp.root();
    let run = root.path().join("run1");
    // run/d0/d1/.../d{MAX_DEPTH + 3}: d_k is at depth k + 1 below the run folder.
    let mut deepest = run.clone();
    for k in 0..MAX_DEPTH + 4 {
        deepest.push(format!("d{k}"));
    }
    std::fs::create_dir_all(&deepest).unwrap();
    std::fs::write(run.join("top"), "x").unwrap();
    std::fs::write(run.join("d0/f"), "x").unwrap();

    root.remove_run("run1");

    assert!(gone(&run.join("top")) && gone(&run.join("d0/f")));
    let mut left = run.clone();
    for k in 0..MAX_DEPTH {
        left.push(format!("d{k}"));
    }
    assert!(left.is_dir(), "the folder at depth MAX_DEPTH is left");
}

/// `renameat2(a, b, RENAME_EXCHANGE)`.
fn exchange(a: &CString, b: &CString) -> std::io::Result<()> {
    // SAFETY: both are valid NUL-terminated paths; renameat2 reads nothing else.
    #[allow(unsafe_code)]
    let rc = unsafe {
        libc::syscall(
            libc::SYS_renameat2,
            libc::AT_FDCWD,
            a.as_ptr(),
            libc::AT_FDCWD,
            b.as_ptr(),
            libc::RENAME_EXCHANGE,
        )
    };
    if rc == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

fn c(path: &Path) -> CString {
    CString::new(path.as_os_str().as_bytes()).unwrap()
}

/// Rounds of the race, each on a fresh tree.
const ROUNDS: usize = 30;
/// Exchanges per round at most, whatever the walk does.
const MAX_SWAPS: usize = 200_000;
/// Polls for the swapper's first exchange at most.
const MAX_POLLS: usize = 1_000_000;

#[test]
fn exchanging_a_folder_and_a_link_mid_removal_never_reaches_the_victim() {
    let mut raced = 0;
    for round in 0..ROUNDS {
        let tmp = Scratch::new("race");
        let root = tmp.root();
        let outside = tmp.0.join("victim");
        victim(&outside);
        // What a sandboxed agent can write to: its drone folder under the run.
        let drone = root.path().join("run1/drone0");
        let a = drone.join("a");
        for d in 0..8 {
            std::fs::create_dir_all(a.join(format!("s{d}/t"))).unwrap();
            for f in 0..32 {
                std::fs::write(a.join(format!("s{d}/f{f}")), "x").unwrap();
            }
            std::fs::write(a.join(format!("s{d}/t/keep")), "x").unwrap();
        }
        for f in VICTIM_FILES.iter().filter(|f| !f.contains('/')) {
            std::fs::write(a.join(f), "x").unwrap();
        }
        // Even rounds: the link lives outside the run, so the exchanges go on for the whole
        // walk; odd rounds: next to the folder, where the walk itself unlinks it.
        let link = if round % 2 == 0 {
            tmp.0.join("link")
        } else {
            drone.join("l")
        };
        symlink(&outside, &link).unwrap();
        let (ca, cl) = (c(&a), c(&link));
        match exchange(&ca, &cl).and_then(|()| exchange(&ca, &cl)) {
            Ok(()) => {}
            Err(e) if matches!(e.raw_os_error(), Some(libc::EINVAL | libc::ENOSYS)) => {
                eprintln!("skipped: renameat2(RENAME_EXCHANGE) is not supported here: {e}");
                return;
            }
            Err(e) => panic!("renameat2: {e}"),
        }

        let stop = Arc::new(AtomicBool::new(false));
        let swaps = Arc::new(AtomicUsize::new(0));
        let swapper = {
            let (stop, swaps) = (Arc::clone(&stop), Arc::clone(&swaps));
            std::thread::spawn(move || {
                for _ in 0..MAX_SWAPS {
                    if stop.load(Ordering::Relaxed) {
                        break;
                    }
                    match exchange(&ca, &cl) {
                        Ok(()) => {
                            swaps.fetch_add(1, Ordering::Relaxed);
                        }
                        // One of the two is gone: the walk unlinked the link.
                        Err(_) => break,
                    }
                }
                stop.store(true, Ordering::Relaxed);
            })
        };
        for _ in 0..MAX_POLLS {
            if swaps.load(Ordering::Relaxed) > 0 || stop.load(Ordering::Relaxed) {
                break;
            }
            std::thread::yield_now();
        }

        root.remove_run("run1");

        stop.store(true, Ordering::Relaxed);
        swapper.join().expect("swapper");
        if swaps.load(Ordering::Relaxed) > 0 {
            raced += 1;
        }
        assert_victim(&outside, round);
        // With the swaps over, a second pass removes what the race left of the run.
        root.remove_run("run1");
        assert!(gone(&root.path().join("run1")), "round {round}: run left");
        assert_victim(&outside, round);
    }
    assert!(raced > 0, "no round exchanged anything while removing");
}
