//! The short summary `swarm run` prints.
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
    let isolation = m
        .isolation
        .as_ref()
        .map_or(String::new(), |r| format!("{}\n", r.summary_line()));
    format!(
        "{drones} drones, policy {policy}, {mode}: {ticks} ticks ({sim:.1} s simulated) in {wall:.2} s wall\n\
         arrived {arrived}/{drones}, separation losses drone-drone {dd}, drone-obstacle {dobs}, arena contacts {darena}, lost agents {lost}\n\
         {losses}min separation {sep} (r_min {r_min_m:.2} m), min obstacle clearance {clear}, rejected commands {rej}\n\
         avoidance: infeasible commands {infeasible}, commands with slack {slack}\n\
         {faults}{failed}{priorities}{isolation}digest {digest}\n\
         run folder {dir}",
        drones = m.drones,
        ticks = m.ticks,
        sim = m.ticks as f64 * dt_s,
        wall = o.wall_s,
        arrived = m.arrived,
        dd = m.collisions_drone_drone,
        dobs = m.collisions_drone_obstacle,
        darena = m.collisions_drone_arena,
        lost = m.lost_agents,
        rej = m.rejected_commands,
        infeasible = m.infeasible_commands,
        slack = m.slack_commands,
        digest = m.digest,
        dir = o.dir.path.display(),
    )
}
