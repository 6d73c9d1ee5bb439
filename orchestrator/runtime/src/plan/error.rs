//! The run plan's errors: a bad spec ([`FaultError`], its reason a [`FaultProblem`]), an
//! unreadable `[[faults]]` section ([`FaultFileError`]), and every refusal of a `swarm run`'s
//! fault, mode and fixture arguments ([`PlanError`], exit 2). The messages are the
//! user's: each names the spec, flag or file and what to write instead.
use std::path::PathBuf;

use swarm_world::sensing::SENSOR_FAULT_GRAMMAR;

use super::{grammar, Fault};

/// A malformed fault spec.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("bad fault {spec:?}: {why}\n  grammar: {}", grammar())]
pub struct FaultError {
    pub spec: String,
    /// What is wrong.
    pub why: FaultProblem,
}

/// What is wrong with a fault spec (the text after `bad fault "SPEC": `).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FaultProblem {
    /// `kill:3` and the like.
    #[error("expected DRONE@TICK")]
    ExpectedDroneAtTick,
    /// A DRONE, TICK or TICKS that does not parse.
    #[error("{what} {text:?} is not a whole number")]
    NotWholeNumber {
        /// Which number (`DRONE`, `TICK`, `TICKS`).
        what: &'static str,
        /// As written.
        text: String,
    },
    /// A drone id the run does not have.
    #[error("drone {drone} does not exist (the run has {drones} drones)")]
    NoSuchDrone {
        /// The id.
        drone: u32,
        /// Drones of the run.
        drones: usize,
    },
    /// `random-kill:x`.
    #[error("RATE {text:?} is not a number")]
    RateNotNumber {
        /// As written.
        text: String,
    },
    /// `random-kill:2`.
    #[error("RATE must be a probability within 0..=1")]
    RateOutOfRange,
    /// `random-kill:0.1,again:3`.
    #[error("unknown option {option:?}")]
    UnknownOption {
        /// As written.
        option: String,
    },
    /// `restart-after:0`.
    #[error("restart-after must be at least 1 tick")]
    ZeroRestartAfter,
    /// A sensor fault the world's parser refuses (its message).
    #[error("{why} ({SENSOR_FAULT_GRAMMAR})")]
    Sensor {
        /// The world's reason.
        why: Box<swarm_world::sensing::SensorFaultError>,
    },
    /// No `NAME:` at all.
    #[error("unknown fault")]
    Unknown,
    /// `explode:1@2`.
    #[error("unknown fault kind {name:?}")]
    UnknownKind {
        /// As written.
        name: String,
    },
    /// `stall:1@3` or `stall:1@3+0`.
    #[error("stall needs DRONE@TICK+TICKS with TICKS >= 1")]
    StallNeedsTicks,
    /// `kill-world@60+2` (no unit), `+0s`, `+90s`.
    #[error(
        "the world's downtime {text:?} must be seconds in (0, {max}] with the unit, e.g. kill-world@60+2s",
        max = super::faults::MAX_WORLD_DOWN_S
    )]
    BadWorldDowntime {
        /// As written after the `+`.
        text: String,
    },
    /// `kill:1@3+2`.
    #[error("{name} takes DRONE@TICK (no +TICKS)")]
    NoTicksAllowed {
        /// `kill` or `restart`.
        name: String,
    },
}

/// The `[[faults]]` of a scenario file could not be read.
#[derive(Debug, thiserror::Error)]
pub enum FaultFileError {
    /// The file.
    #[error("{}: {error}", path.display())]
    Read {
        /// File.
        path: PathBuf,
        /// Cause.
        #[source]
        error: std::io::Error,
    },
    /// Its TOML (or a `[[faults]]` entry's keys).
    #[error("{}: {error}", path.display())]
    Syntax {
        /// File.
        path: PathBuf,
        /// Cause.
        #[source]
        error: toml::de::Error,
    },
}

