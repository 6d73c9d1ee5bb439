//! Which code and which input produced an output: the code version (crate version, git
//! commit and dirty flag, read when the `swarm` binary was built) and, per run, the exact
//! command line, the scenario's name and the hash of its resolved text, the policy (the name
//! of what flew, user agents included) and its `[policy.params]`, the seed, and the user's
//! code: each user agent's executable and files with their SHA-256, the SDK it announced and
//! its crate's git state ([`user_code`]), and a user's binary built on the Rust SDK.
//!
//! The code version is stamped by the binary's build script (orchestrator/cli/build.rs) and
//! installed once at start-up ([`install_code`]): only the leaf crate rebuilds when the tree
//! changes. A library used without the binary (unit tests) reports `unknown`.
use std::sync::OnceLock;

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

pub mod user_code;

pub use user_code::{AgentCode, BinaryCode, CrateCode, FileHash, SdkInfo, UserCrate};

/// The code that produced an output.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct CodeVersion {
    /// The workspace crates' version.
    pub version: String,
    /// Git commit of the build (`unknown` outside a git checkout, e.g. from a tarball).
    pub commit: String,
    /// Whether the tree had uncommitted changes at build time (`None`: unknown).
    pub dirty: Option<bool>,
}

impl CodeVersion {
    /// `0.1.0 (abc123…, dirty)`: one line for tables and logs.
    pub fn label(&self) -> String {
        let short: String = self.commit.chars().take(12).collect();
        let state = match self.dirty {
            Some(true) => ", dirty",
            Some(false) => "",
            None => ", dirty unknown",
        };
        format!("{} ({short}{state})", self.version)
    }
}

static CODE: OnceLock<CodeVersion> = OnceLock::new();

/// Installs the binary's code version (first call wins; later calls are ignored).
pub fn install_code(code: CodeVersion) {
    let _ = CODE.set(code);
}

/// The installed code version, or this crate's version with an unknown commit.
pub fn code() -> CodeVersion {
    CODE.get().cloned().unwrap_or_else(|| CodeVersion {
        version: env!("CARGO_PKG_VERSION").to_string(),
        commit: "unknown".into(),
        dirty: None,
    })
}

static PROGRAM: OnceLock<String> = OnceLock::new();

/// Installs the name the binary calls itself in messages (first call wins): a user's binary
/// built on swarm-cli (`my-swarm`) is not `swarm`.
pub fn install_program(name: &str) {
    let _ = PROGRAM.set(name.to_string());
}

/// The installed program name, or `swarm`.
pub fn program() -> &'static str {
    PROGRAM.get().map_or("swarm", String::as_str)
}

/// The program name of a process started as `argv0`: its file name (`/x/my-swarm` →
/// `my-swarm`), or `swarm` when there is none.
pub fn program_of(argv0: Option<&std::ffi::OsStr>) -> String {
    argv0
        .map(std::path::Path::new)
        .and_then(std::path::Path::file_name)
        .map(|n| n.to_string_lossy().into_owned())
        .filter(|n| !n.is_empty())
        .unwrap_or_else(|| "swarm".to_string())
}

/// The exact command line of this process, each argument quoted when it needs to be.
pub fn command_line() -> String {
    std::env::args()
        .map(|a| {
            if !a.is_empty()
                && a.chars()
                    .all(|c| c.is_ascii_alphanumeric() || "-_./=:,+@%".contains(c))
            {
                a
            } else {
                format!("'{}'", a.replace('\'', r"'\''"))
            }
        })
        .collect::<Vec<_>>()
        .join(" ")
}

/// SHA-256 (hex) of a text: the hash of a resolved scenario or of a sweep file.
pub fn sha256_hex(text: &str) -> String {
    hex(&Sha256::digest(text.as_bytes()))
}

