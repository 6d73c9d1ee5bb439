//! The scan for foreign participants on the run's services (docs/ARCHITECTURE.md,
//! Channels). It runs at the first tick (every agent is verified then), whenever a drone was
//! (re-)admitted since the last scan, and about once per [`SCAN_PERIOD`] of wall time: never
//! per tick. Each finding is recorded once per (node, place) through [`Intruders::record`].
//!
//! What it looks at: the ports on the world's own services (their dynamic configs, read in
//! shared memory) and the list of the run's services (`ipc::Service::list` with the run's
//! config, only when the listing of its static files shows a service the world did not
//! create). A node's pid is read (`Node::list`) only when a port of a node not yet known as a
//! drone's agent or the orchestrator is found. Measured once on a 64-drone run (196
//! services, test profile, 2 busy cores): about 1 ms per scan (8 ms when it reads the
//! pids), i.e. 0.1 % of the wall time.
use std::collections::{BTreeMap, BTreeSet};
use std::time::{Duration, Instant};

use iceoryx2::identifiers::UniqueNodeId;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::PortFactory;
use iceoryx2::service::service_hash::ServiceHash;

use crate::protocol::NO_DRONE;

use super::connect::{live_node_pids, node_text, AgentRoster};
use super::ports::{DronePorts, RunPorts};

/// How often the flight scans at most, wall time.
pub const SCAN_PERIOD: Duration = Duration::from_secs(1);

/// Where a port was found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Place {
    /// One of drone i's services (sense, cmd, map, wake, tick): only its agent may be there.
    Drone(usize),
    /// `world/report` or `world/control`: only the orchestrator may be there.
    Orchestrator,
    /// The map publishers, the wake listeners and the tick notifiers: the world's alone.
    World,
}

/// One port of a node other than the world's.
struct Port {
    place: Place,
    /// `drone/3/map subscriber`, `drone/3/wake notifier`, `drone/3/cmd publisher`, …
    what: String,
    node: UniqueNodeId,
    /// The drone whose folder holds the port's node (None: the run's own folder).
    folder: Option<usize>,
}

/// State of the scan across a run.
#[derive(Debug)]
pub struct Scanner {
    next: Option<Instant>,
    /// `roster.verified` at the last scan: a drone verified since then was (re-)admitted.
    verified: Vec<bool>,
    /// Every node ever admitted as drone i's agent (a lost but living agent stays one).
    agent_nodes: Vec<BTreeSet<UniqueNodeId>>,
    /// The services the world created (or opened) for this run.
    own: BTreeSet<ServiceHash>,
    /// The orchestrator: the world's parent process, and its node once seen.
    parent_pid: u32,
    orchestrator: BTreeSet<UniqueNodeId>,
    /// Foreign services already recorded (their static file is not looked at again).
    reported: BTreeSet<String>,
    /// The first scan's cost, logged once.
    measured: bool,
}

impl Scanner {
    /// A scanner knowing the world's own services.
    pub fn new(run: &RunPorts, drones: &[DronePorts]) -> Self {
        let mut own = BTreeSet::new();
        own.insert(*run.report_factory().service_hash());
        own.insert(*run.control_factory().service_hash());
        for d in drones {
            own.insert(*d.sense_service.service_hash());
            own.insert(*d.cmd_service.service_hash());
            own.insert(*d.map.service.service_hash());
            own.insert(*d.wake_service.service_hash());
            own.insert(*d.tick_service.service_hash());
        }
        // The single control publisher slot is the one whose authenticated messages admitted
        // the agents, and the single report subscriber reads our reports: the orchestrator's.
        // Knowing its node saves a `Node::list` per scan.
        let mut orchestrator = BTreeSet::new();
        run.control_factory().dynamic_config().list_publishers(|p| {
            orchestrator.insert(p.node_id);
            CallbackProgression::Continue
        });
        run.report_factory().dynamic_config().list_subscribers(|p| {
            orchestrator.insert(p.node_id);
            CallbackProgression::Continue
        });
        Scanner {
            next: None,
            verified: vec![false; drones.len()],
            agent_nodes: vec![BTreeSet::new(); drones.len()],
            own,
            parent_pid: std::os::unix::process::parent_id(),
            orchestrator,
            reported: BTreeSet::new(),
            measured: false,
        }
    }

    /// Scans if one is due (the first call, a drone admitted since the last scan, or
    /// [`SCAN_PERIOD`] passed). Findings go to `roster.intruders`.
    pub fn maybe_scan(
        &mut self,
        node: &Node<ipc::Service>,
        run: &RunPorts,
        drones: &[DronePorts],
        roster: &mut AgentRoster,
    ) {
        let admitted = roster
            .verified
            .iter()
            .zip(&self.verified)
            .any(|(&now, &before)| now && !before);
        let due = self.next.is_none_or(|t| Instant::now() >= t);
        if due || admitted {
            self.scan(node, run, drones, roster);
        }
    }