/// A refused fault plan, tick mode or fixture agent of `swarm run` (exit 2, before any
/// process starts).
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// The scenario's `[[faults]]` could not be read.
    #[error(transparent)]
    File(#[from] FaultFileError),
    /// A bad `[sandbox]` table.
    #[error(transparent)]
    Sandbox(#[from] crate::sandbox::SandboxError),
    /// A bad `[[faults]]` spec of the scenario file.
    #[error("{}:{line}: [[faults]] spec: {error}", path.display())]
    ScenarioFault {
        /// Scenario file.
        path: PathBuf,
        /// 1-based line of its `[[faults]]` header.
        line: usize,
        /// The spec's error.
        #[source]
        error: FaultError,
    },
    /// A bad `--fault`.
    #[error("--fault: {0}")]
    CliFault(#[source] FaultError),
    /// `--hz` in lockstep.
    #[error("--hz applies only to --mode realtime")]
    HzWithoutRealtime,
    /// `--hz` out of range.
    #[error("--hz {hz}: give a rate in (0, 10000] Hz")]
    BadHz {
        /// As given.
        hz: f64,
    },
    /// `--mode realtime` without `--hz`.
    #[error("--mode realtime needs --hz H (ticks per second)")]
    RealtimeNeedsHz,
    /// `--mode realtime --in-process`.
    #[error("--mode realtime needs processes; drop --in-process")]
    RealtimeInProcess,
    /// A process fault with `--in-process`.
    #[error("{fault} is a process fault: it needs processes; drop --in-process (sensor faults work in both modes)")]
    ProcessFaultInProcess {
        /// The first such fault.
        fault: Fault,
    },
    /// `--agent-exe` without `=`.
    #[error("--agent-exe {spec:?}: expected DRONE=PATH")]
    AgentExeSyntax {
        /// As given.
        spec: String,
    },
    /// `--agent-exe x=PATH`.
    #[error("--agent-exe {spec:?}: DRONE is not a number")]
    AgentExeDrone {
        /// As given.
        spec: String,
    },
    /// A refused `--agent-cmd` or `[[agents]]` entry.
    #[error(transparent)]
    AgentCmd(#[from] super::AgentCmdError),
    /// `--agent-exe 9=PATH` in a smaller run.
    #[error("--agent-exe {spec:?}: the run has {drones} drones")]
    AgentExeNoSuchDrone {
        /// As given.
        spec: String,
        /// Drones of the run.
        drones: usize,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_bad_spec_gives_its_variant_and_message() {
        let cases: &[(&str, FaultProblem, &str)] = &[
            (
                "kill:1",
                FaultProblem::ExpectedDroneAtTick,
                "expected DRONE@TICK",
            ),
            (
                "kill:a@3",
                FaultProblem::NotWholeNumber {
                    what: "DRONE",
                    text: "a".into(),
                },
                "DRONE \"a\" is not a whole number",
            ),
            (
                "kill:9@3",
                FaultProblem::NoSuchDrone {
                    drone: 9,
                    drones: 4,
                },
                "drone 9 does not exist (the run has 4 drones)",
            ),
            (
                "random-kill:x",
                FaultProblem::RateNotNumber { text: "x".into() },
                "RATE \"x\" is not a number",
            ),
            (
                "random-kill:2",
                FaultProblem::RateOutOfRange,
                "RATE must be a probability within 0..=1",
            ),
            (
                "random-kill:0.1,again:3",
                FaultProblem::UnknownOption {
                    option: "again:3".into(),
                },
                "unknown option \"again:3\"",
            ),
            (
                "random-kill:0.1,restart-after:0",
                FaultProblem::ZeroRestartAfter,
                "restart-after must be at least 1 tick",
            ),
            ("", FaultProblem::Unknown, "unknown fault"),
            (
                "explode:1@2",
                FaultProblem::UnknownKind {
                    name: "explode".into(),
                },
                "unknown fault kind \"explode\"",
            ),
            (
                "stall:1@3+0",
                FaultProblem::StallNeedsTicks,
                "stall needs DRONE@TICK+TICKS with TICKS >= 1",
            ),
            (
                "kill:1@3+2",
                FaultProblem::NoTicksAllowed {
                    name: "kill".into(),
                },
                "kill takes DRONE@TICK (no +TICKS)",
            ),
        ];
        for (spec, want, text) in cases {
            let e = Fault::parse(spec, 4).expect_err(spec);
            assert_eq!(&e.why, want, "{spec}");
            assert_eq!(
                e.to_string(),
                format!("bad fault {spec:?}: {text}\n  grammar: {}", grammar())
            );
        }
        let e = Fault::parse("noise:-1", 4).expect_err("noise");
        assert!(matches!(e.why, FaultProblem::Sensor { .. }), "{e:?}");
        assert!(e.to_string().contains(SENSOR_FAULT_GRAMMAR), "{e}");
    }

    /// The supervision plan of `swarm run ARGS`, read as the CLI would fill its fields.
    fn refusal(args: &[&str]) -> PlanError {
        let mut run = crate::plan::SupervisionArgs::default();
        let mut it = args.iter();
        while let Some(&a) = it.next() {
            let mut value = || it.next().expect("a value").to_string();
            match a {
                "--hz" => run.hz = Some(value().parse().expect("a number")),
                "--mode" if value() == "realtime" => run.mode = crate::plan::TickMode::Realtime,
                "--mode" => run.mode = crate::plan::TickMode::Lockstep,
                "--in-process" => run.in_process = true,
                "--fault" => run.faults.push(value()),
                "--agent-exe" => run.agent_exe.push(value()),
                path => run.scenario = Some(path.into()),
            }
        }
        let s = swarm_world::scenario::builtin_default();
        crate::plan::from_args(&run, &s).expect_err("refused")
    }

    #[test]
    fn every_refused_run_argument_gives_its_variant_and_message() {
        use PlanError as E;
        let e = refusal(&["--hz", "5"]);
        assert!(matches!(e, E::HzWithoutRealtime), "{e:?}");
        assert_eq!(e.to_string(), "--hz applies only to --mode realtime");
        let e = refusal(&["--mode", "realtime"]);
        assert!(matches!(e, E::RealtimeNeedsHz), "{e:?}");
        assert_eq!(
            e.to_string(),
            "--mode realtime needs --hz H (ticks per second)"
        );
        let e = refusal(&["--mode", "realtime", "--hz", "0"]);
        assert!(matches!(e, E::BadHz { .. }), "{e:?}");
        assert_eq!(e.to_string(), "--hz 0: give a rate in (0, 10000] Hz");
        let e = refusal(&["--mode", "realtime", "--hz", "5", "--in-process"]);
        assert!(matches!(e, E::RealtimeInProcess), "{e:?}");
        let e = refusal(&["--fault", "kill:0@3", "--in-process"]);
        assert!(matches!(e, E::ProcessFaultInProcess { .. }), "{e:?}");
        assert!(
            e.to_string()
                .starts_with("kill:0@3 is a process fault: it needs processes"),
            "{e}"
        );
        let e = refusal(&["--fault", "kill:0"]);
        assert!(matches!(e, E::CliFault(_)), "{e:?}");
        assert!(
            e.to_string().starts_with("--fault: bad fault \"kill:0\""),
            "{e}"
        );
        let e = refusal(&["--agent-exe", "x"]);
        assert!(matches!(e, E::AgentExeSyntax { .. }), "{e:?}");
        assert_eq!(e.to_string(), "--agent-exe \"x\": expected DRONE=PATH");
        let e = refusal(&["--agent-exe", "a=/bin/true"]);
        assert!(matches!(e, E::AgentExeDrone { .. }), "{e:?}");
        let e = refusal(&["--agent-exe", "99999=/bin/true"]);
        assert!(matches!(e, E::AgentExeNoSuchDrone { .. }), "{e:?}");
        assert!(e.to_string().contains("the run has"), "{e}");
    }

    #[test]
    fn a_bad_scenario_fault_names_the_file_and_line() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("s.toml");
        std::fs::write(&path, "name = \"x\"\n\n[[faults]]\nspec = \"kill:1\"\n").expect("write");
        let path_text = path.to_str().expect("utf-8");
        let e = refusal(&[path_text]);
        assert!(
            matches!(e, PlanError::ScenarioFault { line: 3, .. }),
            "{e:?}"
        );
        assert!(
            e.to_string()
                .starts_with(&format!("{path_text}:3: [[faults]] spec: bad fault")),
            "{e}"
        );
        std::fs::write(&path, "[[faults]]\nspec = \"kill:1@2\"\nwhat = 1\n").expect("write");
        let e = refusal(&[path_text]);
        assert!(
            matches!(e, PlanError::File(FaultFileError::Syntax { .. })),
            "{e:?}"
        );
        assert!(e.to_string().starts_with(path_text), "{e}");
    }
}
