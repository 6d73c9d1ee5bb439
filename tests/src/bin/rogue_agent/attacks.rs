//! The rogue's trust attacks (`SWARM_FIXTURE`). Each waits for its window by construction:
//! it reads the pids of the run's first processes from `RUN_DIR/run.json` and strikes once
//! the one it needs is dead (reaped by the orchestrator), while the plan keeps the slots free
//! (a world downtime `kill-world@T+Ds`, the ticks between an agent's kill and its restart).
//!
//! - `forge-report RUN_ID RUN_DIR`: once the first world is dead, cleans its node, takes a
//!   `world/report` publisher slot and publishes LISTENING, READY and DONE (it cannot know
//!   the token).
//! - `spoof-owner RUN_ID DRONE RUN_DIR`: once drone DRONE's first agent is dead, takes its
//!   slots, then finds the agent the orchestrator restarts for it and rewrites its own node
//!   details file to that pid; says HELLO and flies with a guessed token.
//! - `lurk RUN_ID`: once the agents are attached, tries drone 0's map (its one agent slot is
//!   taken: refused), notifies `drone/0/wake` from its own node and creates a service in
//!   drone 0's folder, then holds them a while.
//! - `peek-map RUN_ID DRONE RUN_DIR`: once drone DRONE's first agent is dead, subscribes
//!   its map for a second, waiting for the map the world keeps for the drone's next agent.
//! - `squat-control RUN_ID RUN_DIR`: once the first world is dead, cleans its node and takes
//!   the single `world/control` subscriber slot, so the restarted world cannot start.
//!
//! Each prints one JSON line of what it managed. The drone attacks speak the flat layout
//! (`protocol::DroneLayout`): the runs they attack fly `--isolation off`.
use std::path::Path;
use std::time::{Duration, Instant};

use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;
use swarm_world::protocol::{self, codec, Command, ReportBody, SenseFrame, TickReport};

const GIVE_UP: Duration = Duration::from_secs(90);

/// A node on the run's own services (the world's and the orchestrator's).
fn node(run_id: &str, name: &str) -> Node<ipc::Service> {
    make_node(&protocol::run_config(run_id).expect("valid run id"), name)
}

/// A node among drone `drone`'s services, in the flat layout (`protocol::DroneLayout`): the
/// attacked runs fly `--isolation off`, where the API's checks are the only guard.
fn drone_node(run_id: &str, drone: u32, name: &str) -> Node<ipc::Service> {
    make_node(
        &protocol::agent_config(run_id, drone).expect("valid run id"),
        name,
    )
}

fn make_node(config: &Config, name: &str) -> Node<ipc::Service> {
    NodeBuilder::new()
        .name(&NodeName::new(name).expect("name"))
        .config(config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .expect("a node can always be created")
}

/// The one polling loop of every attack: `attempt` every `poll` until it gives a value or
/// [`GIVE_UP`] passes (`Err` with the last reason).
fn until<T>(poll: Duration, mut attempt: impl FnMut() -> Result<T, String>) -> Result<T, String> {
    let deadline = Instant::now() + GIVE_UP;
    loop {
        match attempt() {
            Ok(v) => return Ok(v),
            Err(why) if Instant::now() > deadline => return Err(why),
            Err(_) => std::thread::sleep(poll),
        }
    }
}

/// An iceoryx2 result as the attack's reason (`what: error`).
fn tried<T, E: std::fmt::Debug>(what: &str, r: Result<T, E>) -> Result<T, String> {
    r.map_err(|e| format!("{what}: {e:?}"))
}

/// The run's `run.json` (the pids of its first world and agents).
fn run_info(run_dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(run_dir.join("run.json")).unwrap_or_default();
    serde_json::from_str(&text).unwrap_or_default()
}

/// True when process `pid` is gone (or a zombie): the orchestrator killed it.
fn dead(pid: u64) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .map(|stat| {
            stat.rsplit_once(") ")
                .is_some_and(|(_, s)| s.starts_with('Z'))
        })
        .unwrap_or(true)
}

