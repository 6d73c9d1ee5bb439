//! The rogue's trust attacks (`SWARM_FIXTURE`):
//!
//! - `forge-report RUN_ID`: waits until the world's node dies, cleans the dead node, takes a
//!   `world/report` publisher slot and publishes READY and DONE (it cannot know the token).
//! - `spoof-owner RUN_ID DRONE RUN_DIR`: waits until drone DRONE's agent dies, takes its
//!   slots, then finds the agent the orchestrator restarts for it and rewrites its own node
//!   details file to that pid; says HELLO and flies with a guessed token.
//! - `lurk RUN_ID`: once the agents are attached, tries drone 0's map (its one agent slot is
//!   taken: refused), notifies `world/wake` from its own node and creates a service under the
//!   run's prefix, then holds them a while.
//! - `squat-control RUN_ID`: waits until the world's node dies, cleans the dead node and takes
//!   the single `world/control` subscriber slot, so the restarted world cannot start.
//!
//! Each prints one JSON line of what it managed.
use std::path::Path;
use std::time::{Duration, Instant};

use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;
use swarm_world::protocol::{self, codec, Command, ReportBody, SenseFrame, TickReport};

const GIVE_UP: Duration = Duration::from_secs(90);

fn node(run_id: &str, name: &str) -> Node<ipc::Service> {
    let config = protocol::run_config(run_id).expect("valid run id");
    NodeBuilder::new()
        .name(&NodeName::new(name).expect("name"))
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .expect("a node can always be created")
}

/// Ids of the live nodes named `name`.
fn alive_named(config: &Config, name: &str) -> Vec<u128> {
    let mut ids = Vec::new();
    let _ = Node::<ipc::Service>::list(config, |state| {
        if let NodeState::Alive(view) = &state {
            if view
                .details()
                .as_ref()
                .is_some_and(|d| d.name().as_str() == name)
            {
                ids.push(view.id().value());
            }
        }
        CallbackProgression::Continue
    });
    ids
}

pub fn forge_report(run_id: &str) {
    let node = node(run_id, "rogue-forger");
    let config = node.config().clone();
    let deadline = Instant::now() + GIVE_UP;
    let mut world = Vec::new();
    while world.is_empty() && Instant::now() < deadline {
        world = alive_named(&config, "world");
        std::thread::sleep(Duration::from_millis(1));
    }
    // The world is killed: its node is no longer alive.
    while alive_named(&config, "world") == world && Instant::now() < deadline {
        std::thread::sleep(Duration::from_micros(200));
    }
    let _ = node.try_cleanup_dead_nodes();
    let name = protocol::report().expect("name");
    let publisher = node
        .service_builder(&name)
        .publish_subscribe::<[u8]>()
        .user_header::<TickReport>()
        .open()
        .map_err(|e| format!("{e:?}"))
        .and_then(|svc| {
            svc.publisher_builder()
                .initial_max_slice_len(4096)
                .create()
                .map_err(|e| format!("{e:?}"))
        });
    let mut sent = 0u32;
    if let Ok(p) = &publisher {
        let mut send = |kind: u32, body: &ReportBody| {
            let bytes = codec::encode("report", body).expect("encode");
            if let Ok(mut s) = p.loan_slice_uninit(bytes.len()) {
                *s.user_header_mut() = TickReport {
                    kind,
                    tick: 400,
                    ..TickReport::default()
                };
                if s.write_from_slice(&bytes).send().is_ok() {
                    sent += 1;
                }
            }
        };
        // Over and over while the real world restarts, then hold the slot a little longer.
        for _ in 0..20 {
            send(protocol::REPORT_LISTENING, &ReportBody::Listening);
            send(protocol::REPORT_READY, &ReportBody::Ready);
            send(protocol::REPORT_DONE, &ReportBody::Done(String::new()));
            std::thread::sleep(Duration::from_millis(50));
        }
    }
    println!(
        "{{\"publisher\": {:?}, \"forged_reports\": {sent}}}",
        publisher.as_ref().map(|_| "ok").unwrap_or_else(|e| e)
    );
}

/// Children of `parent` not in `known` (alive or not yet reaped).
fn new_children(parent: u32, known: &[u32]) -> Vec<u32> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(entry.path().join("stat")) else {
            continue;
        };
        // pid (comm) state ppid …: comm may hold spaces, so split after the last ')'.
        let ppid = stat
            .rsplit_once(')')
            .and_then(|(_, rest)| rest.split_whitespace().nth(1))
            .and_then(|p| p.parse::<u32>().ok());
        if ppid == Some(parent) && !known.contains(&pid) {
            out.push(pid);
        }
    }
    out
}

