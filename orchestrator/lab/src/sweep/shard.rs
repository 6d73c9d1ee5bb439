//! Shards: `--shard K/N` flies the cases at grid positions K-1, K-1+N, K-1+2N, … (round
//! robin over the grid order, so every shard gets a mix of families, values and seeds and
//! sizes differ by at most one). The split depends only on the grid, so it is stable while
//! the sweep file (and the scenarios it names) are unchanged. Every output folder carries a
//! `sweep.json` manifest naming the sweep (its hash), the code and the shard, which merge
//! and resume check.
//!
//! Layout ([`default_out`]): the whole sweep goes to `sweeps/out/<name>/`, its shards beside
//! it, to `sweeps/out/<name>-shards/shard-K-of-N/`, so that `swarm sweep merge
//! sweeps/out/<name> sweeps/out/<name>-shards/shard-*-of-N` fills the folder the unsharded
//! sweep would have. No sweep folder is inside another ([`refuse_nested`]).
use std::path::{Path, PathBuf};
use std::str::FromStr;

use serde::{Deserialize, Serialize};
use swarm_runtime::provenance::{self, CodeVersion};

use super::grid::Case;
use super::{io, SweepError};

/// `K/N`: the K-th (1-based) of N slices.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ShardSpec {
    /// Which slice, 1 ≤ k ≤ n.
    pub k: usize,
    /// How many slices.
    pub n: usize,
}

impl ShardSpec {
    /// The whole grid.
    pub const ALL: ShardSpec = ShardSpec { k: 1, n: 1 };

    /// Whether the case at grid position `index` is in this slice.
    pub fn holds(&self, index: usize) -> bool {
        index % self.n == self.k - 1
    }

    /// `shard-K-of-N`, the default folder name of a shard.
    pub fn folder(&self) -> String {
        format!("shard-{}-of-{}", self.k, self.n)
    }
}

impl std::fmt::Display for ShardSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.k, self.n)
    }
}

impl FromStr for ShardSpec {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("`{s}`: a shard is K/N with 1 <= K <= N, e.g. 2/4");
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let k: usize = k.trim().parse().map_err(|_| bad())?;
        let n: usize = n.trim().parse().map_err(|_| bad())?;
        if k == 0 || n == 0 || k > n {
            return Err(bad());
        }
        Ok(ShardSpec { k, n })
    }
}

/// The output folder of `shard` of the sweep `name` when `--out` is not given:
/// `sweeps/out/<name>` for the whole sweep, `sweeps/out/<name>-shards/shard-K-of-N` for a
/// shard (beside the whole sweep's folder, never inside it).
pub fn default_out(name: &str, shard: ShardSpec) -> PathBuf {
    let root = PathBuf::from("sweeps/out");
    if shard == ShardSpec::ALL {
        root.join(name)
    } else {
        root.join(format!("{name}-shards")).join(shard.folder())
    }
}

/// Refuses an output folder `out` inside another sweep's folder (an enclosing folder that
/// holds a `sweep.json`): a shard or a merge inside the unsharded output would mix their
/// files. `what` names the command in the message.
pub fn refuse_nested(out: &Path, what: &str) -> Result<(), SweepError> {
    let abs = std::env::current_dir()
        .map(|cwd| cwd.join(out))
        .unwrap_or_else(|_| out.to_path_buf());
    for parent in abs.ancestors().skip(1) {
        if parent.join("sweep.json").is_file() {
            return Err(SweepError::File {
                path: out.display().to_string(),
                message: format!(
                    "is inside {}, the folder of another sweep (it has a sweep.json): {what} into a folder beside it, e.g. {}",
                    parent.display(),
                    parent
                        .parent()
                        .map(|p| p.join(format!(
                            "{}-shards",
                            parent.file_name().map_or("sweep".into(), |n| n.to_string_lossy())
                        )))
                        .unwrap_or_default()
                        .display()
                ),
            });
        }
    }
    Ok(())
}

/// What identifies one case in tables and plots (no scenario text).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct CaseLabel {
    /// `family|value|policy|agents|seed`.
    pub key: String,
    /// Family.
    pub family: String,
    /// Parameter key ("" without).
    pub param: String,
    /// Parameter value ("" without).
    pub value: String,
    /// What flies it, as its row's `policy` column names it ([`Case::policy_label`]).
    pub policy: String,
}

impl Case {
    /// The case's label.
    pub fn label(&self) -> CaseLabel {
        CaseLabel {
            key: self.key.clone(),
            family: self.family.clone(),
            param: self.param.clone(),
            value: self.value.clone(),
            policy: self.policy_label.clone(),
        }
    }
}

