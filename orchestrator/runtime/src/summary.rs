//! The short summary `swarm run` prints.
use crate::metrics::applies::{or_na, Evidence, PaperFigure};
use crate::run::RunOutcome;

/// One paragraph a person reads after a run.
pub fn text(o: &RunOutcome, policy: &str, mode: &str, r_min_m: f64, dt_s: f64) -> String {
    let m = &o.metrics;
    let sep = m
        .min_separation_m
        .map_or("n/a".to_string(), |v| format!("{v:.3} m"));
    let clear = m
        .min_obstacle_clearance_m
        .map_or("n/a".to_string(), |v| format!("{v:.3} m"));
    let injected = m
        .faults
        .iter()
        .filter(|f| f.event == crate::metrics::FaultLogEvent::FaultInjected)
        .count();
    let faults = if injected == 0
        && m.restarts == 0
        && m.world_restarts == 0
        && m.deadline_misses == 0
    {
        String::new()
    } else {
        let by_drone: Vec<String> = m
            .deadline_misses_by_drone
            .iter()
            .map(|(d, n)| format!("{d}: {n}"))
            .collect();
        format!(
            "faults injected {}, agent restarts {}, world restarts {}, deadline misses {} (by drone: {})\n",
            injected,
            m.restarts,
            m.world_restarts,
            m.deadline_misses,
            if by_drone.is_empty() { "none".to_string() } else { by_drone.join(", ") },
        )
    };
    let losses = if m.collisions_drone_drone == 0 {
        String::new()
    } else {
        let d = &m.monitor.loss_depth;
        format!(
            "{} (classes: docs/results.md); {} pair-ticks below r_min, {} episodes below 0.7 r_min\n",
            m.monitor.loss_classes.sentence(),
            d.pair_ticks,
            d.below_0_7_r_min,
        )
    };
    let priorities = if m.realtime_priorities.is_empty() {
        String::new()
    } else {
        let each: Vec<String> = m
            .realtime_priorities
            .iter()
            .map(|(k, v)| format!("{k} {v}"))
            .collect();
        format!("realtime priorities of the world: {}\n", each.join(", "))
    };
    let failed = if m.agents_failed.is_empty() {
        String::new()
    } else {
        let each: Vec<String> = m.agents_failed.iter().map(|f| format!("  {f}\n")).collect();
        format!(
            "outcome {}: {} agent(s) lost without an injected fault (their logs are named above)\n{}",
            m.outcome.name(),
            m.agents_failed.len(),
            each.concat()
        )
    };
    let user_code = m
        .provenance
        .as_ref()
        .map_or(String::new(), |p| p.agents.iter().map(agent_line).collect());
    let avoidance = avoidance_line(m, policy);
    let crashes = crash_line(m);
    let isolation = m
        .isolation
        .as_ref()
        .map_or(String::new(), |r| format!("{}\n", r.summary_line()));
    format!(
        "{drones} drones, policy {policy}, {mode}: {ticks} ticks ({sim:.1} s simulated) in {wall:.2} s wall\n\
         arrived {arrived}/{drones}, crashed {crashed}, separation losses drone-drone {dd}, drone-obstacle {dobs}, arena contacts {darena}, lost agents {lost}\n\
         {crashes}{losses}min separation {sep} (r_min {r_min_m:.2} m), min obstacle clearance {clear}, rejected commands {rej}\n\
         {avoidance}\n\
         {faults}{failed}{priorities}{user_code}{isolation}digest {digest}\n\
         run folder {dir}",
        drones = m.drones,
        ticks = m.ticks,
        sim = m.ticks as f64 * dt_s,
        wall = o.wall_s,
        arrived = m.arrived,
        crashed = m.crashed,
        dd = m.collisions_drone_drone,
        dobs = m.collisions_drone_obstacle,
        darena = m.collisions_drone_arena,
        lost = m.lost_agents,
        rej = m.rejected_commands,
        digest = m.digest,
        dir = o.dir.path.display(),
    )
}

