//! Startup: wait until every drone's agent is attached to its own channels, and check that
//! the ports on drone i's channels belong to the process the orchestrator spawned for drone i.
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use iceoryx2::identifiers::UniqueNodeId;
use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;

use crate::protocol::{
    Control, Event, CONTROL_AGENT_KILLED, CONTROL_AGENT_PID, CONTROL_AGENT_STOPPED, CONTROL_GO,
    CONTROL_STOP, NO_DRONE,
};
use crate::session::Token;

use super::intruders::Intruders;
use super::ports::{DronePorts, RunPorts};
use super::WorldError;

/// What the world knows about each drone's agent process.
#[derive(Debug, Default)]
pub struct AgentRoster {
    /// This world incarnation's session token: control messages without it are ignored.
    pub world_token: Token,
    /// Pid the orchestrator spawned for each drone (0 = not told yet).
    pub expected_pid: Vec<u32>,
    /// Session token the orchestrator gave each drone's current agent ([0, 0] = not told).
    pub expected_token: Vec<Token>,
    /// The node that sent a HELLO with the expected token on each drone's cmd channel.
    pub hello_node: Vec<Option<UniqueNodeId>>,
    /// Drones whose ports were verified to belong to the expected agent.
    pub verified: Vec<bool>,
    /// A stop was requested while connecting.
    pub stop_requested: bool,
    /// Drones whose agent process the orchestrator saw exit before the run started.
    pub gone: Vec<bool>,
    /// The highest tick a paced world was allowed to fly ([`CONTROL_GO`]).
    pub go_tick: Option<u64>,
    /// The pid whose ports the world accepted for each drone (0 = none yet).
    pub flying_pid: Vec<u32>,
    /// The token of the agent the world accepted for each drone: its commands must carry it.
    pub flying_token: Vec<Token>,
    /// Foreign participants seen (recorded once each).
    pub intruders: Intruders,
}

impl AgentRoster {
    /// A roster for `n` drones of the world incarnation holding `world_token`.
    pub fn new(n: usize, world_token: Token) -> Self {
        AgentRoster {
            world_token,
            expected_pid: vec![0; n],
            expected_token: vec![[0; 2]; n],
            hello_node: vec![None; n],
            verified: vec![false; n],
            stop_requested: false,
            gone: vec![false; n],
            go_tick: None,
            flying_pid: vec![0; n],
            flying_token: vec![[0; 2]; n],
            intruders: Intruders::default(),
        }
    }

    /// Applies one control message; returns the drone whose agent changed, if any. A
    /// message without this incarnation's token is ignored and recorded.
    pub fn apply(&mut self, c: &Control) -> Option<usize> {
        if c.token != self.world_token {
            self.intruders.record(
                "control/unauthenticated".into(),
                NO_DRONE,
                format!(
                    "a control message (kind {}) without the session token was ignored",
                    c.kind
                ),
            );
            return None;
        }
        match c.kind {
            CONTROL_AGENT_PID if (c.drone as usize) < self.expected_pid.len() => {
                let d = c.drone as usize;
                // Every (re-)admission needs a fresh HELLO, a continued agent's too: it comes
                // after the agent's answer to the frame it was stopped on, so that stale
                // answer is drained at re-admission, the same with or without a world restart.
                self.hello_node[d] = None;
                self.expected_pid[d] = c.pid;
                self.expected_token[d] = c.agent_token;
                self.verified[d] = false;
                Some(d)
            }
            CONTROL_STOP => {
                self.stop_requested = true;
                None
            }
            CONTROL_AGENT_STOPPED if (c.drone as usize) < self.flying_pid.len() => {
                // Known (its ports are no intruder's), not restored until continued.
                self.flying_pid[c.drone as usize] = c.pid;
                self.flying_token[c.drone as usize] = c.agent_token;
                None
            }
            CONTROL_AGENT_KILLED if (c.drone as usize) < self.gone.len() => {
                self.gone[c.drone as usize] = true;
                None
            }
            CONTROL_GO => {
                self.go_tick = Some(self.go_tick.map_or(c.tick, |t| t.max(c.tick)));
                None
            }
            _ => None,
        }
    }

