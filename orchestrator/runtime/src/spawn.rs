//! Starting and ending child processes: every child dies with the orchestrator
//! (`PR_SET_PDEATHSIG`), writes its output to `logs/<name>.log`, and is reaped by us. A
//! child started in its own process group (an external agent command, which may fork) is
//! signalled as a whole group, so a wrapper's children are stopped and killed with it.
use std::fs::File;
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// Creates a child's log file; a failure names the log, not the executable (which would make
/// a read-only `logs/` read as "cannot start world (…/swarm): Permission denied").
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

/// The environment variable naming the orchestrator's pid to a `swarm` child, which then
/// arranges to die with it itself (`swarm_world::session::take_token`).
pub const PARENT_PID_ENV: &str = swarm_world::session::PARENT_PID_ENV;

/// One process to start for the run, as role `role` with its output in `log`: it dies with
/// this process, and reads a session token on its stdin (one line, then what
/// [`Launch::input`] adds, then the pipe is closed): only the child can know it (see
/// `swarm_world::session`).
#[derive(Debug, Clone)]
pub struct Launch<'a> {
    exe: &'a Path,
    args: &'a [String],
    role: &'a str,
    log: &'a Path,
    env: &'a [(String, String)],
    own_group: bool,
    own_exe: bool,
    token: Option<swarm_world::session::Token>,
    input: Option<&'a str>,
}

impl<'a> Launch<'a> {
    /// One of this `swarm` executable's own roles (world, built-in agent, the sandbox
    /// launcher). No code runs between fork and exec, so the standard library uses
    /// `posix_spawn` (a vfork that does not copy this process's page tables: with the
    /// bench's twin in memory a fork cost tens of milliseconds, 1024 of them most of the
    /// 1024-agent startup); the child sets `PR_SET_PDEATHSIG` itself, told the parent's pid
    /// by [`PARENT_PID_ENV`].
    pub fn swarm(exe: &'a Path, args: &'a [String], role: &'a str, log: &'a Path) -> Self {
        Launch {
            exe,
            args,
            role,
            log,
            env: &[],
            own_group: false,
            own_exe: true,
            token: None,
            input: None,
        }
    }

    /// Any other executable (a user's agent command, a test fixture): `PR_SET_PDEATHSIG`
    /// is set between fork and exec.
    pub fn foreign(exe: &'a Path, args: &'a [String], role: &'a str, log: &'a Path) -> Self {
        Launch {
            own_exe: false,
            ..Launch::swarm(exe, args, role, log)
        }
    }

    /// `env` added to the child's environment.
    pub fn env(self, env: &'a [(String, String)]) -> Self {
        Launch { env, ..self }
    }

    /// The child leads a new process group (signalled as a group by [`Spawned`]); set by
    /// the spawn itself, so the group exists before the first signal can be sent to it.
    pub fn own_group(self) -> Self {
        Launch {
            own_group: true,
            ..self
        }
    }

    /// Hands the child `token` instead of a fresh one: a remote drone's agent
    /// (`swarm agents`) gets the token its drone's link got on the world's host.
    pub fn token(self, token: swarm_world::session::Token) -> Self {
        Launch {
            token: Some(token),
            ..self
        }
    }

    /// One more line on the child's stdin after the token (the world's arguments).
    pub fn input(self, line: &'a str) -> Self {
        Launch {
            input: Some(line),
            ..self
        }
    }

    /// Starts it.
    pub fn spawn(self) -> std::io::Result<Spawned> {
        let out = create_log(self.log)?;
        let err = out.try_clone()?;
        let mut command = Command::new(self.exe);
        command
            .args(self.args)
            .envs(self.env.iter().map(|(k, v)| (k, v)))
            .stdin(Stdio::piped())
            .stdout(out)
            .stderr(err);
        if self.own_exe {
            command.env(PARENT_PID_ENV, std::process::id().to_string());
            if self.own_group {
                command.process_group(0);
            }
        } else {
            die_with_parent_at_exec(&mut command, self.own_group);
        }
        let child = command.spawn()?;
        let token = self.token.unwrap_or_else(swarm_world::session::new_token);
        Ok(hand_token(
            child,
            self.role,
            self.own_group,
            token,
            self.input,
        ))
    }
}

/// Makes a foreign child set its process group (with `own_group`) and its parent-death
/// signal between fork and exec.
fn die_with_parent_at_exec(command: &mut Command, own_group: bool) {
    // SAFETY: getpid is async-signal-safe and runs before fork in the parent.
    #[allow(unsafe_code)]
    let parent = unsafe { libc::getpid() };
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
}

/// Writes the session token (and `input`) to the child's stdin and wraps it.
fn hand_token(
    mut child: std::process::Child,
    name: &str,
    group: bool,
    token: swarm_world::session::Token,
    input: Option<&str>,
) -> Spawned {
    if let Some(mut stdin) = child.stdin.take() {
        use std::io::Write;
        // The token's 33 bytes and the world's arguments (well under a kilobyte) fit in the
        // pipe buffer: this never blocks. A child that died already (a bad build) gives
        // EPIPE, which its exit status reports better.
        let _ = writeln!(stdin, "{}", swarm_world::session::format_token(token));
        if let Some(line) = input {
            let _ = writeln!(stdin, "{line}");
        }
    }
    Spawned {
        name: name.to_string(),
        child,
        token,
        group,
    }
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

/// Runs `cmd` (stdin closed, stdout and stderr captured) to its end within `limit`: a short
/// helper process such as the sandbox probe. Past `limit` it is killed and reaped. The
/// error names the program and what went wrong.
pub fn output_within(cmd: &mut Command, limit: Duration) -> Result<std::process::Output, String> {
    let program = cmd.get_program().to_string_lossy().into_owned();
    let mut child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| format!("cannot start {program}: {e}"))?;
    let deadline = Instant::now() + limit;
    loop {
        match child.try_wait() {
            Ok(Some(_)) => break,
            Ok(None) if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(1)),
            _ => {
                let _ = child.kill();
                let _ = child.wait();
                return Err(format!(
                    "{program}: no answer within {} s",
                    limit.as_secs_f64()
                ));
            }
        }
    }
    child
        .wait_with_output()
        .map_err(|e| format!("{program}: {e}"))
}
