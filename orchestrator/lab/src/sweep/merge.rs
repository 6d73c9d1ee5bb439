//! `swarm sweep merge OUT DIR...`: the shard folders of one sweep into one folder, as if it
//! had been flown in one process. Refuses folders of another sweep (file or scenarios
//! changed) or of another code version; reports the cases no shard has and the cases more
//! than one has (the first in shard order is kept). Rows are written in grid order, so the
//! result does not depend on the order of the folders.
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::csv::{csv_field, losses_header, parse_csv_line, read_results, Row};
use super::plots::write_summary;
use super::shard::{Manifest, ShardSpec};
use super::{io, SweepError};

/// What a merge did.
#[derive(Debug, Clone)]
pub struct MergeOutcome {
    /// Output folder.
    pub out: PathBuf,
    /// Cases in the grid.
    pub cases: usize,
    /// Rows written.
    pub rows: usize,
    /// Case keys no folder has, in grid order.
    pub missing: Vec<String>,
    /// Case keys found in more than one folder, with the folders.
    pub duplicates: Vec<(String, Vec<PathBuf>)>,
}

fn bad(path: &Path, message: String) -> SweepError {
    SweepError::File {
        path: path.display().to_string(),
        message,
    }
}

/// One input folder: its manifest, results and losses lines by case.
struct Shard {
    dir: PathBuf,
    manifest: Manifest,
    header: Vec<String>,
    rows: Vec<Row>,
    losses: BTreeMap<String, Vec<String>>,
}

