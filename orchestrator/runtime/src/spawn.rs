//! Starting and ending child processes: every child dies with the orchestrator
//! (`PR_SET_PDEATHSIG`), writes its output to `logs/<name>.log`, and is reaped by us. A
//! child started in its own process group (an external agent command, which may fork) is
//! signalled as a whole group, so a wrapper's children are stopped and killed with it.
use std::fs::File;
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// Creates a child's log file; a failure names the log, not the executable (a read-only
/// `logs/` used to read "cannot start world (…/swarm): Permission denied").
fn create_log(log: &Path) -> std::io::Result<File> {
    File::create(log).map_err(|e| {
        std::io::Error::new(
            e.kind(),
            format!("cannot create its log {}: {e}", log.display()),
        )
    })
}

/// A child process of the run.
#[derive(Debug)]
pub struct Spawned {
    /// Role name (`world`, `agent-3`).
    pub name: String,
    /// The process.
    pub child: Child,
    /// The session token handed to it on its stdin.
    pub token: swarm_world::session::Token,
    /// It leads its own process group (pgid = pid): signals go to the whole group.
    pub group: bool,
}

impl Spawned {
    /// Process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Sends SIGKILL (fault injection and last-resort teardown), to its whole group if it
    /// leads one.
    pub fn kill(&mut self) {
        self.signal(libc::SIGKILL);
        let _ = self.child.kill();
    }

    /// Sends `sig` to the child, or to its whole process group if it leads one. Only while
    /// the child is not reaped (its pid, and so its group id, cannot be reused before).
    pub fn signal(&mut self, sig: libc::c_int) {
        if !matches!(self.child.try_wait(), Ok(None)) && !self.group {
            return;
        }
        let pid = self.child.id() as libc::pid_t;
        // SAFETY: kill(2) on a pid / group we spawned; the group outlives its leader only
        // while one of its members lives, and no new process can take its id meanwhile.
        #[allow(unsafe_code)]
        unsafe {
            if self.group {
                libc::kill(-pid, sig);
            } else {
                libc::kill(pid, sig);
            }
        }
    }

    /// Kills whatever is left of its process group (a wrapper's children after the wrapper
    /// exited); nothing for a child without its own group.
    fn kill_group(&mut self) {
        if self.group {
            self.signal(libc::SIGKILL);
        }
    }

    /// Waits up to `grace` for the child to exit on its own, then kills it; always reaps.
    pub fn end(&mut self, grace: Duration) -> Option<ExitStatus> {
        let deadline = Instant::now() + grace;
        loop {
            match self.child.try_wait() {
                Ok(Some(status)) => {
                    self.kill_group();
                    return Some(status);
                }
                Ok(None) if Instant::now() < deadline => {
                    std::thread::sleep(Duration::from_millis(2))
                }
                _ => {
                    self.kill();
                    return self.child.wait().ok();
                }
            }
        }
    }
}

impl Drop for Spawned {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            self.kill();
            let _ = self.child.wait();
        }
        self.kill_group();
    }
}

/// Spawns `exe args…` as role `name`, output to `log`, dying with this process. A fresh
/// session token is written to its stdin (one line, then the pipe is closed): only the
/// child can know it (see `swarm_world::session`).
pub fn spawn(exe: &Path, args: &[String], name: &str, log: &Path) -> std::io::Result<Spawned> {
    spawn_swarm(exe, args, name, log)
}

/// The environment variable naming the orchestrator's pid to a `swarm` child, which then
/// arranges to die with it itself (`swarm_world::session::take_token`).
pub const PARENT_PID_ENV: &str = swarm_world::session::PARENT_PID_ENV;

/// [`spawn`] for this `swarm` executable's own roles (world, built-in agent): no code runs
/// between fork and exec, so the standard library uses `posix_spawn` (a vfork that does not
/// copy this process's page tables: with the bench's twin in memory a fork cost tens of
/// milliseconds, 1024 of them most of the 1024-agent startup). The child sets
/// `PR_SET_PDEATHSIG` itself, told the parent's pid by [`PARENT_PID_ENV`].
pub fn spawn_swarm(
    exe: &Path,
    args: &[String],
    name: &str,
    log: &Path,
) -> std::io::Result<Spawned> {
    spawn_own(exe, args, &[], false, name, log)
}