/// Lowercase hex of `bytes`.
pub(crate) fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// Provenance of one run: written as the `provenance` field of its metrics.json.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Provenance {
    pub code: CodeVersion,
    /// The command line that started the run (for a sweep case: the sweep's).
    pub command: String,
    /// Scenario name.
    pub scenario: String,
    /// SHA-256 of the resolved scenario (every default and override applied), hex.
    pub scenario_sha256: String,
    /// What flew: the scenario's policy, a user agent's name, or each part of a mixed swarm
    /// with its drones (`mine (0-7) + orca-alpha (8-15)`; `plan::names::policy_label`).
    pub policy: String,
    /// The scenario's `[policy.params]` (every agent's map holds them).
    #[serde(default)]
    pub policy_params: serde_json::Map<String, serde_json::Value>,
    /// SHA-256 of `policy_params` as compact JSON with sorted keys (of `{}` without any).
    #[serde(default)]
    pub policy_params_sha256: String,
    pub seed: u64,
    /// Each user agent's code (empty when every drone flies the built-in agent).
    #[serde(default)]
    pub agents: Vec<AgentCode>,
    /// The binary that flew the run when it is a user's, built on the Rust SDK
    /// (`swarm_cli::main_for`): its executable's hash and its crate's git state.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub binary: Option<BinaryCode>,
}

impl Provenance {
    /// The provenance of flying `s` from this process with its built-in agents.
    pub fn of(s: &swarm_world::scenario::Scenario) -> Provenance {
        let params: std::collections::BTreeMap<_, _> = s.policy.params.iter().collect();
        Provenance {
            code: code(),
            command: command_line(),
            scenario: s.name.clone(),
            scenario_sha256: scenario_hash(s),
            policy: s.policy.name.clone(),
            policy_params: s.policy.params.clone(),
            policy_params_sha256: sha256_hex(&serde_json::to_string(&params).unwrap_or_default()),
            seed: s.seed,
            agents: Vec::new(),
            binary: user_code::binary(),
        }
    }
}

/// SHA-256 of the resolved scenario's canonical JSON (field order fixed by the type).
pub fn scenario_hash(s: &swarm_world::scenario::Scenario) -> String {
    sha256_hex(&serde_json::to_string(s).unwrap_or_default())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_program_is_named_from_its_own_file() {
        use std::ffi::OsStr;
        assert_eq!(
            program_of(Some(OsStr::new("/opt/bin/my-swarm"))),
            "my-swarm"
        );
        assert_eq!(program_of(Some(OsStr::new("my-swarm"))), "my-swarm");
        assert_eq!(program_of(Some(OsStr::new("/"))), "swarm");
        assert_eq!(program_of(Some(OsStr::new(""))), "swarm");
        assert_eq!(program_of(None), "swarm");
    }

    #[test]
    fn hashes_labels_and_quoting() {
        assert_eq!(
            sha256_hex(""),
            "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"
        );
        let c = CodeVersion {
            version: "0.1.0".into(),
            commit: "0123456789abcdef".into(),
            dirty: Some(true),
        };
        assert_eq!(c.label(), "0.1.0 (0123456789ab, dirty)");
        assert!(!command_line().is_empty());
        let s = swarm_world::scenario::load_str(
            swarm_world::scenario::DEFAULT_TOML,
            "default",
            &Default::default(),
        )
        .expect("default scenario");
        let p = Provenance::of(&s);
        assert_eq!(p.scenario_sha256.len(), 64);
        assert_eq!(p.scenario_sha256, scenario_hash(&s));
        assert_eq!(
            (p.seed, p.policy.as_str()),
            (s.seed, s.policy.name.as_str())
        );
        assert_eq!(p.policy_params_sha256, sha256_hex("{}"), "no params");
        let mut s2 = s.clone();
        s2.policy
            .params
            .insert("gain".into(), serde_json::json!(1.5));
        let p2 = Provenance::of(&s2);
        assert_eq!(p2.policy_params_sha256, sha256_hex(r#"{"gain":1.5}"#));
        assert_eq!(p2.policy_params["gain"], 1.5);
    }
}
