//! The iceoryx2 ports of the world: per-drone sense/cmd channels with one slot for the world
//! and one for the drone's agent (its map too, see [`super::map`]), the report and the
//! control channels.
use std::collections::BTreeSet;

use iceoryx2::identifiers::UniqueNodeId;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event, publish_subscribe};

use crate::protocol::{self, Command, Control, SenseFrame, TickReport, MAX_DRONES};

use crate::futex::board::WorldBoard;
use crate::futex::Fast;

use super::map::MapPort;
use super::WorldError;

/// `create()` for a fresh world, `open_or_create()` for a resumed one (the agents kept
/// the services alive while the old world died; opening cleans its dead node).
macro_rules! create_or_open {
    ($builder:expr, $resume:expr) => {{
        let b = $builder;
        if $resume {
            b.open_or_create().map_err(CreateOrOpen::Open)
        } else {
            b.create().map_err(CreateOrOpen::Create)
        }
    }};
}

/// Everything the world holds for one drone. Each service admits exactly one port besides
/// the world's own (`max_* = 1`, `max_nodes = 2`): the slot of drone i's agent. The
/// wake-ups go through the run-wide [`RunPorts::tick_notifier`] (world → agents) and
/// [`RunPorts::wake_listener`] (agents → world).
pub struct DronePorts {
    /// `drone/<i>/sense` pub-sub.
    pub sense_service: publish_subscribe::PortFactory<ipc::Service, SenseFrame, ()>,
    /// `drone/<i>/cmd` pub-sub.
    pub cmd_service: publish_subscribe::PortFactory<ipc::Service, Command, ()>,
    /// Frames out.
    pub sense: Publisher<ipc::Service, SenseFrame, ()>,
    /// Commands in.
    pub cmd: Subscriber<ipc::Service, Command, ()>,
    /// `drone/<i>/map`: this drone's own map.
    pub map: MapPort,
}

/// Commands buffered per drone: enough to see (and count) a burst of stale commands.
pub const CMD_BUFFER: usize = 8;

fn ipc_err(op: &'static str, e: impl std::error::Error + Send + Sync + 'static) -> WorldError {
    WorldError::Ipc(crate::IpcError::new(op, e))
}

fn drone_err(
    drone: u32,
    op: &'static str,
    e: impl std::error::Error + Send + Sync + 'static,
) -> WorldError {
    WorldError::Ipc(crate::IpcError::drone(drone, op, e))
}

/// The error of [`create_or_open!`]: iceoryx2's create or open error, kept as it is.
#[derive(Debug, thiserror::Error)]
enum CreateOrOpen<C: std::error::Error, O: std::error::Error> {
    #[error(transparent)]
    Create(C),
    #[error(transparent)]
    Open(O),
}

impl DronePorts {
    /// Creates drone `i`'s three services (sense, cmd, map) and attaches the world's side. A resumed world
    /// (`resume`) opens them instead where they still exist: the agents held on to them
    /// while the old world died (its dead node is cleaned when the service is opened).
    ///
    /// `slots`: ports of each kind the agent side may hold: 1, or more for a
    /// remote drone's link (`node/remote.rs`); the node limit stays 2 either way.
    pub fn create(
        node: &Node<ipc::Service>,
        i: u32,
        resume: bool,
        slots: usize,
    ) -> Result<Self, WorldError> {
        let sense_name =
            protocol::sense(i).map_err(|e| drone_err(i, "name the sense service", e))?;
        let cmd_name = protocol::cmd(i).map_err(|e| drone_err(i, "name the cmd service", e))?;
        let sense_service = create_or_open!(
            node.service_builder(&sense_name)
                .publish_subscribe::<SenseFrame>()
                .max_publishers(slots)
                .max_subscribers(slots)
                .max_nodes(2)
                .subscriber_max_buffer_size(2)
                .history_size(0)
                .enable_safe_overflow(true),
            resume
        )
        .map_err(|e| drone_err(i, "create the sense service", e))?;
        let cmd_service = create_or_open!(
            node.service_builder(&cmd_name)
                .publish_subscribe::<Command>()
                .max_publishers(slots)
                .max_subscribers(slots)
                .max_nodes(2)
                .subscriber_max_buffer_size(CMD_BUFFER)
                .history_size(0)
                .enable_safe_overflow(true),
            resume
        )
        .map_err(|e| drone_err(i, "create the cmd service", e))?;
        let sense = sense_service
            .publisher_builder()
            .create()
            .map_err(|e| drone_err(i, "create the sense publisher", e))?;
        let cmd = cmd_service
            .subscriber_builder()
            .create()
            .map_err(|e| drone_err(i, "create the cmd subscriber", e))?;
        Ok(DronePorts {
            sense_service,
            cmd_service,
            sense,
            cmd,
            map: MapPort::create(node, i, resume, slots)?,
        })
    }

