//! The fault plan: its grammar (`--fault SPEC` and the scenario's `[[faults]]`), and the
//! schedule the orchestrator executes while it reads the world's tick reports.
//!
//! Process faults (kill, stall, restart, kill-world, random-kill) are executed by the
//! orchestrator when it has read the report of the fault's tick; sensor faults (noise,
//! dropout, delay) are applied by the world's engine when it builds frames (and by the
//! in-process twin's engine alike). See docs/faults.md.
use std::path::Path;

use serde::Deserialize;
use swarm_world::sensing::SensorFault;

use super::error::{FaultError, FaultFileError, FaultProblem};

/// The grammar of the process faults (the sensor faults' is the world's).
pub const PROCESS_FAULT_GRAMMAR: &str = "kill:DRONE@TICK | stall:DRONE@TICK+TICKS | \
restart:DRONE@TICK | kill-world@TICK[+SECONDSs] | random-kill:RATE[,restart-after:TICKS]";

/// The whole grammar, quoted in every refusal and in `swarm run --help`.
pub fn grammar() -> String {
    format!(
        "{PROCESS_FAULT_GRAMMAR} | {}",
        swarm_world::sensing::SENSOR_FAULT_GRAMMAR
    )
}

/// One fault of the plan.
#[derive(Debug, Clone, PartialEq)]
pub enum Fault {
    /// SIGKILL drone's agent after tick `tick`.
    Kill { drone: u32, tick: u64 },
    /// SIGSTOP drone's agent after tick `tick`, SIGCONT after tick `tick + ticks`.
    Stall {
        drone: u32,
        tick: u64,
        /// Ticks stopped.
        ticks: u64,
    },
    /// Spawn a fresh agent for the drone after tick `tick` (killing the old one if alive).
    Restart { drone: u32, tick: u64 },
    /// SIGKILL the world after tick `tick`; it is restarted from its last checkpoint,
    /// `down_s` seconds after its death (0: at once).
    KillWorld {
        tick: u64,
        /// How long the world stays dead before the restart, seconds (`+2s`): the dead
        /// world's slots are free for a known time (a fault drill, and the trust tests'
        /// window for an attacker).
        down_s: f64,
    },
    /// Every tick, every live agent is killed with probability `rate` (seeded by
    /// (seed, drone, tick)); with `restart_after`, a fresh agent is spawned that many ticks later.
    RandomKill {
        /// Per-agent, per-tick probability.
        rate: f64,
        /// Restart delay, ticks.
        restart_after: Option<u64>,
    },
    /// A sensor burst (applied by the world).
    Sensor(SensorFault),
}

/// The fault in the grammar it is written in (`kill:3@40`), for messages.
impl std::fmt::Display for Fault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Fault::Kill { drone, tick } => write!(f, "kill:{drone}@{tick}"),
            Fault::Stall { drone, tick, ticks } => write!(f, "stall:{drone}@{tick}+{ticks}"),
            Fault::Restart { drone, tick } => write!(f, "restart:{drone}@{tick}"),
            Fault::KillWorld { tick, down_s } if *down_s > 0.0 => {
                write!(f, "kill-world@{tick}+{down_s}s")
            }
            Fault::KillWorld { tick, .. } => write!(f, "kill-world@{tick}"),
            Fault::RandomKill {
                rate,
                restart_after,
            } => match restart_after {
                Some(t) => write!(f, "random-kill:{rate},restart-after:{t}"),
                None => write!(f, "random-kill:{rate}"),
            },
            Fault::Sensor(s) => write!(f, "{}", s.spec()),
        }
    }
}

fn bad(spec: &str, why: FaultProblem) -> FaultError {
    FaultError {
        spec: spec.to_string(),
        why,
    }
}

fn num<T: std::str::FromStr>(spec: &str, what: &'static str, text: &str) -> Result<T, FaultError> {
    text.trim().parse().map_err(|_| {
        bad(
            spec,
            FaultProblem::NotWholeNumber {
                what,
                text: text.to_string(),
            },
        )
    })
}

fn drone_at(spec: &str, rest: &str) -> Result<(u32, &'static str, u64, Option<u64>), FaultError> {
    let (d, t) = rest
        .split_once('@')
        .ok_or_else(|| bad(spec, FaultProblem::ExpectedDroneAtTick))?;
    let drone = num(spec, "DRONE", d)?;
    let (tick, extra) = match t.split_once('+') {
        Some((a, b)) => (num(spec, "TICK", a)?, Some(num(spec, "TICKS", b)?)),
        None => (num(spec, "TICK", t)?, None),
    };
    Ok((drone, "", tick, extra))
}

