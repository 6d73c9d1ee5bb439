//! The user's code behind a run, for `provenance` in `metrics.json`, `run.json` and every
//! sweep row:
//!
//! * per user agent ([`AgentCode`]): its name, drones and command, the executable the command
//!   runs (resolved through `PATH`, symlinks followed) and every other existing file the
//!   command names (the script), each with its SHA-256, and the SDK the agent announced;
//! * the SDK announcement: an agent built on an SDK writes one line, [`SDK_PREFIX`] and a
//!   JSON object, to its log when it starts (the Python SDK's `silent_swarm.run`/`fly`, the
//!   Rust SDK's `agent` role: [`sdk_announcement`]); the orchestrator reads it from the log
//!   after the run. It is what the agent says about itself, like any self-report;
//! * a binary built on the Rust SDK with `swarm_cli::main_for(registry,
//!   swarm_cli::user_crate!())` knows its crate's name, version and folder
//!   ([`UserCrate`]); the folder's git commit and dirty flag are read during the run (the
//!   work tree's state then, not at build time: rebuild before a run that counts), for an
//!   agent command running such a binary when the run ends, for such a binary flying the
//!   run itself ([`BinaryCode`]) when it starts.
use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, OnceLock};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::plan::UserAgent;

/// What starts an SDK's announcement line in an agent's log.
pub const SDK_PREFIX: &str = "silent-swarm-sdk: ";

/// How much of a log is searched for the announcement.
const ANNOUNCEMENT_WITHIN_BYTES: u64 = 64 * 1024;

/// A user's crate built on the Rust SDK, as `swarm_cli::user_crate!()` captures it in that
/// crate (`CARGO_PKG_NAME`, `CARGO_PKG_VERSION`, `CARGO_MANIFEST_DIR`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UserCrate {
    /// Package name.
    pub name: &'static str,
    /// Package version.
    pub version: &'static str,
    /// The package's folder when it was built.
    pub manifest_dir: &'static str,
}

static USER_CRATE: OnceLock<UserCrate> = OnceLock::new();

/// Installs the crate of this binary (first call wins): `swarm_cli::main_for` does.
pub fn install_user_crate(c: UserCrate) {
    let _ = USER_CRATE.set(c);
}

/// The installed user crate, if this binary is a user's.
pub fn user_crate() -> Option<UserCrate> {
    USER_CRATE.get().copied()
}

/// A crate's identity and its git state.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, Default)]
pub struct CrateCode {
    /// Package name.
    pub name: String,
    /// Package version.
    pub version: String,
    /// Its folder.
    pub dir: String,
    /// `git rev-parse HEAD` in the folder (`unknown` outside a git work tree).
    pub commit: String,
    /// Uncommitted changes to tracked files of that work tree (None: unknown).
    pub dirty: Option<bool>,
}

/// The SDK an agent announced.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, Default)]
pub struct SdkInfo {
    /// `python` or `rust`.
    pub name: String,
    /// Its version (`silent_swarm.__version__`; the Rust SDK crates' version).
    pub version: String,
    /// The Rust SDK: the Silent Swarm commit it was built from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub commit: Option<String>,
    /// The Rust SDK: the user's crate of the binary, with its git state.
    #[serde(default, rename = "crate", skip_serializing_if = "Option::is_none")]
    pub krate: Option<CrateCode>,
}

/// A file and its SHA-256.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, Default)]
pub struct FileHash {
    /// Absolute path.
    pub path: String,
    /// SHA-256 of its bytes, hex.
    pub sha256: String,
}

/// One user agent's code.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, Default)]
pub struct AgentCode {
    /// Its name (`provenance.policy` shows it).
    pub name: String,
    /// The drones it flew (`0-7`, `2,5-6`).
    pub drones: String,
    /// Its command, before substitution.
    pub cmd: String,
    /// The executable the command runs, resolved through `PATH` with symlinks followed
    /// (None: not found).
    pub exe: Option<String>,
    /// SHA-256 of that executable.
    pub exe_sha256: Option<String>,
    /// Every other existing file the command names (the script), with its SHA-256.
    pub files: Vec<FileHash>,
    /// The SDK the agent announced in its log (None: none announced, e.g. a program on no
    /// SDK, or an agent that never started).
    pub sdk: Option<SdkInfo>,
}

