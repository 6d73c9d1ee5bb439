//! Drones whose agents run on another host (`swarm run --remote-drones RANGE`, built with
//! swarm-cli's `zenoh` feature). The orchestrator spawns no agent for such a drone but a
//! local `swarm link` process for it (its "agent" as the world and the supervisor see it:
//! the one node holding the drone's agent-side ports, whose pid the ownership check
//! expects), and writes the drones' session tokens into a file the user carries to the
//! other host, where `swarm agents` hands each agent its token on stdin. No zenoh here: this
//! file is the plan and the token file; the link lives in the swarm-link crate.
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use swarm_world::session::{format_token, parse_token, Token};

use super::agents::AgentLauncher;
use super::faults::Fault;

/// The token file's name in the run folder.
pub const TOKENS_FILE: &str = "remote-tokens.txt";

/// How long the world waits for remote agents to attach, beyond the local budget, by
/// default: the user starts them by hand on the other host.
pub const DEFAULT_WAIT_S: f64 = 90.0;

/// A refused remote plan or token file.
#[derive(Debug, thiserror::Error)]
pub enum RemoteError {
    /// `--link-listen` is not `HOST:PORT`.
    #[error("--link-listen {value:?}: {why} (expected HOST:PORT, e.g. 10.0.0.1:17450)")]
    BadListen {
        /// The flag's value.
        value: String,
        /// What is wrong with it.
        why: String,
    },
    /// A fault a run with remote drones cannot take.
    #[error("fault {fault} with --remote-drones: {why}")]
    UnsupportedFault {
        /// The fault as written.
        fault: String,
        /// Why, and the fix.
        why: String,
    },
    /// The token file cannot be read or written.
    #[error("token file {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// A line of the token file is not `DRONE TOKEN`.
    #[error("token file {path}, line {line}: {why} (each line is `DRONE TOKEN`, as `swarm run --remote-drones` wrote it; copy the file unchanged)")]
    BadLine {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        why: String,
    },
    /// A drone asked for is not in the token file.
    #[error("token file {path} has no token for drone {drone} (it holds drones {held}): use the file of this run and the range it printed")]
    NoToken {
        /// The file.
        path: PathBuf,
        drone: u32,
        /// The drones it holds.
        held: String,
    },
}

/// The remote drones of a run and where their links listen.
#[derive(Debug, Clone, PartialEq)]
pub struct RemotePlan {
    /// The remote drones, ascending.
    pub drones: Vec<u32>,
    /// The address the local links listen on (reachable from the other host).
    pub host: String,
    /// The k-th remote drone's link listens on `base_port + k`.
    pub base_port: u16,
    /// Extra seconds the world waits for the remote agents to attach.
    pub wait_s: f64,
}

impl RemotePlan {
    /// A plan for `drones` with links listening on `listen` (`HOST:PORT`).
    pub fn new(drones: Vec<u32>, listen: &str, wait_s: f64) -> Result<Self, RemoteError> {
        let bad = |why: &str| RemoteError::BadListen {
            value: listen.to_string(),
            why: why.to_string(),
        };
        let (host, port) = listen.rsplit_once(':').ok_or_else(|| bad("no port"))?;
        if host.is_empty() || host.contains('/') {
            return Err(bad("no host"));
        }
        let base_port: u16 = port.parse().map_err(|_| bad("the port is not a number"))?;
        let last = u32::from(base_port) + drones.len().saturating_sub(1) as u32;
        if base_port == 0 || last > u32::from(u16::MAX) {
            return Err(bad(&format!(
                "ports {base_port}..={last} (one per remote drone) do not fit in 1..=65535"
            )));
        }
        Ok(RemotePlan {
            drones,
            host: host.to_string(),
            base_port,
            wait_s,
        })
    }

    /// True when `drone` is remote.
    pub fn is_remote(&self, drone: u32) -> bool {
        self.drones.binary_search(&drone).is_ok()
    }

    /// The zenoh endpoint of `drone`'s link (`tcp/HOST:PORT`), if it is remote.
    pub fn endpoint(&self, drone: u32) -> Option<String> {
        let k = self.drones.binary_search(&drone).ok()?;
        Some(endpoint(&self.host, self.base_port, k))
    }

    /// The launcher of remote `drone`: the local half of its link, as its "agent".
    pub fn launcher(&self, drone: u32) -> Option<AgentLauncher> {
        let ep = self.endpoint(drone)?;
        Some(AgentLauncher::command(
            "link",
            format!("exec {{swarm}} link --run {{run}} --drones {{id}} --listen {ep}"),
        ))
    }

    /// The drones as a range text (`8-15`, `2,5-6`).
    pub fn range_text(&self) -> String {
        range_text(&self.drones)
    }

    /// The command to run on the other host (with this binary: a user's binary knows its own
    /// policies).
    pub fn agents_command(&self, run_id: &str) -> String {
        format!(
            "{} agents --run {run_id} --range {} --link {}:{} --tokens {TOKENS_FILE}",
            crate::provenance::program(),
            self.range_text(),
            self.host,
            self.base_port
        )
    }
}