    /// Drone `i`'s agent was accepted: its commands must carry its token from now on.
    pub fn admit(&mut self, i: usize) {
        self.verified[i] = true;
        self.flying_pid[i] = self.expected_pid[i];
        self.flying_token[i] = self.expected_token[i];
    }
}

/// How many samples one look at a drone's cmd channel reads at most while connecting.
const HELLO_DRAIN_LIMIT: usize = 64;

/// Reads the HELLOs waiting on drone `i`'s cmd channel once its expected token is known.
/// A HELLO with the token marks the channel's (single) publisher node as the one that knows
/// it; a HELLO or command with another token is an intruder (`Err`). Flight commands with
/// the right token (a continued agent answering an old frame) are dropped.
pub fn read_hellos(ports: &DronePorts, i: usize, roster: &mut AgentRoster) -> Result<(), String> {
    let expected = roster.expected_token[i];
    if expected == [0; 2] {
        return Ok(());
    }
    let publisher = ports.cmd_publisher_node();
    for _ in 0..HELLO_DRAIN_LIMIT {
        let Ok(Some(sample)) = ports.cmd.receive() else {
            break;
        };
        let c = *sample.payload();
        if c.token != expected {
            let what = if c.is_hello() { "HELLO" } else { "command" };
            return Err(format!(
                "a {what} without drone {i}'s session token came on its cmd channel (node {})",
                node_text(publisher.as_ref())
            ));
        }
        if c.is_hello() {
            roster.hello_node[i] = publisher;
        }
    }
    Ok(())
}

/// A node id for messages.
pub fn node_text(id: Option<&UniqueNodeId>) -> String {
    id.map_or_else(|| "unknown".into(), |id| format!("{:?}", id.value()))
}

/// Drains the control channel into the roster.
pub fn drain_control(run: &RunPorts, roster: &mut AgentRoster) -> Result<Vec<usize>, WorldError> {
    let mut changed = Vec::new();
    loop {
        match run.control.receive() {
            Ok(Some(sample)) => changed.extend(roster.apply(sample.payload())),
            Ok(None) => return Ok(changed),
            Err(e) => return Err(crate::IpcError::new("receive control", e).into()),
        }
    }
}

/// Pids of every live node under `config`'s node folder (a drone's or the run's), by node id.
pub fn live_node_pids(config: &Config) -> BTreeMap<UniqueNodeId, u32> {
    let mut pids = BTreeMap::new();
    let _ = Node::<crate::drone::Drone>::list(config, |state| {
        if let NodeState::Alive(view) = &state {
            if let Some(details) = view.details() {
                pids.insert(*view.id(), details.process_id().value() as u32);
            }
        }
        CallbackProgression::Continue
    });
    pids
}

/// Host pids of the given agent-side nodes whose process lives, read from the node ids
/// (the pid is part of a `UniqueNodeId`). One `Node::list` opens four files per node of the
/// run, which at 1024 agents made every pass of the admission loop cost more than the
/// agents' own attach; this reads nothing for an unsandboxed agent. A sandboxed agent
/// writes its pid in its own pid namespace: it is translated to the host pid of the
/// launcher's (`expected_pid`'s) descendant that has it. Like the details file's pid it is
/// the claimant's own word: only a first filter (the HELLO with the token decides).
pub fn agent_node_pids(ids: &[UniqueNodeId], expected_pid: u32) -> BTreeMap<UniqueNodeId, u32> {
    ids.iter()
        .filter_map(|id| {
            let pid = id.pid::<ipc::Service>().ok()?.value() as u32;
            if let Some(host) = super::lineage::host_pid_in_sandbox(pid, expected_pid) {
                return Some((*id, host));
            }
            // A dead node's ports linger until it is cleaned up: unknown, as in a listing.
            super::lineage::is_alive(pid).then_some((*id, pid))
        })
        .collect()
}

