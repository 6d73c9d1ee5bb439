//! Cleanup never reaches outside the run's own files: a symlink planted in the runs root or
//! inside a run's folder leaves its target alone, and a runs root another user could change
//! is refused. Everything happens in a temporary root, never in /dev/shm/ssw-<uid>.
use std::os::unix::fs::{symlink, PermissionsExt};
use std::path::Path;

use swarm_runtime::cleanup::{RootError, RunsRoot};

/// A pid that is certainly dead: a child that has exited and been reaped.
fn dead_pid() -> u32 {
    let mut child = std::process::Command::new("true")
        .spawn()
        .expect("spawn true");
    let pid = child.id();
    child.wait().expect("wait");
    pid
}

/// A folder with an `owner.pid` naming a dead process and a file in a subfolder: what
/// `swarm clean` takes for a stale run if it follows a link to it.
fn victim(dir: &Path) {
    std::fs::create_dir_all(dir.join("s")).unwrap();
    std::fs::write(dir.join("owner.pid"), dead_pid().to_string()).unwrap();
    std::fs::write(dir.join("s/f"), "keep").unwrap();
}

#[test]
fn symlinks_in_the_runs_root_never_empty_their_targets() {
    let tmp = tempfile::tempdir().unwrap();
    let (root_path, shm) = (tmp.path().join("ssw"), tmp.path().join("shm"));
    std::fs::create_dir(&shm).unwrap();
    let root = RunsRoot::open(&root_path, &shm).expect("fresh root");
    // The attack: a link to a folder that looks like a dead run.
    let outside = tmp.path().join("v");
    victim(&outside);
    symlink(&outside, root_path.join("x")).unwrap();
    // A real stale run whose folder holds links out, to a folder and to a file.
    let other = tmp.path().join("w");
    victim(&other);
    let run = root_path.join("deadrun");
    std::fs::create_dir_all(run.join("sub")).unwrap();
    std::fs::write(run.join("owner.pid"), dead_pid().to_string()).unwrap();
    std::fs::write(run.join("sub/state"), "iceoryx2").unwrap();
    symlink(&other, run.join("sub/link")).unwrap();
    symlink(other.join("s/f"), run.join("file-link")).unwrap();
    // Its shared memory: a regular file, and a link with the run's prefix.
    std::fs::write(shm.join("swarm_deadrun_seg"), "x").unwrap();
    symlink(other.join("owner.pid"), shm.join("swarm_deadrun_link")).unwrap();
    std::fs::write(shm.join("swarm_liverun_seg"), "x").unwrap();
    // A live run is never touched.
    let live = root_path.join("liverun");
    std::fs::create_dir(&live).unwrap();
    std::fs::write(live.join("owner.pid"), std::process::id().to_string()).unwrap();

    let removed = root.remove_stale_runs();

    assert_eq!(removed, vec!["deadrun".to_string()]);
    for dir in [&outside, &other] {
        assert_eq!(
            std::fs::read_to_string(dir.join("s/f")).ok().as_deref(),
            Some("keep"),
            "{} was emptied through a symlink",
            dir.display()
        );
        assert!(dir.join("owner.pid").exists());
    }
    assert!(!run.exists(), "the stale run's own folder is removed");
    assert!(!shm.join("swarm_deadrun_seg").exists());
    assert!(
        shm.join("swarm_deadrun_link").symlink_metadata().is_ok(),
        "only regular files are removed from the shm folder"
    );
    assert!(live.join("owner.pid").exists() && shm.join("swarm_liverun_seg").exists());
    assert!(
        root_path.join("x").symlink_metadata().is_ok(),
        "a link in the root is not a run: left alone"
    );
}

fn refusal(path: &Path) -> String {
    match RunsRoot::open(path, Path::new("/dev/shm")) {
        Err(e @ RootError::Unsafe { .. }) => e.to_string(),
        other => panic!("{} was not refused: {other:?}", path.display()),
    }
}

#[test]
fn a_runs_root_with_the_wrong_mode_owner_or_type_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let open = tmp.path().join("open");
    std::fs::create_dir(&open).unwrap();
    std::fs::set_permissions(&open, std::fs::Permissions::from_mode(0o777)).unwrap();
    let err = refusal(&open);
    assert!(
        err.contains(&open.display().to_string()) && err.contains("0777") && err.contains("0700"),
        "{err}"
    );

    let link = tmp.path().join("link");
    let target = tmp.path().join("target");
    std::fs::create_dir(&target).unwrap();
    std::fs::set_permissions(&target, std::fs::Permissions::from_mode(0o700)).unwrap();
    symlink(&target, &link).unwrap();
    assert!(refusal(&link).contains("a symlink"));

    // Another user's folder: as root, make one; otherwise / is one.
    let foreign = if swarm_runtime::cleanup::current_uid() == 0 {
        let p = tmp.path().join("foreign");
        std::fs::create_dir(&p).unwrap();
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o700)).unwrap();
        std::os::unix::fs::chown(&p, Some(65534), None).unwrap();
        p
    } else {
        "/".into()
    };
    let err = refusal(&foreign);
    assert!(err.contains("owned by uid"), "{err}");

    // A fresh one is made 0700 and accepted, also under a permissive umask's parent.
    let fresh = tmp.path().join("fresh");
    RunsRoot::open(&fresh, Path::new("/dev/shm")).expect("fresh root accepted");
    let mode = std::fs::metadata(&fresh).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o700);
}