    /// One full scan.
    pub fn scan(
        &mut self,
        node: &Node<ipc::Service>,
        run: &RunPorts,
        drones: &[DronePorts],
        roster: &mut AgentRoster,
    ) {
        let started = Instant::now();
        self.verified.clone_from(&roster.verified);
        for (i, set) in self.agent_nodes.iter_mut().enumerate() {
            if let (true, Some(h)) = (roster.verified[i], roster.hello_node[i]) {
                set.insert(h);
            }
        }
        let mut world: BTreeSet<UniqueNodeId> = drones.iter().map(|d| *d.node.id()).collect();
        world.insert(*node.id());
        let suspects: Vec<Port> = ports(run, drones)
            .into_iter()
            .filter(|p| !world.contains(&p.node) && !self.is_agent(p))
            .collect();
        // Pids are read only when someone unknown is attached (a restarted agent before its
        // admission, a dead node not cleaned up yet, or an intruder), in the folder that
        // holds the port's node.
        let mut pids: BTreeMap<Option<usize>, BTreeMap<UniqueNodeId, u32>> = BTreeMap::new();
        for p in suspects {
            let known = pids.entry(p.folder).or_insert_with(|| match p.folder {
                Some(i) => live_node_pids(drones[i].node.config()),
                None => live_node_pids(node.config()),
            });
            // A dead node's ports linger until it is cleaned up: it is nobody now.
            let Some(&pid) = known.get(&p.node) else {
                continue;
            };
            if self.expected(p.place, pid, roster) {
                if p.place == Place::Orchestrator {
                    self.orchestrator.insert(p.node);
                }
                continue;
            }
            let who = node_text(Some(&p.node));
            let (key, drone, detail) = match p.place {
                // The key of the ownership check (connect.rs): one event per node and drone.
                Place::Drone(i) => (
                    format!("drone/{i}/{who}"),
                    i as u32,
                    format!(
                        "a {} of process {pid} (node {who}) is attached where only drone {i}'s agent may be",
                        p.what
                    ),
                ),
                _ => (
                    format!("{}/{who}", p.what),
                    NO_DRONE,
                    format!(
                        "a {} of foreign process {pid} (node {who}) is attached",
                        p.what
                    ),
                ),
            };
            roster.intruders.record(key, drone, detail);
        }
        self.foreign_services(node.config(), roster);
        for d in drones {
            self.foreign_services(d.node.config(), roster);
        }
        let cost = started.elapsed();
        if !self.measured {
            self.measured = true;
            tracing::info!(us = cost.as_micros() as u64, "first intruder scan");
        }
        self.next = Some(Instant::now() + SCAN_PERIOD);
    }

    /// True when the port's node is an agent admitted where the port is.
    fn is_agent(&self, p: &Port) -> bool {
        match p.place {
            Place::Drone(i) => self.agent_nodes[i].contains(&p.node),
            Place::Orchestrator => self.orchestrator.contains(&p.node),
            Place::World => false,
        }
    }

    /// True when `pid` is a process the orchestrator told us about for this place: an agent
    /// not admitted yet (its HELLO is checked on admission), or the orchestrator itself.
    fn expected(&self, place: Place, pid: u32, roster: &AgentRoster) -> bool {
        // A user's wrapper command's child attaches: descendants count as the agent's.
        let of = |agent_pid: u32| super::lineage::belongs_to(pid, agent_pid);
        let agent = |i: usize| of(roster.expected_pid[i]) || of(roster.flying_pid[i]);
        match place {
            Place::Drone(i) => agent(i),
            Place::Orchestrator => pid == self.parent_pid,
            Place::World => false,
        }
    }

    /// Hashes of the services under the run's prefix that are neither the world's nor
    /// recorded yet: one directory listing of the static service files (cheap; reading every
    /// service's details with `Service::list` costs about 1 ms per 2 services).
    fn unknown_services(&self, config: &Config) -> Vec<String> {
        let dir = config.global.service_dir().to_string();
        let prefix = config.global.prefix.to_string();
        let suffix = config
            .global
            .service
            .static_config_storage_suffix
            .to_string();
        let own: BTreeSet<&str> = self.own.iter().map(|h| h.as_str()).collect();
        std::fs::read_dir(dir)
            .into_iter()
            .flatten()
            .flatten()
            .filter_map(|e| {
                let name = e.file_name().to_string_lossy().to_string();
                let hash = name
                    .strip_prefix(&prefix)?
                    .strip_suffix(&suffix)?
                    .to_string();
                (!own.contains(hash.as_str()) && !self.reported.contains(&hash)).then_some(hash)
            })
            .collect()
    }

