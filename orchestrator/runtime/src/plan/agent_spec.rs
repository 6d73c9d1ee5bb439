//! The grammar of agent commands: `--agent-cmd [RANGE][:NAME]=CMD` (or `[RANGE=]CMD`) and
//! the scenario's `[[agents]]` (`drones = "RANGE"`, `name = "NAME"`, `cmd = "CMD"`), checked
//! before any process starts. Every user agent has a name ([`super::names`]): the one given,
//! or one derived from its command.
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::AgentLauncher;

/// A refused agent command (exit 2).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum AgentCmdError {
    /// Nothing to run.
    #[error("{at}: empty command; give the program to run, e.g. --agent-cmd \"0-3=python3 agent.py --run {{run}} --id {{id}}\"")]
    EmptyCommand {
        /// Where (`--agent-cmd "…"`, `FILE:LINE: [[agents]]`).
        at: String,
    },
    /// A malformed RANGE.
    #[error("{at}: bad drone range {range:?}: {why}; write DRONE, FIRST-LAST or a comma-separated list of them (e.g. 0-3,8)")]
    BadRange {
        /// Where.
        at: String,
        /// As given.
        range: String,
        /// What is wrong.
        why: String,
    },
    /// A drone id beyond the run.
    #[error("{at}: drone {drone} does not exist (the run has {drones} drones: 0-{last})", last = drones.saturating_sub(1))]
    NoSuchDrone {
        /// Where.
        at: String,
        /// The id.
        drone: u32,
        /// Drones of the run.
        drones: usize,
    },
    /// Two entries of the same source name one drone.
    #[error("{first} and {second} both name drone {drone}: give each drone one agent command")]
    Overlap {
        /// The earlier entry.
        first: String,
        /// The later entry.
        second: String,
        /// A drone both name.
        drone: u32,
    },
    /// User agents in the in-process twin.
    #[error("{at}: an agent command needs processes; drop --in-process")]
    InProcess {
        /// Where.
        at: String,
    },
    /// A user agent's name outside the grammar.
    #[error("{at}: bad agent name {name:?}: {why}; a name is 1-64 letters, digits, `.`, `_` or `-`, starting with a letter or digit (e.g. --agent-cmd \"0-7:mine=python3 my.py --run {{run}} --id {{id}}\")")]
    BadName {
        /// Where.
        at: String,
        /// As given.
        name: String,
        /// What is wrong.
        why: String,
    },
    /// One name for two different commands.
    #[error("{first} and {second} both name their agent `{name}` but run different commands: give each command its own name")]
    NameClash {
        /// The earlier entry.
        first: String,
        /// The later entry.
        second: String,
        /// The name.
        name: String,
    },
    /// The scenario file's `[[agents]]` could not be read.
    #[error("{}: [[agents]]: {message}", path.display())]
    File {
        /// Scenario file.
        path: PathBuf,
        /// The read or TOML error.
        message: String,
    },
}

/// One agent command and the drones it flies.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AgentCmdSpec {
    /// Drones, ascending.
    pub drones: Vec<u32>,
    /// The command (before substitution).
    pub cmd: String,
    /// The name given (`0-7:mine=…`, `name = "mine"`); None: derived from the command.
    pub name: Option<String>,
    /// Where it was given, for messages.
    pub at: String,
}

/// Parses `3`, `0-7`, `0-3,8-11` into ascending drone ids, each below `drones`.
pub fn parse_range(text: &str, drones: usize, at: &str) -> Result<Vec<u32>, AgentCmdError> {
    let bad = |why: &str| AgentCmdError::BadRange {
        at: at.to_string(),
        range: text.to_string(),
        why: why.to_string(),
    };
    let num = |t: &str| -> Result<u32, AgentCmdError> {
        t.trim()
            .parse::<u32>()
            .map_err(|_| bad(&format!("{:?} is not a drone id", t.trim())))
    };
    let mut ids = std::collections::BTreeSet::new();
    for part in text.split(',') {
        let (a, b) = match part.split_once('-') {
            Some((a, b)) => (num(a)?, num(b)?),
            None => {
                let d = num(part)?;
                (d, d)
            }
        };
        if a > b {
            return Err(bad(&format!("{a}-{b} runs backwards")));
        }
        if b as usize >= drones {
            return Err(AgentCmdError::NoSuchDrone {
                at: at.to_string(),
                drone: b,
                drones,
            });
        }
        ids.extend(a..=b);
    }
    Ok(ids.into_iter().collect())
}