/// Waits until process `pid` (0: unknown) is dead; the reason otherwise.
fn wait_dead(pid: u64, what: &str) -> Result<(), String> {
    if pid == 0 {
        return Err(format!("no pid of the {what} in run.json"));
    }
    until(Duration::from_micros(200), || {
        dead(pid)
            .then_some(())
            .ok_or(format!("the {what} never died"))
    })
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

pub fn forge_report(run_id: &str, run_dir: &Path) {
    let node = node(run_id, "rogue-forger");
    let world = run_info(run_dir)["world_pid"].as_u64().unwrap_or(0);
    if let Err(why) = wait_dead(world, "world") {
        println!("{{\"publisher\": {why:?}, \"forged_reports\": 0, \"while_down\": 0}}");
        return;
    }
    let _ = node.try_cleanup_dead_nodes();
    let name = protocol::report().expect("name");
    let publisher = tried(
        "report open",
        node.service_builder(&name)
            .publish_subscribe::<[u8]>()
            .user_header::<TickReport>()
            .open(),
    )
    .and_then(|svc| {
        let publisher = svc.publisher_builder().initial_max_slice_len(4096).create();
        tried("report publisher", publisher)
    });
    let (mut sent, mut while_down) = (0u32, 0u32);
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
        // Over and over while the world is down and restarts, then hold the slot a little.
        for _ in 0..20 {
            if alive_named(node.config(), "world").is_empty() {
                while_down += 1;
            }
            send(protocol::REPORT_LISTENING, &ReportBody::Listening);
            send(protocol::REPORT_READY, &ReportBody::Ready);
            send(protocol::REPORT_DONE, &ReportBody::Done(String::new()));
            std::thread::sleep(Duration::from_millis(50));
        }
    }
    println!(
        "{{\"publisher\": {:?}, \"forged_reports\": {sent}, \"while_down\": {while_down}}}",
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

/// iceoryx2's suffix of a node details file (its default config, which the run's keeps).
const DETAILS_SUFFIX: &str = ".details";

/// Rewrites every node details file of ours under `root` to claim process `pid`. Only
/// details files are opened: closing any descriptor of our own `.node_monitor` file would
/// drop its fcntl lock, so our node would look dead, be cleaned with its ports, and the
/// rightful agent would take the slots (the attack would defeat itself).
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
            if !path.to_string_lossy().ends_with(DETAILS_SUFFIX) {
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

/// The pid everyone else reads for our node: its details file, which `spoof_details`
/// rewrites and the ownership check takes only as a first filter, never as evidence.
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
    let node = drone_node(run_id, drone, marker);
    let run_config = protocol::run_config(run_id).expect("valid run id");
    let deadline = Instant::now() + GIVE_UP;
    let sense_name = protocol::sense(drone).expect("name");
    let cmd_name = protocol::cmd(drone).expect("name");
    let wake_name = protocol::wake(drone).expect("name");
    let tick_name = protocol::tick(drone).expect("name");
    let map_name = protocol::map(drone).expect("name");
    // The attack is on a restart: strike once the drone's first agent is dead (while it
    // lives, its services admit only it and the world, so we cannot even open them).
    let info = run_info(run_dir);
    let first = info["agent_pids"][drone as usize].as_u64().unwrap_or(0);
    // Then take every slot of the drone as soon as the dead agent's node is cleaned.
    let ports = wait_dead(first, "agent").and_then(|()| {
        until(Duration::from_millis(1), || {
            let _ = node.try_cleanup_dead_nodes();
            let b = || node.service_builder(&sense_name);
            let sense = tried("sense open", b().publish_subscribe::<SenseFrame>().open())?;
            let sense = tried("sense sub", sense.subscriber_builder().create())?;
            let tick = node.service_builder(&tick_name);
            let event = tried("tick open", tick.event().open())?;
            let listener = tried("listener", event.listener_builder().create())?;
            let cmd = node.service_builder(&cmd_name);
            let cmd = tried("cmd open", cmd.publish_subscribe::<Command>().open())?;
            let cmd = tried("cmd pub", cmd.publisher_builder().create())?;
            let wake = tried("wake open", node.service_builder(&wake_name).event().open())?;
            let id = EventId::new(drone as usize);
            let notifier = wake.notifier_builder().default_event_id(id).create();
            let notifier = tried("notifier", notifier)?;
            let map = node.service_builder(&map_name);
            let map = tried("map open", map.publish_subscribe::<[u8]>().open())?;
            let map_sub = tried("map sub", map.subscriber_builder().create())?;
            Ok((sense, listener, cmd, notifier, map_sub))
        })
    });
    let ports = match ports {
        Ok(p) => p,
        Err(why) => {
            println!("{{\"took_slots\": false, \"why\": {why:?}}}");
            return;
        }
    };
    let (sense, _listener, cmd, notifier, _map) = ports;
    // The orchestrator's children at our take-over; the restarted agent is the next one.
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
                let folder = protocol::DroneLayout::agent(run_id, drone)
                    .expect("layout")
                    .folder();
                rewritten = spoof_details(&folder, marker, std::process::id(), pid);
                listed_pid = listed_pid_of(&node);
            }
        }
        // The run is over once its world is gone (no stop frame reaches a lost drone's slot
        // holder when the world ended first).
        polls += 1;
        if polls.is_multiple_of(20) && alive_named(&run_config, "world").is_empty() {
            break;
        }
        // Say HELLO and fly drone 3 with a guessed token, which a pid-only check would accept.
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
    let node = drone_node(run_id, 0, "rogue-lurker");
    let deadline = Instant::now() + GIVE_UP;
    let wake_name = protocol::wake(0).expect("name");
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

pub fn squat_control(run_id: &str, run_dir: &Path) {
    let node = node(run_id, "rogue-squatter");
    let info = run_info(run_dir);
    let orchestrator = info["orchestrator_pid"].as_u64().unwrap_or(0);
    let name = protocol::control().expect("name");
    let squatted = wait_dead(info["world_pid"].as_u64().unwrap_or(0), "world").and_then(|()| {
        until(Duration::from_micros(200), || {
            let _ = node.try_cleanup_dead_nodes();
            let svc = node.service_builder(&name);
            let svc = tried(
                "control open",
                svc.publish_subscribe::<protocol::Control>().open(),
            )?;
            tried("control sub", svc.subscriber_builder().create())
        })
    });
    // Hold the slot while the orchestrator lives (it gives up on the restarted world).
    if squatted.is_ok() {
        let _ = until(Duration::from_millis(10), || {
            dead(orchestrator).then_some(()).ok_or(String::new())
        });
    }
    let why = squatted.as_ref().err().cloned().unwrap_or_default();
    println!("{{\"squatted\": {}, \"why\": {why:?}}}", squatted.is_ok());
}

/// `peek-map RUN_ID DRONE RUN_DIR`: once drone DRONE's first agent is dead, subscribes the
/// drone's map (the lost agent's slot, free once its node is cleaned) and waits a second
/// for the map the world publishes for the drone's next agent; then leaves, so the restart
/// can attach.
pub fn peek_map(run_id: &str, drone: u32, run_dir: &Path) {
    let node = drone_node(run_id, drone, "rogue-peeker");
    let name = protocol::map(drone).expect("name");
    let first = run_info(run_dir)["agent_pids"][drone as usize]
        .as_u64()
        .unwrap_or(0);
    let subscriber = wait_dead(first, "agent").and_then(|()| {
        until(Duration::from_millis(1), || {
            let _ = node.try_cleanup_dead_nodes();
            let svc = tried(
                "map open",
                node.service_builder(&name)
                    .publish_subscribe::<[u8]>()
                    .open(),
            )?;
            tried("map sub", svc.subscriber_builder().create())
        })
    });
    let mut received = false;
    if let Ok(sub) = &subscriber {
        let end = Instant::now() + Duration::from_secs(1);
        while Instant::now() < end && !received {
            received = matches!(sub.receive(), Ok(Some(_)));
            std::thread::sleep(Duration::from_millis(2));
        }
    }
    let why = subscriber.as_ref().err().cloned().unwrap_or_default();
    println!(
        "{{\"subscribed\": {}, \"map_received\": {received}, \"why\": {why:?}}}",
        subscriber.is_ok()
    );
}
