//! Zenoh's own round trip between two hosts, the floor of the remote link's tick
//! (docs/performance.md, "Agents on another host"; `tests/remote_bench.sh` runs it in the same
//! two namespaces as the link). The pong side echoes every ping; the ping side sends one
//! `--size`-byte message at a time and prints the round trip's percentiles. The sessions are
//! configured as the link's are: peers, no scouting, one listens and one connects.
//!
//! ```sh
//! zenoh_rtt pong --listen tcp/10.77.0.1:17499            # host A
//! zenoh_rtt ping --connect tcp/10.77.0.1:17499 --count 2000 --size 1200   # host B
//! ```
use std::time::{Duration, Instant};

use zenoh::Wait;

const PING: &str = "swarm/rtt/ping";
const PONG: &str = "swarm/rtt/pong";

fn arg(args: &[String], flag: &str) -> Option<String> {
    args.iter()
        .position(|a| a == flag)
        .and_then(|i| args.get(i + 1).cloned())
}

fn config(args: &[String]) -> anyhow::Result<zenoh::Config> {
    let mut c = zenoh::Config::default();
    let set = |c: &mut zenoh::Config, k: &str, v: &str| {
        c.insert_json5(k, v)
            .map_err(|e| anyhow::anyhow!("set {k} = {v}: {e}"))
    };
    set(&mut c, "mode", r#""peer""#)?;
    set(&mut c, "scouting/multicast/enabled", "false")?;
    set(&mut c, "scouting/gossip/enabled", "false")?;
    match (arg(args, "--listen"), arg(args, "--connect")) {
        (Some(ep), None) => {
            set(&mut c, "listen/endpoints", &format!(r#"["{ep}"]"#))?;
            set(&mut c, "connect/endpoints", "[]")?;
        }
        (None, Some(ep)) => {
            set(&mut c, "listen/endpoints", "[]")?;
            set(&mut c, "connect/endpoints", &format!(r#"["{ep}"]"#))?;
        }
        _ => anyhow::bail!("give --listen EP or --connect EP (tcp/HOST:PORT)"),
    }
    Ok(c)
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let session = zenoh::open(config(&args)?)
        .wait()
        .map_err(|e| anyhow::anyhow!("open the session: {e}"))?;
    let zerr = |what: &str| {
        let what = what.to_string();
        move |e: zenoh::Error| anyhow::anyhow!("{what}: {e}")
    };
    match args.first().map(String::as_str) {
        Some("pong") => {
            let publisher = session
                .declare_publisher(PONG)
                .wait()
                .map_err(zerr("declare the pong publisher"))?;
            let _echo = session
                .declare_subscriber(PING)
                .callback(move |sample| {
                    let _ = publisher.put(sample.payload().clone()).wait();
                })
                .wait()
                .map_err(zerr("subscribe to pings"))?;
            loop {
                std::thread::sleep(Duration::from_secs(3600));
            }
        }
        Some("ping") => {
            let count: usize = arg(&args, "--count").map_or(Ok(2000), |v| v.parse())?;
            let size: usize = arg(&args, "--size").map_or(Ok(1200), |v| v.parse())?;
            let publisher = session
                .declare_publisher(PING)
                .wait()
                .map_err(zerr("declare the ping publisher"))?;
            let pongs = session
                .declare_subscriber(PONG)
                .wait()
                .map_err(zerr("subscribe to pongs"))?;
            let payload = vec![0u8; size];
            // Until the pong side answers (its subscriber may come up after this one).
            let deadline = Instant::now() + Duration::from_secs(30);
            loop {
                publisher
                    .put(payload.clone())
                    .wait()
                    .map_err(zerr("ping"))?;
                if pongs
                    .recv_timeout(Duration::from_millis(100))
                    .ok()
                    .flatten()
                    .is_some()
                {
                    break;
                }
                anyhow::ensure!(Instant::now() < deadline, "no pong within 30 s");
            }
            let mut rtts_us = Vec::with_capacity(count);
            for _ in 0..count {
                let t0 = Instant::now();
                publisher
                    .put(payload.clone())
                    .wait()
                    .map_err(zerr("ping"))?;
                pongs.recv().map_err(zerr("pong"))?;
                rtts_us.push(t0.elapsed().as_secs_f64() * 1e6);
            }
            rtts_us.sort_by(f64::total_cmp);
            let at = |q: f64| rtts_us[((rtts_us.len() - 1) as f64 * q) as usize];
            println!(
                "zenoh round trip, {size} B, {count} pings: p50 {:.0} us, p90 {:.0} us, p99 {:.0} us, max {:.0} us",
                at(0.5),
                at(0.9),
                at(0.99),
                at(1.0)
            );
            Ok(())
        }
        _ => anyhow::bail!(
            "usage: zenoh_rtt pong --listen EP | ping --connect EP [--count N] [--size B]"
        ),
    }
}