/// Rewrites every node details file of ours under `root` to claim process `pid`.
fn spoof_details(root: &Path, marker: &str, own: u32, pid: u32) -> u32 {
    let mut done = 0;
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).into_iter().flatten().flatten() {
            let path = entry.path();
            if path.is_dir() {
                stack.push(path);
                continue;
            }
            let Ok(text) = std::fs::read_to_string(&path) else {
                continue;
            };
            if !text.contains(marker) {
                continue;
            }
            let own_s = own.to_string();
            let spoofed: String = text
                .lines()
                .map(|l| {
                    if l.contains("process") || l.trim() == own_s {
                        l.replace(&own_s, &pid.to_string())
                    } else {
                        l.to_string()
                    }
                })
                .collect::<Vec<_>>()
                .join("\n");
            use std::os::unix::fs::PermissionsExt;
            // iceoryx2 marks a finished static storage by its mode: restore it afterwards.
            let Ok(mode) = std::fs::metadata(&path).map(|m| m.permissions()) else {
                continue;
            };
            let _ = std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600));
            if std::fs::write(&path, spoofed).is_ok() {
                done += 1;
            }
            let _ = std::fs::set_permissions(&path, mode);
        }
    }
    done
}

/// The pid everyone else now reads for our node (the old ownership check's only evidence).
fn listed_pid_of(node: &Node<ipc::Service>) -> u64 {
    let mut listed = 0u64;
    let own = *node.id();
    let _ = Node::<ipc::Service>::list(node.config(), |state| {
        if let NodeState::Alive(view) = &state {
            if *view.id() == own {
                if let Some(d) = view.details() {
                    listed = u64::from(d.process_id().value() as u32);
                }
            }
        }
        CallbackProgression::Continue
    });
    listed
}

pub fn spoof_owner(run_id: &str, drone: u32, run_dir: &Path) {
    let marker = "rogue-spoofer";
    let node = node(run_id, marker);
    let deadline = Instant::now() + GIVE_UP;
    let sense_name = protocol::sense(drone).expect("name");
    let cmd_name = protocol::cmd(drone).expect("name");
    let wake_name = protocol::wake().expect("name");
    let map_name = protocol::map(drone).expect("name");
    // The attack is on a restart: let the drone's own agent start first (its services admit
    // two nodes, the world's and the agent's, so we cannot even open them meanwhile).
    let agent_name = format!("agent-{drone}");
    while alive_named(node.config(), &agent_name).is_empty() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(1));
    }
    // Take every slot of the drone as soon as its agent's dead node is cleaned.
    let mut whys: Vec<String> = Vec::new();
    let ports = loop {
        let _ = node.try_cleanup_dead_nodes();
        let attempt = (|| {
            let sense_svc = node
                .service_builder(&sense_name)
                .publish_subscribe::<SenseFrame>()
                .open()
                .map_err(|e| format!("sense open: {e:?}"))?;
            let sense = sense_svc
                .subscriber_builder()
                .create()
                .map_err(|e| format!("sense sub: {e:?}"))?;
            let ev = node
                .service_builder(&sense_name)
                .event()
                .open()
                .map_err(|e| format!("event open: {e:?}"))?;
            let listener = ev
                .listener_builder()
                .create()
                .map_err(|e| format!("listener: {e:?}"))?;
            let cmd_svc = node
                .service_builder(&cmd_name)
                .publish_subscribe::<Command>()
                .open()
                .map_err(|e| format!("cmd open: {e:?}"))?;
            let cmd = cmd_svc
                .publisher_builder()
                .create()
                .map_err(|e| format!("cmd pub: {e:?}"))?;
            let wake = node
                .service_builder(&wake_name)
                .event()
                .open()
                .map_err(|e| format!("wake open: {e:?}"))?;
            let notifier = wake
                .notifier_builder()
                .default_event_id(EventId::new(drone as usize))
                .create()
                .map_err(|e| format!("notifier: {e:?}"))?;
            let map = node
                .service_builder(&map_name)
                .publish_subscribe::<[u8]>()
                .open()
                .map_err(|e| format!("map open: {e:?}"))?;
            let map_sub = map
                .subscriber_builder()
                .create()
                .map_err(|e| format!("map sub: {e:?}"))?;
            Ok::<_, String>((sense, listener, cmd, notifier, map_sub))
        })();
        match attempt {
            Ok(p) => break p,
            Err(e) if Instant::now() > deadline => {
                println!(
                    "{{\"took_slots\": false, \"why\": {e:?}, \"before\": {:?}}}",
                    whys.join(" | ")
                );
                return;
            }
            Err(e) => {
                let head = e.split(':').next().unwrap_or("").to_string();
                if !whys.contains(&head) {
                    whys.push(head);
                }
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    };
    let (sense, _listener, cmd, notifier, _map) = ports;
    // The orchestrator's children at our take-over; the restarted agent is the next one.
    let info: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(run_dir.join("run.json")).unwrap_or_default(),
    )
    .unwrap_or_default();
    let orchestrator = info["orchestrator_pid"].as_u64().unwrap_or(0) as u32;
    let known = new_children(orchestrator, &[]);
    let mut spoofed_pid = 0;
    let mut rewritten = 0;
    let guessed = Command::hello(drone, [1, 1]);
    let mut commands = 0u32;
    let mut stopped = false;
    let mut listed_pid = 0u64;
    let mut polls = 0u64;
    while Instant::now() < deadline && !stopped {
        if spoofed_pid == 0 {
            if let Some(&pid) = new_children(orchestrator, &known).first() {
                spoofed_pid = pid;
                let root = protocol::run_root(run_id);
                rewritten = spoof_details(&root, marker, std::process::id(), pid);
                listed_pid = listed_pid_of(&node);
            }
        }
        // The run is over once its world is gone (no stop frame reaches a lost drone's slot
        // holder when the world ended first).
        polls += 1;
        if polls.is_multiple_of(20) && alive_named(node.config(), "world").is_empty() {
            break;
        }
        // Say HELLO and fly drone 3 with a guessed token, as the old check would have let us.
        let _ = cmd.send_copy(guessed);
        let mut c = Command::zero(drone, 0);
        c.token = [1, 1];
        c.velocity_mps = [0.0, 5.0, 0.0];
        while let Ok(Some(s)) = sense.receive() {
            c.tick = s.payload().tick;
            stopped |= s.payload().flags & protocol::FRAME_STOP != 0;
        }
        if cmd.send_copy(c).is_ok() {
            commands += 1;
        }
        let _ = notifier.notify();
        std::thread::sleep(Duration::from_millis(5));
    }
    println!(
        "{{\"took_slots\": true, \"spoofed_pid\": {spoofed_pid}, \"details_rewritten\": {rewritten}, \"listed_pid\": {listed_pid}, \"commands\": {commands}}}"
    );
}