/// A user's binary built on the Rust SDK that flew the run (orchestrator and built-in
/// agents alike).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, Default)]
pub struct BinaryCode {
    /// The name it calls itself (its file name).
    pub program: String,
    /// Its executable.
    pub exe: String,
    /// SHA-256 of the executable.
    pub exe_sha256: String,
    /// The Silent Swarm (Rust SDK) version it is built on.
    pub sdk_version: String,
    /// Its crate (None: built with `main_with`, which does not know it).
    #[serde(default, rename = "crate", skip_serializing_if = "Option::is_none")]
    pub krate: Option<CrateCode>,
}

/// The line the Rust SDK's agent role writes to its log when it starts.
pub fn sdk_announcement() -> String {
    let code = super::code();
    let mut v = serde_json::json!({
        "sdk": "rust",
        "version": code.version,
        "commit": code.commit,
    });
    if let Some(c) = user_crate() {
        v["crate"] = serde_json::json!({
            "name": c.name, "version": c.version, "dir": c.manifest_dir,
        });
    }
    format!("{SDK_PREFIX}{v}")
}

#[derive(Deserialize)]
struct Announced {
    sdk: String,
    version: String,
    #[serde(default)]
    commit: Option<String>,
    #[serde(default, rename = "crate")]
    krate: Option<AnnouncedCrate>,
}

#[derive(Deserialize)]
struct AnnouncedCrate {
    name: String,
    version: String,
    dir: String,
}

/// The SDK announced in `log` (its first announcement line within the first 64 KiB), with
/// the git state of the crate it names.
pub fn read_announcement(log: &Path) -> Option<SdkInfo> {
    let mut text = String::new();
    std::fs::File::open(log)
        .ok()?
        .take(ANNOUNCEMENT_WITHIN_BYTES)
        .read_to_string(&mut text)
        .ok()?;
    let line = text.lines().find_map(|l| {
        let at = l.find(SDK_PREFIX)?;
        Some(&l[at + SDK_PREFIX.len()..])
    })?;
    let a: Announced = serde_json::from_str(line.trim()).ok()?;
    Some(SdkInfo {
        name: a.sdk,
        version: a.version,
        commit: a.commit,
        krate: a
            .krate
            .map(|c| crate_code(&c.name, &c.version, Path::new(&c.dir))),
    })
}

/// `name`/`version` with the git state of `dir`.
fn crate_code(name: &str, version: &str, dir: &Path) -> CrateCode {
    let (commit, dirty) = git_state(dir);
    CrateCode {
        name: name.to_string(),
        version: version.to_string(),
        dir: dir.display().to_string(),
        commit,
        dirty,
    }
}

