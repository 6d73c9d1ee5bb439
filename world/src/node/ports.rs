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

use crate::drone::Drone;
use crate::protocol::board::WorldBoard;

use super::map::MapPort;
use super::WorldError;
use crate::IpcContext;

/// `create()` for a fresh world, `open_or_create()` for a resumed one (the agents kept
/// the services alive while the old world died; its dead node is cleaned first).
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

/// Everything the world holds for one drone: its own node of the [`Drone`] variant in the
/// drone's folder (`protocol::DroneLayout`), and on it the drone's five services. Each
/// admits exactly one port of each kind besides the world's (`max_* = 1`,
/// `max_nodes = 2`): the slot of drone i's agent.
pub struct DronePorts {
    /// `drone/<i>/sense` pub-sub.
    pub sense_service: publish_subscribe::PortFactory<Drone, SenseFrame, ()>,
    /// `drone/<i>/cmd` pub-sub.
    pub cmd_service: publish_subscribe::PortFactory<Drone, Command, ()>,
    /// Frames out.
    pub sense: Publisher<Drone, SenseFrame, ()>,
    /// Commands in.
    pub cmd: Subscriber<Drone, Command, ()>,
    /// `drone/<i>/map`: this drone's own map.
    pub map: MapPort,
    /// `drone/<i>/wake`: the agent notifies after its command, the world listens.
    pub wake_service: event::PortFactory<Drone>,
    /// `drone/<i>/tick`: the world notifies once the frame is out, the agent listens.
    pub tick_service: event::PortFactory<Drone>,
    /// The world's notifier on `drone/<i>/tick` (the only one the service admits).
    pub tick_notifier: Notifier<Drone>,
    /// Where the drone's files are (the world's side).
    pub layout: protocol::DroneLayout,
    /// The world's node in the drone's folder (last: dropped after its ports).
    pub node: Node<Drone>,
}

/// Commands buffered per drone: enough to see (and count) a burst of stale commands.
pub const CMD_BUFFER: usize = 8;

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

/// Wake-up ports of drone i's agent beyond its own (a restarted agent whose predecessor's
/// dead node is not cleaned up yet).
pub const WAKE_SPARE_PORTS: usize = 2;

impl DronePorts {
    /// Creates drone `i`'s node (in `layout`) and its five services (sense, cmd, map,
    /// wake, tick) and attaches the world's side; returns the world's wake listener apart
    /// (the flight's WaitSet borrows it, see `wake_set::WakeSet`). A resumed world (`resume`) opens them
    /// instead where they still exist: the agents held on to them while the old world died
    /// (the dead world's node in the drone's folder is cleaned first: it holds one of each
    /// service's two node slots).
    ///
    /// `slots`: ports of each kind the agent side may hold: 1, or more for a
    /// remote drone's link (`node/remote.rs`); the node limit stays 2 either way.
    pub fn create(
        run_id: &str,
        layout: protocol::DroneLayout,
        i: u32,
        resume: bool,
        slots: usize,
    ) -> Result<(Self, Listener<Drone>), WorldError> {
        crate::drone::folder::create_folder(&layout.folder())
            .map_err(|e| drone_err(i, "create the drone's folder", e))?;
        let alias = layout
            .alias(run_id, i)
            .map_err(|e| drone_err(i, "lay out the drone's folder", e))?;
        if let Some((link, target)) = alias {
            crate::drone::folder::create_alias(&link, &target)
                .map_err(|e| drone_err(i, "create the drone folder's alias", e))?;
        }
        let config = layout
            .config(run_id)
            .map_err(|e| drone_err(i, "configure the drone's folder", e))?;
        let node = NodeBuilder::new()
            .name(&NodeName::new(&format!("world-{i}")).map_err(|e| drone_err(i, "node name", e))?)
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Drone>()
            .map_err(|e| drone_err(i, "create the world's node in the drone's folder", e))?;
        if resume {
            // The dead world's node of this drone still holds one of each service's two
            // node slots (the orchestrator cleans only the run's own folder).
            let _ = node.try_cleanup_dead_nodes();
        }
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
        let event_slots = slots + WAKE_SPARE_PORTS;
        let wake_service = create_or_open!(
            node.service_builder(&protocol::wake(i).map_err(|e| drone_err(i, "wake name", e))?)
                .event()
                .max_listeners(1)
                .max_notifiers(event_slots)
                .max_nodes(2 + WAKE_SPARE_PORTS)
                // Any id: the agents of protocol 3 notified with their drone id.
                .event_id_max_value(MAX_DRONES),
            resume
        )
        .map_err(|e| drone_err(i, "create the wake service", e))?;
        let wake_listener = wake_service
            .listener_builder()
            .create()
            .map_err(|e| drone_err(i, "create the wake listener", e))?;
        let tick_service = create_or_open!(
            node.service_builder(&protocol::tick(i).map_err(|e| drone_err(i, "tick name", e))?)
                .event()
                .max_notifiers(1)
                .max_listeners(event_slots)
                .max_nodes(2 + WAKE_SPARE_PORTS),
            resume
        )
        .map_err(|e| drone_err(i, "create the tick service", e))?;
        let tick_notifier = tick_service
            .notifier_builder()
            .create()
            .map_err(|e| drone_err(i, "create the tick notifier", e))?;
        let map = MapPort::create(&node, i, resume, slots)?;
        let ports = DronePorts {
            sense_service,
            cmd_service,
            sense,
            cmd,
            map,
            wake_service,
            tick_service,
            tick_notifier,
            layout,
            node,
        };
        Ok((ports, wake_listener))
    }

