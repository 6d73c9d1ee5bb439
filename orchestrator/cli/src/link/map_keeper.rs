//! The agents' host keeps each remote drone's map for agents that subscribe late. The map
//! crosses once (the world publishes it once, with history 1), and the link's mirror
//! publisher on this host delivers history only at its next connection update, which a
//! link that has nothing more to send never makes: an agent that subscribed after the map
//! came through would wait for it forever. So this side holds, on the link's own node (the
//! link never relays what its own node publishes), a subscriber and a history-1 publisher
//! on each drone's mirrored map: it republishes the map it receives and updates its
//! connections, so a late subscriber gets it. The map is the drone's own: nothing new
//! reaches the agent.
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use swarm_world::protocol;

struct Kept {
    publisher: Publisher<ipc::Service, [u8], ()>,
    subscriber: Subscriber<ipc::Service, [u8], ()>,
}

/// The maps of the remote drones on the agents' host.
pub struct MapKeeper {
    drones: Vec<(u32, Option<Kept>)>,
}

impl MapKeeper {
    /// Keeps the maps of `drones` (attached once their mirrors exist).
    pub fn new(drones: &[u32]) -> Self {
        MapKeeper {
            drones: drones.iter().map(|&d| (d, None)).collect(),
        }
    }

    /// Attaches to mirrors that appeared (call it between the link's discovery and its
    /// propagation, so the keeper is subscribed before the map comes in).
    pub fn attach(&mut self, node: &Node<ipc::Service>) {
        for (d, kept) in &mut self.drones {
            if kept.is_none() {
                *kept = attach(node, *d);
            }
        }
    }

    /// Republishes maps that came, updates connections (a late agent gets the map).
    pub fn step(&mut self, node: &Node<ipc::Service>) {
        self.attach(node);
        for (_, kept) in &mut self.drones {
            let Some(k) = kept else { continue };
            while let Ok(Some(sample)) = k.subscriber.receive() {
                // Its own republished maps come back on its subscriber: republishing
                // them again would never end (and starve the link of this thread).
                if sample.header().node_id() == *node.id() {
                    continue;
                }
                let bytes = sample.payload();
                if let Ok(s) = k.publisher.loan_slice_uninit(bytes.len()) {
                    let _ = s.write_from_slice(bytes).send();
                }
            }
            let _ = k.publisher.update_connections();
        }
    }
}

fn attach(node: &Node<ipc::Service>, d: u32) -> Option<Kept> {
    let name = protocol::map(d).ok()?;
    let service = node
        .service_builder(&name)
        .publish_subscribe::<[u8]>()
        .open()
        .ok()?;
    let subscriber = service.subscriber_builder().create().ok()?;
    let publisher = service
        .publisher_builder()
        .initial_max_slice_len(4096)
        .allocation_strategy(AllocationStrategy::PowerOfTwo)
        .create()
        .ok()?;
    Some(Kept {
        publisher,
        subscriber,
    })
}
