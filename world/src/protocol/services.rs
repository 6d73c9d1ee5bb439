//! Service names and the per-run iceoryx2 configuration. Never format a service name elsewhere.
use iceoryx2::config::Config;
use iceoryx2::prelude::*;

use super::PROTOCOL_VERSION;

/// Error building a name or configuration from a run id.
#[derive(Debug, thiserror::Error)]
pub enum ServiceNameError {
    /// The run id has characters iceoryx2 does not accept in a file name.
    #[error("run id {run_id:?} is not usable as an iceoryx2 prefix (use at most 24 letters, digits, '-' and '_')")]
    BadRunId {
        /// The offending run id.
        run_id: String,
    },
    /// The service name was refused by iceoryx2.
    #[error("service name {name:?} refused by iceoryx2")]
    BadName {
        /// The offending name.
        name: String,
    },
}

fn name(s: String) -> Result<ServiceName, ServiceNameError> {
    ServiceName::new(&s).map_err(|_| ServiceNameError::BadName { name: s })
}

/// `drone/<i>/sense`: world → agent i, pub-sub (the wake-up goes through [`tick`]).
pub fn sense(drone: u32) -> Result<ServiceName, ServiceNameError> {
    name(format!("swarm/v{PROTOCOL_VERSION}/drone/{drone}/sense"))
}

/// `drone/<i>/cmd`: agent i → world, pub-sub (the wake-up goes through [`wake`]).
pub fn cmd(drone: u32) -> Result<ServiceName, ServiceNameError> {
    name(format!("swarm/v{PROTOCOL_VERSION}/drone/{drone}/cmd"))
}

/// `world/wake`: every agent → world, one event service with the world as its only
/// listener; agent i notifies with event id i after publishing its command. The ids land in
/// a bit set in shared memory, so wake-ups of many agents coalesce into one and none is lost.
pub fn wake() -> Result<ServiceName, ServiceNameError> {
    name(format!("swarm/v{PROTOCOL_VERSION}/world/wake"))
}

/// `world/tick`: world → every agent, one event service with the world's notifier as its
/// only one and a listener per agent: notified once per tick after every frame is out (and
/// after the stop frames). One service instead of an event service per drone saves the world
/// three descriptors per agent; an agent can only listen on it, never notify.
pub fn tick() -> Result<ServiceName, ServiceNameError> {
    name(format!("swarm/v{PROTOCOL_VERSION}/world/tick"))
}

/// `world/tick-fast`: [`tick`] in the crate's futex service variant (`swarm_world::futex`),
/// notified together with it; the built-in agents listen here. Not part of the external
/// contract (an `ipc` process cannot listen on it).
pub fn tick_fast() -> Result<ServiceName, ServiceNameError> {
    name(format!("swarm/v{PROTOCOL_VERSION}/world/tick-fast"))
}

/// `drone/<i>/map`: world → agent i, drone i's own [`super::DroneMap`] as JSON bytes
/// (history 1, published once before tick 0 and again by a restarted world).
pub fn map(drone: u32) -> Result<ServiceName, ServiceNameError> {
    name(format!("swarm/v{PROTOCOL_VERSION}/drone/{drone}/map"))
}

/// `world/report`: world → orchestrator, one sample per tick.
pub fn report() -> Result<ServiceName, ServiceNameError> {
    name(format!("swarm/v{PROTOCOL_VERSION}/world/report"))
}

/// `world/control`: orchestrator → world.
pub fn control() -> Result<ServiceName, ServiceNameError> {
    name(format!("swarm/v{PROTOCOL_VERSION}/world/control"))
}

/// The iceoryx2 prefix of a run's resources (shm files and root-path files start with it).
pub fn run_prefix(run_id: &str) -> String {
    format!("swarm_{run_id}_")
}

// Event sockets live at `<root><prefix><u128 listener id>.event` and a Unix socket path has
// at most 107 bytes, so root and prefix stay short (ids of about 30 digits).

/// The longest run id that keeps every iceoryx2 socket path within the Unix limit.
pub const MAX_RUN_ID_LEN: usize = 24;

/// The root path of a run's iceoryx2 files: `/dev/shm/ssw-<euid>/<id>/`. In memory
/// (tmpfs) because iceoryx2 `fsync`s every static file it writes (a service's static config,
/// a node's details), about 2 ms each on this disk-backed `/tmp` and some 20 per drone at
/// startup. Per user because `/dev/shm` is world-writable: the orchestrator creates the
/// per-user folder with mode 0700 and refuses one it does not own (`orchestrator::cleanup`),
/// so no other user can plant a symlink in it.
///
/// [`RUNS_ROOT_ENV`] overrides the per-user folder: the orchestrator sets it for every
/// sandboxed agent, whose uid inside its user namespace is not the orchestrator's.
pub fn run_root(run_id: &str) -> std::path::PathBuf {
    if let Some(root) = std::env::var_os(RUNS_ROOT_ENV).filter(|r| !r.is_empty()) {
        return std::path::Path::new(&root).join(format!("{run_id}/"));
    }
    #[allow(unsafe_code)]
    // SAFETY: geteuid has no preconditions and cannot fail.
    let uid = unsafe { libc::geteuid() };
    std::path::PathBuf::from(format!("/dev/shm/ssw-{uid}/{run_id}/"))
}

/// Names the per-user folder of the runs' root paths (default `/dev/shm/ssw-<euid>`).
pub const RUNS_ROOT_ENV: &str = "SWARM_RUNS_ROOT";

/// The iceoryx2 configuration of one run: its own prefix and root path, built from the
/// defaults (never from `Config::global_config()`, which reads `$PWD/config/`).
pub fn run_config(run_id: &str) -> Result<Config, ServiceNameError> {
    let bad = || ServiceNameError::BadRunId {
        run_id: run_id.to_string(),
    };
    if run_id.is_empty()
        || run_id.len() > MAX_RUN_ID_LEN
        || !run_id
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
    {
        return Err(bad());
    }
    let mut config = Config::default();
    config.global.prefix = FileName::new(run_prefix(run_id).as_bytes()).map_err(|_| bad())?;
    let root = run_root(run_id);
    let root = Path::new(root.to_string_lossy().as_bytes()).map_err(|_| bad())?;
    config.global.set_root_path(&root);
    // Every node creation and service open would otherwise scan all nodes of the run for
    // dead ones: quadratic startup with 1024 agents. The world cleans up explicitly when it
    // detects a lost agent, and the orchestrator removes dead runs' files.
    config.global.node.cleanup_dead_nodes_on_creation = false;
    config.global.service.cleanup_dead_nodes_on_open = false;
    // The same scan at every node's drop: 1024 agents leaving would list all nodes 1024
    // times (each listing opens four files per node). The orchestrator removes the run's
    // files when it ends.
    config.global.node.cleanup_dead_nodes_on_destruction = false;
    Ok(config)
}
