//! The agents' host's halves of the remote drones' links: one thread per drone, each with
//! its own zenoh session connected to exactly that drone's endpoint on the world's host,
//! like the world's host runs one link per drone. One session connected to every drone's
//! endpoint discovered the services of only one of them (tests/remote.sh, 2026-12-19).
//!
//! Each thread moves its drone's channels, keeps its drone's map for late subscribers
//! (`map_keeper`) and, whenever a frame came through, notifies this host's
//! `drone/<i>/tick` (after the frame was published here, so the agent finds it). It sleeps
//! on the link's wake and on the drone's `drone/<i>/wake`, which the agent notifies after
//! each command.
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::thread::JoinHandle;
use std::time::Duration;

use iceoryx2::prelude::*;
use swarm_world::protocol::{self, SenseFrame};

use crate::link::filter;
use crate::link::map_keeper::MapKeeper;
use crate::link::runner::{LinkError, SwarmLink};
use crate::link::zconfig::Endpoints;
use swarm_world::IpcContext;

/// The running link threads of the remote drones.
pub struct DroneLinks {
    stop: Arc<AtomicBool>,
    threads: Vec<(u32, JoinHandle<()>)>,
}

impl DroneLinks {
    /// Starts one link per `(drone, endpoint)` in run `run_id`; returns once every link is
    /// up (its session open, its tick notifier made), or the first error.
    pub fn start(
        run_id: &str,
        drones: &[(u32, String)],
        poll: Duration,
    ) -> Result<DroneLinks, LinkError> {
        let stop = Arc::new(AtomicBool::new(false));
        let mut links = DroneLinks {
            stop: stop.clone(),
            threads: Vec::new(),
        };
        let (ready_tx, ready_rx) = mpsc::channel::<Result<(), LinkError>>();
        for (d, endpoint) in drones.iter().cloned() {
            let (run_id, stop, ready) = (run_id.to_string(), stop.clone(), ready_tx.clone());
            let handle = std::thread::Builder::new()
                .name(format!("link-{d}"))
                .spawn(move || match open(&run_id, d, &endpoint, poll) {
                    Ok((link, tick)) => {
                        let _ = ready.send(Ok(()));
                        fly(link, tick, d, &stop);
                    }
                    Err(e) => {
                        let _ = ready.send(Err(e));
                    }
                })
                .map_err(|e| LinkError::Input(format!("cannot start drone {d}'s link: {e}")))?;
            links.threads.push((d, handle));
        }
        drop(ready_tx);
        for _ in drones {
            match ready_rx.recv() {
                Ok(Ok(())) => {}
                Ok(Err(e)) => return Err(e),
                Err(_) => return Err(LinkError::Input("a link thread ended early".into())),
            }
        }
        Ok(links)
    }

    /// Stops every link and waits for its thread.
    pub fn stop(self) {
        drop(self);
    }
}

impl Drop for DroneLinks {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for (d, t) in self.threads.drain(..) {
            if t.join().is_err() {
                tracing::warn!(drone = d, "the link thread panicked");
            }
        }
    }
}

/// This host's wake-ups of the drone: its tick, notified as the world notifies it on its
/// host, and the one listener of its wake, which the agent notifies after each command (the
/// link thread sleeps on it, so a command crosses as soon as it is sent).
struct Tick {
    ipc: iceoryx2::port::notifier::Notifier<ipc::Service>,
    agent_wake: iceoryx2::port::listener::Listener<ipc::Service>,
}

impl Tick {
    fn notify(&self) {
        let _ = self.ipc.notify();
    }
}

fn open(
    run_id: &str,
    d: u32,
    endpoint: &str,
    poll: Duration,
) -> Result<(SwarmLink, Tick), LinkError> {
    let link = SwarmLink::open(
        run_id,
        d,
        &format!("link-{d}"),
        &Endpoints::Connect(&[endpoint.to_string()]),
        move |n| filter::bridged(n, &[d]),
        poll,
    )?;
    let tick_name = protocol::tick(d).ipc("tick name")?;
    let tick_ipc = link
        .node()
        .service_builder(&tick_name)
        .event()
        .open()
        .ipc("open this host's drone tick")?
        .notifier_builder()
        .create()
        .ipc("notify this host's drone tick")?;
    let wake_name = protocol::wake(d).ipc("wake name")?;
    let agent_wake = link
        .node()
        .service_builder(&wake_name)
        .event()
        .open()
        .ipc("open this host's drone wake")?
        .listener_builder()
        .create()
        .ipc("listen on this host's drone wake")?;
    Ok((
        link,
        Tick {
            ipc: tick_ipc,
            agent_wake,
        },
    ))
}

fn fly(mut link: SwarmLink, tick: Tick, d: u32, stop: &AtomicBool) {
    let mut maps = MapKeeper::new(&[d]);
    let mut frames = FrameWatch::default();
    while !stop.load(Ordering::Relaxed) {
        // The keeper subscribes a new map mirror before the link ingests into it: the map
        // crosses once, and the mirror's publisher gives no history to later subscribers.
        link.discover_if_due();
        maps.attach(link.node());
        frames.attach(link.node(), d);
        link.propagate();
        maps.step(link.node());
        if frames.came() {
            tick.notify();
            link.traffic_came();
        }
        link.wait(&[&tick.agent_wake]);
        // The agent's wake-ups are for the world, which is not here: they only woke this
        // thread.
        let _ = tick.agent_wake.try_wait(|_| {});
    }
}

/// A subscriber of the drone's mirrored `sense` on the link's node: it tells when a frame
/// came through, so the agent is woken exactly then (the link's own wake-up does not say
/// whether it moved anything).
#[derive(Default)]
struct FrameWatch {
    subscriber: Option<iceoryx2::port::subscriber::Subscriber<ipc::Service, SenseFrame, ()>>,
}

impl FrameWatch {
    fn attach(&mut self, node: &Node<ipc::Service>, d: u32) {
        if self.subscriber.is_some() {
            return;
        }
        let Ok(name) = protocol::sense(d) else { return };
        self.subscriber = node
            .service_builder(&name)
            .publish_subscribe::<SenseFrame>()
            .open()
            .ok()
            .and_then(|s| s.subscriber_builder().create().ok());
    }

    /// True when frames came since the last look (they are dropped here: the agent reads
    /// its own copy).
    fn came(&self) -> bool {
        let Some(sub) = &self.subscriber else {
            return false;
        };
        let mut any = false;
        while let Ok(Some(_)) = sub.receive() {
            any = true;
        }
        any
    }
}