/// `tcp/HOST:PORT+k` (an IPv6 host in brackets stays as given).
pub fn endpoint(host: &str, base_port: u16, k: usize) -> String {
    format!("tcp/{host}:{}", u32::from(base_port) + k as u32)
}

/// `[2, 5, 6]` → `2,5-6`.
pub fn range_text(drones: &[u32]) -> String {
    let mut out = String::new();
    let mut i = 0;
    while i < drones.len() {
        let mut j = i;
        while j + 1 < drones.len() && drones[j + 1] == drones[j] + 1 {
            j += 1;
        }
        if !out.is_empty() {
            out.push(',');
        }
        if i == j {
            let _ = write!(out, "{}", drones[i]);
        } else {
            let _ = write!(out, "{}-{}", drones[i], drones[j]);
        }
        i = j + 1;
    }
    out
}

/// The token file's text: one `DRONE TOKEN` line per remote drone.
pub fn tokens_text(tokens: &[(u32, Token)]) -> String {
    tokens
        .iter()
        .map(|(d, t)| format!("{d} {}\n", format_token(*t)))
        .collect()
}

/// Parses a token file's text (`path` names it in errors).
pub fn parse_tokens(path: &Path, text: &str) -> Result<Vec<(u32, Token)>, RemoteError> {
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        let bad = |why: String| RemoteError::BadLine {
            path: path.to_path_buf(),
            line: n + 1,
            why,
        };
        let (d, t) = line
            .split_once(' ')
            .ok_or_else(|| bad("no space between drone and token".into()))?;
        let d: u32 = d
            .parse()
            .map_err(|_| bad(format!("{d:?} is not a drone id")))?;
        let t = parse_token(t.trim())
            .ok_or_else(|| bad("the token is not 32 lowercase hex digits".into()))?;
        if out.iter().any(|(x, _)| *x == d) {
            return Err(bad(format!("drone {d} appears twice")));
        }
        out.push((d, t));
    }
    Ok(out)
}

/// Refuses faults a run with remote drones cannot take: a restart of a remote drone (its
/// new token would not reach the other host; `random-kill` with `restart-after` may pick
/// one), and a world restart (the links would have to re-attach to the resumed world's
/// services: not supported). Kills and stalls act on the local link process, which cuts
/// the drone off: it is lost like a local one.
pub fn check_faults(plan: &RemotePlan, faults: &[Fault]) -> Result<(), RemoteError> {
    for f in faults {
        let why = match f {
            Fault::Restart { drone, .. } if plan.is_remote(*drone) => format!(
                "drone {drone} is remote: its new agent's token would not reach the other host (use kill:{drone}@TICK, or keep the drone local)"
            ),
            Fault::RandomKill {
                restart_after: Some(_),
                ..
            } => "restart-after may restart a remote drone, whose new token would not reach the other host (drop restart-after)".to_string(),
            Fault::KillWorld { .. } => {
                "a world restart is not supported with remote drones (their links stay on the dead world's services)".to_string()
            }
            _ => continue,
        };
        return Err(RemoteError::UnsupportedFault {
            fault: f.to_string(),
            why,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_remote_drone_gets_its_own_port_and_launcher() {
        let p = RemotePlan::new(vec![2, 5, 6], "10.0.0.1:17450", 9.0).unwrap();
        assert_eq!(p.endpoint(2).as_deref(), Some("tcp/10.0.0.1:17450"));
        assert_eq!(p.endpoint(6).as_deref(), Some("tcp/10.0.0.1:17452"));
        assert_eq!(p.endpoint(3), None);
        assert_eq!(p.range_text(), "2,5-6");
        let Some(AgentLauncher::Command { cmd: c, .. }) = p.launcher(5) else {
            panic!("a command launcher")
        };
        assert_eq!(
            c,
            "exec {swarm} link --run {run} --drones {id} --listen tcp/10.0.0.1:17451"
        );
        assert_eq!(
            p.agents_command("R1"),
            "swarm agents --run R1 --range 2,5-6 --link 10.0.0.1:17450 --tokens remote-tokens.txt"
        );
    }

    #[test]
    fn a_bad_listen_address_is_refused_with_the_fix() {
        for bad in ["10.0.0.1", ":17450", "h:x", "h:65535"] {
            let e = RemotePlan::new(vec![0, 1], bad, 1.0)
                .unwrap_err()
                .to_string();
            assert!(e.contains("HOST:PORT"), "{bad}: {e}");
        }
    }

    #[test]
    fn tokens_round_trip_and_bad_lines_name_file_and_line() {
        let t = vec![(3, [1, 2]), (4, [u64::MAX, 7])];
        let path = Path::new("tok.txt");
        assert_eq!(parse_tokens(path, &tokens_text(&t)).unwrap(), t);
        let e = parse_tokens(path, "3 00000000000000010000000000000002\n4 xyz\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("tok.txt, line 2"), "{e}");
    }
}
