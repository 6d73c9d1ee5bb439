//! Checking every case of a sweep before any runs: a misspelt `param` or a value the
//! scenario refuses is one error naming the sweep file, the family, the param and the
//! scenario's own message (with the valid keys), reported once however many cases share it.
use std::path::Path;

use rayon::prelude::*;
use swarm_world::scenario::ScenarioError;

use crate::sweep::{Case, SweepError};

/// The scenario's message without the line:col, which would point into the generated text
/// of the case rather than the file the user wrote.
fn scenario_message(e: &ScenarioError) -> String {
    match e {
        ScenarioError::Read { .. } => e.to_string(),
        // A CLI flag's error has no scenario line:col to strip.
        ScenarioError::Flag { .. } => e.to_string(),
        ScenarioError::Syntax { place, message } => format!("{}: {message}", place.origin),
        ScenarioError::Invalid {
            place,
            field,
            message,
        } => format!("{}: {field}: {message}", place.origin),
    }
}

/// Resolves every case's scenario; all distinct failures in one [`SweepError::File`].
pub fn validate(file: &Path, cases: &[Case]) -> Result<(), SweepError> {
    let failures: Vec<(&Case, String)> = cases
        .par_iter()
        .filter_map(|c| match c.scenario() {
            Ok(_) => None,
            Err(SweepError::Scenario { source, .. }) => Some((c, scenario_message(&source))),
            Err(other) => Some((c, other.to_string())),
        })
        .collect();
    if failures.is_empty() {
        return Ok(());
    }
    // One entry per (family, message), in grid order, with the values that hit it.
    let mut groups: Vec<(&Case, String, Vec<String>, usize)> = Vec::new();
    for (case, message) in failures {
        match groups
            .iter_mut()
            .find(|g| g.0.family == case.family && g.1 == message)
        {
            Some(g) => {
                if !g.2.contains(&case.value) {
                    g.2.push(case.value.clone());
                }
                g.3 += 1;
            }
            None => groups.push((case, message, vec![case.value.clone()], 1)),
        }
    }
    let lines: Vec<String> = groups
        .iter()
        .map(|(case, message, values, n)| {
            let param = if case.param.is_empty() {
                String::new()
            } else {
                format!(", param = {:?} (values {})", case.param, values.join(", "))
            };
            format!("family {:?}{param}, {n} case(s): {message}", case.family)
        })
        .collect();
    Err(SweepError::File {
        path: file.display().to_string(),
        message: format!(
            "{} of {} cases cannot be built, so none was run:\n  {}",
            groups.iter().map(|g| g.3).sum::<usize>(),
            cases.len(),
            lines.join("\n  ")
        ),
    })
}

impl SweepError {
    /// Bad input (the sweep file, a scenario it names, a results.csv of another version):
    /// exit 2; anything else (I/O, a failed run) exits 3.
    pub fn is_input(&self) -> bool {
        matches!(self, SweepError::File { .. } | SweepError::Scenario { .. })
    }
}
