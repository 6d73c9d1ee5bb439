//! Startup: wait until every drone's agent is attached to its own channels, and check that
//! the ports on drone i's channels belong to the process the orchestrator spawned for drone i.
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use iceoryx2::identifiers::UniqueNodeId;
use iceoryx2::node::NodeView;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;

use crate::protocol::{
    Control, Event, CONTROL_AGENT_KILLED, CONTROL_AGENT_PID, CONTROL_GO, CONTROL_STOP,
};

use super::ports::{DronePorts, RunPorts};
use super::WorldError;

/// What the world knows about each drone's agent process.
#[derive(Debug, Clone, Default)]
pub struct AgentRoster {
    /// Pid the orchestrator spawned for each drone (0 = not told yet).
    pub expected_pid: Vec<u32>,
    /// Drones whose ports were verified to belong to the expected pid.
    pub verified: Vec<bool>,
    /// A stop was requested while connecting.
    pub stop_requested: bool,
    /// Drones whose agent process the orchestrator saw exit before the run started.
    pub gone: Vec<bool>,
    /// The highest tick a paced world was allowed to fly ([`CONTROL_GO`]).
    pub go_tick: Option<u64>,
    /// The pid whose ports the world accepted for each drone (0 = none yet).
    pub flying_pid: Vec<u32>,
}

impl AgentRoster {
    /// A roster for `n` drones.
    pub fn new(n: usize) -> Self {
        AgentRoster {
            expected_pid: vec![0; n],
            verified: vec![false; n],
            stop_requested: false,
            gone: vec![false; n],
            go_tick: None,
            flying_pid: vec![0; n],
        }
    }

