//! One link over Zenoh for the channels of some drones, and its loop step: move what is
//! pending, sleep on the link's wake (zenoh traffic arrived) at most one poll period (the
//! local side's traffic wakes nobody: it is polled), and look for new services now and then.
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use iceoryx2_integrations_zenoh_link_carrier::ZenohCarrier;
use iceoryx2_link::Link;
use iceoryx2_link_backend::WakeService;
use iceoryx2_link_tunnel::Tunnel;

pub use crate::link::error::LinkError;
use swarm_world::IpcContext;

use crate::link::zconfig::{self, Endpoints};

/// Discovery lists every service of the run: often while the link comes up, then rarely.
const DISCOVER_FAST: Duration = Duration::from_millis(20);
const DISCOVER_SLOW: Duration = Duration::from_millis(250);
const FAST_PHASE: Duration = Duration::from_secs(5);

pub(crate) type ZLink = Link<ipc::Service, Tunnel<ZenohCarrier>>;

/// A running link and its wake-up.
pub(crate) struct SwarmLink {
    pub link: ZLink,
    wake: iceoryx2::port::listener::Listener<WakeService>,
    started: Instant,
    last_discover: Option<Instant>,
    poll: Duration,
}

impl SwarmLink {
    /// A link in drone `drone`'s iceoryx2 domain of run `run_id` (the flat layout: a link
    /// and the agents it serves are never sandboxed, `protocol::DroneLayout`) bridging only
    /// the channels `filter` admits.
    pub fn open(
        run_id: &str,
        drone: u32,
        node_name: &str,
        endpoints: &Endpoints<'_>,
        filter: impl Fn(&str) -> bool + 'static,
        poll: Duration,
    ) -> Result<SwarmLink, LinkError> {
        let config = swarm_world::protocol::DroneLayout::world(run_id, drone, false)
            .and_then(|l| l.config(run_id))
            .map_err(|e| LinkError::Input(e.to_string()))?;
        let name = NodeName::new(node_name).ipc("node name")?;
        let node = NodeBuilder::new()
            .name(&name)
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .ipc("create the link's node")?;
        let zc = zconfig::config(endpoints)?;
        let carrier = ZenohCarrier::create(zc).map_err(|e| LinkError::Zenoh {
            what: "open the session".into(),
            detail: format!("{e:?} (is the address one of this host's, and the port free?)"),
        })?;
        let mut link = Link::new(node, Tunnel::new(carrier, &config))
            .with_filter(move |name: &ServiceName| filter(name.as_str()));
        // What every bridge moves, at iceoryx2's trace level (IOX2_LOG_LEVEL=Trace).
        if std::env::var_os("SWARM_LINK_MONITOR").is_some() {
            link = link.with_monitoring();
        }
        let wake = link.listener().ipc("create the link's wake")?;
        Ok(SwarmLink {
            link,
            wake,
            started: Instant::now(),
            last_discover: None,
            poll,
        })
    }

    /// One round: discover when due, move everything pending, then wait for zenoh traffic
    /// at most one poll period. Errors of one bridge are logged, never fatal: a peer that
    /// went away is the drone's loss, which the world detects.
    pub fn step(&mut self) {
        self.discover_if_due();
        self.propagate();
    }

    /// Runs a discovery cycle when one is due (mirrors appear and go here).
    pub fn discover_if_due(&mut self) {
        let period = if self.started.elapsed() < FAST_PHASE {
            DISCOVER_FAST
        } else {
            DISCOVER_SLOW
        };
        if self.last_discover.is_none_or(|t| t.elapsed() >= period) {
            if let Err(e) = self.link.discover() {
                tracing::warn!("link discovery: {e}");
            }
            self.last_discover = Some(Instant::now());
        }
    }

    /// Moves everything pending in both directions.
    pub fn propagate(&mut self) {
        if let Err(e) = self.link.propagate() {
            tracing::debug!("link propagation: {e}");
        }
    }

    /// Sleeps until zenoh traffic arrives or one poll period passed.
    pub fn wait(&self) {
        let _ = self.wake.timed_wait(|_| {}, self.poll);
    }

    /// The link's node (extra ports of the link's side live on it).
    pub fn node(&self) -> &Node<ipc::Service> {
        self.link.node()
    }
}
