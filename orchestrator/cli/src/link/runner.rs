//! One link over Zenoh for the channels of some drones, and its loop step: move what is
//! pending, sleep until the link's wake (zenoh traffic arrived) or a local wake-up the caller
//! names (the drone's tick or wake: this host's traffic) fires, at most one poll period, and
//! look for new services now and then.
use std::time::{Duration, Instant};

use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;
use iceoryx2_integrations_zenoh_link_carrier::ZenohCarrier;
use iceoryx2_link::Link;
use iceoryx2_link_backend::WakeService;
use iceoryx2_link_tunnel::Tunnel;

pub use crate::link::error::LinkError;
use swarm_world::IpcContext;

use crate::link::zconfig::{self, Endpoints};

/// The most local wake-ups [`SwarmLink::wait`] watches besides the link's own.
const MAX_LOCAL_WAKES: usize = 2;

/// Discovery lists the drone's services and reads every port holder's node files (about 5 ms
/// of the link's thread, during which nothing crosses): often while the link comes up, then
/// rarely, and seldom once traffic crossed (the bridges are up then; a lost and restarted
/// peer is found within a second).
const DISCOVER_FAST: Duration = Duration::from_millis(20);
const DISCOVER_SLOW: Duration = Duration::from_millis(250);
const DISCOVER_FLOWING: Duration = Duration::from_secs(1);
const FAST_PHASE: Duration = Duration::from_secs(5);

pub(crate) type ZLink = Link<ipc::Service, Tunnel<ZenohCarrier>>;

/// A running link and its wake-up.
pub(crate) struct SwarmLink {
    pub link: ZLink,
    wake: Listener<WakeService>,
    started: Instant,
    last_discover: Option<Instant>,
    /// Traffic came through (`SwarmLink::traffic_came`): the bridges are up.
    flowing: bool,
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
            flowing: false,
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
        let period = if self.flowing {
            DISCOVER_FLOWING
        } else if self.started.elapsed() < FAST_PHASE {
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

    /// Tells the link that its drone's traffic came through: a frame on the agents' host, a
    /// command on the world's (each needs both ways bridged), so discovery can slow down.
    pub fn traffic_came(&mut self) {
        self.flowing = true;
    }

    /// Moves everything pending in both directions.
    pub fn propagate(&mut self) {
        if let Err(e) = self.link.propagate() {
            tracing::debug!("link propagation: {e}");
        }
    }

    /// Sleeps until zenoh traffic arrives, one of `local` is notified (the caller drains
    /// it), or one poll period passed.
    ///
    /// `ppoll` on the listeners' descriptors, not the link listener's own timed wait: that is
    /// a socket receive timeout, which Linux rounds up to a scheduler tick, so a 200 µs poll
    /// slept 6.9 ms on average (docs/performance.md, "Agents on another host").
    #[allow(unsafe_code)]
    pub fn wait(&self, local: &[&Listener<ipc::Service>]) {
        // SAFETY: the descriptors belong to listeners that outlive this call.
        let fd = |l: &dyn FileDescriptorBased| unsafe { l.file_descriptor().native_handle() };
        let mut fds = [libc::pollfd {
            fd: -1,
            events: libc::POLLIN,
            revents: 0,
        }; 1 + MAX_LOCAL_WAKES];
        fds[0].fd = fd(&self.wake);
        for (slot, l) in fds[1..].iter_mut().zip(local) {
            slot.fd = fd(*l);
        }
        let n = 1 + local.len().min(MAX_LOCAL_WAKES);
        let timeout = libc::timespec {
            tv_sec: self.poll.as_secs() as libc::time_t,
            tv_nsec: self.poll.subsec_nanos() as libc::c_long,
        };
        // SAFETY: `fds` holds `n` initialised entries; the timeout and the null signal mask
        // are valid for the call.
        unsafe {
            libc::ppoll(
                fds.as_mut_ptr(),
                n as libc::nfds_t,
                &timeout,
                std::ptr::null(),
            );
        }
        let _ = self.wake.try_wait(|_| {});
    }

    /// The link's node (extra ports of the link's side live on it).
    pub fn node(&self) -> &Node<ipc::Service> {
        self.link.node()
    }
}
