//! Starting and ending child processes: every child dies with the orchestrator
//! (`PR_SET_PDEATHSIG`), writes its output to `logs/<name>.log`, and is reaped by us.
use std::fs::File;
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// A child process of the run.
#[derive(Debug)]
pub struct Spawned {
    /// Role name (`world`, `agent-3`).
    pub name: String,
    /// The process.
    pub child: Child,
    /// The session token handed to it on its stdin.
    pub token: swarm_world::session::Token,
}

impl Spawned {
    /// Process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Sends SIGKILL (fault injection and last-resort teardown).
    pub fn kill(&mut self) {
        let _ = self.child.kill();
    }

    /// Waits up to `grace` for the child to exit on its own, then kills it; always reaps.
    pub fn end(&mut self, grace: Duration) -> Option<ExitStatus> {
        let deadline = Instant::now() + grace;
        loop {
            match self.child.try_wait() {
                Ok(Some(status)) => return Some(status),
                Ok(None) if Instant::now() < deadline => {
                    std::thread::sleep(Duration::from_millis(2))
                }
                _ => {
                    let _ = self.child.kill();
                    return self.child.wait().ok();
                }
            }
        }
    }
}

impl Drop for Spawned {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// Spawns `exe args…` as role `name`, output to `log`, dying with this process. A fresh
/// session token is written to its stdin (one line, then the pipe is closed): only the
/// child can know it (see `swarm_world::session`).
pub fn spawn(exe: &Path, args: &[String], name: &str, log: &Path) -> std::io::Result<Spawned> {
    let out = File::create(log)?;
    let err = out.try_clone()?;
    // SAFETY: getpid is async-signal-safe and runs before fork in the parent.
    #[allow(unsafe_code)]
    let parent = unsafe { libc::getpid() };
    let mut command = Command::new(exe);
    command
        .args(args)
        .stdin(Stdio::piped())
        .stdout(out)
        .stderr(err);
    // SAFETY: the closure runs in the forked child before exec and only calls the
    // async-signal-safe prctl, getppid and _exit.
    #[allow(unsafe_code)]
    unsafe {
        command.pre_exec(move || {
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL);
            // The parent may have died before prctl took effect.
            if libc::getppid() != parent {
                libc::_exit(1);
            }
            Ok(())
        });
    }
    let mut child = command.spawn()?;
    let token = swarm_world::session::new_token();
    if let Some(mut stdin) = child.stdin.take() {
        use std::io::Write;
        // 33 bytes fit in the pipe buffer: this never blocks. A child that died already
        // (a bad build) gives EPIPE, which its exit status reports better.
        let _ = writeln!(stdin, "{}", swarm_world::session::format_token(token));
    }
    Ok(Spawned {
        name: name.to_string(),
        child,
        token,
    })
}

/// Raises this process's soft `RLIMIT_NOFILE` to the hard limit (children inherit it): the
/// world holds about 16 descriptors per agent.
pub fn raise_fd_limit() -> u64 {
    // About 21 descriptors per agent in the world: 1024 agents need more than the usual
    // hard limit of 20 000, so a privileged orchestrator raises the hard limit too.
    const WANTED: libc::rlim_t = 65_536;
    let mut lim = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: `lim` is a valid rlimit the calls read and write.
    #[allow(unsafe_code)]
    unsafe {
        if libc::getrlimit(libc::RLIMIT_NOFILE, &mut lim) == 0 {
            if lim.rlim_max < WANTED {
                let raised = libc::rlimit {
                    rlim_cur: WANTED,
                    rlim_max: WANTED,
                };
                if libc::setrlimit(libc::RLIMIT_NOFILE, &raised) == 0 {
                    return WANTED;
                }
            }
            if lim.rlim_cur < lim.rlim_max {
                lim.rlim_cur = lim.rlim_max;
                libc::setrlimit(libc::RLIMIT_NOFILE, &lim);
            }
        }
    }
    lim.rlim_cur
}

/// True if a process with this pid exists.
pub fn process_alive(pid: u32) -> bool {
    // SAFETY: signal 0 only checks for existence and permission.
    #[allow(unsafe_code)]
    let rc = unsafe { libc::kill(pid as libc::pid_t, 0) };
    rc == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
}