/// Spawns one of this executable's roles by posix_spawn, `env` added, with `group` in a
/// process group of its own (set by posix_spawn itself: the group exists before the first
/// signal can be sent to it).
fn spawn_own(
    exe: &Path,
    args: &[String],
    env: &[(String, String)],
    group: bool,
    name: &str,
    log: &Path,
) -> std::io::Result<Spawned> {
    let out = create_log(log)?;
    let err = out.try_clone()?;
    let mut command = Command::new(exe);
    command
        .args(args)
        .envs(env.iter().map(|(k, v)| (k, v)))
        .env(PARENT_PID_ENV, std::process::id().to_string())
        .stdin(Stdio::piped())
        .stdout(out)
        .stderr(err);
    if group {
        command.process_group(0);
    }
    let child = command.spawn()?;
    Ok(hand_token(
        child,
        name,
        group,
        swarm_world::session::new_token(),
    ))
}

/// [`spawn_swarm`] for the agent sandbox's launcher (`swarm sandbox … -- CMD`) with `env`
/// added: it makes itself the leader of its own process group (signals go to the group,
/// which its pid namespace's processes share) and sets its own parent-death signal.
pub fn spawn_launcher(
    exe: &Path,
    args: &[String],
    env: &[(String, String)],
    name: &str,
    log: &Path,
) -> std::io::Result<Spawned> {
    spawn_own(exe, args, env, true, name, log)
}

/// Writes a fresh session token to the child's stdin and wraps it.
fn hand_token(
    mut child: std::process::Child,
    name: &str,
    group: bool,
    token: swarm_world::session::Token,
) -> Spawned {
    if let Some(mut stdin) = child.stdin.take() {
        use std::io::Write;
        // 33 bytes fit in the pipe buffer: this never blocks. A child that died already
        // (a bad build) gives EPIPE, which its exit status reports better.
        let _ = writeln!(stdin, "{}", swarm_world::session::format_token(token));
    }
    Spawned {
        name: name.to_string(),
        child,
        token,
        group,
    }
}

/// [`spawn`] with `env` added to the child's environment and, with `own_group`, the child
/// made the leader of a new process group (signalled as a group by [`Spawned`]).
pub fn spawn_with(
    exe: &Path,
    args: &[String],
    env: &[(String, String)],
    own_group: bool,
    name: &str,
    log: &Path,
) -> std::io::Result<Spawned> {
    let token = swarm_world::session::new_token();
    spawn_with_token(exe, args, env, own_group, name, log, token)
}

/// [`spawn_with`] handing the child `token` instead of a fresh one: a remote drone's agent
/// (`swarm agents`) gets the token its drone's link got on the world's host.
#[allow(clippy::too_many_arguments)]
pub fn spawn_with_token(
    exe: &Path,
    args: &[String],
    env: &[(String, String)],
    own_group: bool,
    name: &str,
    log: &Path,
    token: swarm_world::session::Token,
) -> std::io::Result<Spawned> {
    let out = create_log(log)?;
    let err = out.try_clone()?;
    // SAFETY: getpid is async-signal-safe and runs before fork in the parent.
    #[allow(unsafe_code)]
    let parent = unsafe { libc::getpid() };
    let mut command = Command::new(exe);
    command
        .args(args)
        .envs(env.iter().map(|(k, v)| (k, v)))
        .stdin(Stdio::piped())
        .stdout(out)
        .stderr(err);
    // SAFETY: the closure runs in the forked child before exec and only calls the
    // async-signal-safe setpgid, prctl, getppid and _exit.
    #[allow(unsafe_code)]
    unsafe {
        command.pre_exec(move || {
            // Before anything else: once the orchestrator can signal the group, every
            // process of it is the child's own.
            if own_group && libc::setpgid(0, 0) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL);
            // The parent may have died before prctl took effect.
            if libc::getppid() != parent {
                libc::_exit(1);
            }
            Ok(())
        });
    }
    let child = command.spawn()?;
    Ok(hand_token(child, name, own_group, token))
}

/// Raises this process's soft `RLIMIT_NOFILE` to the hard limit (children inherit it): the
/// world holds about 15 descriptors per agent while agents attach, 14 while flying.
pub fn raise_fd_limit() -> u64 {
    // About 15 descriptors per agent in the world at startup: 1024 agents stay under the
    // usual hard limit of 20 000 with little slack, so a privileged orchestrator raises the
    // hard limit too.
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