    /// True when the agent's ports are attached: one subscriber and one publisher besides
    /// the world's, and on the publisher's node a notifier of `world/wake` and a listener of
    /// `world/tick` (`shared`, from [`RunPorts::shared_port_nodes`]), or, for an agent on
    /// the tick board (`on_board`), no listener: it waits on the board.
    pub fn agent_attached(&self, shared: &SharedPortNodes, on_board: bool) -> bool {
        if self.sense_service.dynamic_config().number_of_subscribers() != 1
            || self.cmd_service.dynamic_config().number_of_publishers() != 1
        {
            return false;
        }
        let mut attached = false;
        self.cmd_service.dynamic_config().list_publishers(|d| {
            attached |= shared.wake_notifiers.contains(&d.node_id)
                && (on_board || shared.listens_to_ticks(&d.node_id));
            CallbackProgression::Continue
        });
        attached
    }

    /// The node of the cmd channel's one publisher (the drone's agent, or whoever holds
    /// its slot).
    pub fn cmd_publisher_node(&self) -> Option<UniqueNodeId> {
        let mut node = None;
        self.cmd_service.dynamic_config().list_publishers(|d| {
            node = Some(d.node_id);
            CallbackProgression::Continue
        });
        node
    }

    /// Node ids of the agent-side ports of drone i's own channels (subscriber, publisher).
    pub fn agent_node_ids(
        &self,
        world: &iceoryx2::identifiers::UniqueNodeId,
    ) -> Vec<iceoryx2::identifiers::UniqueNodeId> {
        let mut ids = Vec::with_capacity(2);
        self.sense_service.dynamic_config().list_subscribers(|d| {
            ids.push(d.node_id);
            CallbackProgression::Continue
        });
        self.cmd_service.dynamic_config().list_publishers(|d| {
            ids.push(d.node_id);
            CallbackProgression::Continue
        });
        ids.retain(|id| id != world);
        ids
    }
}

/// Nodes holding a port on the run-wide wake-up services (see [`DronePorts::agent_attached`]).
#[derive(Debug, Default)]
pub struct SharedPortNodes {
    /// Nodes with a `world/wake` notifier.
    pub wake_notifiers: BTreeSet<UniqueNodeId>,
    /// Nodes with a `world/tick` listener.
    pub tick_listeners: BTreeSet<UniqueNodeId>,
    /// Processes with a `world/tick-fast` listener (a built-in agent listens there from its
    /// second node, of the futex variant: same process, another node id).
    pub tick_fast_pids: BTreeSet<libc::pid_t>,
}

impl SharedPortNodes {
    /// True when `node` (or, for the futex variant, its process) listens to a tick service.
    pub fn listens_to_ticks(&self, node: &UniqueNodeId) -> bool {
        self.tick_listeners.contains(node)
            || node
                .pid::<ipc::Service>()
                .is_ok_and(|p| self.tick_fast_pids.contains(&p.value()))
    }
}

/// The world's run-wide ports.
pub struct RunPorts {
    /// `world/report` publisher (TickReport header + bincode body).
    pub report: Publisher<ipc::Service, [u8], TickReport>,
    /// `world/control` subscriber.
    pub control: Subscriber<ipc::Service, Control, ()>,
    /// `world/wake`: the one wake-up every agent notifies (event id = drone id).
    pub wake_service: event::PortFactory<ipc::Service>,
    /// The world's listener on `world/wake` (the only one the service admits).
    pub wake_listener: Listener<ipc::Service>,
    /// `world/tick`: the one wake-up the world notifies per tick, every agent listens.
    pub tick_service: event::PortFactory<ipc::Service>,
    /// The world's notifier on `world/tick` (the only one the service admits).
    pub tick_notifier: Notifier<ipc::Service>,
    /// `world/tick-fast`: the same wake-up in the futex variant, for built-in agents.
    pub tick_fast_service: event::PortFactory<Fast>,
    /// The world's notifier on `world/tick-fast` (the only one the service admits).
    pub tick_fast_notifier: Notifier<Fast>,
    /// This world incarnation's session token, stamped on every report.
    pub token: crate::session::Token,
    /// The tick board (`crate::futex::board`): one futex wake-up per tick for the built-in
    /// agents and their answers. None when it could not be made (they use the events).
    pub board: Option<WorldBoard>,
    _report_service: publish_subscribe::PortFactory<ipc::Service, [u8], TickReport>,
    _control_service: publish_subscribe::PortFactory<ipc::Service, Control, ()>,
    /// The world's node of the futex variant (last: dropped after its ports).
    _fast_node: Node<Fast>,
}

