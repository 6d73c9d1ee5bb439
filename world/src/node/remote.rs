//! Drones whose agents attach from another host through iceoryx2's link (`swarm run
//! --remote-drones`, docs/remote.md). On this host, such a drone's agent side is the local
//! half of its link: one node (the `swarm link` process the orchestrator spawned for the
//! drone, whose pid and token the ownership check expects like any agent's). The link opens
//! a publisher AND a subscriber (a notifier AND a listener) on every service it bridges,
//! and its local half adds a cmd subscriber to wake the world, so the per-port limits of a
//! remote drone's services leave room for them. The node limit stays at two, the world's
//! and one other: only the link's node can attach, and the ownership check still requires
//! all of the drone's agent-side ports on that one node and a HELLO with the drone's token
//! (which only the remote agent knows) before the drone is admitted.

/// Ports of each kind a drone's service admits: one besides the world's own for a local
/// agent; for a remote drone, the link's pair plus the local half's own cmd subscriber.
pub fn port_slots(remote_drones: &[u32], drone: u32) -> usize {
    if remote_drones.contains(&drone) {
        REMOTE_PORT_SLOTS
    } else {
        1
    }
}

/// See [`port_slots`]: the world's port, the link's two, the local half's one.
pub const REMOTE_PORT_SLOTS: usize = 3;

/// True when drone `d`'s services were made with the link's slots (a remote drone).
pub fn link_slots(d: &super::ports::DronePorts) -> bool {
    use iceoryx2::prelude::PortFactory;
    d.map.service.static_config().max_publishers() > 1
}

/// How often a remote drone's map is sent again until its agent is admitted.
pub const MAP_RESEND: std::time::Duration = std::time::Duration::from_millis(250);

/// Sends the maps of the drones whose agents are not admitted yet again: the link carries
/// each sample once, so a remote drone's map that left before the other host's half was up
/// never arrives, and the agent says HELLO only once it has read its map
/// (agent/src/node.rs). A local drone's map normally reaches its agent through the history,
/// but not always: one agent of 256 started under load waited 30 s for it (its subscriber
/// was counted before the world's connection update could reach it, and the next update
/// came only when the count changed), so a local drone whose map has a subscriber gets it
/// again too.
pub fn resend_maps(drones: &[super::ports::DronePorts], admitted: &[bool]) {
    for (i, d) in drones.iter().enumerate() {
        let waiting = link_slots(d) || d.map.has_subscriber();
        if waiting && !admitted.get(i).copied().unwrap_or(true) {
            if let Err(e) = d.map.republish(i as u32) {
                tracing::warn!(drone = i, "cannot send the map again: {e}");
            }
        }
    }
}

/// Sends a silent remote drone its frame again (lockstep, while the world waits for its
/// command): Zenoh drops samples under congestion, so a frame or a command may not cross.
/// The agent answers a tick it already answered with the same command (agent/src/answered.rs),
/// so the flight is unchanged. A local drone's frame is never sent again.
pub fn resend_frame(d: &super::ports::DronePorts, frame: &crate::protocol::SenseFrame) {
    if link_slots(d) {
        let _ = d.sense.send_copy(*frame);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_remote_drones_get_the_link_slots() {
        assert_eq!(port_slots(&[2, 3], 2), REMOTE_PORT_SLOTS);
        assert_eq!(port_slots(&[2, 3], 1), 1);
        assert_eq!(port_slots(&[], 0), 1);
    }
}