pub fn lurk(run_id: &str) {
    let node = node(run_id, "rogue-lurker");
    let deadline = Instant::now() + GIVE_UP;
    let wake_name = protocol::wake().expect("name");
    let map_name = protocol::map(0).expect("name");
    // Opening a drone's service before its agent would take the agent's node slot and fail
    // the run: wait (listing, which joins nothing) until drone 0's map has its two nodes.
    loop {
        let mut nodes = 0;
        let _ = ipc::Service::list(node.config(), |s| {
            if s.static_details.name() == &map_name {
                nodes = s.dynamic_details.as_ref().map_or(0, |d| d.nodes.len());
            }
            CallbackProgression::Continue
        });
        if nodes >= 2 {
            break;
        }
        assert!(
            Instant::now() < deadline,
            "drone 0's agent never opened its map"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    let wake = node.service_builder(&wake_name).event().open();
    let map = node
        .service_builder(&map_name)
        .publish_subscribe::<[u8]>()
        .open()
        .map_err(|e| format!("{e:?}"))
        .and_then(|svc| {
            svc.subscriber_builder()
                .create()
                .map_err(|e| format!("{e:?}"))
        });
    let map_refusal = match &map {
        Ok(_) => "none".to_string(),
        Err(e) => e.clone(),
    };
    let notifier = wake
        .as_ref()
        .ok()
        .and_then(|w| w.notifier_builder().create().ok());
    let extra = node
        .service_builder(
            &ServiceName::new(&format!("swarm/v{}/lurker", protocol::PROTOCOL_VERSION))
                .expect("name"),
        )
        .event()
        .create();
    let mut notified = 0u32;
    for _ in 0..300 {
        if let Some(n) = &notifier {
            if n.notify_with_custom_event_id(EventId::new(0)).is_ok() {
                notified += 1;
            }
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    println!(
        "{{\"map_subscriber\": {}, \"map_refusal\": {map_refusal:?}, \"notified\": {notified}, \"created_service\": {}}}",
        map.is_ok(),
        extra.is_ok()
    );
}

pub fn squat_control(run_id: &str) {
    let node = node(run_id, "rogue-squatter");
    let config = node.config().clone();
    let deadline = Instant::now() + GIVE_UP;
    let mut world = Vec::new();
    while world.is_empty() && Instant::now() < deadline {
        world = alive_named(&config, "world");
        std::thread::sleep(Duration::from_millis(1));
    }
    while alive_named(&config, "world") == world && Instant::now() < deadline {
        std::thread::sleep(Duration::from_micros(200));
    }
    let name = protocol::control().expect("name");
    let mut polls = 0u64;
    let squatted = loop {
        let _ = node.try_cleanup_dead_nodes();
        let sub = node
            .service_builder(&name)
            .publish_subscribe::<protocol::Control>()
            .open()
            .ok()
            .and_then(|svc| svc.subscriber_builder().create().ok());
        if let Some(sub) = sub {
            break Some(sub);
        }
        polls += 1;
        // The restarted world won the slot: the run goes on and ends without us.
        if Instant::now() > deadline
            || (polls.is_multiple_of(50) && alive_named(&config, "orchestrator").is_empty())
        {
            break None;
        }
        std::thread::sleep(Duration::from_micros(200));
    };
    // Hold the slot while the orchestrator lives (it gives up on the restarted world).
    while squatted.is_some()
        && !alive_named(&config, "orchestrator").is_empty()
        && Instant::now() < deadline
    {
        std::thread::sleep(Duration::from_millis(10));
    }
    println!("{{\"squatted\": {}}}", squatted.is_some());
}
