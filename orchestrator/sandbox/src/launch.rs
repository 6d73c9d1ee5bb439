//! The launcher: the hidden `sandbox` role of the `swarm` executable, spawned by the
//! orchestrator for every agent. It applies the layers in order and `exec`s the agent.
//!
//! With a pid namespace it forks once: the child is pid 1 of the namespace (the agent
//! itself after exec; when it dies, the kernel kills every process it started) and the
//! launcher waits for it and exits with its status, so the orchestrator's pid, signals and
//! exit codes keep their meaning. Both carry `PR_SET_PDEATHSIG`, so a dead orchestrator
//! still takes the whole namespace down.
use std::collections::BTreeMap;
use std::ffi::OsString;
use std::os::unix::process::CommandExt;

use crate::fs_rules::FsRules;
use crate::{Isolation, IsolationReport, Layer, LayerState, SandboxSpec};

/// Exit code of a launcher that could not apply a layer it was asked for.
pub const EXIT_SETUP_FAILED: i32 = 125;

/// Names layers (comma-separated keys) the probe reports refused without trying them: the
/// degradation path (`best` flying without them, `strict` refusing to fly) under test on a
/// machine that has every layer.
pub const REFUSE_ENV: &str = "SWARM_SANDBOX_REFUSE";

fn refused_by_env(layer: Layer) -> bool {
    std::env::var(REFUSE_ENV)
        .map(|v| v.split(',').any(|k| k.trim() == layer.key()))
        .unwrap_or(false)
}

/// The probe's answer on stdout: one JSON line, each layer's state by key.
pub type ProbeStates = BTreeMap<String, LayerState>;

struct Setup<'a> {
    spec: &'a SandboxSpec,
    probe: bool,
    states: ProbeStates,
}

impl Setup<'_> {
    /// Applies `layer` with `f` if asked for: in a probe a failure is recorded, otherwise
    /// it ends the launcher with a message naming the layer.
    fn apply(&mut self, layer: Layer, f: impl FnOnce() -> Result<(), String>) -> bool {
        if !self.spec.has(layer) {
            self.states.insert(layer.key().into(), LayerState::Off);
            return false;
        }
        if self.probe && refused_by_env(layer) {
            self.states.insert(
                layer.key().into(),
                LayerState::Refused(format!("{REFUSE_ENV} names it")),
            );
            return false;
        }
        match f() {
            Ok(()) => {
                self.states.insert(layer.key().into(), LayerState::Applied);
                true
            }
            Err(reason) if self.probe => {
                let state = if reason.contains("not enabled") || reason.contains("ENOSYS") {
                    LayerState::Unavailable(reason)
                } else {
                    LayerState::Refused(reason)
                };
                self.states.insert(layer.key().into(), state);
                false
            }
            Err(reason) => fail(self.spec.drone, layer, &reason),
        }
    }

    fn applied(&self, layer: Layer) -> bool {
        self.states.get(layer.key()) == Some(&LayerState::Applied)
    }
}

fn fail(drone: u32, layer: Layer, reason: &str) -> ! {
    eprintln!(
        "swarm sandbox: drone {drone}: cannot apply {}: {reason} (docs/isolation.md; `--isolation best` flies without what this machine refuses)",
        layer.key()
    );
    std::process::exit(EXIT_SETUP_FAILED)
}

/// Forks; the parent waits for the child and exits as it did. Returns in the child.
fn fork_and_wait() -> Result<(), String> {
    // SAFETY: the launcher is single-threaded here (nothing spawned a thread), so the
    // child may run any code.
    #[allow(unsafe_code)]
    let pid = unsafe { libc::fork() };
    if pid < 0 {
        return Err(format!("fork: {}", std::io::Error::last_os_error()));
    }
    if pid == 0 {
        // SAFETY: prctl and getppid take no pointers.
        #[allow(unsafe_code)]
        unsafe {
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL);
            // pid 1's parent is outside the namespace: getppid is 0 while it lives.
            if libc::getppid() != 0 {
                libc::_exit(EXIT_SETUP_FAILED);
            }
        }
        return Ok(());
    }
    let mut status = 0;
    loop {
        // SAFETY: `status` is a valid int for waitpid to write.
        #[allow(unsafe_code)]
        let rc = unsafe { libc::waitpid(pid, &mut status, 0) };
        if rc == pid {
            break;
        }
        if std::io::Error::last_os_error().raw_os_error() != Some(libc::EINTR) {
            std::process::exit(EXIT_SETUP_FAILED);
        }
    }
    if libc::WIFSIGNALED(status) {
        let sig = libc::WTERMSIG(status);
        // Die of the same signal, so the orchestrator reads the agent's own end.
        // SAFETY: resetting a disposition and raising a signal on ourselves.
        #[allow(unsafe_code)]
        unsafe {
            let no_core = libc::rlimit {
                rlim_cur: 0,
                rlim_max: 0,
            };
            libc::setrlimit(libc::RLIMIT_CORE, &no_core);
            libc::signal(sig, libc::SIG_DFL);
            libc::raise(sig);
        }
        std::process::exit(128 + sig);
    }
    std::process::exit(libc::WEXITSTATUS(status))
}

