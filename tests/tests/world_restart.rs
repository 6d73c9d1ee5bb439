//! A world restart is transparent (docs/faults.md, *Checkpoints and world restart*): for
//! each combination of scheduled agent faults, the run with a `kill-world` shortly after has
//! the same digest, the same per-tick positions and statuses, the same losses and arrivals,
//! and every event of the run without it (the restart's own events aside). The scenario is
//! the long wall (`common::long_wall_scenario`), where a drone held in place by a wrong restart shows at once.
use crate::common;

use std::path::Path;
use std::process::Stdio;
use std::time::Duration;

use common::*;
use serde_json::Value;
use swarm_world::protocol::{Event, FaultKind, TickRecord};

const AGENTS: &str = "8";
const MAX_TICKS: u64 = 150;

/// Runs `swarm run` on the long wall with `faults`, bounded; metrics and the recorded ticks.
fn run(dir: &Path, name: &str, faults: &[String], land: bool) -> (Value, Vec<TickRecord>) {
    let sc = long_wall_scenario(dir, MAX_TICKS);
    if land {
        let text = std::fs::read_to_string(&sc).unwrap();
        std::fs::write(&sc, format!("{text}on_agent_loss = \"land\"\n")).unwrap();
    }
    run_scenario(&sc, &dir.join(name), AGENTS, faults)
}