/// Ids of the nodes under `config`'s node folder whose process died (the kernel released
/// their lock).
pub fn dead_nodes(config: &Config) -> std::collections::BTreeSet<UniqueNodeId> {
    let mut dead = std::collections::BTreeSet::new();
    let _ = Node::<crate::drone::Drone>::list(config, |state| {
        if let NodeState::Dead(view) = &state {
            dead.insert(*view.id());
        }
        CallbackProgression::Continue
    });
    dead
}

/// Checks drone `i`'s attached ports: `Ok(true)` when all of them are on one node that
/// sent a HELLO with the agent's session token (`hello_node`), `Ok(false)` while unknown,
/// `Err(detail)` for an intruder. The pid in the node id (which the claimant makes
/// itself) is only a cheap first filter: a match never grants ownership on its own. It
/// matches when it is the agent's pid or a descendant's (a user's wrapper command whose
/// child attaches; `lineage` reads the kernel's parent chain).
pub fn verify_owner(
    ports: &DronePorts,
    expected_pid: u32,
    pids: &BTreeMap<UniqueNodeId, u32>,
    hello_node: Option<&UniqueNodeId>,
) -> Result<bool, String> {
    if expected_pid == 0 {
        return Ok(false);
    }
    let ids = ports.agent_node_ids();
    for id in &ids {
        match pids.get(id) {
            Some(&pid) if super::lineage::is_self_or_descendant(pid, expected_pid) => {}
            Some(&pid) => {
                return Err(format!(
                    "a port of process {pid} is attached where only agent process {expected_pid} (or a descendant of it) may be"
                ))
            }
            None => return Ok(false),
        }
    }
    // Only one publisher is admitted on the cmd channel, so the HELLO came from the node
    // holding it; every other port must be on that same node.
    Ok(!ids.is_empty() && hello_node.is_some_and(|h| ids.iter().all(|id| id == h)))
}

/// Which agents the start waits for, and how long.
#[derive(Clone, Copy)]
pub struct Admission<'a> {
    /// The drones whose agent must attach.
    pub required: &'a [bool],
    /// The run fails when they are not all in by then.
    pub timeout: Duration,
    /// A resumed world: drones still unverified after this long are given up, not a failure.
    pub give_up: Option<Duration>,
}