/// Notifier slots of `world/wake` beyond one per drone (restarts overlapping a cleanup).
pub const WAKE_SPARE_PORTS: usize = 8;

/// Publisher slots of `world/report`: the world's, plus spares so that a process squatting
/// on a dead world's slot cannot keep the restarted world from reporting (the orchestrator
/// reads only reports carrying the current incarnation's token). A squatter on every spare
/// slot makes the restart fail (exit 3); it can never forge a result.
pub const REPORT_PUBLISHERS: usize = 4;

/// Reports buffered for the orchestrator; the world waits (backpressure) rather than drop one.
pub const REPORT_BUFFER: usize = 16;

/// Opens or creates the control service with the QoS both sides agree on.
pub fn control_service(
    node: &Node<ipc::Service>,
) -> Result<publish_subscribe::PortFactory<ipc::Service, Control, ()>, WorldError> {
    node.service_builder(&protocol::control().map_err(|e| ipc_err("control name", e))?)
        .publish_subscribe::<Control>()
        .max_publishers(1)
        .max_subscribers(1)
        .subscriber_max_buffer_size(2 * MAX_DRONES)
        .enable_safe_overflow(false)
        .open_or_create()
        .map_err(|e| ipc_err("open control", e))
}

/// Opens or creates the report service with the QoS both sides agree on.
pub fn report_service(
    node: &Node<ipc::Service>,
) -> Result<publish_subscribe::PortFactory<ipc::Service, [u8], TickReport>, WorldError> {
    node.service_builder(&protocol::report().map_err(|e| ipc_err("report name", e))?)
        .publish_subscribe::<[u8]>()
        .user_header::<TickReport>()
        .max_publishers(REPORT_PUBLISHERS)
        .max_subscribers(1)
        .subscriber_max_buffer_size(REPORT_BUFFER)
        .enable_safe_overflow(false)
        .open_or_create()
        .map_err(|e| ipc_err("open report", e))
}

/// A tick record's encoded size, generously: sized up front because a growing segment can
/// lose samples when the world exits right after a reallocation (iceoryx2 FAQ).
fn report_slice_estimate(drones: usize, record_frames: bool) -> usize {
    let per_neighbour = 40;
    let neighbours = if record_frames {
        drones
            .saturating_sub(1)
            .min(crate::protocol::MAX_NEIGHBOURS)
    } else {
        0
    };
    16 * 1024 + drones * (160 + neighbours * per_neighbour)
}