/// Runs `swarm run SCENARIO --agents AGENTS` with `faults` into `out`, bounded; metrics and
/// the recorded ticks.
fn run_scenario(
    sc: &Path,
    out: &Path,
    agents: &str,
    faults: &[String],
) -> (Value, Vec<TickRecord>) {
    let mut cmd = swarm();
    cmd.arg("run")
        .arg(sc)
        .args(["--agents", agents, "--quiet", "--no-report", "--out"])
        .arg(out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    for f in faults {
        cmd.args(["--fault", f]);
    }
    let output = wait_bounded(cmd.spawn().unwrap(), Duration::from_secs(180), "swarm run");
    assert!(
        output.status.success(),
        "swarm run {faults:?} failed: {}\n{}",
        String::from_utf8_lossy(&output.stderr),
        logs_of(out)
    );
    let rec = swarm_runtime::record::read_recording(&out.join("recording.mcap")).unwrap();
    assert_nothing_left(out);
    (read_json(&out.join("metrics.json")), rec.ticks)
}

/// The events of a tick that are not the world restart's own, in a canonical order (the
/// orchestrator appends the faults it injected after the world's events).
fn events(r: &TickRecord) -> Vec<String> {
    let mut v: Vec<String> = r
        .events
        .iter()
        .filter(|e| match e {
            Event::WorldResumed { .. } => false,
            Event::FaultInjected { fault, .. } => *fault != FaultKind::KillWorld,
            _ => true,
        })
        .map(|e| match e {
            // Pids and process ids in details differ between two runs.
            Event::FaultInjected { fault, drone, .. } => format!("fault {fault} {drone}"),
            Event::AgentRestored { drone, .. } => format!("restored {drone}"),
            e => format!("{e:?}"),
        })
        .collect();
    v.sort();
    v
}

/// Flies `faults` with and without `kill-world@W` for each W of `world_kills`; the two
/// runs must be the same flight with the same events.
fn transparent(name: &str, faults: &[&str], world_kills: &[u64]) {
    transparent_with(name, faults, world_kills, false)
}

fn transparent_with(name: &str, faults: &[&str], world_kills: &[u64], land: bool) {
    let tmp = tempfile::tempdir().unwrap();
    let base: Vec<String> = faults.iter().map(|s| s.to_string()).collect();
    let mut killed = base.clone();
    killed.extend(world_kills.iter().map(|w| format!("kill-world@{w}")));
    let without = run(tmp.path(), "base", &base, land);
    let with = run(tmp.path(), "killed", &killed, land);
    same_flight(name, &without, &with, world_kills.len());
}

/// The run with `world_restarts` world kills (`with`) flew as the run without them: the
/// same ticks, positions, statuses and events (the restart's own aside), digest, losses,
/// arrivals and restarts.
fn same_flight(
    name: &str,
    (m0, t0): &(Value, Vec<TickRecord>),
    (m1, t1): &(Value, Vec<TickRecord>),
    world_restarts: usize,
) {
    assert_eq!(
        m1["world_restarts"], world_restarts,
        "{name}: world restarted"
    );
    assert!(
        m0["lost_agents"].as_u64() > Some(0),
        "{name}: the faults hit"
    );
    assert_eq!(
        t0.len(),
        t1.len(),
        "{name}: same ticks; faults without the world kill: {}\nwith: {}",
        m0["faults"],
        m1["faults"]
    );
    for (a, b) in t0.iter().zip(t1) {
        assert_eq!(a.tick, b.tick, "{name}: tick order");
        for (i, (da, db)) in a.drones.iter().zip(&b.drones).enumerate() {
            assert_eq!(
                (da.position_m, da.status),
                (db.position_m, db.status),
                "{name}: drone {i} at tick {}",
                a.tick
            );
        }
        assert_eq!(events(a), events(b), "{name}: events of tick {}", a.tick);
    }
    for k in ["digest", "ticks", "arrived", "lost_agents", "restarts"] {
        assert_eq!(m0[k], m1[k], "{name}: {k}");
    }
}

#[test]
fn world_restart_after_an_agent_kill_is_transparent() {
    let _shared = common::run_shared();
    // Drone 3 is lost at tick 61; the world dies after tick 70 and resumes from its
    // checkpoint of tick 50, where drone 3 still flew.
    transparent("kill", &["kill:3@60"], &[70]);
}

#[test]
fn world_restart_at_the_kill_and_on_a_checkpoint_tick_is_transparent() {
    let _shared = common::run_shared();
    // Killed at the same barrier as the world: its agent is gone when the world resumes (at
    // tick 100, a checkpoint tick), and it must be lost in tick 100 as without the restart.
    transparent("kill at kill-world", &["kill:3@99", "kill:5@40"], &[99]);
}

#[test]
fn world_restart_during_a_stall_is_transparent() {
    let _shared = common::run_shared();
    // Lost while stopped (tick 56), continued after the world's restart (tick 86).
    transparent("stall", &["stall:2@55+30"], &[65]);
}

#[test]
fn world_restart_among_random_kills_is_transparent() {
    let _shared = common::run_shared();
    transparent("random-kill", &["random-kill:0.004"], &[60, 110]);
}

#[test]
fn world_restart_after_an_agent_restart_is_transparent() {
    let _shared = common::run_shared();
    // With on_agent_loss = "land" the restarted drone is not re-admitted, so the run without
    // the world kill is reproducible (a re-admission's tick depends on timing): the restart
    // (killing the live agent), the landing and the idle new agent span the world restart.
    transparent_with("restart", &["restart:4@55", "kill:1@30"], &[62], true);
}

/// Every combination: `on_agent_loss` in {hover, drift, land} × the agent's
/// fault in {kill, kill + restart, stall + continue}, each flown with and without a
/// `kill-world` between the agent's fault (after tick 30) and its restart or continue (after
/// tick 60). Cheap: the fault tests' four drones (`tests/data/faults.toml`, checkpoints
/// every 25 ticks, so the world resumes from tick 25 caught up to 45), one run pair per case
/// (a stall costs the loss timeout).
mod every_combination {
    use super::*;

    /// The world dies between the agent's fault and its restart (or continue).
    const WORLD_KILL: &str = "kill-world@45";

    /// `restored`: drones re-admitted (a landed drone never is).
    fn case(loss: &str, faults: &[&str], restored: u64) {
        let _shared = common::run_shared();
        let tmp = tempfile::tempdir().unwrap();
        let extra = format!("on_agent_loss = \"{loss}\"\n");
        // A loss timeout of 3 s, not 0.5: on a loaded machine a live agent can be slower
        // than 0.5 s once, be declared lost and change one run of the pair.
        let toml = FAULTS_SCENARIO.replace("loss_timeout_s = 0.5", "loss_timeout_s = 3.0");
        assert_ne!(toml, FAULTS_SCENARIO);
        let sc = write_scenario(tmp.path(), "faults.toml", &toml, &extra);
        let base: Vec<String> = faults.iter().map(|f| f.to_string()).collect();
        let killed = [&base[..], &[WORLD_KILL.to_string()]].concat();
        let without = run_scenario(&sc, &tmp.path().join("without"), "4", &base);
        let with = run_scenario(&sc, &tmp.path().join("with"), "4", &killed);
        let name = format!("{loss} {faults:?}");
        same_flight(&name, &without, &with, 1);
        assert_eq!(without.0["restarts"], restored, "{name}: re-admitted");
    }

    macro_rules! cases {
        ($($name:ident: $loss:literal, $faults:expr, $restored:literal;)*) => {
            $(
                #[test]
                fn $name() {
                    case($loss, $faults, $restored);
                }
            )*
        };
    }

    cases! {
        hover_kill: "hover", &["kill:1@30"], 0;
        hover_kill_restart: "hover", &["kill:1@30", "restart:1@60"], 1;
        hover_stall: "hover", &["stall:1@30+30"], 1;
        drift_kill: "drift", &["kill:1@30"], 0;
        drift_kill_restart: "drift", &["kill:1@30", "restart:1@60"], 1;
        drift_stall: "drift", &["stall:1@30+30"], 1;
        land_kill: "land", &["kill:1@30"], 0;
        land_kill_restart: "land", &["kill:1@30", "restart:1@60"], 0;
        land_stall: "land", &["stall:1@30+30"], 0;
    }
}
