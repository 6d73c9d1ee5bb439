//! Stamps the `swarm` binary with the git commit and whether the tree was dirty, for the
//! provenance of every output (swarm_runtime::provenance). Outside a git checkout (a
//! tarball) both are `unknown`. Reruns when HEAD, the index or any source folder of the
//! workspace changes, so the dirty flag follows edits; only this leaf crate rebuilds.
//!
//! It also stamps a build id, a hash of every source the binaries link: `swarm run` uses
//! the lean `swarm-agent` beside it only when that one carries the same id (a `cargo run`
//! rebuilds `swarm` alone and would otherwise fly a stale agent).
use std::hash::{Hash, Hasher};
use std::path::{Path, PathBuf};
use std::process::Command;

fn git(root: &Path, args: &[&str]) -> Option<String> {
    let o = Command::new("git")
        .arg("-C")
        .arg(root)
        .args(args)
        .output()
        .ok()?;
    o.status
        .success()
        .then(|| String::from_utf8_lossy(&o.stdout).trim().to_string())
}

fn main() {
    let manifest = std::env::var("CARGO_MANIFEST_DIR").unwrap_or_else(|_| ".".into());
    let root = Path::new(&manifest).join("../..");
    let commit = git(&root, &["rev-parse", "HEAD"]).filter(|c| !c.is_empty());
    let dirty = commit.as_ref().and_then(|_| {
        git(&root, &["status", "--porcelain", "--untracked-files=no"]).map(|s| !s.is_empty())
    });
    println!(
        "cargo:rustc-env=SWARM_GIT_COMMIT={}",
        commit.as_deref().unwrap_or("unknown")
    );
    println!(
        "cargo:rustc-env=SWARM_GIT_DIRTY={}",
        dirty.map_or("unknown", |d| if d { "true" } else { "false" })
    );
    for p in ["HEAD", "index", "packed-refs"] {
        if let Some(path) = git(&root, &["rev-parse", "--git-path", p]) {
            let path = Path::new(&path);
            let abs = if path.is_absolute() {
                path.to_path_buf()
            } else {
                root.join(path)
            };
            println!("cargo:rerun-if-changed={}", abs.display());
        }
    }
    if let Some(head_ref) = git(&root, &["symbolic-ref", "-q", "HEAD"]) {
        if let Some(path) = git(&root, &["rev-parse", "--git-path", &head_ref]) {
            let path = Path::new(&path);
            let abs = if path.is_absolute() {
                path.to_path_buf()
            } else {
                root.join(path)
            };
            println!("cargo:rerun-if-changed={}", abs.display());
        }
    }
    // Source folders (a folder is scanned recursively): an edit flips the dirty flag.
    let sources = [
        "world",
        "agent",
        "orchestrator/runtime",
        "orchestrator/lab",
        "orchestrator/cli/src",
        "Cargo.toml",
        "Cargo.lock",
    ];
    println!(
        "cargo:rustc-env=SWARM_BUILD_ID={}",
        build_id(&root, &sources)
    );
    for dir in sources {
        let p = root.join(dir);
        if p.exists() {
            println!("cargo:rerun-if-changed={}", p.display());
        }
    }
    println!("cargo:rerun-if-changed=build.rs");
}

/// A hash of the contents of every file under `sources` (sorted paths), the profile and
/// the target: equal ids mean binaries built from the same code the same way.
fn build_id(root: &Path, sources: &[&str]) -> String {
    let mut files = Vec::new();
    for s in sources {
        collect(&root.join(s), &mut files);
    }
    files.sort();
    // SipHash with fixed keys: the same input gives the same id on every build.
    #[allow(deprecated)]
    let mut h = std::hash::SipHasher::new();
    for f in &files {
        f.strip_prefix(root).unwrap_or(f).hash(&mut h);
        std::fs::read(f).unwrap_or_default().hash(&mut h);
    }
    for var in ["PROFILE", "TARGET", "OPT_LEVEL", "DEBUG"] {
        std::env::var(var).unwrap_or_default().hash(&mut h);
    }
    let mut features: Vec<String> = std::env::vars()
        .map(|(k, _)| k)
        .filter(|k| k.starts_with("CARGO_FEATURE_"))
        .collect();
    features.sort();
    features.hash(&mut h);
    format!("{:016x}", h.finish())
}

fn collect(path: &Path, out: &mut Vec<PathBuf>) {
    match std::fs::read_dir(path) {
        Ok(entries) => {
            for e in entries.flatten() {
                collect(&e.path(), out);
            }
        }
        Err(_) if path.is_file() => out.push(path.to_path_buf()),
        Err(_) => {}
    }
}