    /// Records every service under the run's prefix the world did not create, once per node
    /// on it when it is found.
    fn foreign_services(&mut self, config: &Config, roster: &mut AgentRoster) {
        let unknown = self.unknown_services(config);
        if unknown.is_empty() {
            return;
        }
        let mut found: Vec<(String, Vec<UniqueNodeId>)> = Vec::new();
        let _ = ipc::Service::list(config, |s| {
            let hash = s.static_details.service_hash().as_str();
            if unknown.iter().any(|u| u == hash) {
                self.reported.insert(hash.to_string());
                let nodes = s
                    .dynamic_details
                    .map(|d| d.nodes.iter().map(|n| *n.node_id()).collect())
                    .unwrap_or_default();
                found.push((s.static_details.name().to_string(), nodes));
            }
            CallbackProgression::Continue
        });
        for (name, nodes) in found {
            let text = if nodes.is_empty() {
                "none".to_string()
            } else {
                nodes
                    .iter()
                    .map(|n| node_text(Some(n)))
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            let detail = format!(
                "service {name} under the run's prefix was not created by the run (nodes: {text})"
            );
            if nodes.is_empty() {
                roster
                    .intruders
                    .record(format!("service/{name}/none"), NO_DRONE, detail.clone());
            }
            for n in &nodes {
                let key = format!("service/{name}/{}", node_text(Some(n)));
                roster.intruders.record(key, NO_DRONE, detail.clone());
            }
        }
    }
}

/// Every port on the world's own services, with its node.
fn ports(run: &RunPorts, drones: &[DronePorts]) -> Vec<Port> {
    let mut out = Vec::new();
    let mut add = |place: Place, what: &str, node: UniqueNodeId, folder: Option<usize>| {
        out.push(Port {
            place,
            what: what.to_string(),
            node,
            folder,
        })
    };
    for (i, d) in drones.iter().enumerate() {
        let at = Place::Drone(i);
        let sense = d.sense_service.dynamic_config();
        sense.list_publishers(|p| {
            add(
                at,
                &format!("drone/{i}/sense publisher"),
                p.node_id,
                Some(i),
            );
            CallbackProgression::Continue
        });
        sense.list_subscribers(|p| {
            add(
                at,
                &format!("drone/{i}/sense subscriber"),
                p.node_id,
                Some(i),
            );
            CallbackProgression::Continue
        });
        let cmd = d.cmd_service.dynamic_config();
        cmd.list_publishers(|p| {
            add(at, &format!("drone/{i}/cmd publisher"), p.node_id, Some(i));
            CallbackProgression::Continue
        });
        cmd.list_subscribers(|p| {
            add(at, &format!("drone/{i}/cmd subscriber"), p.node_id, Some(i));
            CallbackProgression::Continue
        });
        let map = d.map.service.dynamic_config();
        map.list_subscribers(|p| {
            add(at, &format!("drone/{i}/map subscriber"), p.node_id, Some(i));
            CallbackProgression::Continue
        });
        // A remote drone's link holds a map publisher too (node/remote.rs): there, it is
        // the drone's place; elsewhere the map publisher is the world's alone.
        let map_publisher_at = if super::remote::link_slots(d) {
            at
        } else {
            Place::World
        };
        map.list_publishers(|p| {
            add(
                map_publisher_at,
                &format!("drone/{i}/map publisher"),
                p.node_id,
                Some(i),
            );
            CallbackProgression::Continue
        });
        let wake = d.wake_service.dynamic_config();
        wake.list_notifiers(|p| {
            add(at, &format!("drone/{i}/wake notifier"), p.node_id, Some(i));
            CallbackProgression::Continue
        });
        wake.list_listeners(|p| {
            add(
                Place::World,
                &format!("drone/{i}/wake listener"),
                p.node_id,
                Some(i),
            );
            CallbackProgression::Continue
        });
        let tick = d.tick_service.dynamic_config();
        tick.list_listeners(|p| {
            add(at, &format!("drone/{i}/tick listener"), p.node_id, Some(i));
            CallbackProgression::Continue
        });
        tick.list_notifiers(|p| {
            add(
                Place::World,
                &format!("drone/{i}/tick notifier"),
                p.node_id,
                Some(i),
            );
            CallbackProgression::Continue
        });
    }
    let report = run.report_factory().dynamic_config();
    report.list_publishers(|p| {
        add(
            Place::Orchestrator,
            "world/report publisher",
            p.node_id,
            None,
        );
        CallbackProgression::Continue
    });
    report.list_subscribers(|p| {
        add(
            Place::Orchestrator,
            "world/report subscriber",
            p.node_id,
            None,
        );
        CallbackProgression::Continue
    });
    let control = run.control_factory().dynamic_config();
    control.list_publishers(|p| {
        add(
            Place::Orchestrator,
            "world/control publisher",
            p.node_id,
            None,
        );
        CallbackProgression::Continue
    });
    control.list_subscribers(|p| {
        add(
            Place::Orchestrator,
            "world/control subscriber",
            p.node_id,
            None,
        );
        CallbackProgression::Continue
    });
    out
}