/// The longest a killed world may stay dead (`kill-world@TICK+SECONDSs`): well within the
/// agents' idle timeout (120 s), after which they would give the world up.
pub const MAX_WORLD_DOWN_S: f64 = 60.0;

/// `SECONDSs` of `kill-world@TICK+SECONDSs`: a number of seconds in (0, 60], suffix `s`.
fn world_down_s(spec: &str, text: &str) -> Result<f64, FaultError> {
    let down = text.trim();
    let seconds = down
        .strip_suffix('s')
        .and_then(|n| n.trim().parse::<f64>().ok())
        .filter(|s| s.is_finite() && *s > 0.0 && *s <= MAX_WORLD_DOWN_S);
    seconds.ok_or_else(|| {
        let text = down.to_string();
        bad(spec, FaultProblem::BadWorldDowntime { text })
    })
}

impl Fault {
    /// Parses one spec; `drones` bounds the drone ids.
    pub fn parse(spec: &str, drones: usize) -> Result<Fault, FaultError> {
        let s = spec.trim();
        let check = |drone: u32| {
            if (drone as usize) < drones {
                Ok(drone)
            } else {
                Err(bad(spec, FaultProblem::NoSuchDrone { drone, drones }))
            }
        };
        if let Some(rest) = s.strip_prefix("kill-world@") {
            let (tick, down_s) = match rest.split_once('+') {
                Some((tick, down)) => (tick, world_down_s(spec, down)?),
                None => (rest, 0.0),
            };
            return Ok(Fault::KillWorld {
                tick: num(spec, "TICK", tick)?,
                down_s,
            });
        }
        if let Some(rest) = s.strip_prefix("random-kill:") {
            let mut parts = rest.split(',');
            let rate_text = parts.next().unwrap_or("");
            let rate: f64 = rate_text.trim().parse().map_err(|_| {
                let text = rate_text.to_string();
                bad(spec, FaultProblem::RateNotNumber { text })
            })?;
            if !(0.0..=1.0).contains(&rate) {
                return Err(bad(spec, FaultProblem::RateOutOfRange));
            }
            let mut restart_after = None;
            for p in parts {
                let ticks = p.trim().strip_prefix("restart-after:").ok_or_else(|| {
                    let option = p.to_string();
                    bad(spec, FaultProblem::UnknownOption { option })
                })?;
                let t: u64 = num(spec, "TICKS", ticks)?;
                if t == 0 {
                    return Err(bad(spec, FaultProblem::ZeroRestartAfter));
                }
                restart_after = Some(t);
            }
            return Ok(Fault::RandomKill {
                rate,
                restart_after,
            });
        }
        match SensorFault::parse(s) {
            Ok(Some(f)) => return Ok(Fault::Sensor(f)),
            Ok(None) => {}
            Err(why) => return Err(bad(spec, FaultProblem::Sensor { why: Box::new(why) })),
        }
        let (name, rest) = s
            .split_once(':')
            .ok_or_else(|| bad(spec, FaultProblem::Unknown))?;
        let (drone, _, tick, extra) = match name {
            "kill" | "stall" | "restart" => drone_at(spec, rest)?,
            _ => {
                let name = name.to_string();
                return Err(bad(spec, FaultProblem::UnknownKind { name }));
            }
        };
        let drone = check(drone)?;
        match (name, extra) {
            ("kill", None) => Ok(Fault::Kill { drone, tick }),
            ("restart", None) => Ok(Fault::Restart { drone, tick }),
            ("stall", Some(ticks)) if ticks > 0 => Ok(Fault::Stall { drone, tick, ticks }),
            ("stall", _) => Err(bad(spec, FaultProblem::StallNeedsTicks)),
            _ => {
                let name = name.to_string();
                Err(bad(spec, FaultProblem::NoTicksAllowed { name }))
            }
        }
    }

    /// A fault the orchestrator executes on a process (everything but sensor faults); a plan
    /// with one runs the world paced.
    pub fn is_process(&self) -> bool {
        !matches!(self, Fault::Sensor(_))
    }

    /// The sensor fault, if this is one.
    pub fn sensor(&self) -> Option<SensorFault> {
        match self {
            Fault::Sensor(f) => Some(*f),
            _ => None,
        }
    }
}

/// Parses every spec (CLI and scenario); the first bad one is the error.
pub fn parse_all(specs: &[String], drones: usize) -> Result<Vec<Fault>, FaultError> {
    specs.iter().map(|s| Fault::parse(s, drones)).collect()
}

