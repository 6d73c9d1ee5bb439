//! Namespaces: the user namespace first (it gives the capabilities the others need, and
//! none outside it), then network, IPC, pid and mount, each on its own so that a refusal
//! names the one that failed.
use std::io::Write;

/// The uid (and gid) the agent has inside its namespace when the orchestrator runs as
/// root: not 0, so `execve` drops every capability of the namespace and the agent cannot
/// undo its mounts. A normal user keeps its own ids.
const INSIDE_ID_FOR_ROOT: u32 = 1000;

fn errno_text() -> String {
    std::io::Error::last_os_error().to_string()
}

/// `unshare(flag)`, with the kernel's reason on failure.
pub fn unshare(flag: libc::c_int) -> Result<(), String> {
    // SAFETY: unshare only changes this process's namespaces; it takes no pointers.
    #[allow(unsafe_code)]
    let rc = unsafe { libc::unshare(flag) };
    if rc == 0 {
        Ok(())
    } else {
        Err(errno_text())
    }
}

fn write_proc(file: &str, text: &str) -> Result<(), String> {
    std::fs::OpenOptions::new()
        .write(true)
        .open(file)
        .and_then(|mut f| f.write_all(text.as_bytes()))
        .map_err(|e| format!("{file}: {e}"))
}

/// Enters a new user namespace mapping this process's uid and gid (one each: no
/// subordinate ids are needed) and denies `setgroups`.
pub fn enter_user_namespace() -> Result<(), String> {
    // SAFETY: geteuid and getegid cannot fail.
    #[allow(unsafe_code)]
    let (uid, gid) = unsafe { (libc::geteuid(), libc::getegid()) };
    unshare(libc::CLONE_NEWUSER).map_err(|e| {
        let restricted = std::fs::read_to_string("/proc/sys/kernel/apparmor_restrict_unprivileged_userns")
            .map(|v| v.trim() == "1")
            .unwrap_or(false);
        if restricted {
            format!("{e}; kernel.apparmor_restrict_unprivileged_userns = 1 restricts unprivileged user namespaces")
        } else {
            e
        }
    })?;
    let inside = |id: u32| if id == 0 { INSIDE_ID_FOR_ROOT } else { id };
    write_proc("/proc/self/setgroups", "deny")?;
    write_proc("/proc/self/uid_map", &format!("{} {uid} 1\n", inside(uid)))?;
    write_proc("/proc/self/gid_map", &format!("{} {gid} 1\n", inside(gid)))?;
    Ok(())
}

/// Brings nothing up in a fresh network namespace: its only interface, `lo`, starts down,
/// so the agent has no network at all. Checks that no other interface exists.
pub fn check_network_is_empty() -> Result<(), String> {
    let dev = std::fs::read_to_string("/proc/self/net/dev").map_err(|e| e.to_string())?;
    let names: Vec<&str> = dev
        .lines()
        .skip(2)
        .filter_map(|l| l.split(':').next())
        .map(str::trim)
        .collect();
    if names.iter().all(|n| *n == "lo") {
        Ok(())
    } else {
        Err(format!("interfaces other than lo: {}", names.join(", ")))
    }
}

/// Drops every capability: the bounding and ambient sets, then the effective, permitted
/// and inheritable ones. A process that made a user namespace holds every capability in it
/// until it execs as a non-root uid; the built-in agent runs in the launcher's process
/// without that exec (`launch::run_in_place`), so it drops them here. Needs
/// `PR_SET_NO_NEW_PRIVS` beforehand only for Landlock, not for this.
pub fn drop_capabilities() -> Result<(), String> {
    let last = std::fs::read_to_string("/proc/sys/kernel/cap_last_cap")
        .ok()
        .and_then(|s| s.trim().parse::<libc::c_ulong>().ok())
        .unwrap_or(63);
    // SAFETY: prctl and capset only change this process's capability sets; the header and
    // data outlive the call.
    #[allow(unsafe_code)]
    unsafe {
        for cap in 0..=last {
            // EINVAL for a capability this kernel does not know; anything else is real.
            if libc::prctl(libc::PR_CAPBSET_DROP, cap, 0, 0, 0) != 0
                && std::io::Error::last_os_error().raw_os_error() != Some(libc::EINVAL)
            {
                return Err(format!(
                    "cannot drop capability {cap} from the bounding set: {}",
                    std::io::Error::last_os_error()
                ));
            }
        }
        libc::prctl(
            libc::PR_CAP_AMBIENT,
            libc::PR_CAP_AMBIENT_CLEAR_ALL,
            0,
            0,
            0,
        );
        #[repr(C)]
        struct Header {
            version: u32,
            pid: i32,
        }
        #[repr(C)]
        #[derive(Clone, Copy)]
        struct Data {
            effective: u32,
            permitted: u32,
            inheritable: u32,
        }
        const LINUX_CAPABILITY_VERSION_3: u32 = 0x2008_0522;
        let mut header = Header {
            version: LINUX_CAPABILITY_VERSION_3,
            pid: 0,
        };
        let data = [Data {
            effective: 0,
            permitted: 0,
            inheritable: 0,
        }; 2];
        if libc::syscall(libc::SYS_capset, &mut header, data.as_ptr()) != 0 {
            return Err(format!(
                "cannot clear the capability sets: {}",
                std::io::Error::last_os_error()
            ));
        }
    }
    Ok(())
}
