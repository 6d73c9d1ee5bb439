//! The world's [`Drone`] variant and an agent's `ipc` variant share one drone's services:
//! both create, open, publish and notify across the two storages.
use std::time::Duration;

use iceoryx2::prelude::*;

use super::Drone;
use crate::protocol::{self, DroneLayout};

/// Runs `f` with a world-side node (flat layout) and an agent-side `ipc` node of drone 0
/// under a run id of its own; every file of the run is removed afterwards.
fn with_nodes(tag: &str, f: impl FnOnce(&Node<Drone>, &Node<ipc::Service>)) {
    let run_id = format!("t-dv-{tag}-{}", std::process::id());
    let world_cfg = DroneLayout::world(&run_id, 0, false)
        .and_then(|l| l.config(&run_id))
        .expect("world layout");
    let agent_cfg = DroneLayout {
        root: "/dev/shm/".into(),
        subdir: DroneLayout::world(&run_id, 0, false)
            .expect("layout")
            .subdir,
    }
    .config(&run_id)
    .expect("agent layout");
    {
        let world = NodeBuilder::new()
            .config(&world_cfg)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Drone>()
            .expect("world node");
        let agent = NodeBuilder::new()
            .config(&agent_cfg)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .expect("agent node");
        f(&world, &agent);
    }
    let _ = std::fs::remove_dir_all(protocol::run_root(&run_id));
    let prefix = protocol::run_prefix(&run_id);
    for e in std::fs::read_dir("/dev/shm")
        .into_iter()
        .flatten()
        .flatten()
    {
        if e.file_name().to_string_lossy().starts_with(&prefix) {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

#[test]
fn ipc_and_drone_share_segments() {
    with_nodes("pubsub", |world, agent| {
        let name = protocol::sense(0).expect("name");
        let w_svc = world
            .service_builder(&name)
            .publish_subscribe::<u64>()
            .create()
            .expect("world creates");
        let a_svc = agent
            .service_builder(&name)
            .publish_subscribe::<u64>()
            .open()
            .expect("agent opens the world's service");
        // World → agent: the world's data segment, read by the agent.
        let publisher = w_svc.publisher_builder().create().expect("publisher");
        let subscriber = a_svc.subscriber_builder().create().expect("subscriber");
        publisher.send_copy(42).expect("send");
        let got = subscriber.receive().expect("receive").map(|s| *s.payload());
        assert_eq!(got, Some(42), "the agent reads the world's sample");
        // Agent → world: the agent's data segment (created by `shm_open`), read by the world.
        let back = a_svc.publisher_builder().create().expect("agent publisher");
        let world_sub = w_svc
            .subscriber_builder()
            .create()
            .expect("world subscriber");
        back.send_copy(7).expect("send back");
        let got = world_sub.receive().expect("receive").map(|s| *s.payload());
        assert_eq!(got, Some(7), "the world reads the agent's sample");
    });
}

#[test]
fn events_cross_the_two_variants_both_ways() {
    with_nodes("event", |world, agent| {
        let wake = protocol::wake(0).expect("name");
        let w_wake = world.service_builder(&wake).event().create().expect("wake");
        let listener = w_wake.listener_builder().create().expect("listener");
        let a_wake = agent.service_builder(&wake).event().open().expect("open");
        let notifier = a_wake
            .notifier_builder()
            .default_event_id(EventId::new(3))
            .create()
            .expect("notifier");
        notifier.notify().expect("notify");
        let mut ids = Vec::new();
        listener
            .timed_wait(|a| ids.push(a.id.as_value()), Duration::from_secs(10))
            .expect("wait");
        assert_eq!(ids, vec![3], "the world hears the agent");

        let tick = protocol::tick(0).expect("name");
        // The agent creates this one: the world opens a socket and bit set `ipc` made.
        let a_tick = agent.service_builder(&tick).event().create().expect("tick");
        let a_listener = a_tick.listener_builder().create().expect("listener");
        let w_tick = world.service_builder(&tick).event().open().expect("open");
        let w_notifier = w_tick
            .notifier_builder()
            .default_event_id(EventId::new(1))
            .create()
            .expect("notifier");
        w_notifier.notify().expect("notify");
        let mut ids = Vec::new();
        a_listener
            .timed_wait(|a| ids.push(a.id.as_value()), Duration::from_secs(10))
            .expect("wait");
        assert_eq!(ids, vec![1], "the agent hears the world");
    });
}

#[test]
fn a_confined_root_path_leads_back_to_the_drone_folder_through_its_alias() {
    let run_id = format!("t-dv-alias-{}", std::process::id());
    let layout = DroneLayout::world(&run_id, 3, true).expect("layout");
    assert_eq!(layout.root, protocol::drone_folder(&run_id, 3));
    let (link, target) = layout
        .alias(&run_id, 3)
        .expect("alias")
        .expect("a confined layout has one");
    crate::drone::folder::create_alias(&link, &target).expect("create the alias");
    // Seen from the host, the alias is the drone folder itself ...
    let resolved = std::fs::canonicalize(&link).expect("resolve");
    let folder = std::fs::canonicalize(&layout.root).expect("folder");
    assert_eq!(resolved, folder);
    // ... and it sits at the flat folder below the drone folder: in the agent's view, where
    // the drone folder is `/dev/shm`, the root path `/dev/shm/<flat folder>/` is this link.
    let flat = DroneLayout::world(&run_id, 3, false).expect("flat").subdir;
    assert_eq!(link, layout.root.join(&flat));
    // Created twice (a restarted world): kept.
    crate::drone::folder::create_alias(&link, &target).expect("again");
    assert!(DroneLayout::world(&run_id, 3, false)
        .expect("flat")
        .alias(&run_id, 3)
        .expect("alias")
        .is_none());
    let _ = std::fs::remove_dir_all(protocol::run_root(&run_id));
}
