//! Each drone's own map on `drone/<i>/map`: the JSON of [`crate::scenario::drone_map`], published
//! once before tick 0 (and again by a restarted world) with history 1, so an agent that
//! subscribes later still gets it. Like drone i's other channels the service has one slot
//! besides the world's: agent i's subscriber, which the agent keeps for the whole run.
//!
//! The world drops its publisher once agent i answered a frame (which proves it read the
//! map): the publisher costs four descriptors per drone (its port tag, its two data
//! segments, the connection). It keeps the service, so its node slot stays taken and no
//! stranger can join; it creates the publisher again as soon as the drone is lost, while
//! the lost agent's (maybe dead) node still holds the other slot, so a re-admitted agent
//! gets its map from the world and from nobody else.
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use iceoryx2::identifiers::UniqueNodeId;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe;

use crate::drone::Drone;
use crate::protocol::{self, DroneMap};

use super::WorldError;
use crate::IpcContext;

/// The world's side of `drone/<i>/map`.
pub struct MapPort {
    /// The service (its subscriber list tells whether agent i asked for its map).
    pub service: publish_subscribe::PortFactory<Drone, [u8], ()>,
    /// `None` while agent i flies with its map ([`MapPort::leave`]).
    publisher: Option<Publisher<Drone, [u8], ()>>,
    /// Subscribers seen at the last connection update (see [`MapPort::refresh`]).
    seen: AtomicUsize,
    /// The JSON last published (sent again for a remote drone, `republish`).
    last_json: Mutex<Vec<u8>>,
    /// A lost drone's map, held back until its subscriber is the new agent
    /// ([`MapPort::release_to`]).
    pending: Mutex<Option<DroneMap>>,
}

impl MapPort {
    /// Creates drone `i`'s map service and the world's publisher; a resumed world opens the
    /// service where agent i kept it alive.
    pub fn create(
        node: &Node<Drone>,
        i: u32,
        resume: bool,
        slots: usize,
    ) -> Result<Self, WorldError> {
        let name = protocol::map(i).ipc_for(i, "map name")?;
        let builder = node
            .service_builder(&name)
            .publish_subscribe::<[u8]>()
            .max_publishers(slots)
            .max_subscribers(slots)
            .max_nodes(2)
            .history_size(1)
            .subscriber_max_buffer_size(1);
        let service = if resume {
            builder
                .open_or_create()
                .ipc_for(i, "open or create the map service")?
        } else {
            builder.create().ipc_for(i, "create the map service")?
        };
        let publisher = Self::publisher(&service, i)?;
        Ok(MapPort {
            service,
            publisher: Some(publisher),
            seen: AtomicUsize::new(0),
            last_json: Mutex::new(Vec::new()),
            pending: Mutex::new(None),
        })
    }

    fn publisher(
        service: &publish_subscribe::PortFactory<Drone, [u8], ()>,
        i: u32,
    ) -> Result<Publisher<Drone, [u8], ()>, WorldError> {
        Ok(service
            .publisher_builder()
            .initial_max_slice_len(4096)
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .create()
            .ipc_for(i, "create the map publisher")?)
    }

    /// Drops the publisher: agent i has its map (see the module doc).
    pub fn leave(&mut self) {
        self.publisher = None;
    }

    /// True while the world has no publisher on the map.
    pub fn has_left(&self) -> bool {
        self.publisher.is_none()
    }

    /// Creates the publisher again (drone `map.drone` was lost: its next agent needs the
    /// map) and holds `map` back until [`MapPort::release_to`] finds the subscriber is the
    /// new agent: published at once, the history would reach whoever subscribes first.
    pub fn rejoin(&mut self, map: &DroneMap) -> Result<(), WorldError> {
        if self.publisher.is_none() {
            self.publisher = Some(Self::publisher(&self.service, map.drone)?);
            self.seen.store(0, Ordering::Relaxed);
        }
        if let Ok(mut pending) = self.pending.lock() {
            *pending = Some(map.clone());
        }
        Ok(())
    }

    /// Publishes the held-back map once the map has a subscriber and `is_agent` says its
    /// node ids are the new agent's; true once nothing is held back.
    pub fn release_to(&self, is_agent: impl Fn(&[UniqueNodeId]) -> bool) -> bool {
        let Ok(mut pending) = self.pending.lock() else {
            return false;
        };
        let Some(map) = pending.as_ref() else {
            return true;
        };
        let mut subscribers = Vec::new();
        self.service.dynamic_config().list_subscribers(|d| {
            subscribers.push(d.node_id);
            CallbackProgression::Continue
        });
        if subscribers.is_empty() || !is_agent(&subscribers) {
            return false;
        }
        if self.publish(map).is_err() {
            return false;
        }
        *pending = None;
        self.update();
        true
    }

    /// Publishes `map` (kept as the service's history; nothing while the world left).
    pub fn publish(&self, map: &DroneMap) -> Result<(), WorldError> {
        let Some(publisher) = &self.publisher else {
            return Ok(());
        };
        let json = map.to_json();
        send(publisher, map.drone, &json)?;
        if let Ok(mut last) = self.last_json.lock() {
            *last = json;
        }
        Ok(())
    }

    /// Sends the last published map again (a remote drone's: the link carries a sample
    /// once, and one sent before the other host's half was up is gone; node/remote.rs).
    pub fn republish(&self, drone: u32) -> Result<(), WorldError> {
        let Some(publisher) = &self.publisher else {
            return Ok(());
        };
        if self.pending.lock().map_or(true, |p| p.is_some()) {
            return Ok(()); // held back for the new agent (release_to)
        }
        let json = match self.last_json.lock() {
            Ok(last) if !last.is_empty() => last.clone(),
            _ => return Ok(()),
        };
        send(publisher, drone, &json)
    }

    /// History reaches a new subscriber only at the publisher's next connection update:
    /// updates when the subscriber count changed since the last one (cheap otherwise).
    pub fn refresh(&self) {
        let Some(publisher) = &self.publisher else {
            return;
        };
        let subs = self.service.dynamic_config().number_of_subscribers();
        if self.seen.swap(subs, Ordering::Relaxed) != subs {
            let _ = publisher.update_connections();
        }
    }

    /// True when someone (the agent, normally) subscribes this map.
    pub fn has_subscriber(&self) -> bool {
        self.service.dynamic_config().number_of_subscribers() > 0
    }

    /// Connects the publisher to new subscribers now (a re-admitted agent's).
    pub fn update(&self) {
        if let Some(publisher) = &self.publisher {
            let _ = publisher.update_connections();
        }
    }

    /// True when one of `agent` (the node ids of an agent's ports) subscribes this map.
    pub fn subscribed_by(&self, agent: &[UniqueNodeId]) -> bool {
        let mut found = false;
        self.service.dynamic_config().list_subscribers(|d| {
            found |= agent.contains(&d.node_id);
            CallbackProgression::Continue
        });
        found
    }
}

/// Publishes every drone's own map (before tick 0, and on a restarted world).
fn send(publisher: &Publisher<Drone, [u8], ()>, drone: u32, json: &[u8]) -> Result<(), WorldError> {
    let sample = publisher
        .loan_slice_uninit(json.len())
        .ipc_for(drone, "loan the map sample")?;
    sample
        .write_from_slice(json)
        .send()
        .ipc_for(drone, "send the map")?;
    Ok(())
}