    /// Applies one control message; returns the drone whose pid changed, if any.
    pub fn apply(&mut self, c: &Control) -> Option<usize> {
        match c.kind {
            CONTROL_AGENT_PID if (c.drone as usize) < self.expected_pid.len() => {
                self.expected_pid[c.drone as usize] = c.pid;
                self.verified[c.drone as usize] = false;
                Some(c.drone as usize)
            }
            CONTROL_STOP => {
                self.stop_requested = true;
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
}

/// Drains the control channel into the roster.
pub fn drain_control(run: &RunPorts, roster: &mut AgentRoster) -> Result<Vec<usize>, WorldError> {
    let mut changed = Vec::new();
    loop {
        match run.control.receive() {
            Ok(Some(sample)) => changed.extend(roster.apply(sample.payload())),
            Ok(None) => return Ok(changed),
            Err(e) => {
                return Err(WorldError::Ipc {
                    what: "receive control".into(),
                    detail: format!("{e:?}"),
                })
            }
        }
    }
}

/// Pids of every live node of this run, by node id (one listing for all drones).
pub fn live_node_pids(config: &Config) -> BTreeMap<UniqueNodeId, u32> {
    let mut pids = BTreeMap::new();
    let _ = Node::<ipc::Service>::list(config, |state| {
        if let NodeState::Alive(view) = &state {
            if let Some(details) = view.details() {
                pids.insert(*view.id(), details.process_id().value() as u32);
            }
        }
        CallbackProgression::Continue
    });
    pids
}

/// Ids of the nodes of this run whose process died (the kernel released their lock).
pub fn dead_nodes(config: &Config) -> std::collections::BTreeSet<UniqueNodeId> {
    let mut dead = std::collections::BTreeSet::new();
    let _ = Node::<ipc::Service>::list(config, |state| {
        if let NodeState::Dead(view) = &state {
            dead.insert(*view.id());
        }
        CallbackProgression::Continue
    });
    dead
}

/// Checks drone `i`'s attached ports against the expected pid. `Ok(true)` when they all
/// belong to it, `Ok(false)` while unknown, `Err(detail)` for an intruder.
pub fn verify_owner(
    ports: &DronePorts,
    world_id: &UniqueNodeId,
    expected_pid: u32,
    pids: &BTreeMap<UniqueNodeId, u32>,
) -> Result<bool, String> {
    if expected_pid == 0 {
        return Ok(false);
    }
    for id in ports.agent_node_ids(world_id) {
        match pids.get(&id) {
            Some(&pid) if pid == expected_pid => {}
            Some(&pid) => {
                return Err(format!(
                    "a port of process {pid} is attached where only agent process {expected_pid} may be"
                ))
            }
            None => return Ok(false),
        }
    }
    Ok(true)
}

/// Waits until every `required` drone's agent is attached and verified, publishing the map
/// meanwhile. Intruders are reported as events (the run waits for the rightful agent).
/// With `give_up` (a resumed world), drones still unverified after that long are returned
/// instead of failing the run: their agents died with the old world and they are lost.
#[allow(clippy::too_many_arguments)]
pub fn wait_for_agents(
    node: &Node<ipc::Service>,
    drones: &[DronePorts],
    run: &RunPorts,
    roster: &mut AgentRoster,
    required: &[bool],
    timeout: Duration,
    give_up: Option<Duration>,
    events: &mut Vec<Event>,
) -> Result<Vec<usize>, WorldError> {
    let started = Instant::now();
    let mut reported = vec![false; drones.len()];
    loop {
        drain_control(run, roster)?;
        if roster.stop_requested {
            return Ok(Vec::new());
        }
        let required: Vec<bool> = (0..drones.len())
            .map(|i| required[i] && !roster.gone[i])
            .collect();
        let wanted = required.iter().filter(|&&r| r).count();
        let _ = run.map.update_connections();
        let wake_nodes = run.wake_notifier_nodes();
        let pending: Vec<usize> = (0..drones.len())
            .filter(|&i| {
                required[i] && !roster.verified[i] && drones[i].agent_attached(&wake_nodes)
            })
            .collect();
        if !pending.is_empty() {
            let pids = live_node_pids(node.config());
            for i in pending {
                match verify_owner(&drones[i], node.id(), roster.expected_pid[i], &pids) {
                    Ok(ok) => {
                        roster.verified[i] = ok;
                        if ok {
                            roster.flying_pid[i] = roster.expected_pid[i];
                        }
                    }
                    Err(detail) => {
                        if !reported[i] {
                            tracing::warn!(drone = i, "{detail}");
                            events.push(Event::IntruderRefused {
                                drone: i as u32,
                                detail,
                            });
                            reported[i] = true;
                        }
                    }
                }
            }
        }
        let unverified: Vec<usize> = (0..drones.len())
            .filter(|&i| required[i] && !roster.verified[i])
            .collect();
        // History reaches a new subscriber only at the publisher's next connection update,
        // so the map must be subscribed by every agent before the last update.
        let map_subscribers = run.map_service.dynamic_config().number_of_subscribers();
        let gone: Vec<usize> = (0..drones.len()).filter(|&i| roster.gone[i]).collect();
        if unverified.is_empty() && map_subscribers >= wanted {
            let _ = run.map.update_connections();
            return Ok(gone);
        }
        if let Some(limit) = give_up {
            if started.elapsed() > limit {
                let _ = run.map.update_connections();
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

/// Checks whether lost drone `i`'s new agent (pid told by the orchestrator) is attached and
/// owns all four agent-side ports. `Ok(true)` once it does; `Err` for an intruder.
pub fn try_reattach(
    node: &Node<ipc::Service>,
    run: &RunPorts,
    ports: &DronePorts,
    expected_pid: u32,
) -> Result<bool, String> {
    if expected_pid == 0 || !ports.agent_attached(&run.wake_notifier_nodes()) {
        return Ok(false);
    }
    let pids = live_node_pids(node.config());
    verify_owner(ports, node.id(), expected_pid, &pids)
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
            return Err(WorldError::Ipc {
                what: format!("wait for the orchestrator's go for tick {tick}"),
                detail: format!("no answer in {} s", BARRIER_TIMEOUT.as_secs()),
            });
        }
        // The orchestrator answers within its poll period; a short sleep keeps a core free.
        std::thread::sleep(Duration::from_micros(20));
    }
}
