//! Every key of `metrics.json`, defined once: its unit and meaning, in the order the
//! report's metrics table shows them (outcome, safety, agent and command health, the
//! safety monitor, then bookkeeping). The report's table and `docs/metrics.md` are made
//! from [`METRICS`]; tests check that it names every key [`super::Metrics`] writes and
//! that the doc is the table's current text.

/// One key of `metrics.json` (a nested key is written `table.key`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MetricDef {
    /// The JSON key.
    pub key: &'static str,
    /// Its unit (`count`, `m`, `s`, `µs`, `ratio`; `—` for text and tables).
    pub unit: &'static str,
    /// What it means.
    pub doc: &'static str,
}

const fn def(key: &'static str, unit: &'static str, doc: &'static str) -> MetricDef {
    MetricDef { key, unit, doc }
}

/// The definitions, in table order.
pub const METRICS: &[MetricDef] = &[
    def(
        "outcome",
        "—",
        "completed, or agents_lost: an agent was lost for a reason the fault plan did not inject (swarm run exits 4 unless --allow-lost-agents)",
    ),
    def(
        "agents_failed",
        "—",
        "the agents lost without an injected fault: drone, tick and the world's reason",
    ),
    def("drones", "count", "drones in the run"),
    def("ticks", "count", "ticks flown"),
    def("arrived", "count", "drones that reached the goal region"),
    def(
        "crashed",
        "count",
        "drones whose body touched an obstacle or another drone's (run.on_contact = crash): stopped there, never arrived",
    ),
    def(
        "crashed_into_obstacle",
        "count",
        "drones crashed into an obstacle",
    ),
    def(
        "crashed_into_drone",
        "count",
        "drones crashed into another drone (a contact of two flying drones crashes both)",
    ),
    def(
        "crashes",
        "—",
        "every crash: tick, drone, hit ({\"obstacle\": k} or {\"drone\": id}) and where it stopped (position_m, m)",
    ),
    def("makespan_s", "s", "simulated time of the last arrival (null if none arrived)"),
    def(
        "path_length_ratio",
        "ratio",
        "mean flown path / straight start–goal distance (arrived drones)",
    ),
    def(
        "planned_length_ratio",
        "ratio",
        "mean flown path / the path planned at the first command (arrived drones)",
    ),
    def(
        "collisions_drone_drone",
        "count",
        "drone–drone separation losses (pair closer than r_min; once per episode)",
    ),
    def(
        "collisions_drone_obstacle",
        "count",
        "drone–obstacle separation losses (once per episode)",
    ),
    def(
        "collisions_drone_arena",
        "count",
        "drones held at a wall, the ground or the ceiling (once per episode)",
    ),
    def(
        "min_separation_m",
        "m",
        "smallest centre distance between two airborne drones (null: never two)",
    ),
    def(
        "min_obstacle_clearance_m",
        "m",
        "smallest drone–obstacle clearance (null: no obstacles)",
    ),
    def(
        "r_min_m",
        "m",
        "the scenario's r_min: a drone–drone or drone–obstacle distance below it is a separation loss",
    ),
    def("lost_agents", "count", "agents declared lost"),
    def(
        "deadline_misses",
        "count",
        "flying drones without a command at a tick",
    ),
    def(
        "deadline_misses_by_drone",
        "count",
        "deadline misses per drone (drone → count; only drones with any)",
    ),
    def(
        "rejected_commands",
        "count",
        "commands not applied as sent (dropped, clamped or stale)",
    ),
    def("stale_commands", "count", "commands for another tick (never applied)"),
    def(
        "rejected_by_drone",
        "count",
        "rejected commands per drone (drone → count; only drones with any)",
    ),
    def(
        "infeasible_commands",
        "count",
        "commands whose avoidance problem was infeasible",
    ),
    def("slack_commands", "count", "commands that needed slack (VR-ORCA)"),
    def("solver_failures", "count", "commands after a solver failure"),
    def(
        "no_path_commands",
        "count",
        "commands whose planner found no path within max_bends",
    ),
    def(
        "path_bends",
        "count",
        "bends the commands reported (k-bend paths: S1 … Sk; 0 = straight or no path)",
    ),
    def(
        "faults",
        "—",
        "every injected fault and what the world detected (lost, restored, resumed, intruders), in tick order",
    ),
    def(
        "restarts",
        "count",
        "lost drones whose agent came back (restarted or continued) and flew again",
    ),
    def("world_restarts", "count", "world restarts from a checkpoint"),
    def(
        "intruders",
        "count",
        "foreign participants refused on the run's channels (each once)",
    ),
    def(
        "condition_violations",
        "count",
        "pair-ticks violating the paper's visibility conditions (Section VI)",
    ),
    def(
        "condition_violation_ticks",
        "count",
        "ticks with at least one violating pair",
    ),
    def(
        "condition_violation_pairs",
        "count",
        "distinct pairs that ever violated the conditions",
    ),
    def(
        "max_condition_violations_per_tick",
        "count",
        "most violating pairs at one tick",
    ),
    def(
        "separation_losses_with_violation",
        "count",
        "separation losses whose pair violated the conditions within the monitor window",
    ),
    def(
        "separation_losses_without_violation",
        "count",
        "separation losses whose pair held the conditions throughout the window",
    ),
    def("monitor_window_ticks", "count", "the monitor's window W, ticks"),
    def(
        "loss_classes",
        "count",
        "separation losses per class of their legs at onset (sums to collisions_drone_drone; docs/results.md)",
    ),
    def(
        "loss_depth",
        "—",
        "how deep and long the losses went (pair-ticks, longest episode, ticks below fractions of r_min)",
    ),
    def(
        "loss_records",
        "—",
        "every separation loss with its monitor state and class",
    ),
    def(
        "clearance_conditions",
        "—",
        "the conditions checked at the clearance (r_min plus margin): violations and losses with one",
    ),
    def(
        "tightened_conditions",
        "—",
        "tightened k-bend condition (each drone of a close pair sees the other's next two bends): pair-ticks violating it, and losses with / without a violation in the 2 s before",
    ),
    def(
        "intention",
        "—",
        "intention consistency: angle (deg) and speed error (m/s) between the assumed and the flown velocity of neighbours (null: never a pair in range)",
    ),
    def(
        "latency_us",
        "µs",
        "latency percentiles per stage (absent when not profiled)",
    ),
    def(
        "latency_per_drone_us",
        "µs",
        "per-drone compute p50/p99 and round-trip p99",
    ),
    def(
        "realtime_priorities",
        "—",
        "realtime runs: the pacing thread's sched_fifo, cpu_affinity and mlockall, each applied or refused (reason)",
    ),
    def(
        "isolation",
        "—",
        "multi-process runs: the agent sandbox's mode and each layer's state (as in run.json)",
    ),
    def(
        "digest",
        "hex",
        "digest over every tick's positions (determinism check)",
    ),
    def(
        "provenance.code.version",
        "—",
        "crate version of the swarm binary that flew the run",
    ),
    def(
        "provenance.code.commit",
        "—",
        "git commit the binary was built from (unknown: no .git)",
    ),
    def(
        "provenance.code.dirty",
        "—",
        "uncommitted changes in the tree at build time",
    ),
    def("provenance.command", "—", "the exact command line"),
    def("provenance.scenario", "—", "scenario name"),
    def(
        "provenance.scenario_sha256",
        "—",
        "SHA-256 of the resolved scenario (every override applied)",
    ),
    def(
        "provenance.policy",
        "—",
        "what flew: the policy, a user agent's name, or each part of a mixed swarm with its drones (`mine (0-7) + orca-alpha (8-15)`)",
    ),
    def(
        "provenance.policy_params",
        "—",
        "the scenario's [policy.params] (every agent's map holds them)",
    ),
    def(
        "provenance.policy_params_sha256",
        "hex",
        "SHA-256 of policy_params as compact JSON with sorted keys",
    ),
    def("provenance.seed", "—", "seed of every random draw"),
    def(
        "provenance.agents",
        "—",
        "each user agent: name, drones, cmd, exe (resolved through PATH) and exe_sha256, files (what the command names, with sha256), sdk (name, version, and for the Rust SDK the commit and the user's crate with its git commit and dirty flag) as the agent announced it; empty without user agents",
    ),
    def(
        "provenance.binary",
        "—",
        "a user's binary built on the Rust SDK that flew the run: program, exe, exe_sha256, sdk_version, crate (name, version, dir, commit, dirty; with swarm_cli::main_for); absent for swarm",
    ),
];