impl RunPorts {
    /// Creates the run-wide services: control first (the orchestrator may already publish),
    /// then the two wake-ups and the report.
    pub fn create(
        node: &Node<ipc::Service>,
        drones: usize,
        record_frames: bool,
        resume: bool,
        token: crate::session::Token,
    ) -> Result<Self, WorldError> {
        let control_svc = control_service(node)?;
        let control = control_svc
            .subscriber_builder()
            .create()
            .map_err(|e| ipc_err("control subscriber", e))?;
        let wake_svc = create_or_open!(
            node.service_builder(&protocol::wake().map_err(|e| ipc_err("wake name", e))?)
                .event()
                .max_listeners(1)
                // One per agent, plus slack for restarted agents whose predecessor's dead
                // node is not cleaned yet.
                .max_notifiers(drones.max(1) + WAKE_SPARE_PORTS)
                .max_nodes(drones + WAKE_SPARE_PORTS + 2)
                .event_id_max_value(drones.max(1)),
            resume
        )
        .map_err(|e| ipc_err("create wake", e))?;
        let wake_listener = wake_svc
            .listener_builder()
            .create()
            .map_err(|e| ipc_err("wake listener", e))?;
        let tick_svc = create_or_open!(
            node.service_builder(&protocol::tick().map_err(|e| ipc_err("tick name", e))?)
                .event()
                .max_notifiers(1)
                // One per agent, plus slack for restarted agents (as for `world/wake`).
                .max_listeners(drones.max(1) + WAKE_SPARE_PORTS)
                .max_nodes(drones + WAKE_SPARE_PORTS + 2),
            resume
        )
        .map_err(|e| ipc_err("create tick", e))?;
        let tick_notifier = tick_svc
            .notifier_builder()
            .create()
            .map_err(|e| ipc_err("tick notifier", e))?;
        let fast_node = NodeBuilder::new()
            .name(&NodeName::new("world-fast").map_err(|e| ipc_err("node name", e))?)
            .config(node.config())
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Fast>()
            .map_err(|e| ipc_err("create the world's futex node", e))?;
        let tick_fast_svc = create_or_open!(
            fast_node
                .service_builder(&protocol::tick_fast().map_err(|e| ipc_err("tick name", e))?)
                .event()
                .max_notifiers(1)
                .max_listeners(drones.max(1) + WAKE_SPARE_PORTS)
                .max_nodes(drones + WAKE_SPARE_PORTS + 2),
            resume
        )
        .map_err(|e| ipc_err("create tick-fast", e))?;
        let tick_fast_notifier = tick_fast_svc
            .notifier_builder()
            .create()
            .map_err(|e| ipc_err("tick-fast notifier", e))?;
        let report_svc = report_service(node)?;
        let report = report_svc
            .publisher_builder()
            .initial_max_slice_len(report_slice_estimate(drones, record_frames))
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
            .create()
            .map_err(|e| ipc_err("report publisher", e))?;
        Ok(RunPorts {
            report,
            control,
            wake_service: wake_svc,
            wake_listener,
            tick_service: tick_svc,
            tick_notifier,
            tick_fast_service: tick_fast_svc,
            tick_fast_notifier,
            token,
            board: None,
            _report_service: report_svc,
            _control_service: control_svc,
            _fast_node: fast_node,
        })
    }

    /// True when drone i's agent waits and answers on the tick board.
    pub fn on_board(&self, i: usize) -> bool {
        self.board.as_ref().is_some_and(|b| b.attached(i))
    }

    /// The `world/report` service (its ports are scanned for foreign participants).
    pub fn report_factory(
        &self,
    ) -> &publish_subscribe::PortFactory<ipc::Service, [u8], TickReport> {
        &self._report_service
    }

    /// The `world/control` service (its ports are scanned for foreign participants).
    pub fn control_factory(&self) -> &publish_subscribe::PortFactory<ipc::Service, Control, ()> {
        &self._control_service
    }

    /// The id of the world's node of the futex variant (it holds the tick-fast notifier).
    pub fn fast_node_id(&self) -> UniqueNodeId {
        *self._fast_node.id()
    }

    /// Nodes holding a notifier of `world/wake` or a listener of `world/tick`.
    pub fn shared_port_nodes(&self) -> SharedPortNodes {
        let mut nodes = SharedPortNodes::default();
        self.wake_service.dynamic_config().list_notifiers(|d| {
            nodes.wake_notifiers.insert(d.node_id);
            CallbackProgression::Continue
        });
        self.tick_service.dynamic_config().list_listeners(|d| {
            nodes.tick_listeners.insert(d.node_id);
            CallbackProgression::Continue
        });
        self.tick_fast_service.dynamic_config().list_listeners(|d| {
            if let Ok(pid) = d.node_id.pid::<Fast>() {
                nodes.tick_fast_pids.insert(pid.value());
            }
            CallbackProgression::Continue
        });
        nodes
    }

    /// Wakes every agent: the frames of this tick are out (or the stop frames).
    /// The tick's wake-up, once its frames are out: the board for the agents on it,
    /// `world/tick` for the others, and `world/tick-fast` only when `fast` (some drone's
    /// agent is not on the board).
    pub fn notify_tick(&self, fast: bool) {
        if let Some(board) = &self.board {
            board.publish_tick();
        }
        // A failure here is a listener gone (a dead agent): the others were notified.
        let _ = self.tick_notifier.notify();
        if fast || self.board.is_none() {
            let _ = self.tick_fast_notifier.notify();
        }
    }

    /// Publishes one report: the fixed header and a body of bytes.
    pub fn send_report(&self, header: TickReport, body: &[u8]) -> Result<(), WorldError> {
        let mut sample = self
            .report
            .loan_slice_uninit(body.len())
            .map_err(|e| ipc_err("loan report", e))?;
        *sample.user_header_mut() = TickReport {
            token: self.token,
            ..header
        };
        let sample = sample.write_from_slice(body);
        sample.send().map_err(|e| ipc_err("send report", e))?;
        Ok(())
    }
}
