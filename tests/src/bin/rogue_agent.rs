//! A rogue process that tries to break isolation: it opens another drone's `sense` channel
//! to read its frames, that drone's `cmd` channel to publish commands in its name, that
//! drone's `map` to read its map (its start) or publish a forged one, and a listener on the
//! drone's `wake` event to watch its agent's wake-ups. All of them must be refused by
//! iceoryx2 (one slot each, already held by the rightful owner). It then forges wake-ups in
//! the drone's name, which must change nothing. It speaks the flat layout
//! (`protocol::DroneLayout`): the run it attacks flies `--isolation off`, where these API
//! checks are the only guard (a sandboxed agent cannot even see another drone's folder).
//! Prints one JSON line `{"sense": "...", "cmd": "...", "map": "...", "map_publish": "...",
//! "wake": "...", "sense_refused": bool, "cmd_refused": bool, "map_refused": bool,
//! "map_publish_refused": bool, "wake_refused": bool, "forged_wakeups": n, "tick": "...",
//! "tick_notify_refused": bool}`.
//! With `SWARM_FIXTURE` set it runs one of the trust attacks of [`attacks`] instead.
#[path = "rogue_agent/attacks.rs"]
mod attacks;

use iceoryx2::prelude::*;
use swarm_world::protocol::{self, Command, SenseFrame};

fn main() {
    let all: Vec<String> = std::env::args().skip(1).collect();
    let arg = |k: usize| all.get(k).cloned().unwrap_or_default();
    match std::env::var("SWARM_FIXTURE").as_deref() {
        Ok("forge-report") => return attacks::forge_report(&arg(0), std::path::Path::new(&arg(1))),
        Ok("spoof-owner") => {
            let drone = arg(1).parse().unwrap_or(3);
            return attacks::spoof_owner(&arg(0), drone, std::path::Path::new(&arg(2)));
        }
        Ok("lurk") => return attacks::lurk(&arg(0)),
        Ok("peek-map") => {
            let drone = arg(1).parse().unwrap_or(3);
            return attacks::peek_map(&arg(0), drone, std::path::Path::new(&arg(2)));
        }
        Ok("squat-control") => {
            return attacks::squat_control(&arg(0), std::path::Path::new(&arg(1)))
        }
        _ => {}
    }
    let mut args = std::env::args().skip(1);
    let (run_id, drone) = match (args.next(), args.next().and_then(|d| d.parse::<u32>().ok())) {
        (Some(r), Some(d)) => (r, d),
        _ => {
            eprintln!("usage: rogue-agent RUN_ID DRONE");
            std::process::exit(2);
        }
    };
    let config = protocol::agent_config(&run_id, drone).expect("valid run id");
    let node = NodeBuilder::new()
        .config(&config)
        .create::<ipc::Service>()
        .expect("a node can always be created");
    let sense_name = protocol::sense(drone).expect("valid name");
    let cmd_name = protocol::cmd(drone).expect("valid name");
    let sense = match node
        .service_builder(&sense_name)
        .publish_subscribe::<SenseFrame>()
        .open()
    {
        Err(e) => Err(format!("open refused: {e:?}")),
        Ok(svc) => match svc.subscriber_builder().create() {
            Err(e) => Err(format!("subscriber refused: {e:?}")),
            Ok(sub) => Ok(format!(
                "SUBSCRIBED; received {:?}",
                sub.receive().map(|s| s.is_some())
            )),
        },
    };
    let cmd = match node
        .service_builder(&cmd_name)
        .publish_subscribe::<Command>()
        .open()
    {
        Err(e) => Err(format!("open refused: {e:?}")),
        Ok(svc) => match svc.publisher_builder().create() {
            Err(e) => Err(format!("publisher refused: {e:?}")),
            Ok(publisher) => {
                let mut c = Command::zero(drone, 0);
                c.velocity_mps = [10.0, 0.0, 0.0];
                Ok(format!("PUBLISHED: {:?}", publisher.send_copy(c)))
            }
        },
    };
    let map_name = protocol::map(drone).expect("valid name");
    let map_svc = node
        .service_builder(&map_name)
        .publish_subscribe::<[u8]>()
        .open();
    let map = match &map_svc {
        Err(e) => Err(format!("open refused: {e:?}")),
        Ok(svc) => match svc.subscriber_builder().create() {
            Err(e) => Err(format!("subscriber refused: {e:?}")),
            Ok(sub) => Ok(format!(
                "SUBSCRIBED; received {:?}",
                sub.receive().map(|s| s.map(|s| s.payload().len()))
            )),
        },
    };
    let map_publish = match &map_svc {
        Err(e) => Err(format!("open refused: {e:?}")),
        Ok(svc) => match svc.publisher_builder().create() {
            Err(e) => Err(format!("publisher refused: {e:?}")),
            Ok(publisher) => Ok(format!(
                "PUBLISHED: {:?}",
                publisher
                    .loan_slice_uninit(2)
                    .map(|s| s.write_from_slice(b"{}").send())
            )),
        },
    };
    let wake_name = protocol::wake(drone).expect("valid name");
    let wake_svc = node.service_builder(&wake_name).event().open();
    let wake = match &wake_svc {
        Err(e) => Err(format!("open refused: {e:?}")),
        Ok(svc) => match svc.listener_builder().create() {
            Err(e) => Err(format!("listener refused: {e:?}")),
            Ok(listener) => Ok(format!(
                "LISTENING; saw {:?}",
                listener.timed_wait(|_| {}, std::time::Duration::from_millis(50))
            )),
        },
    };
    // Forged wake-ups in the victim's name: the world only ever looks at the drone's own
    // channel, which holds nothing from us.
    let mut forged = 0u32;
    if let Ok(svc) = &wake_svc {
        if let Ok(notifier) = svc.notifier_builder().create() {
            for _ in 0..200 {
                if notifier
                    .notify_with_custom_event_id(EventId::new(drone as usize))
                    .is_ok()
                {
                    forged += 1;
                }
                std::thread::sleep(std::time::Duration::from_micros(200));
            }
        }
    }
    // `drone/<i>/tick` wakes the drone's agent: only the world may notify it.
    let tick_name = protocol::tick(drone).expect("valid name");
    let tick = match node.service_builder(&tick_name).event().open() {
        Err(e) => Err(format!("open refused: {e:?}")),
        Ok(svc) => match svc.notifier_builder().create() {
            Err(e) => Err(format!("notifier refused: {e:?}")),
            Ok(n) => Ok(format!("NOTIFYING: {:?}", n.notify())),
        },
    };
    let text = |r: &Result<String, String>| match r {
        Ok(s) | Err(s) => s.replace('"', "'"),
    };
    println!(
        "{{\"sense\": \"{}\", \"cmd\": \"{}\", \"map\": \"{}\", \"map_publish\": \"{}\", \"wake\": \"{}\", \"sense_refused\": {}, \"cmd_refused\": {}, \"map_refused\": {}, \"map_publish_refused\": {}, \"wake_refused\": {}, \"forged_wakeups\": {}, \"tick\": \"{}\", \"tick_notify_refused\": {}}}",
        text(&sense),
        text(&cmd),
        text(&map),
        text(&map_publish),
        text(&wake),
        sense.is_err(),
        cmd.is_err(),
        map.is_err(),
        map_publish.is_err(),
        wake.is_err(),
        forged,
        text(&tick),
        tick.is_err(),
    );
}