/// Waits until every required drone's agent is attached, verified and subscribed to its
/// map, connecting the maps to their subscribers meanwhile. Intruders are reported as
/// events (the run waits for the rightful agent). With `give_up` (a resumed world), drones
/// still unverified after that long are returned instead of failing the run: their agents
/// died with the old world and they are lost.
pub fn wait_for_agents(
    drones: &[DronePorts],
    run: &RunPorts,
    roster: &mut AgentRoster,
    admission: &Admission,
    events: &mut Vec<Event>,
) -> Result<Vec<usize>, WorldError> {
    let Admission {
        required,
        timeout,
        give_up,
    } = *admission;
    let started = Instant::now();
    let mut resent = Instant::now();
    loop {
        drain_control(run, roster)?;
        if resent.elapsed() >= super::remote::MAP_RESEND {
            resent = Instant::now();
            super::remote::resend_maps(drones, &roster.verified);
        }
        events.extend(roster.intruders.take_events());
        if roster.stop_requested {
            return Ok(Vec::new());
        }
        let required: Vec<bool> = (0..drones.len())
            .map(|i| required[i] && !roster.gone[i])
            .collect();
        let wanted = required.iter().filter(|&&r| r).count();
        super::ports::refresh_all(drones);
        let pending: Vec<usize> = (0..drones.len())
            .filter(|&i| {
                required[i] && !roster.verified[i] && drones[i].agent_attached(run.on_board(i))
            })
            .collect();
        if !pending.is_empty() {
            for i in pending {
                let pids = agent_node_pids(&drones[i].agent_node_ids(), roster.expected_pid[i]);
                let verdict = read_hellos(&drones[i], i, roster).and_then(|()| {
                    verify_owner(
                        &drones[i],
                        roster.expected_pid[i],
                        &pids,
                        roster.hello_node[i].as_ref(),
                    )
                });
                match verdict {
                    Ok(true) => roster.admit(i),
                    Ok(false) => {}
                    Err(detail) => {
                        let key = format!(
                            "drone/{i}/{}",
                            node_text(drones[i].cmd_publisher_node().as_ref())
                        );
                        roster.intruders.record(key, i as u32, detail);
                    }
                }
            }
        }
        let unverified: Vec<usize> = (0..drones.len())
            .filter(|&i| required[i] && !roster.verified[i])
            .collect();
        // History reaches a new subscriber only at the publisher's next connection update,
        // so each map must be subscribed by its agent before the last update. Only drone
        // i's verified agent's own subscriber counts (its map has one slot besides ours).
        let map_subscribers = (0..drones.len())
            .filter(|&i| required[i] && drones[i].map.subscribed_by(&drones[i].agent_node_ids()))
            .count();
        let gone: Vec<usize> = (0..drones.len()).filter(|&i| roster.gone[i]).collect();
        events.extend(roster.intruders.take_events());
        if unverified.is_empty() && map_subscribers >= wanted {
            super::ports::refresh_all(drones);
            return Ok(gone);
        }
        if let Some(limit) = give_up {
            if started.elapsed() > limit {
                super::ports::refresh_all(drones);
                return Ok(unverified.into_iter().chain(gone).collect());
            }
        }
        if started.elapsed() > timeout {
            return Err(WorldError::ConnectTimeout {
                missing: unverified.iter().map(|&i| i as u32).collect(),
                waited_s: timeout.as_secs_f64(),
            });
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// Checks whether lost drone `i`'s new agent (pid and token told by the orchestrator) is
/// attached, said HELLO with its token and owns its agent-side ports. `Ok(true)` once
/// it does; `Err` for an intruder.
pub fn try_reattach(
    run: &RunPorts,
    ports: &DronePorts,
    i: usize,
    roster: &mut AgentRoster,
) -> Result<bool, String> {
    if roster.expected_pid[i] == 0 || !ports.agent_attached(run.on_board(i)) {
        return Ok(false);
    }
    read_hellos(ports, i, roster)?;
    let pids = agent_node_pids(&ports.agent_node_ids(), roster.expected_pid[i]);
    verify_owner(
        ports,
        roster.expected_pid[i],
        &pids,
        roster.hello_node[i].as_ref(),
    )
}

/// How long a paced world waits for the orchestrator's go before it gives up.
const BARRIER_TIMEOUT: Duration = Duration::from_secs(120);

/// Paced mode: waits until the orchestrator lets `tick` fly (or asks to stop). Returns the
/// drones whose pid changed meanwhile (restarted agents), like [`drain_control`].
pub fn wait_for_go(
    run: &RunPorts,
    roster: &mut AgentRoster,
    tick: u64,
) -> Result<Vec<usize>, WorldError> {
    let started = Instant::now();
    let mut changed = Vec::new();
    loop {
        changed.extend(drain_control(run, roster)?);
        if roster.stop_requested || roster.go_tick.is_some_and(|t| t >= tick) {
            return Ok(changed);
        }
        if started.elapsed() > BARRIER_TIMEOUT {
            return Err(WorldError::NoGo {
                tick,
                waited_s: BARRIER_TIMEOUT.as_secs_f64(),
            });
        }
        // The orchestrator answers within its poll period; a short sleep keeps a core free.
        std::thread::sleep(Duration::from_micros(20));
    }
}