fn read_shard(dir: &Path) -> Result<Shard, SweepError> {
    let manifest = Manifest::read(dir)?.ok_or_else(|| {
        bad(
            dir,
            "no sweep.json: not the output folder of `swarm sweep` (or written before shards existed)".into(),
        )
    })?;
    let (header, rows) = read_results(&dir.join("results.csv"))?;
    let lpath = dir.join("losses.csv");
    let mut losses: BTreeMap<String, Vec<String>> = BTreeMap::new();
    match std::fs::read_to_string(&lpath) {
        Ok(text) => {
            let mut lines = text.lines();
            if let Some(h) = lines.next() {
                if h != losses_header() {
                    return Err(bad(&lpath, "its columns differ from this version's".into()));
                }
            }
            for l in lines.filter(|l| !l.trim().is_empty()) {
                let key = parse_csv_line(l).into_iter().next().unwrap_or_default();
                losses.entry(key).or_default().push(l.to_string());
            }
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => return Err(io(&lpath)(e)),
    }
    Ok(Shard {
        dir: dir.to_path_buf(),
        manifest,
        header,
        rows,
        losses,
    })
}

/// Merges the sweep folders `dirs` into `out`.
pub fn merge(out: &Path, dirs: &[PathBuf]) -> Result<MergeOutcome, SweepError> {
    if dirs.is_empty() {
        return Err(bad(out, "give at least one shard folder to merge".into()));
    }
    let mut shards = dirs
        .iter()
        .map(|d| read_shard(d))
        .collect::<Result<Vec<_>, _>>()?;
    // Shard order, not argument order: the kept duplicate is the same however they are named.
    shards.sort_by(|a, b| {
        (a.manifest.shard.n, a.manifest.shard.k, &a.dir).cmp(&(
            b.manifest.shard.n,
            b.manifest.shard.k,
            &b.dir,
        ))
    });
    let first = &shards[0];
    for s in &shards[1..] {
        let (a, b) = (&first.manifest, &s.manifest);
        if a.name != b.name || a.sweep_sha256 != b.sweep_sha256 {
            return Err(bad(
                &s.dir,
                format!(
                    "is sweep `{}` (hash {}…) but {} is sweep `{}` (hash {}…): shards of different sweep files (or scenarios) do not merge",
                    b.name, &b.sweep_sha256[..12.min(b.sweep_sha256.len())],
                    first.dir.display(), a.name, &a.sweep_sha256[..12.min(a.sweep_sha256.len())]
                ),
            ));
        }
        if a.code != b.code {
            return Err(bad(
                &s.dir,
                format!(
                    "was flown by {} but {} by {}: shards of different code versions do not merge (rerun one with the other's build)",
                    b.code.label(),
                    first.dir.display(),
                    a.code.label()
                ),
            ));
        }
        if !s.header.is_empty() && !first.header.is_empty() && s.header != first.header {
            return Err(bad(
                &s.dir.join("results.csv"),
                format!(
                    "its columns differ from {}",
                    first.dir.join("results.csv").display()
                ),
            ));
        }
    }
    if shards.iter().any(|s| s.dir.as_path() == out) {
        return Err(bad(
            out,
            "is one of the folders to merge: choose a new OUT".into(),
        ));
    }
    let abs = |p: &Path| {
        std::env::current_dir()
            .map(|c| c.join(p))
            .unwrap_or_else(|_| p.to_path_buf())
    };
    if let Some(s) = shards.iter().find(|s| abs(&s.dir).starts_with(abs(out))) {
        return Err(bad(
            out,
            format!(
                "holds the shard folder {}: merge into a folder beside the shards, not around them",
                s.dir.display()
            ),
        ));
    }
    super::shard::refuse_nested(out, "merge")?;
    let header = shards
        .iter()
        .find(|s| !s.header.is_empty())
        .map(|s| s.header.clone())
        .unwrap_or_default();
    let manifest = Manifest {
        shard: ShardSpec::ALL,
        command: swarm_runtime::provenance::command_line(),
        ..first.manifest.clone()
    };
    // key -> (shard index, row); the first holder in shard order wins.
    let mut chosen: BTreeMap<&str, (usize, &Row)> = BTreeMap::new();
    let mut holders: BTreeMap<&str, Vec<PathBuf>> = BTreeMap::new();
    for (i, s) in shards.iter().enumerate() {
        for r in &s.rows {
            let key = r.get("case").map_or("", String::as_str);
            if !manifest.grid.iter().any(|c| c.key == key) {
                return Err(bad(
                    &s.dir.join("results.csv"),
                    format!(
                        "case `{key}` is not in the grid of sweep `{}`",
                        manifest.name
                    ),
                ));
            }
            chosen.entry(key).or_insert((i, r));
            holders.entry(key).or_default().push(s.dir.clone());
        }
    }
    std::fs::create_dir_all(out).map_err(io(out))?;
    let results = out.join("results.csv");
    let losses = out.join("losses.csv");
    let mut rtext = header
        .iter()
        .map(|h| csv_field(h))
        .collect::<Vec<_>>()
        .join(",")
        + "\n";
    let mut ltext = format!("{}\n", losses_header());
    let mut rows = Vec::new();
    let mut missing = Vec::new();
    for c in &manifest.grid {
        let Some((i, r)) = chosen.get(c.key.as_str()) else {
            missing.push(c.key.clone());
            continue;
        };
        let line: Vec<String> = header
            .iter()
            .map(|h| csv_field(r.get(h).map_or("", String::as_str)))
            .collect();
        rtext.push_str(&line.join(","));
        rtext.push('\n');
        for l in shards[*i].losses.get(&c.key).into_iter().flatten() {
            ltext.push_str(l);
            ltext.push('\n');
        }
        rows.push((*r).clone());
    }
    std::fs::write(&results, rtext).map_err(io(&results))?;
    std::fs::write(&losses, ltext).map_err(io(&losses))?;
    manifest.write(out)?;
    write_summary(out, &manifest, &manifest.grid, &rows)?;
    let duplicates = manifest
        .grid
        .iter()
        .filter_map(|c| {
            holders
                .get(c.key.as_str())
                .filter(|h| h.len() > 1)
                .map(|h| (c.key.clone(), h.clone()))
        })
        .collect();
    Ok(MergeOutcome {
        out: out.to_path_buf(),
        cases: manifest.grid.len(),
        rows: rows.len(),
        missing,
        duplicates,
    })
}