/// True when `text` reads as a RANGE (digits, `-`, `,`, spaces): the part before the first
/// `=` of a spec is one only then, so `FOO=1 ./agent` is a command.
fn looks_like_range(text: &str) -> bool {
    !text.trim().is_empty()
        && text.trim().starts_with(|c: char| c.is_ascii_digit())
        && text
            .chars()
            .all(|c| c.is_ascii_digit() || matches!(c, '-' | ',' | ' '))
}

/// `RANGE:NAME` or `:NAME` before the `=` of a spec: (range text, name). None when the head
/// has no `:` or is no such pair (`FOO=1 ./agent`, `a:b c=…` are commands).
fn named_head(head: &str) -> Option<(&str, &str)> {
    let (range, name) = head.split_once(':')?;
    let range_ok = range.trim().is_empty() || looks_like_range(range);
    (range_ok && !name.is_empty() && !name.contains(char::is_whitespace)).then_some((range, name))
}

/// Parses one `--agent-cmd [RANGE][:NAME]=CMD` or `[RANGE=]CMD` (no RANGE = every drone; no
/// NAME = derived from the command).
pub fn parse_cli_spec(spec: &str, drones: usize) -> Result<AgentCmdSpec, AgentCmdError> {
    let at = format!("--agent-cmd {spec:?}");
    let every = || (0..drones as u32).collect::<Vec<u32>>();
    let (ids, name, cmd) = match spec.split_once('=') {
        Some((head, cmd)) => match named_head(head) {
            Some((range, name)) => {
                super::names::check_name(name).map_err(|why| AgentCmdError::BadName {
                    at: at.clone(),
                    name: name.to_string(),
                    why,
                })?;
                let ids = if range.trim().is_empty() {
                    every()
                } else {
                    parse_range(range, drones, &at)?
                };
                (ids, Some(name.to_string()), cmd)
            }
            None if looks_like_range(head) => (parse_range(head, drones, &at)?, None, cmd),
            None => (every(), None, spec),
        },
        None => (every(), None, spec),
    };
    if cmd.trim().is_empty() {
        return Err(AgentCmdError::EmptyCommand { at });
    }
    Ok(AgentCmdSpec {
        drones: ids,
        cmd: cmd.to_string(),
        name,
        at,
    })
}

