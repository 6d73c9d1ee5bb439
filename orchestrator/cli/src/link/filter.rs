//! The allow-list of a link: only the named drones' own channels cross (`drone/<i>/sense`,
//! `drone/<i>/cmd`, `drone/<i>/map`). Never another drone's channels, never the wake-ups
//! `drone/<i>/wake` and `drone/<i>/tick` (each side wakes its own processes: see
//! `world_side` and `agents_side`),
//! never `world/report` or `world/control` (the orchestrator and the world share a host).
use swarm_world::protocol;

/// True when the service `name` is one of `drones`' own channels.
pub fn bridged(name: &str, drones: &[u32]) -> bool {
    drones.iter().any(|&d| {
        [protocol::sense(d), protocol::cmd(d), protocol::map(d)]
            .into_iter()
            .flatten()
            .any(|n| n.as_str() == name)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_named_drones_own_channels_cross() {
        let drones = [2, 5];
        for d in drones {
            for n in [protocol::sense(d), protocol::cmd(d), protocol::map(d)] {
                assert!(bridged(n.unwrap().as_str(), &drones));
            }
        }
        // Other drones' channels, including ids that share digits with the allowed ones.
        for d in [0, 1, 3, 12, 25, 52] {
            for n in [protocol::sense(d), protocol::cmd(d), protocol::map(d)] {
                assert!(!bridged(n.unwrap().as_str(), &drones), "drone {d}");
            }
        }
        for n in [
            protocol::wake(2),
            protocol::tick(2),
            protocol::report(),
            protocol::control(),
        ] {
            assert!(!bridged(n.unwrap().as_str(), &drones));
        }
        assert!(!bridged("swarm/v1/drone/2/sense/extra", &drones));
        assert!(!bridged("", &drones));
    }
}
