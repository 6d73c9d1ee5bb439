//! Landlock: the filesystem is read-only except the agent's own writable places, TCP bind
//! and connect are denied (no rule allows any port), and the signal and abstract-unix
//! scopes keep the agent from signalling, or connecting to an abstract socket of, any
//! process outside its own Landlock domain.
use std::path::{Path, PathBuf};

use landlock::{
    path_beneath_rules, Access, AccessFs, AccessNet, CompatLevel, Compatible, Ruleset, RulesetAttr,
    RulesetCreatedAttr, RulesetStatus, Scope, ABI,
};

use crate::Bind;

/// The newest ABI this crate knows; the kernel's own (11 here) is used up to it.
const ABI_WANTED: ABI = ABI::V6;

/// The paths the agent may read and the ones it may also write.
#[derive(Debug, Default)]
pub struct FsRules {
    /// Read and execute beneath these.
    pub read: Vec<PathBuf>,
    /// Everything beneath these.
    pub write: Vec<PathBuf>,
    /// Read and write these device files.
    pub devices: Vec<PathBuf>,
}

impl FsRules {
    /// The rules for a view of `binds`. In a view of its own (`private_view`) the agent
    /// also has its private /tmp, its /dev and, with its own pid namespace, all of /proc;
    /// without one only its own /proc entry.
    pub fn for_view(binds: &[Bind], private_view: bool, own_pids: bool) -> FsRules {
        let mut rules = FsRules::default();
        for b in binds {
            if b.writable {
                rules.write.push(b.path.clone());
            } else {
                rules.read.push(b.path.clone());
            }
        }
        for dev in [
            "/dev/null",
            "/dev/zero",
            "/dev/full",
            "/dev/random",
            "/dev/urandom",
        ] {
            rules.devices.push(dev.into());
        }
        if private_view {
            rules.write.push("/tmp".into());
        }
        if private_view && own_pids {
            rules.read.push("/proc".into());
        } else if let Ok(me) = std::fs::canonicalize("/proc/self") {
            rules.read.push(me);
        }
        rules
    }
}

fn existing(paths: &[PathBuf]) -> Vec<&Path> {
    paths
        .iter()
        .map(PathBuf::as_path)
        .filter(|p| p.exists())
        .collect()
}

/// Restricts this process (and whatever it execs) to `rules`. Returns what was enforced.
pub fn restrict(rules: &FsRules) -> Result<String, String> {
    let abi = ABI_WANTED;
    let e = |e: landlock::RulesetError| e.to_string();
    let status = Ruleset::default()
        .set_compatibility(CompatLevel::BestEffort)
        .handle_access(AccessFs::from_all(abi))
        .map_err(e)?
        .handle_access(AccessNet::from_all(abi))
        .map_err(e)?
        .scope(Scope::from_all(abi))
        .map_err(e)?
        .create()
        .map_err(e)?
        .add_rules(path_beneath_rules(
            existing(&rules.read),
            AccessFs::from_read(abi),
        ))
        .map_err(e)?
        .add_rules(path_beneath_rules(
            existing(&rules.write),
            AccessFs::from_all(abi),
        ))
        .map_err(e)?
        .add_rules(path_beneath_rules(
            existing(&rules.devices),
            AccessFs::ReadFile | AccessFs::WriteFile,
        ))
        .map_err(e)?
        .restrict_self()
        .map_err(e)?;
    match status.ruleset {
        RulesetStatus::FullyEnforced => Ok("fully enforced".into()),
        RulesetStatus::PartiallyEnforced => Err(
            "only partially enforced: this kernel's Landlock ABI lacks the TCP rules or the signal and abstract-socket scopes (ABI 6)".into(),
        ),
        RulesetStatus::NotEnforced => Err("Landlock is not enabled in this kernel".into()),
    }
}