/// `sweep.json`: which sweep, code and shard wrote a folder.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Manifest {
    /// The sweep's name.
    pub name: String,
    /// SHA-256 of the sweep file's text and of every case's resolved scenario text.
    pub sweep_sha256: String,
    /// The code that flies the cases.
    pub code: CodeVersion,
    /// The slice of the grid in this folder.
    pub shard: ShardSpec,
    /// The command line that created the folder.
    pub command: String,
    /// The sweep file, absolute (for `swarm run --case KEY --sweep DIR`).
    #[serde(default)]
    pub file: String,
    /// The whole grid, in order (every shard lists all of it, so a merge knows what is missing).
    pub grid: Vec<CaseLabel>,
}

impl Manifest {
    /// The manifest of `shard` of the sweep `name` read from `file_text` with `cases`.
    pub fn new(
        name: &str,
        file: &Path,
        file_text: &str,
        cases: &[Case],
        shard: ShardSpec,
    ) -> Manifest {
        let mut all = String::from(file_text);
        for c in cases {
            all.push('\0');
            all.push_str(&c.key);
            all.push('\0');
            all.push_str(&c.scenario_text);
        }
        Manifest {
            name: name.to_string(),
            sweep_sha256: provenance::sha256_hex(&all),
            code: provenance::code(),
            shard,
            command: provenance::command_line(),
            file: std::fs::canonicalize(file)
                .unwrap_or_else(|_| file.to_path_buf())
                .display()
                .to_string(),
            grid: cases.iter().map(Case::label).collect(),
        }
    }

    /// Whether `other` describes the same sweep, code and shard (the command may differ).
    pub fn same_run(&self, other: &Manifest) -> bool {
        self.name == other.name
            && self.sweep_sha256 == other.sweep_sha256
            && self.code == other.code
            && self.shard == other.shard
    }

    /// Reads `dir/sweep.json` (None when absent).
    pub fn read(dir: &Path) -> Result<Option<Manifest>, SweepError> {
        let p = dir.join("sweep.json");
        let text = match std::fs::read_to_string(&p) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(io(&p)(e)),
        };
        serde_json::from_str(&text)
            .map(Some)
            .map_err(|e| SweepError::File {
                path: p.display().to_string(),
                message: format!("not a sweep manifest: {e}"),
            })
    }

    /// Writes `dir/sweep.json`.
    pub fn write(&self, dir: &Path) -> Result<(), SweepError> {
        let p = dir.join("sweep.json");
        let text = serde_json::to_string_pretty(self).unwrap_or_default();
        std::fs::write(&p, text + "\n").map_err(io(&p))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shard_specs_parse_and_slices_partition_the_grid() {
        assert_eq!("2/4".parse::<ShardSpec>(), Ok(ShardSpec { k: 2, n: 4 }));
        for bad in ["0/3", "4/3", "3", "a/b", "1/0", ""] {
            let e = bad.parse::<ShardSpec>().expect_err(bad);
            assert!(e.contains("K/N"), "{e}");
        }
        let n = 3;
        let sizes: Vec<usize> = (1..=n)
            .map(|k| (0..10).filter(|&i| ShardSpec { k, n }.holds(i)).count())
            .collect();
        assert_eq!(sizes, [4, 3, 3]);
        for i in 0..10 {
            let owners = (1..=n).filter(|&k| ShardSpec { k, n }.holds(i)).count();
            assert_eq!(owners, 1, "case {i} in exactly one shard");
        }
        assert_eq!(ShardSpec { k: 2, n: 3 }.folder(), "shard-2-of-3");
    }

    #[test]
    fn shards_go_beside_the_whole_sweep_and_no_sweep_folder_nests_in_another() {
        let whole = default_out("paper", ShardSpec::ALL);
        let shard = default_out("paper", ShardSpec { k: 2, n: 4 });
        assert_eq!(whole, Path::new("sweeps/out/paper"));
        assert_eq!(shard, Path::new("sweeps/out/paper-shards/shard-2-of-4"));
        assert!(
            !shard.starts_with(&whole),
            "a shard is not inside the whole sweep's folder"
        );
        let dir = tempfile::tempdir().expect("tempdir");
        let sweep = dir.path().join("paper");
        std::fs::create_dir_all(&sweep).expect("mkdir");
        refuse_nested(&sweep.join("shard-1-of-2"), "fly the shard").expect("no sweep.json yet");
        std::fs::write(sweep.join("sweep.json"), "{}").expect("write");
        refuse_nested(&sweep, "fly").expect("the folder itself is fine (a resume)");
        let e = refuse_nested(&sweep.join("shard-1-of-2"), "fly the shard").expect_err("nested");
        assert!(
            e.is_input() && e.to_string().contains("folder of another sweep"),
            "{e}"
        );
        assert!(
            e.to_string().contains("paper-shards"),
            "names a place beside it: {e}"
        );
    }
}
