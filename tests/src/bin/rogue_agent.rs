//! A rogue process that tries to break isolation: it opens another drone's `sense` channel
//! to read its frames and that drone's `cmd` channel to publish commands in its name. Both
//! must be refused by iceoryx2 (one slot per channel, already held by the rightful agent).
//! Prints one JSON line `{"sense": "...", "cmd": "...", "sense_refused": bool, "cmd_refused": bool}`.
use iceoryx2::prelude::*;
use swarm_world::protocol::{self, Command, SenseFrame};

fn main() {
    let mut args = std::env::args().skip(1);
    let (run_id, drone) = match (args.next(), args.next().and_then(|d| d.parse::<u32>().ok())) {
        (Some(r), Some(d)) => (r, d),
        _ => {
            eprintln!("usage: rogue-agent RUN_ID DRONE");
            std::process::exit(2);
        }
    };
    let config = protocol::run_config(&run_id).expect("valid run id");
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
    let text = |r: &Result<String, String>| match r {
        Ok(s) | Err(s) => s.replace('"', "'"),
    };
    println!(
        "{{\"sense\": \"{}\", \"cmd\": \"{}\", \"sense_refused\": {}, \"cmd_refused\": {}}}",
        text(&sense),
        text(&cmd),
        sense.is_err(),
        cmd.is_err()
    );
}
