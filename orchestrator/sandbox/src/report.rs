//! Each layer's state as a run records it (`isolation` in run.json and metrics.json) and
//! the one summary line.
use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::{Isolation, Layer};

/// What became of one layer.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LayerState {
    /// In force for every agent of the run.
    Applied,
    /// The kernel has it, but this user or configuration may not use it (the reason says
    /// which, e.g. an AppArmor policy on unprivileged user namespaces).
    Refused(String),
    /// This kernel lacks it.
    Unavailable(String),
    /// Not requested (`--isolation off`).
    Off,
}

impl std::fmt::Display for LayerState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LayerState::Applied => f.write_str("applied"),
            LayerState::Refused(r) => write!(f, "refused ({r})"),
            LayerState::Unavailable(r) => write!(f, "unavailable on this kernel ({r})"),
            LayerState::Off => f.write_str("off"),
        }
    }
}

impl LayerState {
    /// Parses what [`Display`](std::fmt::Display) wrote.
    pub fn parse(text: &str) -> LayerState {
        let inner = |prefix: &str| {
            text.strip_prefix(prefix)
                .and_then(|r| r.strip_suffix(')'))
                .map(str::to_string)
        };
        if text == "applied" {
            LayerState::Applied
        } else if text == "off" {
            LayerState::Off
        } else if let Some(r) = inner("refused (") {
            LayerState::Refused(r)
        } else if let Some(r) = inner("unavailable on this kernel (") {
            LayerState::Unavailable(r)
        } else {
            LayerState::Refused(text.to_string())
        }
    }
}

impl Serialize for LayerState {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.to_string())
    }
}

impl<'de> Deserialize<'de> for LayerState {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let text = String::deserialize(d)?;
        Ok(LayerState::parse(&text))
    }
}

/// The sandbox of a run: its mode and every layer's state.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct IsolationReport {
    /// `--isolation`.
    pub mode: Isolation,
    /// Each layer's state, by [`Layer::key`].
    pub layers: BTreeMap<String, LayerState>,
    /// What no layer of this sandbox closes (docs/isolation.md), one line each.
    pub residual: Vec<String>,
    /// The executable that launched and ran the agents: the lean `swarm-agent`, or the
    /// `swarm` executable itself (docs/performance.md, "Lean agents").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub launcher: Option<String>,
}

impl IsolationReport {
    /// A report of `mode` with every layer in `state`.
    pub fn uniform(mode: Isolation, state: LayerState, residual: Vec<String>) -> Self {
        IsolationReport {
            mode,
            layers: Layer::ALL
                .iter()
                .map(|l| (l.key().to_string(), state.clone()))
                .collect(),
            residual,
            launcher: None,
        }
    }

    /// The state of `layer` (refused when missing).
    pub fn state(&self, layer: Layer) -> LayerState {
        self.layers
            .get(layer.key())
            .cloned()
            .unwrap_or_else(|| LayerState::Refused("not probed".into()))
    }

    /// The layers in force.
    pub fn applied(&self) -> Vec<Layer> {
        Layer::ALL
            .into_iter()
            .filter(|l| self.state(*l) == LayerState::Applied)
            .collect()
    }

    /// The layers not in force, with their states.
    pub fn missing(&self) -> Vec<(Layer, LayerState)> {
        Layer::ALL
            .into_iter()
            .map(|l| (l, self.state(l)))
            .filter(|(_, s)| *s != LayerState::Applied)
            .collect()
    }

    /// One line for the run's summary: `isolation: best, 9/9 layers applied` or the
    /// missing ones by name.
    pub fn summary_line(&self) -> String {
        let applied = self.applied().len();
        let missing = self.missing();
        let mut line = format!(
            "isolation: {}, {applied}/{} layers applied",
            self.mode,
            Layer::ALL.len()
        );
        if self.mode == Isolation::Off {
            line.push_str(" (--isolation off: agents are not confined)");
        } else if !missing.is_empty() {
            let names: Vec<String> = missing
                .iter()
                .map(|(l, s)| format!("{} {s}", l.key()))
                .collect();
            line.push_str(&format!("; not applied: {}", names.join(", ")));
        }
        line
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn states_print_and_parse_back() {
        for s in [
            LayerState::Applied,
            LayerState::Off,
            LayerState::Refused("user namespaces are restricted (AppArmor)".into()),
            LayerState::Unavailable("Landlock ABI 0".into()),
        ] {
            assert_eq!(LayerState::parse(&s.to_string()), s);
        }
    }

    #[test]
    fn the_summary_names_each_missing_layer() {
        let mut r = IsolationReport::uniform(Isolation::Best, LayerState::Applied, vec![]);
        assert_eq!(r.summary_line(), "isolation: best, 9/9 layers applied");
        r.layers.insert(
            "landlock".into(),
            LayerState::Unavailable("Landlock is not enabled".into()),
        );
        assert_eq!(
            r.summary_line(),
            "isolation: best, 8/9 layers applied; not applied: landlock unavailable on this kernel (Landlock is not enabled)"
        );
        assert_eq!(r.missing().len(), 1);
    }
}