/// Applies every layer of `spec` to this process. Returns in the process that goes on to
/// exec (the namespace's pid 1 with a pid namespace).
fn set_up(spec: &SandboxSpec, probe: bool) -> ProbeStates {
    let mut s = Setup {
        spec,
        probe,
        states: BTreeMap::new(),
    };
    s.apply(Layer::CloseFds, crate::limits::close_inherited_fds);
    // SAFETY: geteuid cannot fail.
    #[allow(unsafe_code)]
    let root = unsafe { libc::geteuid() } == 0;
    let user = s.apply(Layer::UserNamespace, crate::ns::enter_user_namespace);
    // Without its own user namespace a root agent would keep every capability in the
    // others (and could undo its mounts); a normal user cannot make them at all.
    let needs_user = |ok: bool| {
        move || -> Result<(), String> {
            if ok {
                Ok(())
            } else if root {
                Err("needs the user namespace (a root agent would keep its capabilities)".into())
            } else {
                Err("needs the user namespace".into())
            }
        }
    };
    s.apply(Layer::NetworkNamespace, || {
        needs_user(user)()?;
        crate::ns::unshare(libc::CLONE_NEWNET)
    });
    s.apply(Layer::IpcNamespace, || {
        needs_user(user)()?;
        crate::ns::unshare(libc::CLONE_NEWIPC)
    });
    let pid = s.apply(Layer::PidNamespace, || {
        needs_user(user)()?;
        crate::ns::unshare(libc::CLONE_NEWPID)?;
        fork_and_wait()
    });
    if s.applied(Layer::NetworkNamespace) {
        if let Err(e) = crate::ns::check_network_is_empty() {
            if !probe {
                fail(spec.drone, Layer::NetworkNamespace, &e);
            }
            s.states
                .insert(Layer::NetworkNamespace.key().into(), LayerState::Refused(e));
        }
    }
    let view = s.apply(Layer::MountNamespace, || {
        needs_user(user)()?;
        crate::ns::unshare(libc::CLONE_NEWNS)?;
        crate::view::enter(&spec.binds, &spec.cwd, pid)
    });
    s.apply(Layer::Rlimits, || crate::limits::apply(&spec.limits, user));
    // SAFETY: prctl(PR_SET_NO_NEW_PRIVS) only sets a flag of this process.
    #[allow(unsafe_code)]
    unsafe {
        libc::prctl(libc::PR_SET_NO_NEW_PRIVS, 1, 0, 0, 0);
    }
    let rules = FsRules::for_view(&spec.binds, view, pid);
    s.apply(Layer::Landlock, || {
        crate::fs_rules::restrict(&rules).map(|_| ())
    });
    // Whatever runs next holds no capability, exec'd or not (a user namespace gives every
    // one of them until an exec as a non-root uid). Without a user namespace only root has
    // any; a normal user's process has none, and may not touch its bounding set.
    let drop = if user || root {
        crate::ns::drop_capabilities()
    } else {
        Ok(())
    };
    if let Err(e) = drop {
        if !probe {
            fail(spec.drone, Layer::UserNamespace, &e);
        }
        s.states
            .insert(Layer::UserNamespace.key().into(), LayerState::Refused(e));
    }
    s.apply(Layer::Seccomp, crate::filter::apply);
    s.states
}

/// Confines this process per `spec` and execs `command` (argv). Returns only an exit code
/// on failure: a layer that could not be applied (reported on stderr, the agent's log) or
/// an exec that failed.
pub fn run(spec: &SandboxSpec, command: &[OsString]) -> i32 {
    let Some((program, args)) = command.split_first() else {
        eprintln!("swarm sandbox: no command to run");
        return 2;
    };
    set_up(spec, false);
    let mut cmd = std::process::Command::new(program);
    cmd.args(args);
    if spec.has(Layer::PidNamespace) {
        // The agent's parent is outside its namespace (its getppid is 0): it already dies
        // with the launcher, so it must not look for the orchestrator itself.
        cmd.env_remove(crate::PARENT_PID_ENV);
    }
    if std::env::set_current_dir(&spec.cwd).is_err() {
        let _ = std::env::set_current_dir("/");
    }
    let err = cmd.exec();
    eprintln!(
        "swarm sandbox: drone {}: cannot run {}: {err}{}",
        spec.drone,
        program.to_string_lossy(),
        if spec.has(Layer::MountNamespace) {
            " (the agent sees only the paths its command names; add more with --sandbox-expose PATH)"
        } else {
            ""
        }
    );
    127
}

/// Confines this process per `spec` as [`run`] does, then runs `agent` in it instead of
/// exec'ing a program: the built-in agent, which is this executable's own `agent` role.
/// It saves the second exec of a large binary per drone (about 2 ms of CPU, which at 1024
/// agents on 2 cores is a second of startup); the agent is confined the same way.
pub fn run_in_place(spec: &SandboxSpec, agent: impl FnOnce() -> i32) -> i32 {
    set_up(spec, false);
    if spec.has(Layer::PidNamespace) {
        // As in `run`: the agent's parent is outside its namespace.
        std::env::remove_var(crate::PARENT_PID_ENV);
    }
    if std::env::set_current_dir(&spec.cwd).is_err() {
        let _ = std::env::set_current_dir("/");
    }
    agent()
}

/// Tries every layer of `spec` (the real view of a run's agent) in a throwaway process
/// tree and prints each layer's state as one JSON line on stdout. Never execs.
pub fn probe(spec: &SandboxSpec) -> i32 {
    let mut all = spec.clone();
    all.layers = Layer::ALL.into_iter().collect();
    let states = set_up(&all, true);
    match serde_json::to_string(&states) {
        Ok(line) => {
            println!("{line}");
            0
        }
        Err(e) => {
            eprintln!("swarm sandbox: probe: {e}");
            EXIT_SETUP_FAILED
        }
    }
}

/// The report of a run in `mode` from the probe's states: `off` marks every layer off.
pub fn report(mode: Isolation, states: &ProbeStates, residual: Vec<String>) -> IsolationReport {
    if mode == Isolation::Off {
        return IsolationReport::uniform(mode, LayerState::Off, residual);
    }
    let mut report =
        IsolationReport::uniform(mode, LayerState::Refused("not probed".into()), residual);
    for (k, v) in states {
        report.layers.insert(k.clone(), v.clone());
    }
    report
}
