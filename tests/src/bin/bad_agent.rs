//! A misbehaving agent for the fault tests: it speaks the protocol as drone I (started like
//! `swarm agent`: `bad-agent agent --run RUN --id I`, via `swarm run --agent-exe I=PATH`)
//! and misbehaves as `SWARM_FIXTURE` says:
//!
//! - `crash`: exits at once, before attaching;
//! - `hang`: attaches and never answers;
//! - `silent-after:N`: answers (hover) until tick N, then never again;
//! - `nan`, `inf`, `huge`: answers every tick with a NaN / infinite / 1e300 m/s velocity;
//! - `wrong-tick`: answers every tick with a command for another tick;
//! - `flood`: answers every tick, after 200 commands for other ticks;
//! - `late:MS`: answers every tick (hover) MS milliseconds after the frame came;
//! - `other-drone`: answers every tick on its own channel, in the name of drone I + 1.
//!
//! With `SWARM_DRONE` set and no `--id` (a user agent command, `swarm run --agent-cmd`), it
//! takes its drone and run from `SWARM_DRONE` / `SWARM_RUN`.
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use swarm_world::protocol::{self, Command, SenseFrame, FRAME_STOP};

fn arg(name: &str) -> Option<String> {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1).cloned())
}

fn main() {
    let mode = std::env::var("SWARM_FIXTURE").unwrap_or_else(|_| "hang".into());
    let (Some(run_id), Some(drone)) = (
        arg("--run").or_else(|| std::env::var("SWARM_RUN").ok()),
        arg("--id")
            .or_else(|| std::env::var("SWARM_DRONE").ok())
            .and_then(|d| d.parse::<u32>().ok()),
    ) else {
        eprintln!("usage: bad-agent agent --run RUN --id I (SWARM_FIXTURE=mode)");
        std::process::exit(2);
    };
    eprintln!("bad-agent: drone {drone}, mode {mode}");
    if mode == "crash" {
        std::process::exit(3);
    }
    // Like `swarm agent`: the session token comes on stdin and goes into every command.
    let token = match swarm_world::session::take_token("agent") {
        Ok(t) => t,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(2);
        }
    };
    let config = protocol::agent_config(&run_id, drone).expect("valid run id");
    let node = NodeBuilder::new()
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .expect("node");
    let sense_name = protocol::sense(drone).expect("name");
    let cmd_name = protocol::cmd(drone).expect("name");
    let deadline = Instant::now() + Duration::from_secs(30);
    let retry = |f: &mut dyn FnMut() -> bool| {
        while !f() {
            assert!(
                Instant::now() < deadline,
                "the world's channels did not appear"
            );
            std::thread::sleep(Duration::from_millis(5));
        }
    };
    let mut sense_svc = None;
    retry(&mut || {
        sense_svc = node
            .service_builder(&sense_name)
            .publish_subscribe::<SenseFrame>()
            .open()
            .ok();
        sense_svc.is_some()
    });
    let sense = sense_svc
        .unwrap()
        .subscriber_builder()
        .create()
        .expect("sense");
    // The world's wake-up per tick for this drone.
    let tick_name = protocol::tick(drone).expect("name");
    let mut sense_ev = None;
    retry(&mut || {
        sense_ev = node.service_builder(&tick_name).event().open().ok();
        sense_ev.is_some()
    });
    let listener = sense_ev
        .unwrap()
        .listener_builder()
        .create()
        .expect("listener");
    let mut cmd_svc = None;
    retry(&mut || {
        cmd_svc = node
            .service_builder(&cmd_name)
            .publish_subscribe::<Command>()
            .open()
            .ok();
        cmd_svc.is_some()
    });
    let cmd = cmd_svc.unwrap().publisher_builder().create().expect("cmd");
    let wake_name = protocol::wake(drone).expect("name");
    let mut wake_ev = None;
    retry(&mut || {
        wake_ev = node.service_builder(&wake_name).event().open().ok();
        wake_ev.is_some()
    });
    let notifier = wake_ev
        .unwrap()
        .notifier_builder()
        .default_event_id(EventId::new(drone as usize))
        .create()
        .expect("notifier");
    // The world waits for every agent to subscribe its own map before tick 0.
    let map_name = protocol::map(drone).expect("name");
    let mut map_svc = None;
    retry(&mut || {
        map_svc = node
            .service_builder(&map_name)
            .publish_subscribe::<[u8]>()
            .open()
            .ok();
        map_svc.is_some()
    });
    let _map = map_svc.unwrap().subscriber_builder().create().expect("map");
    let hello = || {
        let _ = cmd.send_copy(Command::hello(drone, token));
        let _ = notifier.notify();
    };
    hello();

    let silent_after: Option<u64> = mode
        .strip_prefix("silent-after:")
        .and_then(|n| n.parse().ok());
    let late_ms: Option<u64> = mode.strip_prefix("late:").and_then(|n| n.parse().ok());
    let mut last_frame = Instant::now();
    loop {
        let mut latest = None;
        while let Ok(Some(s)) = sense.receive() {
            latest = Some(*s.payload());
        }
        if let Some(frame) = latest {
            last_frame = Instant::now();
            if frame.flags & FRAME_STOP != 0 {
                return;
            }
            let tick = frame.tick;
            let mut c = Command {
                token,
                ..Command::zero(drone, tick)
            };
            let answer = match mode.as_str() {
                "hang" => false,
                "nan" => {
                    c.velocity_mps = [f64::NAN, 0.0, 0.0];
                    true
                }
                "inf" => {
                    c.velocity_mps = [f64::INFINITY, 0.0, f64::NEG_INFINITY];
                    true
                }
                "huge" => {
                    c.velocity_mps = [1e300, 1e300, 0.0];
                    true
                }
                "other-drone" => {
                    c.drone = drone + 1;
                    true
                }
                "wrong-tick" => {
                    c.tick = tick + 1000;
                    true
                }
                "flood" => {
                    for k in 0..200u64 {
                        let _ = cmd.send_copy(Command {
                            token,
                            ..Command::zero(drone, tick + 1 + k)
                        });
                        let _ = notifier.notify();
                    }
                    true
                }
                _ => silent_after.is_none_or(|n| tick < n),
            };
            if let Some(ms) = late_ms {
                std::thread::sleep(Duration::from_millis(ms));
            }
            if answer {
                let _ = cmd.send_copy(c);
                let _ = notifier.notify();
            }
            continue;
        }
        if last_frame.elapsed() > Duration::from_secs(60) {
            return;
        }
        // Idle (not admitted yet, or a restarted world): announce ourselves again.
        if last_frame.elapsed() > Duration::from_millis(100) {
            hello();
        }
        let _ = listener.timed_wait(|_| {}, Duration::from_millis(100));
    }
}