/// `agent mine (drones 0-7): /usr/bin/python3.11 sha256 1a2b3c4d5e6f…, my.py sha256 …, sdk
/// python 0.1.0`: one user agent's code, hashes shortened (metrics.json has them whole).
fn agent_line(a: &crate::provenance::AgentCode) -> String {
    let short = |h: &str| format!("{}…", &h[..h.len().min(12)]);
    let mut parts = vec![match (&a.exe, &a.exe_sha256) {
        (Some(exe), Some(h)) => format!("{exe} sha256 {}", short(h)),
        _ => "executable not found".to_string(),
    }];
    for f in &a.files {
        let name = std::path::Path::new(&f.path)
            .file_name()
            .map_or(f.path.clone(), |n| n.to_string_lossy().into_owned());
        parts.push(format!("{name} sha256 {}", short(&f.sha256)));
    }
    match &a.sdk {
        Some(sdk) => {
            let krate = sdk.krate.as_ref().map_or(String::new(), |c| {
                let dirty = match c.dirty {
                    Some(true) => ", dirty",
                    Some(false) => "",
                    None => ", dirty unknown",
                };
                format!(
                    " (crate {} {}, {}{dirty})",
                    c.name,
                    c.version,
                    short(&c.commit)
                )
            });
            parts.push(format!("sdk {} {}{krate}", sdk.name, sdk.version));
        }
        None => parts.push("no sdk announced".into()),
    }
    format!(
        "agent {} (drones {}): {}\n",
        a.name,
        a.drones,
        parts.join(", ")
    )
}

/// `avoidance: infeasible commands N, commands with slack N`, each `n/a` where the policy does
/// not produce it (`metrics::applies`).
pub fn avoidance_line(m: &crate::metrics::Metrics, policy: &str) -> String {
    let evidence = Evidence::of(m);
    let infeasible = or_na(
        PaperFigure::Infeasible,
        policy,
        &evidence,
        m.infeasible_commands.to_string(),
    );
    let slack = or_na(
        PaperFigure::Slack,
        policy,
        &evidence,
        m.slack_commands.to_string(),
    );
    format!("avoidance: infeasible commands {infeasible}, commands with slack {slack}")
}

/// The crashes most worth a look (the first few, in tick order), as one line; empty without.
fn crash_line(m: &crate::metrics::Metrics) -> String {
    const SHOWN: usize = 6;
    if m.crashes.is_empty() {
        return String::new();
    }
    let each: Vec<String> = m
        .crashes
        .iter()
        .take(SHOWN)
        .map(|c| format!("drone {} into {} at tick {}", c.drone, c.hit, c.tick))
        .collect();
    let more = match m.crashes.len().saturating_sub(SHOWN) {
        0 => String::new(),
        n => format!(" and {n} more (metrics.json: crashes)"),
    };
    format!(
        "crashes ({} into obstacles, {} into drones; bodies of body_radius_m are solid, run.on_contact): {}{more}\n",
        m.crashed_into_obstacle,
        m.crashed_into_drone,
        each.join(", ")
    )
}

#[cfg(test)]
mod tests {
    use swarm_world::protocol::Collider;

    use super::*;
    use crate::metrics::CrashEntry;
    use crate::metrics::Metrics;

    #[test]
    fn the_avoidance_line_says_n_a_where_the_policy_produces_no_such_figure() {
        let m = Metrics {
            infeasible_commands: 12,
            ..Metrics::default()
        };
        assert_eq!(
            avoidance_line(&m, "orca-alpha"),
            "avoidance: infeasible commands 12, commands with slack n/a"
        );
        assert_eq!(
            avoidance_line(&Metrics::default(), "straight"),
            "avoidance: infeasible commands n/a, commands with slack n/a"
        );
        assert_eq!(
            avoidance_line(&Metrics::default(), "vr-orca"),
            "avoidance: infeasible commands 0, commands with slack 0"
        );
        // A user agent: a count it produced is shown, a 0 is n/a.
        assert_eq!(
            avoidance_line(&m, "my-agent"),
            "avoidance: infeasible commands 12, commands with slack n/a"
        );
    }

    #[test]
    fn the_crash_line_names_the_drones_what_they_hit_and_when() {
        let mut m = Metrics::default();
        assert_eq!(super::crash_line(&m), "");
        m.crashed_into_obstacle = 7;
        m.crashes = (0..7)
            .map(|d| CrashEntry {
                tick: 40 + d as u64,
                drone: d,
                hit: Collider::Obstacle(3),
                position_m: [1.0, 2.0, 3.0],
            })
            .collect();
        let line = super::crash_line(&m);
        assert!(
            line.starts_with("crashes (7 into obstacles, 0 into drones;"),
            "{line}"
        );
        assert!(
            line.contains("drone 0 into obstacle 3 at tick 40, drone 1 into"),
            "{line}"
        );
        assert!(
            line.contains("drone 5 into obstacle 3 at tick 45 and 1 more"),
            "{line}"
        );
        assert!(!line.contains("tick 46"), "{line}");
    }
}