#[derive(Debug, Deserialize)]
struct AgentsOnly {
    #[serde(default)]
    agents: Vec<AgentTable>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct AgentTable {
    /// RANGE as a string; absent = every drone.
    drones: Option<String>,
    /// The agent's name; absent = derived from `cmd`.
    name: Option<String>,
    cmd: String,
}

/// The `[[agents]]` entries of a scenario file's text, checked against `drones`; `origin`
/// names the file in messages.
pub fn scenario_agent_specs_str(
    text: &str,
    origin: &Path,
    drones: usize,
) -> Result<Vec<AgentCmdSpec>, AgentCmdError> {
    let parsed: AgentsOnly = toml::from_str(text).map_err(|e| AgentCmdError::File {
        path: origin.to_path_buf(),
        message: e.to_string(),
    })?;
    // As for [[faults]]: the k-th entry is the k-th `[[agents]]` header.
    let headers: Vec<usize> = text
        .lines()
        .enumerate()
        .filter(|(_, l)| l.trim_start().starts_with("[[agents]]"))
        .map(|(i, _)| i + 1)
        .collect();
    let mut specs = Vec::new();
    for (k, t) in parsed.agents.into_iter().enumerate() {
        let line = headers.get(k).copied().unwrap_or(0);
        let at = format!("{}:{line}: [[agents]]", origin.display());
        let ids = match &t.drones {
            Some(r) => parse_range(r, drones, &at)?,
            None => (0..drones as u32).collect(),
        };
        if t.cmd.trim().is_empty() {
            return Err(AgentCmdError::EmptyCommand { at });
        }
        if let Some(name) = &t.name {
            super::names::check_name(name).map_err(|why| AgentCmdError::BadName {
                at: at.clone(),
                name: name.clone(),
                why,
            })?;
        }
        specs.push(AgentCmdSpec {
            drones: ids,
            cmd: t.cmd,
            name: t.name,
            at,
        });
    }
    Ok(specs)
}

/// [`scenario_agent_specs_str`] on a file.
pub fn scenario_agent_specs(
    path: &Path,
    drones: usize,
) -> Result<Vec<AgentCmdSpec>, AgentCmdError> {
    let text = std::fs::read_to_string(path).map_err(|e| AgentCmdError::File {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    scenario_agent_specs_str(&text, path, drones)
}

/// The drones' launchers: the scenario's entries, then the CLI's, which override the
/// scenario's for the drones they name. Two entries of one source naming a drone are refused,
/// and so is one name for two different commands; a derived name that another command has
/// already taken gets `-2`, `-3`, … ([`super::names`]).
pub fn launchers(
    scenario: &[AgentCmdSpec],
    cli: &[AgentCmdSpec],
) -> Result<BTreeMap<u32, AgentLauncher>, AgentCmdError> {
    let mut owners: BTreeMap<u32, &AgentCmdSpec> = BTreeMap::new();
    for source in [scenario, cli] {
        let mut owner: BTreeMap<u32, &AgentCmdSpec> = BTreeMap::new();
        for s in source {
            for &d in &s.drones {
                if let Some(first) = owner.insert(d, s) {
                    return Err(AgentCmdError::Overlap {
                        first: first.at.clone(),
                        second: s.at.clone(),
                        drone: d,
                    });
                }
                owners.insert(d, s);
            }
        }
    }
    // Names of the specs that still fly a drone, explicit ones first (a derived name never
    // takes an explicit one's place).
    let mut flying: Vec<&AgentCmdSpec> = Vec::new();
    for s in owners.values() {
        if !flying.iter().any(|f| std::ptr::eq(*f, *s)) {
            flying.push(s);
        }
    }
    flying.sort_by_key(|s| s.name.is_none());
    let mut named: Vec<(String, &AgentCmdSpec)> = Vec::new();
    for s in flying {
        let name = match &s.name {
            Some(n) => {
                if let Some((_, first)) = named.iter().find(|(m, f)| m == n && f.cmd != s.cmd) {
                    return Err(AgentCmdError::NameClash {
                        first: first.at.clone(),
                        second: s.at.clone(),
                        name: n.clone(),
                    });
                }
                n.clone()
            }
            None => {
                let base = super::names::derive_name(&s.cmd);
                let same = |m: &str| named.iter().any(|(n, f)| n == m && f.cmd != s.cmd);
                let mut name = base.clone();
                let mut k = 2;
                while same(&name) {
                    name = format!("{base}-{k}");
                    k += 1;
                }
                name
            }
        };
        named.push((name, s));
    }
    Ok(owners
        .into_iter()
        .map(|(d, s)| {
            let name = named
                .iter()
                .find(|(_, f)| std::ptr::eq(*f, s))
                .map(|(n, _)| n.clone())
                .unwrap_or_default();
            (d, AgentLauncher::command(name, s.cmd.clone()))
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_parse_and_bad_ones_are_refused() {
        assert_eq!(parse_range("3", 8, "x"), Ok(vec![3]));
        assert_eq!(parse_range("0-2,5-6", 8, "x"), Ok(vec![0, 1, 2, 5, 6]));
        for bad in ["", "a", "3-1", "1-", "-2", "1,,2"] {
            let e = parse_range(bad, 8, "x").expect_err(bad);
            assert!(matches!(e, AgentCmdError::BadRange { .. }), "{bad}: {e}");
        }
        let e = parse_range("6-8", 8, "--agent-cmd \"6-8=x\"").expect_err("beyond");
        assert_eq!(
            e.to_string(),
            "--agent-cmd \"6-8=x\": drone 8 does not exist (the run has 8 drones: 0-7)"
        );
    }

    #[test]
    fn a_spec_without_a_range_is_every_drone_and_env_assignments_are_commands() {
        let s = parse_cli_spec("./a.sh --id {id}", 3).expect("ok");
        assert_eq!(
            (s.drones, s.cmd.as_str()),
            (vec![0, 1, 2], "./a.sh --id {id}")
        );
        let s = parse_cli_spec("FOO=1 ./a.sh", 3).expect("ok");
        assert_eq!((s.drones.len(), s.cmd.as_str()), (3, "FOO=1 ./a.sh"));
        let s = parse_cli_spec("1-2=./a.sh --x=1", 3).expect("ok");
        assert_eq!((s.drones, s.cmd.as_str()), (vec![1, 2], "./a.sh --x=1"));
        assert!(matches!(
            parse_cli_spec("0= ", 3),
            Err(AgentCmdError::EmptyCommand { .. })
        ));
    }

    #[test]
    fn overlaps_are_refused_naming_both_and_the_cli_overrides_the_scenario() {
        let text = "[[agents]]\ndrones = \"0-3\"\ncmd = \"./s.sh\"\n";
        let sc = scenario_agent_specs_str(text, Path::new("f.toml"), 4).expect("ok");
        assert_eq!(sc[0].at, "f.toml:1: [[agents]]");
        let cli = vec![parse_cli_spec("2=./c.sh", 4).expect("ok")];
        let l = launchers(&sc, &cli).expect("ok");
        assert_eq!(l[&1], AgentLauncher::command("s.sh", "./s.sh"));
        assert_eq!(l[&2], AgentLauncher::command("c.sh", "./c.sh"));
        let cli = vec![
            parse_cli_spec("0-2=./a", 4).expect("ok"),
            parse_cli_spec("2-3=./b", 4).expect("ok"),
        ];
        let e = launchers(&[], &cli).expect_err("overlap");
        assert_eq!(
            e.to_string(),
            "--agent-cmd \"0-2=./a\" and --agent-cmd \"2-3=./b\" both name drone 2: give each drone one agent command"
        );
        let e = scenario_agent_specs_str("[[agents]]\ncmd = 3\n", Path::new("f.toml"), 4)
            .expect_err("type");
        assert!(e.to_string().starts_with("f.toml: [[agents]]: "), "{e}");
    }

    #[test]
    fn names_are_given_after_a_colon_or_derived_and_never_shared_by_two_commands() {
        let s = parse_cli_spec("0-1:mine=python3 my.py --x=1", 4).expect("named");
        assert_eq!(
            (s.drones, s.name.as_deref(), s.cmd.as_str()),
            (vec![0, 1], Some("mine"), "python3 my.py --x=1")
        );
        let s = parse_cli_spec(":all=./a.sh", 3).expect("every drone, named");
        assert_eq!((s.drones.len(), s.name.as_deref()), (3, Some("all")));
        let s = parse_cli_spec("FOO=1 ./a.sh", 3).expect("a command");
        assert_eq!(s.name, None);
        let e = parse_cli_spec("0:-bad=./a.sh", 3).expect_err("bad name");
        assert!(e.to_string().contains("bad agent name \"-bad\""), "{e}");
        let text = "[[agents]]\ndrones = \"0\"\nname = \"mine\"\ncmd = \"./a.sh\"\n\
                    [[agents]]\ndrones = \"1\"\nname = \"mine\"\ncmd = \"./b.sh\"\n";
        let sc = scenario_agent_specs_str(text, Path::new("f.toml"), 4).expect("ok");
        let e = launchers(&sc, &[]).expect_err("one name, two commands");
        assert!(
            e.to_string()
                .contains("both name their agent `mine` but run different commands"),
            "{e}"
        );
        // Two different scripts of one file name: the second derived name is numbered; the
        // same command on two entries keeps one name.
        let cli = vec![
            parse_cli_spec("0=python3 a/agent.py", 4).expect("ok"),
            parse_cli_spec("1=python3 b/agent.py", 4).expect("ok"),
            parse_cli_spec("2=python3 a/agent.py", 4).expect("ok"),
        ];
        let l = launchers(&[], &cli).expect("ok");
        let names: Vec<&str> = l.values().map(|x| x.name().unwrap_or("")).collect();
        assert_eq!(names, ["agent.py", "agent.py-2", "agent.py"]);
    }
}
