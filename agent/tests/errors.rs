//! The agent's IPC errors are typed: a drone whose channel has no free node slot is
//! refused at once as `AlreadyFlying`, with iceoryx2's own error as its source (matched by
//! variant, not by text), and the message is one line without Rust Debug text.
use std::error::Error;

use iceoryx2::prelude::*;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenError;
use swarm_agent::node::{run, AgentArgs, AgentError};
use swarm_world::protocol::{self, SenseFrame};

#[test]
fn a_taken_channel_is_already_flying_with_iceoryx2s_error_as_source() {
    let run_id = format!("t-errors-{}", std::process::id());
    let config = protocol::agent_config(&run_id, 0).expect("a valid run id");
    let node = NodeBuilder::new()
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .expect("node");
    // Drone 0's sense service with its only node slot held by this test's node.
    let service = node
        .service_builder(&protocol::sense(0).expect("name"))
        .publish_subscribe::<SenseFrame>()
        .max_nodes(1)
        .create()
        .expect("sense service");
    let args = AgentArgs {
        run_id: run_id.clone(),
        drone: 0,
        attach_timeout_s: 5.0,
        idle_timeout_s: 1.0,
        token: [1, 2],
    };
    let result = run(&args, &swarm_agent::PolicyRegistry::builtin());
    drop(service);
    drop(node);
    let _ = std::fs::remove_dir_all(protocol::run_root(&run_id));
    // iceoryx2 leaves the config's management segment behind; nothing of the run may stay.
    let prefix = protocol::run_prefix(&run_id);
    for f in std::fs::read_dir("/dev/shm").expect("/dev/shm").flatten() {
        if f.file_name().to_string_lossy().starts_with(&prefix) {
            let _ = std::fs::remove_file(f.path());
        }
    }

    let err = result.expect_err("the slot is taken");
    assert!(
        matches!(
            err,
            AgentError::AlreadyFlying {
                drone: 0,
                channel: "sense",
                ..
            }
        ),
        "{err}"
    );
    let source = err.source().expect("iceoryx2's error is the source");
    assert!(
        matches!(
            source.downcast_ref(),
            Some(PublishSubscribeOpenError::ExceedsMaxNumberOfNodes)
        ),
        "{source}"
    );
    let text = err.to_string();
    assert!(text.starts_with("drone 0 is already flying"), "{text}");
    assert!(!text.contains('\n'), "one line: {text}");
    assert!(!text.contains(['{', '"']), "no Debug text: {text}");
}
