//! Descriptors and resource limits.
use crate::Limits;

/// Closes every descriptor from 3 up: what the caller of `swarm run` left inheritable
/// (a pipe, a socket) must not reach two agents. Stdin carries the token; stdout and
/// stderr are the agent's log.
pub fn close_inherited_fds() -> Result<(), String> {
    // SAFETY: close_range takes no pointers; closing descriptors this process does not
    // use any more is its whole purpose (the launcher holds none of its own past 2).
    #[allow(unsafe_code)]
    let rc = unsafe { libc::syscall(libc::SYS_close_range, 3u32, u32::MAX, 0u32) };
    if rc == 0 {
        return Ok(());
    }
    // Kernels before 5.9: close them one by one.
    let entries = std::fs::read_dir("/proc/self/fd").map_err(|e| e.to_string())?;
    let fds: Vec<i32> = entries
        .filter_map(|e| e.ok()?.file_name().to_str()?.parse().ok())
        .filter(|fd| *fd > 2)
        .collect();
    for fd in fds {
        // SAFETY: closing a descriptor number; a stale one (the listing's own) fails harmlessly.
        #[allow(unsafe_code)]
        unsafe {
            libc::close(fd);
        }
    }
    Ok(())
}

fn set(resource: libc::__rlimit_resource_t, value: u64, name: &str) -> Result<(), String> {
    let lim = libc::rlimit {
        rlim_cur: value as libc::rlim_t,
        rlim_max: value as libc::rlim_t,
    };
    // SAFETY: `lim` is a valid rlimit the call reads.
    #[allow(unsafe_code)]
    let rc = unsafe { libc::setrlimit(resource, &lim) };
    if rc == 0 {
        Ok(())
    } else {
        Err(format!("{name}: {}", std::io::Error::last_os_error()))
    }
}

/// Sets the agent's limits (soft = hard, so it cannot raise them). The process limit is
/// set only inside a user namespace, where it counts the agent's own processes; outside
/// one it would count every process of the user.
pub fn apply(limits: &Limits, own_user_namespace: bool) -> Result<(), String> {
    const MIB: u64 = 1024 * 1024;
    if own_user_namespace {
        set(libc::RLIMIT_NPROC, limits.max_processes, "RLIMIT_NPROC")?;
    }
    set(libc::RLIMIT_AS, limits.max_memory_mb * MIB, "RLIMIT_AS")?;
    set(
        libc::RLIMIT_FSIZE,
        limits.max_file_size_mb * MIB,
        "RLIMIT_FSIZE",
    )?;
    set(libc::RLIMIT_CORE, 0, "RLIMIT_CORE")?;
    Ok(())
}