/// The definition of `key` (a flattened key such as `loss_classes.crossing` or
/// `rejected_by_drone.3` gets its table's), if any.
pub fn find(key: &str) -> Option<&'static MetricDef> {
    METRICS.iter().find(|d| d.key == key).or_else(|| {
        METRICS
            .iter()
            .filter(|d| key.starts_with(d.key) && key.as_bytes().get(d.key.len()) == Some(&b'.'))
            .max_by_key(|d| d.key.len())
    })
}

/// `key`'s place in the table (keys without a definition go last).
pub fn rank(key: &str) -> usize {
    find(key)
        .and_then(|d| METRICS.iter().position(|m| m.key == d.key))
        .unwrap_or(METRICS.len())
}

/// `docs/metrics.md`: the definitions as a Markdown table.
pub fn markdown() -> String {
    let mut out = String::from(
        "# metrics.json\n\nEvery key a run's `metrics.json` holds, in the order the report shows \
them. Generated from `orchestrator/runtime/src/metrics/defs.rs` (a test fails when this file \
differs: regenerate with `SWARM_WRITE_METRICS_DOC=1 cargo test -p swarm-runtime metrics_doc`).\n\n\
| key | unit | meaning |\n|---|---|---|\n",
    );
    for d in METRICS {
        out.push_str(&format!("| `{}` | {} | {} |\n", d.key, d.unit, d.doc));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nested_keys_find_their_table_and_unknown_keys_go_last() {
        assert_eq!(
            find("loss_classes.crossing").map(|d| d.key),
            Some("loss_classes")
        );
        assert_eq!(
            find("rejected_by_drone.3").map(|d| d.key),
            Some("rejected_by_drone")
        );
        assert_eq!(
            find("provenance.code.commit").map(|d| d.key),
            Some("provenance.code.commit")
        );
        assert_eq!(find("drones_x"), None);
        assert_eq!(rank("outcome"), 0);
        assert_eq!(rank("no_such_key"), METRICS.len());
        assert!(rank("ticks") < rank("digest"));
    }

    #[test]
    fn every_key_is_defined_once() {
        for (i, d) in METRICS.iter().enumerate() {
            assert!(
                METRICS[..i].iter().all(|e| e.key != d.key),
                "{} twice",
                d.key
            );
            assert!(!d.doc.is_empty() && !d.unit.is_empty(), "{}", d.key);
        }
    }

    #[test]
    fn the_table_names_every_key_metrics_json_holds_and_no_other() {
        let scenario = swarm_world::scenario::builtin_default();
        let metrics = super::super::Metrics {
            provenance: Some(crate::provenance::Provenance::of(&scenario)),
            isolation: Some(crate::sandbox::IsolationReport::uniform(
                crate::sandbox::Isolation::Best,
                crate::sandbox::LayerState::Applied,
                vec![],
            )),
            realtime_priorities: [("mlockall".to_string(), "applied".to_string())].into(),
            ..Default::default()
        };
        let json = serde_json::to_value(&metrics).expect("serialises");
        let keys: Vec<&String> = json.as_object().expect("an object").keys().collect();
        for k in &keys {
            let nested = format!("{k}.");
            assert!(
                find(k).is_some() || METRICS.iter().any(|d| d.key.starts_with(&nested)),
                "metrics.json key `{k}` has no MetricDef"
            );
        }
        for d in METRICS {
            let top = d.key.split('.').next().expect("a key");
            assert!(
                keys.iter().any(|k| *k == top),
                "MetricDef `{}` names no key of metrics.json",
                d.key
            );
        }
    }

    #[test]
    fn metrics_doc_is_the_table() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/metrics.md");
        if std::env::var_os("SWARM_WRITE_METRICS_DOC").is_some() {
            std::fs::write(path, markdown()).expect("write docs/metrics.md");
        }
        let doc = std::fs::read_to_string(path).expect("docs/metrics.md");
        assert!(
            doc == markdown(),
            "docs/metrics.md differs from metrics/defs.rs: regenerate it with \
             SWARM_WRITE_METRICS_DOC=1 cargo test -p swarm-runtime metrics_doc"
        );
    }
}
