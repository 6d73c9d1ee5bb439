//! `swarm agents`: on the agents' host, the other half of the remote drones' links (one
//! per drone, `drone_links`) and the agents: each
//! `swarm agent --run ID --id D`, with drone D's token from the token file on its stdin.
//! The wake-ups `drone/<i>/wake` and `drone/<i>/tick` do not cross: this side creates its own,
//! in each drone's domain. The agents notify their `drone/<i>/wake` (the one listener is
//! the drone's link thread, which sends the command on at once; the world's host wakes the
//! world itself, see `world_side`), and each drone's link thread notifies its
//! `drone/<i>/tick` whenever a frame came through (after it was published here, so the agent
//! it wakes finds its frame).
//! Ends when every agent has exited, then removes this run's files on this host.
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use swarm_runtime::spawn::{self, Spawned};
use swarm_runtime::{plan::remote, token_file};
use swarm_world::protocol;
use swarm_world::IpcContext;

use crate::link::drone_links::DroneLinks;
use crate::link::runner::LinkError;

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
    let tokens = token_file::read_tokens(&args.tokens, &args.drones)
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
    // This host's wake-ups live as long as the agents fly.
    let _side = open_side(args)?;
    let pairs: Vec<(u32, String)> = args
        .drones
        .iter()
        .copied()
        .zip(endpoints.iter().cloned())
        .collect();
    let links = DroneLinks::start(&args.run_id, &pairs, args.poll)?;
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
        let a = spawn::Launch::foreign(&exe, &argv, &role, &log)
            .token(token)
            .spawn()
            .map_err(|source| swarm_runtime::run::RunError::Spawn {
                role,
                exe: exe.clone(),
                source,
            })?;
        agents.push((d, a));
    }
    eprintln!(
        "{}: agents of drones {} started (logs in {}); linking to {}",
        swarm_runtime::provenance::program(),
        remote::range_text(&args.drones),
        args.log_dir.display(),
        endpoints.join(", ")
    );
    let mut exits: Vec<Option<String>> = vec![None; agents.len()];
    let mut all_done_at: Option<Instant> = None;
    loop {
        std::thread::sleep(EXIT_POLL);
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
    }
    links.stop();
    Ok(agents
        .iter()
        .zip(exits)
        .map(|((d, _), e)| (*d, e.unwrap_or_default()))
        .collect())
}

/// How often the agents' exits are looked at.
const EXIT_POLL: Duration = Duration::from_millis(10);

/// This host's own `drone/<i>/wake` and `drone/<i>/tick` of every remote drone (the link
/// threads notify the latter), each on a node in the drone's domain.
struct Side {
    /// Held, never read: the services live while it does.
    _drones: Vec<SideDrone>,
}

struct SideDrone {
    _wake: iceoryx2::service::port_factory::event::PortFactory<ipc::Service>,
    _tick: iceoryx2::service::port_factory::event::PortFactory<ipc::Service>,
    /// Last: dropped after its services.
    _node: Node<ipc::Service>,
}

/// Creates this host's wake-ups of every remote drone, as the world creates them on its
/// host (in the flat layout: these agents are not sandboxed).
fn open_side(args: &AgentsArgs) -> Result<Side, LinkError> {
    let mut drones = Vec::with_capacity(args.drones.len());
    for &d in &args.drones {
        let config = protocol::DroneLayout::world(&args.run_id, d, false)
            .and_then(|l| l.config(&args.run_id))
            .map_err(|e| LinkError::Input(e.to_string()))?;
        let name = NodeName::new(&format!("agents-host-{d}")).ipc("node name")?;
        let node = NodeBuilder::new()
            .name(&name)
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .ipc("create this host's node")?;
        let wake_name = protocol::wake(d).ipc("wake name")?;
        // Nodes: this one, the drone's link, its agent (and a restarted one's).
        let wake = node
            .service_builder(&wake_name)
            .event()
            .max_listeners(1)
            .max_notifiers(3)
            .max_nodes(4)
            .create()
            .ipc("create the drone's wake on this host (is another `swarm agents` of this run running?)")?;
        let tick_name = protocol::tick(d).ipc("tick name")?;
        let tick = node
            .service_builder(&tick_name)
            .event()
            .max_notifiers(1)
            .max_listeners(3)
            .max_nodes(4)
            .create()
            .ipc("create the drone's tick on this host")?;
        drones.push(SideDrone {
            _wake: wake,
            _tick: tick,
            _node: node,
        });
    }
    Ok(Side { _drones: drones })
}

/// `swarm link --connect`: the agents' half without agents (the user starts them, each
/// with its drone's token on stdin): the k-th endpoint is the k-th drone's. Runs until
/// killed.
pub fn link_only(args: &AgentsArgs, endpoints: &[String]) -> Result<(), LinkError> {
    if endpoints.len() != args.drones.len() {
        return Err(LinkError::Input(format!(
            "--connect has {} endpoints for {} drones: give one per drone, in the order of --drones (drone k's link listens on the first port + k)",
            endpoints.len(),
            args.drones.len()
        )));
    }
    swarm_runtime::cleanup::claim(&args.run_id).map_err(|e| LinkError::Input(e.to_string()))?;
    let side = open_side(args)?;
    let pairs: Vec<(u32, String)> = args
        .drones
        .iter()
        .copied()
        .zip(endpoints.iter().cloned())
        .collect();
    let _links = DroneLinks::start(&args.run_id, &pairs, args.poll)?;
    eprintln!(
        "{}: linking drones {} to {}",
        swarm_runtime::provenance::program(),
        remote::range_text(&args.drones),
        endpoints.join(", ")
    );
    // The services live while `side` does; the link threads do the rest.
    let _side = side;
    loop {
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// The default log folder: `swarm-agents-<run id>` in the current folder.
pub fn default_log_dir(run_id: &str) -> PathBuf {
    Path::new(&format!("swarm-agents-{run_id}")).to_path_buf()
}
