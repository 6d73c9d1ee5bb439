//! The sweep file and its grid: families × values × policies × drones × seeds, expanded in a
//! fixed order, each case keyed `family|value|policy|agents|seed` (the resume key).
use std::path::{Path, PathBuf};

use serde::Deserialize;
use swarm_agent::PolicyRegistry;
use swarm_world::scenario::{self, Overrides, Scenario};

use super::{io, SweepError};

/// `seeds = 10` (1 … 10) or an explicit list.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
enum Seeds {
    Count(u64),
    List(Vec<u64>),
}

/// One family of the sweep file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FamilySpec {
    /// Name (a column of results.csv).
    pub name: String,
    /// Scenario file, relative to the sweep file's folder or the working directory.
    pub scenario: PathBuf,
    /// Dotted key of the scenario file to set (e.g. `forest.density`).
    pub param: Option<String>,
    /// Values of `param`.
    #[serde(default)]
    pub values: Vec<toml::Value>,
    /// Drone counts for this family (replaces the sweep's `agents`; `[]` = the scenario's).
    pub agents: Option<Vec<usize>>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepFile {
    name: String,
    policies: Vec<String>,
    seeds: Seeds,
    agents: Option<Vec<usize>>,
    max_ticks: Option<u64>,
    families: Vec<FamilySpec>,
}

/// One run of the grid.
#[derive(Debug, Clone)]
pub struct Case {
    /// `family|value|policy|agents|seed`: the resume key.
    pub key: String,
    /// Family name.
    pub family: String,
    /// Parameter key ("" without).
    pub param: String,
    /// Parameter value as text ("" without).
    pub value: String,
    /// Policy.
    pub policy: String,
    /// Drones (None: the scenario's).
    pub agents: Option<usize>,
    /// Seed.
    pub seed: u64,
    pub(crate) scenario_text: String,
    pub(crate) origin: String,
}
fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// A sweep `param` (or `max_ticks`) that cannot be set in the scenario document.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DottedKeyError {
    /// `a.b` where `a` holds a value, not a table.
    #[error("`{key}`: `{part}` is not inside a table")]
    NotInATable {
        /// The whole key.
        key: String,
        /// The part whose parent is not a table.
        part: String,
    },
}

pub(super) fn set_dotted(
    doc: &mut toml::Value,
    key: &str,
    value: toml::Value,
) -> Result<(), DottedKeyError> {
    let mut at = doc;
    let parts: Vec<&str> = key.split('.').collect();
    for (n, part) in parts.iter().enumerate() {
        let table = at
            .as_table_mut()
            .ok_or_else(|| DottedKeyError::NotInATable {
                key: key.to_string(),
                part: (*part).to_string(),
            })?;
        if n + 1 == parts.len() {
            table.insert((*part).to_string(), value);
            return Ok(());
        }
        at = table
            .entry((*part).to_string())
            .or_insert_with(|| toml::Value::Table(Default::default()));
    }
    Ok(())
}

/// Reads a sweep file and expands its grid, in a fixed order; its policies must be in
/// `registry`.
pub fn plan(file: &Path, registry: &PolicyRegistry) -> Result<(String, Vec<Case>), SweepError> {
    let path = file.display().to_string();
    let bad = |message: String| SweepError::File {
        path: path.clone(),
        message,
    };
    let text = std::fs::read_to_string(file).map_err(io(file))?;
    let sweep: SweepFile = toml::from_str(&text).map_err(|e| bad(e.to_string()))?;
    if sweep.policies.is_empty() || sweep.families.is_empty() {
        return Err(bad(
            "needs at least one policy and one [[families]] entry".into()
        ));
    }
    for p in &sweep.policies {
        registry.resolve(p).map_err(|e| bad(e.to_string()))?;
    }
    let seeds: Vec<u64> = match &sweep.seeds {
        Seeds::Count(n) => (1..=*n).collect(),
        Seeds::List(l) => l.clone(),
    };
    let agents: Vec<Option<usize>> = match &sweep.agents {
        Some(list) if !list.is_empty() => list.iter().map(|n| Some(*n)).collect(),
        _ => vec![None],
    };
    let base = file.parent().unwrap_or(Path::new("."));
    let mut cases = Vec::new();
    for fam in &sweep.families {
        let scen_path = if fam.scenario.is_absolute() || fam.scenario.exists() {
            fam.scenario.clone()
        } else {
            base.join(&fam.scenario)
        };
        let scen_text = std::fs::read_to_string(&scen_path).map_err(io(&scen_path))?;
        let mut doc: toml::Value =
            toml::from_str(&scen_text).map_err(|e| bad(format!("{}: {e}", scen_path.display())))?;
        if let Some(t) = sweep.max_ticks {
            set_dotted(&mut doc, "max_ticks", toml::Value::Integer(t as i64))
                .map_err(|e| bad(e.to_string()))?;
        }
        let values: Vec<Option<toml::Value>> = match (&fam.param, fam.values.is_empty()) {
            (Some(_), false) => fam.values.iter().cloned().map(Some).collect(),
            (Some(p), true) => {
                return Err(bad(format!("family {}: `{p}` has no values", fam.name)))
            }
            (None, _) => vec![None],
        };
        for v in &values {
            let mut d = doc.clone();
            if let (Some(p), Some(v)) = (&fam.param, v) {
                set_dotted(&mut d, p, v.clone()).map_err(|e| bad(e.to_string()))?;
            }
            let text = toml::to_string(&d).map_err(|e| bad(e.to_string()))?;
            let fam_agents: Vec<Option<usize>> = match &fam.agents {
                Some(list) if list.is_empty() => vec![None],
                Some(list) => list.iter().map(|n| Some(*n)).collect(),
                None => agents.clone(),
            };
            for policy in &sweep.policies {
                for a in &fam_agents {
                    for &seed in &seeds {
                        let value = v.as_ref().map(value_text).unwrap_or_default();
                        let a_text = a.map_or("-".to_string(), |n| n.to_string());
                        cases.push(Case {
                            key: format!("{}|{}|{}|{}|{}", fam.name, value, policy, a_text, seed),
                            family: fam.name.clone(),
                            param: fam.param.clone().unwrap_or_default(),
                            value,
                            policy: policy.clone(),
                            agents: *a,
                            seed,
                            scenario_text: text.clone(),
                            origin: scen_path.display().to_string(),
                        });
                    }
                }
            }
        }
    }
    Ok((sweep.name, cases))
}

impl Case {
    /// The case's resolved scenario.
    pub fn scenario(&self) -> Result<Scenario, SweepError> {
        scenario::load_str(
            &self.scenario_text,
            &self.origin,
            &Overrides {
                agents: self.agents,
                seed: Some(self.seed),
                policy: Some(self.policy.clone()),
                max_ticks: None,
            },
        )
        .map_err(|source| SweepError::Scenario {
            case: self.key.clone(),
            source,
        })
    }
}