    /// Nodes holding a notifier of this drone's wake service and a listener of its tick
    /// service.
    fn wake_port_nodes(&self) -> (BTreeSet<UniqueNodeId>, BTreeSet<UniqueNodeId>) {
        let (mut notifiers, mut listeners) = (BTreeSet::new(), BTreeSet::new());
        self.wake_service.dynamic_config().list_notifiers(|d| {
            notifiers.insert(d.node_id);
            CallbackProgression::Continue
        });
        self.tick_service.dynamic_config().list_listeners(|d| {
            listeners.insert(d.node_id);
            CallbackProgression::Continue
        });
        (notifiers, listeners)
    }

    /// True when the agent's ports are attached: one subscriber and one publisher besides
    /// the world's, and on the publisher's node a notifier of `drone/<i>/wake` and a
    /// listener of `drone/<i>/tick`, or, for an agent on the tick board (`on_board`), no
    /// listener: it waits on the board.
    pub fn agent_attached(&self, on_board: bool) -> bool {
        if self.sense_service.dynamic_config().number_of_subscribers() != 1
            || self.cmd_service.dynamic_config().number_of_publishers() != 1
        {
            return false;
        }
        let (notifiers, listeners) = self.wake_port_nodes();
        let mut attached = false;
        self.cmd_service.dynamic_config().list_publishers(|d| {
            attached |=
                notifiers.contains(&d.node_id) && (on_board || listeners.contains(&d.node_id));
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
    pub fn agent_node_ids(&self) -> Vec<UniqueNodeId> {
        let world = self.node.id();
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

/// The world's run-wide ports.
pub struct RunPorts {
    /// `world/report` publisher (TickReport header + bincode body).
    pub report: Publisher<ipc::Service, [u8], TickReport>,
    /// `world/control` subscriber.
    pub control: Subscriber<ipc::Service, Control, ()>,
    /// This world incarnation's session token, stamped on every report.
    pub token: crate::session::Token,
    /// The tick board (`crate::protocol::board`): one futex wake-up per tick for the built-in
    /// agents and their answers. None when it could not be made (they use the events).
    pub board: Option<WorldBoard>,
    _report_service: publish_subscribe::PortFactory<ipc::Service, [u8], TickReport>,
    _control_service: publish_subscribe::PortFactory<ipc::Service, Control, ()>,
}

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
    Ok(node
        .service_builder(&protocol::control().ipc("control name")?)
        .publish_subscribe::<Control>()
        .max_publishers(1)
        .max_subscribers(1)
        .subscriber_max_buffer_size(2 * MAX_DRONES)
        .enable_safe_overflow(false)
        .open_or_create()
        .ipc("open control")?)
}

/// Opens or creates the report service with the QoS both sides agree on.
pub fn report_service(
    node: &Node<ipc::Service>,
) -> Result<publish_subscribe::PortFactory<ipc::Service, [u8], TickReport>, WorldError> {
    Ok(node
        .service_builder(&protocol::report().ipc("report name")?)
        .publish_subscribe::<[u8]>()
        .user_header::<TickReport>()
        .max_publishers(REPORT_PUBLISHERS)
        .max_subscribers(1)
        .subscriber_max_buffer_size(REPORT_BUFFER)
        .enable_safe_overflow(false)
        .open_or_create()
        .ipc("open report")?)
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

/// [`MapPort::refresh`] for every drone.
pub fn refresh_all(drones: &[DronePorts]) {
    for d in drones {
        d.map.refresh();
    }
}

impl RunPorts {
    /// Creates the run-wide services (the orchestrator's alone): control first (the
    /// orchestrator may already publish), then the report.
    pub fn create(
        node: &Node<ipc::Service>,
        drones: usize,
        record_frames: bool,
        token: crate::session::Token,
    ) -> Result<Self, WorldError> {
        let control_svc = control_service(node)?;
        let control = control_svc
            .subscriber_builder()
            .create()
            .ipc("control subscriber")?;
        let report_svc = report_service(node)?;
        let report = report_svc
            .publisher_builder()
            .initial_max_slice_len(report_slice_estimate(drones, record_frames))
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
            .create()
            .ipc("report publisher")?;
        Ok(RunPorts {
            report,
            control,
            token,
            board: None,
            _report_service: report_svc,
            _control_service: control_svc,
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

    /// The tick's wake-up, once the frames are out (or the stop frames): the board for
    /// the agents on it (one `FUTEX_WAKE` for all), `drone/<i>/tick` for the others.
    pub fn notify_tick(&self, drones: &[DronePorts]) {
        if let Some(board) = &self.board {
            board.publish_tick();
        }
        for (i, d) in drones.iter().enumerate() {
            if !self.on_board(i) {
                // A failure here is a listener gone (a dead agent): the others were notified.
                let _ = d.tick_notifier.notify();
            }
        }
    }

    /// Publishes one report: the fixed header and a body of bytes.
    pub fn send_report(&self, header: TickReport, body: &[u8]) -> Result<(), WorldError> {
        let mut sample = self
            .report
            .loan_slice_uninit(body.len())
            .ipc("loan report")?;
        *sample.user_header_mut() = TickReport {
            token: self.token,
            ..header
        };
        let sample = sample.write_from_slice(body);
        sample.send().ipc("send report")?;
        Ok(())
    }
}
