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
    /// A flat drone layout needs its folder under `/dev/shm` (where `shm_open` puts segments).
    #[error("the drone folder {folder} is not under /dev/shm, which an agent without a mount namespace needs (unset SWARM_RUNS_ROOT, or fly with --isolation best)")]
    NotUnderShm {
        /// The drone folder.
        folder: String,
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

/// `drone/<i>/wake`: agent i → world, an event service with the world as its only
/// listener; the agent notifies after publishing its command. One per drone, in the drone's
/// own folder (see [`DroneLayout`]): a run-wide wake-up would be shared memory every agent
/// writes, a channel between them.
pub fn wake(drone: u32) -> Result<ServiceName, ServiceNameError> {
    name(format!("swarm/v{PROTOCOL_VERSION}/drone/{drone}/wake"))
}

/// `drone/<i>/tick`: world → agent i, an event service with the world's notifier as its
/// only one: notified once per tick after the frame is out (and after the stop frame).
/// Agents on the tick board (`crate::board`) wait there instead.
pub fn tick(drone: u32) -> Result<ServiceName, ServiceNameError> {
    name(format!("swarm/v{PROTOCOL_VERSION}/drone/{drone}/tick"))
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
/// [`RUNS_ROOT_ENV`] overrides the per-user folder (nothing of the project sets it: agents
/// find their drone's files through [`DroneLayout::agent`]'s variables instead, since a
/// sandboxed agent's uid is not the orchestrator's). A flat layout needs it under `/dev/shm`.
pub fn run_root(run_id: &str) -> std::path::PathBuf {
    if let Some(root) = std::env::var_os(RUNS_ROOT_ENV).filter(|r| !r.is_empty()) {
        return std::path::Path::new(&root).join(format!("{run_id}/"));
    }
    #[allow(unsafe_code)]
    // SAFETY: geteuid has no preconditions and cannot fail.
    let uid = unsafe { libc::geteuid() };
    std::path::PathBuf::from(format!("/dev/shm/ssw-{uid}/{run_id}/"))
}

/// Creates the per-user folder above a run's root path with mode 0700 if it is missing.
/// iceoryx2 makes a missing root path itself, with mode 0750, and the orchestrator refuses a
/// per-user folder of any mode but 0700 (`orchestrator::cleanup`): without this, a world or
/// a test that opened a run before the first `swarm run` of a fresh machine left a folder
/// every later run refused. An existing folder is left as it is (the orchestrator checks
/// it); a failure is iceoryx2's to report when it creates the run's files.
fn make_user_folder(run_root: &std::path::Path) {
    if let Some(user) = run_root.parent() {
        let _ = crate::folder::create_private_folder(user);
    }
}

/// Names the per-user folder of the runs' root paths (default `/dev/shm/ssw-<euid>`).
pub const RUNS_ROOT_ENV: &str = "SWARM_RUNS_ROOT";

/// The iceoryx2 configuration of one run: its own prefix and root path, built from the
/// defaults (never from `Config::global_config()`, which reads `$PWD/config/`). Makes the
/// per-user folder above the root path, mode 0700, if it is missing.
pub fn run_config(run_id: &str) -> Result<Config, ServiceNameError> {
    let config = config_of_run(run_id)?;
    make_user_folder(&run_root(run_id));
    Ok(config)
}

/// [`run_config`] without touching the file system: a drone layout replaces its root path.
fn config_of_run(run_id: &str) -> Result<Config, ServiceNameError> {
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

/// Names the iceoryx2 root path of drone i's agent; the orchestrator sets it (with
/// [`DRONE_DIR_ENV`]) for every agent it starts (see [`DroneLayout::agent`]).
pub const DRONE_ROOT_ENV: &str = "SWARM_DRONE_ROOT";

/// Names drone i's folder of static files, node folders and boards, relative to the root.
pub const DRONE_DIR_ENV: &str = "SWARM_DRONE_DIR";

/// The folder of a confined drone's static files, node folders and boards, inside the
/// drone folder.
pub const CONFINED_SUBDIR: &str = "iox";

/// Where the iceoryx2 files of one drone's services live. Both sides use the same one, so
/// what iceoryx2 records in a node's details (its config, which the cleanup of a dead node
/// follows) is true for the other side too.
///
/// iceoryx2 puts a service's shared memory in its root path (the world's
/// [`crate::drone::Drone`] variant) or in `/dev/shm` (`shm_open`, the agent's `ipc`), and its
/// static configs, node folders and event sockets under the root path:
/// - **confined** (the agent's mount namespace shows the drone folder `<run root>/d<i>/` as
///   its `/dev/shm`): root `<run root>/d<i>/`, `subdir` [`CONFINED_SUBDIR`]. Inside the
///   agent's view that path leads back to `/dev/shm` through [`DroneLayout::alias`], so the
///   agent's segments (`/dev/shm/x`) and its root path's files are the one folder. No other
///   drone's byte is in it.
/// - **flat** (an agent without a mount namespace: `--isolation off`, a kernel without one,
///   a remote drone's link): root `/dev/shm/`, `subdir` the drone folder relative to it,
///   `ssw-<uid>/<run id>/d<i>`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DroneLayout {
    /// The iceoryx2 root path (ends with `/`).
    pub root: std::path::PathBuf,
    /// The folder of static configs, node folders and boards, relative to `root`.
    pub subdir: String,
}

const SHM: &str = "/dev/shm/";

/// Drone `drone`'s folder in the run root: `<run root>/d<i>/`.
pub fn drone_folder(run_id: &str, drone: u32) -> std::path::PathBuf {
    run_root(run_id).join(format!("d{drone}/"))
}

/// The file the world creates in drone `drone`'s folder once the drone's services and map
/// exist: the orchestrator starts the drone's first agent then, while the world goes on
/// creating the next drones' (a fresh run only; restarted agents find their services).
pub fn drone_ready_marker(run_id: &str, drone: u32) -> std::path::PathBuf {
    drone_folder(run_id, drone).join("ready")
}

impl DroneLayout {
    /// Drone `drone`'s layout; `confined` when its agent runs in a mount namespace with the
    /// drone folder as `/dev/shm`.
    pub fn world(run_id: &str, drone: u32, confined: bool) -> Result<Self, ServiceNameError> {
        // Both layouts need the drone folder under /dev/shm: the flat one as its folder, the
        // confined one for its alias.
        let subdir = flat_subdir(run_id, drone)?;
        if confined {
            Ok(DroneLayout {
                root: drone_folder(run_id, drone),
                subdir: CONFINED_SUBDIR.to_string(),
            })
        } else {
            Ok(DroneLayout {
                root: SHM.into(),
                subdir,
            })
        }
    }

    /// The agent's layout: [`DRONE_ROOT_ENV`] and [`DRONE_DIR_ENV`] as the orchestrator set
    /// them, or, when unset, the flat one (an agent started by hand beside the run).
    pub fn agent(run_id: &str, drone: u32) -> Result<Self, ServiceNameError> {
        let var = |k: &str| std::env::var(k).ok().filter(|v| !v.is_empty());
        match (var(DRONE_ROOT_ENV), var(DRONE_DIR_ENV)) {
            (Some(root), Some(subdir)) => Ok(DroneLayout {
                root: root.into(),
                subdir,
            }),
            _ => Self::world(run_id, drone, false),
        }
    }

    /// The folder of static files and boards: `root/subdir/`.
    pub fn folder(&self) -> std::path::PathBuf {
        self.root.join(&self.subdir)
    }

    /// A confined layout's alias: the relative symlink `<root>/<flat subdir>` → back to
    /// `<root>`, created by the world in the drone folder. In the agent's view, where the
    /// drone folder is `/dev/shm`, the root path `<run root>/d<i>/` then leads to
    /// `/dev/shm` itself; on the host it leads to the drone folder. `None` when flat.
    /// Returns (the link, its target).
    pub fn alias(
        &self,
        run_id: &str,
        drone: u32,
    ) -> Result<Option<(std::path::PathBuf, String)>, ServiceNameError> {
        if self.root == std::path::Path::new(SHM) {
            return Ok(None);
        }
        let flat = flat_subdir(run_id, drone)?;
        let up = flat.split('/').count().saturating_sub(1);
        let target = if up == 0 {
            ".".to_string()
        } else {
            vec![".."; up].join("/")
        };
        Ok(Some((self.root.join(flat), target)))
    }

    /// The iceoryx2 configuration of the drone's services in this layout.
    pub fn config(&self, run_id: &str) -> Result<Config, ServiceNameError> {
        let bad = || ServiceNameError::BadRunId {
            run_id: run_id.to_string(),
        };
        let mut config = config_of_run(run_id)?;
        // A layout on the host (the world's, or an unconfined agent's) lies in the run's
        // root path; a confined agent's view has no per-user folder to make.
        let run = run_root(run_id);
        if self.folder().starts_with(&run) {
            make_user_folder(&run);
        }
        let root = Path::new(self.root.to_string_lossy().as_bytes()).map_err(|_| bad())?;
        config.global.set_root_path(&root);
        let dir = |leaf: &str| Path::new(format!("{}/{leaf}", self.subdir).as_bytes());
        config.global.service.directory = dir("services").map_err(|_| bad())?;
        config.global.node.directory = dir("nodes").map_err(|_| bad())?;
        Ok(config)
    }

    /// The agent's environment for this layout ([`DRONE_ROOT_ENV`], [`DRONE_DIR_ENV`]).
    pub fn env(&self) -> [(String, String); 2] {
        [
            (
                DRONE_ROOT_ENV.to_string(),
                self.root.to_string_lossy().to_string(),
            ),
            (DRONE_DIR_ENV.to_string(), self.subdir.clone()),
        ]
    }
}

/// The flat layout's folder: the drone folder relative to `/dev/shm/`.
fn flat_subdir(run_id: &str, drone: u32) -> Result<String, ServiceNameError> {
    let folder = drone_folder(run_id, drone);
    let folder = folder.to_string_lossy();
    folder
        .strip_prefix(SHM)
        .map(|s| s.trim_end_matches('/').to_string())
        .ok_or_else(|| ServiceNameError::NotUnderShm {
            folder: folder.to_string(),
        })
}

/// The iceoryx2 configuration of drone `drone`'s agent: [`DroneLayout::agent`]'s.
pub fn agent_config(run_id: &str, drone: u32) -> Result<Config, ServiceNameError> {
    DroneLayout::agent(run_id, drone)?.config(run_id)
}

#[cfg(test)]
mod user_folder_tests {
    use super::make_user_folder;
    use std::os::unix::fs::PermissionsExt;

    #[test]
    fn a_missing_user_folder_is_made_0700_and_an_existing_one_is_left_alone() {
        let tmp = tempfile::tempdir().unwrap();
        let user = tmp.path().join("ssw-test");
        make_user_folder(&user.join("run-1/"));
        let mode = std::fs::metadata(&user).unwrap().permissions().mode() & 0o777;
        assert_eq!(
            mode, 0o700,
            "a fresh per-user folder must be 0700, not iceoryx2's 0750"
        );
        // The orchestrator refuses a folder of another mode; this must not repair it.
        std::fs::set_permissions(&user, std::fs::Permissions::from_mode(0o750)).unwrap();
        make_user_folder(&user.join("run-2/"));
        let mode = std::fs::metadata(&user).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o750);
    }
}