/// `git rev-parse HEAD` and whether tracked files differ from it, in `dir` (cached per
/// folder for the process: a sweep asks once).
fn git_state(dir: &Path) -> (String, Option<bool>) {
    static CACHE: Mutex<BTreeMap<PathBuf, (String, Option<bool>)>> = Mutex::new(BTreeMap::new());
    let mut cache = CACHE.lock().unwrap_or_else(|p| p.into_inner());
    if let Some(hit) = cache.get(dir) {
        return hit.clone();
    }
    let git = |args: &[&str]| {
        let o = std::process::Command::new("git")
            .arg("-C")
            .arg(dir)
            .args(args)
            .stdin(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .output()
            .ok()?;
        o.status
            .success()
            .then(|| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    let state = match git(&["rev-parse", "HEAD"]).filter(|c| !c.is_empty()) {
        Some(commit) => {
            let dirty =
                git(&["status", "--porcelain", "--untracked-files=no"]).map(|s| !s.is_empty());
            (commit, dirty)
        }
        None => ("unknown".to_string(), None),
    };
    cache.insert(dir.to_path_buf(), state.clone());
    state
}

/// SHA-256 of the file at `path` (hex), cached per (path, size, modification time) for the
/// process; None when it cannot be read.
pub fn file_sha256(path: &Path) -> Option<String> {
    type Key = (PathBuf, u64, Option<std::time::SystemTime>);
    static CACHE: Mutex<BTreeMap<Key, String>> = Mutex::new(BTreeMap::new());
    let meta = std::fs::metadata(path).ok().filter(|m| m.is_file())?;
    let key = (path.to_path_buf(), meta.len(), meta.modified().ok());
    if let Some(hit) = CACHE.lock().unwrap_or_else(|p| p.into_inner()).get(&key) {
        return Some(hit.clone());
    }
    let mut file = std::fs::File::open(path).ok()?;
    let mut hasher = Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    loop {
        match file.read(&mut buf) {
            Ok(0) => break,
            Ok(n) => hasher.update(&buf[..n]),
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(_) => return None,
        }
    }
    let hex = super::hex(&hasher.finalize());
    CACHE
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .insert(key, hex.clone());
    Some(hex)
}

/// The executable `word` names: a path (relative to `cwd`) when it has a `/`, else the first
/// executable file of that name in `PATH`; symlinks followed.
fn resolve_program(word: &str, cwd: &Path) -> Option<PathBuf> {
    use std::os::unix::fs::PermissionsExt;
    let executable = |p: &Path| {
        std::fs::metadata(p).is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
    };
    let found = if word.contains('/') {
        Some(cwd.join(word)).filter(|p| executable(p))
    } else {
        std::env::var_os("PATH").and_then(|paths| {
            std::env::split_paths(&paths)
                .map(|d| if d.is_absolute() { d } else { cwd.join(d) }.join(word))
                .find(|p| executable(p))
        })
    }?;
    std::fs::canonicalize(&found).ok()
}

/// The static part of `agent`'s code (everything but the SDK, which its log tells after the
/// run): its command with `{swarm}` as `swarm_exe`, run from `cwd`.
pub fn agent_code(agent: &UserAgent, swarm_exe: &Path, cwd: &Path) -> AgentCode {
    let first = agent.drones.first().copied().unwrap_or(0);
    let line = crate::plan::substitute(&agent.cmd, "RUN", first, swarm_exe);
    let exe = crate::plan::names::program_words(&line)
        .first()
        .and_then(|w| resolve_program(w, cwd));
    let mut files = Vec::new();
    for p in swarm_sandbox::plan::named_paths(&line, cwd) {
        let real = std::fs::canonicalize(&p).unwrap_or(p);
        if Some(&real) == exe.as_ref()
            || files.iter().any(|f: &FileHash| Path::new(&f.path) == real)
        {
            continue;
        }
        if let Some(sha256) = file_sha256(&real) {
            files.push(FileHash {
                path: real.display().to_string(),
                sha256,
            });
        }
    }
    AgentCode {
        name: agent.name.clone(),
        drones: crate::plan::remote::range_text(&agent.drones),
        cmd: agent.cmd.clone(),
        exe_sha256: exe.as_deref().and_then(file_sha256),
        exe: exe.map(|p| p.display().to_string()),
        files,
        sdk: None,
    }
}

/// Fills in `code.sdk` from the first of `logs` (its drones' logs) that holds an
/// announcement.
pub fn read_sdk(code: &mut AgentCode, logs: impl IntoIterator<Item = PathBuf>) {
    code.sdk = logs.into_iter().find_map(|l| read_announcement(&l));
}

/// This binary's code when it is a user's (it installed its crate, or calls itself other
/// than `swarm`), computed once per process.
pub fn binary() -> Option<BinaryCode> {
    static BINARY: OnceLock<Option<BinaryCode>> = OnceLock::new();
    BINARY
        .get_or_init(|| {
            let krate = user_crate();
            if krate.is_none() && super::program() == "swarm" {
                return None;
            }
            let exe = std::env::current_exe().ok()?;
            Some(BinaryCode {
                program: super::program().to_string(),
                exe_sha256: file_sha256(&exe).unwrap_or_default(),
                exe: exe.display().to_string(),
                sdk_version: super::code().version,
                krate: krate.map(|c| crate_code(c.name, c.version, Path::new(c.manifest_dir))),
            })
        })
        .clone()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_agent_code_hashes_the_resolved_program_and_the_script() {
        let dir = tempfile::tempdir().expect("tempdir");
        let script = dir.path().join("my.py");
        std::fs::write(&script, "print(1)\n").expect("write");
        let agent = UserAgent {
            name: "mine".into(),
            cmd: "sh my.py --run {run} --id {id} > /dev/null".into(),
            drones: vec![0, 1, 2, 5],
        };
        let code = agent_code(&agent, Path::new("/bin/true"), dir.path());
        assert_eq!(code.drones, "0-2,5");
        let sh = std::fs::canonicalize(resolve_program("sh", dir.path()).expect("sh on PATH"))
            .expect("real");
        assert_eq!(code.exe.as_deref(), Some(sh.to_str().expect("utf-8")));
        assert_eq!(code.exe_sha256, file_sha256(&sh));
        assert_eq!(code.exe_sha256.as_ref().map(String::len), Some(64));
        let real = std::fs::canonicalize(&script).expect("real");
        assert_eq!(
            code.files,
            vec![FileHash {
                path: real.display().to_string(),
                sha256: crate::provenance::sha256_hex("print(1)\n"),
            }],
            "the script, not /dev/null (no regular file)"
        );
        let missing = UserAgent {
            cmd: "./no-such-program".into(),
            ..agent
        };
        let code = agent_code(&missing, Path::new("/bin/true"), dir.path());
        assert_eq!((code.exe, code.exe_sha256), (None, None));
    }

    #[test]
    fn the_announcement_is_read_back_from_a_log() {
        let dir = tempfile::tempdir().expect("tempdir");
        let log = dir.path().join("agent-0.log");
        std::fs::write(
            &log,
            format!(
                "starting\n2024 INFO {SDK_PREFIX}{{\"sdk\":\"python\",\"version\":\"9.8.7\",\"python\":\"3.11\"}}\n"
            ),
        )
        .expect("write");
        let sdk = read_announcement(&log).expect("announced");
        assert_eq!(
            (sdk.name.as_str(), sdk.version.as_str()),
            ("python", "9.8.7")
        );
        assert_eq!(sdk.krate, None);
        let rust = dir.path().join("agent-1.log");
        let line = format!(
            "{SDK_PREFIX}{{\"sdk\":\"rust\",\"version\":\"0.1.0\",\"crate\":{{\"name\":\"c\",\"version\":\"2.0.0\",\"dir\":{:?}}}}}\n",
            dir.path().display().to_string()
        );
        std::fs::write(&rust, line).expect("write");
        let sdk = read_announcement(&rust).expect("announced");
        let c = sdk.krate.expect("a crate");
        assert_eq!((c.name.as_str(), c.version.as_str()), ("c", "2.0.0"));
        assert_eq!(
            (c.commit.as_str(), c.dirty),
            ("unknown", None),
            "not a git tree"
        );
        let mut code = AgentCode::default();
        read_sdk(&mut code, [dir.path().join("none.log"), log]);
        assert_eq!(code.sdk.map(|s| s.version), Some("9.8.7".to_string()));
        let ours: serde_json::Value = serde_json::from_str(
            sdk_announcement()
                .strip_prefix(SDK_PREFIX)
                .expect("prefixed"),
        )
        .expect("json");
        assert_eq!(ours["sdk"], "rust");
    }
}