#[derive(Debug, Deserialize)]
struct FaultsOnly {
    #[serde(default)]
    faults: Vec<toml::Spanned<FaultTable>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FaultTable {
    spec: String,
}

/// The `[[faults]]` entries (`spec = "kill:3@40"`) of a scenario file, each with its
/// 1-based line, for error messages. Other keys are the scenario loader's business.
pub fn scenario_fault_specs(path: &Path) -> Result<Vec<(String, usize)>, FaultFileError> {
    let text = std::fs::read_to_string(path).map_err(|error| FaultFileError::Read {
        path: path.to_path_buf(),
        error,
    })?;
    scenario_fault_specs_str(&text).map_err(|error| FaultFileError::Syntax {
        path: path.to_path_buf(),
        error,
    })
}

/// [`scenario_fault_specs`] on a text.
pub fn scenario_fault_specs_str(text: &str) -> Result<Vec<(String, usize)>, toml::de::Error> {
    let parsed: FaultsOnly = toml::from_str(text)?;
    // toml gives array-of-tables entries no useful span: the k-th entry is the k-th
    // `[[faults]]` header (its `spec` follows it).
    let headers: Vec<usize> = text
        .lines()
        .enumerate()
        .filter(|(_, l)| l.trim_start().starts_with("[[faults]]"))
        .map(|(i, _)| i + 1)
        .collect();
    Ok(parsed
        .faults
        .into_iter()
        .enumerate()
        .map(|(k, f)| {
            let line = headers.get(k).copied().unwrap_or_else(|| {
                text[..f.span().start.min(text.len())]
                    .lines()
                    .count()
                    .max(1)
            });
            (f.into_inner().spec, line)
        })
        .collect())
}

/// A keyed uniform draw in [0, 1) for random kills (seed, drone, tick).
pub fn kill_draw(seed: u64, drone: u32, tick: u64) -> f64 {
    swarm_world::sensing::keyed_uniform(seed ^ 0x0004_B111_u64, &[u64::from(drone), tick])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_kind_parses() {
        assert_eq!(
            Fault::parse("kill:2@30", 4),
            Ok(Fault::Kill { drone: 2, tick: 30 })
        );
        assert_eq!(
            Fault::parse("stall:1@10+5", 4),
            Ok(Fault::Stall {
                drone: 1,
                tick: 10,
                ticks: 5
            })
        );
        assert_eq!(
            Fault::parse("restart:0@7", 4),
            Ok(Fault::Restart { drone: 0, tick: 7 })
        );
        assert_eq!(
            Fault::parse("kill-world@60", 4),
            Ok(Fault::KillWorld {
                tick: 60,
                down_s: 0.0
            })
        );
        assert_eq!(
            Fault::parse("kill-world@60+2.5s", 4),
            Ok(Fault::KillWorld {
                tick: 60,
                down_s: 2.5
            })
        );
        assert_eq!(
            Fault::parse("kill-world@60+2.5s", 4).unwrap().to_string(),
            "kill-world@60+2.5s"
        );
        assert_eq!(
            Fault::parse("random-kill:0.01,restart-after:20", 4),
            Ok(Fault::RandomKill {
                rate: 0.01,
                restart_after: Some(20)
            })
        );
        assert!(matches!(
            Fault::parse("noise:0.05@100..200", 4),
            Ok(Fault::Sensor(_))
        ));
        assert!(matches!(
            Fault::parse("dropout:0.5", 4),
            Ok(Fault::Sensor(_))
        ));
        assert!(matches!(
            Fault::parse("delay:3@5..9", 4),
            Ok(Fault::Sensor(_))
        ));
    }

    #[test]
    fn malformed_specs_are_refused_with_the_grammar() {
        for s in [
            "kill:9@3",
            "kill:a@3",
            "kill:1",
            "stall:1@3",
            "stall:1@3+0",
            "kill:1@3+2",
            "explode:1@2",
            "random-kill:2",
            "random-kill:0.1,again:3",
            "noise:-1",
            "dropout:1.5",
            "delay:2@9..3",
            "kill-world@x",
            "kill-world@60+2",
            "kill-world@60+0s",
            "kill-world@60+61s",
            "kill-world@60+xs",
            "",
        ] {
            let e = Fault::parse(s, 4).expect_err(s);
            assert!(e.to_string().contains("grammar: kill:DRONE@TICK"), "{e}");
        }
    }

    #[test]
    fn scenario_faults_are_read_with_lines() {
        let text =
            "name = \"x\"\n[[faults]]\nspec = \"kill:1@3\"\n\n[[faults]]\nspec = \"noise:0.1\"\n";
        let specs = scenario_fault_specs_str(text).unwrap();
        assert_eq!(specs.len(), 2);
        assert_eq!(specs[0].0, "kill:1@3");
        assert_eq!((specs[0].1, specs[1].1), (2, 5));
    }
}
