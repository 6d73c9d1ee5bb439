//! `swarm agents`: on the agents' host, the other half of the remote drones' links (one
//! session connecting to every drone's endpoint on the world's host) and the agents: each
//! `swarm agent --run ID --id D`, with drone D's token from the token file on its stdin.
//! `world/wake` does not cross: this side creates its own, which the agents notify (its
//! one listener is ours; the world's host wakes the world itself, see `world_side`).
//! Ends when every agent has exited, then removes this run's files on this host.
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use swarm_runtime::remote;
use swarm_runtime::spawn::{self, Spawned};
use swarm_world::protocol;

use crate::link::filter;
use crate::link::map_keeper::MapKeeper;
use crate::link::runner::{ipc, LinkError, SwarmLink};
use crate::link::zconfig::Endpoints;

/// Arguments of `swarm agents`.
#[derive(Debug, Clone)]
pub struct AgentsArgs {
    /// Run id (as `swarm run` printed it).
    pub run_id: String,
    /// The remote drones (as printed).
    pub drones: Vec<u32>,
    /// The world's host and first port, `HOST:PORT` (as printed).
    pub link: String,
    /// The token file `swarm run` wrote.
    pub tokens: PathBuf,
    /// Folder for the agents' logs.
    pub log_dir: PathBuf,
    /// Longest sleep between two looks at the local side.
    pub poll: Duration,
}

/// After the last agent exited: keep moving this long (its last command crosses).
const DRAIN: Duration = Duration::from_millis(300);

/// Runs the agents' half until every agent has exited; returns each drone's exit text.
pub fn run(args: &AgentsArgs) -> Result<Vec<(u32, String)>, LinkError> {
    let tokens = remote::read_tokens(&args.tokens, &args.drones)
        .map_err(|e| LinkError::Input(e.to_string()))?;
    let plan = remote::RemotePlan::new(args.drones.clone(), &args.link, 0.0)
        .map_err(|e| LinkError::Input(e.to_string().replace("--link-listen", "--link")))?;
    let endpoints: Vec<String> = args
        .drones
        .iter()
        .filter_map(|&d| plan.endpoint(d))
        .collect();
    std::fs::create_dir_all(&args.log_dir)
        .map_err(|e| LinkError::Input(format!("cannot create {}: {e}", args.log_dir.display())))?;
    swarm_runtime::cleanup::claim(&args.run_id).map_err(|e| LinkError::Input(e.to_string()))?;
    let result = fly(args, &tokens, &endpoints);
    // Every process of this side has ended here: its files can go.
    swarm_runtime::cleanup::remove_run_files(&args.run_id);
    result
}

fn fly(
    args: &AgentsArgs,
    tokens: &[(u32, swarm_world::session::Token)],
    endpoints: &[String],
) -> Result<Vec<(u32, String)>, LinkError> {
    let (mut link, _wake, wake_listener) = open_side(args, endpoints)?;
    let exe = std::env::current_exe()
        .map_err(|e| LinkError::Input(format!("cannot find this executable: {e}")))?;
    let mut agents: Vec<(u32, Spawned)> = Vec::new();
    for &(d, token) in tokens {
        let log = args.log_dir.join(format!("agent-{d}.log"));
        let argv = vec![
            "agent".to_string(),
            "--run".into(),
            args.run_id.clone(),
            "--id".into(),
            d.to_string(),
        ];
        let role = format!("agent-{d}");
        let a = spawn::spawn_with_token(&exe, &argv, &[], false, &role, &log, token).map_err(
            |source| swarm_runtime::run::RunError::Spawn {
                role,
                exe: exe.clone(),
                source,
            },
        )?;
        agents.push((d, a));
    }
    eprintln!(
        "swarm: agents of drones {} started (logs in {}); linking to {}",
        remote::range_text(&args.drones),
        args.log_dir.display(),
        endpoints.join(", ")
    );
    let mut exits: Vec<Option<String>> = vec![None; agents.len()];
    let mut all_done_at: Option<Instant> = None;
    let mut maps = MapKeeper::new(&args.drones);
    loop {
        link.step();
        maps.step(link.node());
        // The agents' wake-ups are for the world, which is not here: drop them.
        let _ = wake_listener.try_wait(|_| {});
        for (k, (_, a)) in agents.iter_mut().enumerate() {
            if exits[k].is_none() {
                if let Ok(Some(status)) = a.child.try_wait() {
                    exits[k] = Some(status.to_string());
                }
            }
        }
        if all_done_at.is_none() && exits.iter().all(Option::is_some) {
            all_done_at = Some(Instant::now());
        }
        if all_done_at.is_some_and(|t| t.elapsed() > DRAIN) {
            break;
        }
        link.wait();
    }
    Ok(agents
        .iter()
        .zip(exits)
        .map(|((d, _), e)| (*d, e.unwrap_or_default()))
        .collect())
}

type Wake = (
    SwarmLink,
    iceoryx2::service::port_factory::event::PortFactory<ipc::Service>,
    iceoryx2::port::listener::Listener<ipc::Service>,
);

/// This side's link and its own `world/wake` (the agents open it; its listener is ours).
fn open_side(args: &AgentsArgs, endpoints: &[String]) -> Result<Wake, LinkError> {
    let drones = args.drones.clone();
    let link = SwarmLink::open(
        &args.run_id,
        "link-agents",
        &Endpoints::Connect(endpoints),
        move |n| filter::bridged(n, &drones),
        args.poll,
    )?;
    let max_id = args.drones.iter().copied().max().unwrap_or(0) as usize;
    let wake_name = protocol::wake().map_err(|e| ipc("wake name", e))?;
    let wake = link
        .node()
        .service_builder(&wake_name)
        .event()
        .max_listeners(1)
        .max_notifiers(args.drones.len() + 1)
        .max_nodes(args.drones.len() + 2)
        .event_id_max_value(protocol::MAX_DRONES.max(max_id + 1))
        .create()
        .map_err(|e| {
            ipc(
                "create world/wake on this host (is another `swarm agents` of this run running?)",
                e,
            )
        })?;
    let listener = wake
        .listener_builder()
        .create()
        .map_err(|e| ipc("listen on world/wake", e))?;
    Ok((link, wake, listener))
}

/// `swarm link --connect`: the agents' half without agents (the user starts them, each
/// with its drone's token on stdin). Runs until killed.
pub fn link_only(args: &AgentsArgs, endpoints: &[String]) -> Result<(), LinkError> {
    swarm_runtime::cleanup::claim(&args.run_id).map_err(|e| LinkError::Input(e.to_string()))?;
    let (mut link, _wake, listener) = open_side(args, endpoints)?;
    let mut maps = MapKeeper::new(&args.drones);
    eprintln!(
        "swarm: linking drones {} to {}",
        remote::range_text(&args.drones),
        endpoints.join(", ")
    );
    loop {
        link.step();
        maps.step(link.node());
        let _ = listener.try_wait(|_| {});
        link.wait();
    }
}

/// The default log folder: `swarm-agents-<run id>` in the current folder.
pub fn default_log_dir(run_id: &str) -> PathBuf {
    Path::new(&format!("swarm-agents-{run_id}")).to_path_buf()
}
