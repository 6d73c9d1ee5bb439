//! Which of the paper-specific figures apply to a run, so that the run summary, the report
//! and the sweep's tables print `n/a` instead of a 0 that means nothing.
//!
//! Four figures are specific to the paper's method ([`PaperFigure`]). Each applies when the
//! policy produces what it is computed from:
//!
//! | figure | computed from | applies when |
//! |---|---|---|
//! | `Violations` (viol, losses w/ / w/o, loss classes, tightened and clearance conditions) | the legs `position → bend` the commands report | the policy reports the path it flies |
//! | `Angle` (intention consistency) | those legs and the neighbours' flown velocity | as `Violations`, and some pair was in range (`intention.samples > 0`) |
//! | `Infeasible` | `STATUS_INFEASIBLE` on commands | the policy solves an avoidance problem that can be infeasible |
//! | `Slack` | `STATUS_SLACK` on commands | the policy's optimisation uses slack (VR-ORCA) |
//!
//! "The policy does" is known two ways. A built-in policy declares it ([`BUILTIN`], tested
//! to name every policy of `PolicyRegistry::builtin`). Any other policy (a user's Rust
//! policy, an `--agent-cmd` or `[[agents]]` command, an SDK agent) declares nothing, so the
//! run's own data decide ([`Evidence`]): a status count applies when it is above 0 (the agent
//! evidently sets the bit; a 0 from an agent that never sets it says nothing), and the legs
//! apply when a command reported a bend count (`path_bends.max_bend_count ≥ 1`: a bend the
//! agent left at its default, the goal, is no plan).
use super::Metrics;

/// A figure that only some policies produce.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PaperFigure {
    /// The safety monitor's Section VI conditions on the reported legs, and what is derived
    /// from the legs (loss classes, tightened and clearance conditions).
    Violations,
    /// Intention consistency: the paper's assumed velocity of a neighbour against its flown one.
    Angle,
    /// Commands whose avoidance problem was infeasible.
    Infeasible,
    /// Commands that needed slack.
    Slack,
}

/// What a policy's commands carry.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Reports {
    /// The bend it flies toward is its planned path (the monitor's legs are real).
    pub path: bool,
    /// It sets `STATUS_INFEASIBLE` when its avoidance problem is infeasible.
    pub infeasible: bool,
    /// It sets `STATUS_SLACK` when its optimisation needs slack.
    pub slack: bool,
}

const fn reports(path: bool, infeasible: bool, slack: bool) -> Reports {
    Reports {
        path,
        infeasible,
        slack,
    }
}

/// What every built-in policy reports (`agent/src/policy/`): the one-bend planner's bend is
/// every policy's target (`straight`'s is the goal, its whole path); the LP-based ones flag
/// an infeasible LP (`vr-orca` through its ORCA-α fallback; `bvc-robust` when no cell holds
/// a command and it brakes); only `vr-orca` uses slack.
pub const BUILTIN: &[(&str, Reports)] = &[
    ("straight", reports(true, false, false)),
    ("orca-alpha", reports(true, true, false)),
    ("vr-orca", reports(true, true, true)),
    ("orca-tracked", reports(true, true, false)),
    ("orca-zero", reports(true, true, false)),
    ("fixed-compute", reports(true, false, false)),
    ("fixed-delay", reports(true, false, false)),
    ("bvc", reports(true, true, false)),
    ("bvc-robust", reports(true, true, false)),
];

/// What the built-in policy `name` declares (None: not a built-in policy).
pub fn declared(name: &str) -> Option<Reports> {
    BUILTIN.iter().find(|(n, _)| *n == name).map(|(_, r)| *r)
}

/// What a run's (or a group of runs') metrics show the policy produced.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Evidence {
    /// `infeasible_commands`.
    pub infeasible: u64,
    /// `slack_commands`.
    pub slack: u64,
    /// `intention.samples` (0 when `intention` is null).
    pub angle_samples: u64,
    /// `path_bends.max_bend_count`.
    pub max_bend_count: u64,
}

impl Evidence {
    /// The evidence of one run's metrics.
    pub fn of(m: &Metrics) -> Evidence {
        Evidence {
            infeasible: m.infeasible_commands,
            slack: m.slack_commands,
            angle_samples: m.monitor.intention.as_ref().map_or(0, |i| i.samples),
            max_bend_count: u64::from(m.monitor.path_bends.max_bend_count),
        }
    }

    /// The evidence from dotted `metrics.json` keys (`intention.samples`, …), as a
    /// `results.csv` row or a parsed `metrics.json` holds them; a missing key counts 0.
    pub fn from_keys(get: impl Fn(&str) -> Option<f64>) -> Evidence {
        let n = |k: &str| get(k).filter(|v| v.is_finite() && *v > 0.0).unwrap_or(0.0) as u64;
        Evidence {
            infeasible: n("infeasible_commands"),
            slack: n("slack_commands"),
            angle_samples: n("intention.samples"),
            max_bend_count: n("path_bends.max_bend_count"),
        }
    }

    /// The evidence of two runs together (a sweep group).
    pub fn and(self, o: Evidence) -> Evidence {
        Evidence {
            infeasible: self.infeasible + o.infeasible,
            slack: self.slack + o.slack,
            angle_samples: self.angle_samples + o.angle_samples,
            max_bend_count: self.max_bend_count.max(o.max_bend_count),
        }
    }
}

/// Whether `figure` applies to a run of `policy` whose metrics show `evidence`.
pub fn applies(figure: PaperFigure, policy: &str, evidence: &Evidence) -> bool {
    let declared = declared(policy);
    let path = declared.map_or(evidence.max_bend_count >= 1, |r| r.path);
    match figure {
        PaperFigure::Violations => path,
        PaperFigure::Angle => path && evidence.angle_samples > 0,
        PaperFigure::Infeasible => declared.map_or(evidence.infeasible > 0, |r| r.infeasible),
        PaperFigure::Slack => declared.map_or(evidence.slack > 0, |r| r.slack),
    }
}

/// The paper figure a (dotted) `metrics.json` key belongs to, if any.
pub fn figure_of_key(key: &str) -> Option<PaperFigure> {
    const VIOLATIONS: [&str; 6] = [
        "condition_violation",
        "max_condition_violations_per_tick",
        "separation_losses_with",
        "loss_classes",
        "tightened_conditions",
        "clearance_conditions",
    ];
    if key == "infeasible_commands" {
        Some(PaperFigure::Infeasible)
    } else if key == "slack_commands" {
        Some(PaperFigure::Slack)
    } else if key == "intention" || key.starts_with("intention.") {
        Some(PaperFigure::Angle)
    } else if VIOLATIONS.iter().any(|p| key.starts_with(p)) {
        Some(PaperFigure::Violations)
    } else {
        None
    }
}

/// `value` when `figure` applies, else `n/a`.
pub fn or_na(figure: PaperFigure, policy: &str, evidence: &Evidence, value: String) -> String {
    if applies(figure, policy, evidence) {
        value
    } else {
        "n/a".into()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_built_in_policy_declares_what_it_reports() {
        let registry = swarm_agent::PolicyRegistry::builtin();
        let names = registry.names();
        for name in &names {
            assert!(declared(name).is_some(), "{name} is missing from BUILTIN");
        }
        for (name, _) in BUILTIN {
            assert!(names.contains(name), "{name} is not a built-in policy");
        }
    }

    #[test]
    fn built_in_policies_follow_their_declaration_not_their_counts() {
        let none = Evidence::default();
        // straight never solves an avoidance problem: its zeros are n/a.
        assert!(!applies(PaperFigure::Infeasible, "straight", &none));
        assert!(!applies(PaperFigure::Slack, "straight", &none));
        assert!(applies(PaperFigure::Violations, "straight", &none));
        // orca-alpha's 0 infeasible commands is a result; it never uses slack.
        assert!(applies(PaperFigure::Infeasible, "orca-alpha", &none));
        assert!(!applies(PaperFigure::Slack, "orca-alpha", &none));
        assert!(applies(PaperFigure::Slack, "vr-orca", &none));
        // The angle needs a pair in range even for a policy that reports its path.
        assert!(!applies(PaperFigure::Angle, "orca-alpha", &none));
        let seen = Evidence {
            angle_samples: 3,
            ..none
        };
        assert!(applies(PaperFigure::Angle, "orca-alpha", &seen));
    }

    #[test]
    fn a_user_agent_is_judged_by_what_it_reported() {
        let quiet = Evidence {
            angle_samples: 50,
            ..Evidence::default()
        };
        for f in [
            PaperFigure::Violations,
            PaperFigure::Angle,
            PaperFigure::Infeasible,
            PaperFigure::Slack,
        ] {
            assert!(!applies(f, "my-agent", &quiet), "{f:?}");
        }
        let planner = Evidence {
            infeasible: 4,
            max_bend_count: 1,
            ..quiet
        };
        assert!(applies(PaperFigure::Violations, "my-agent", &planner));
        assert!(applies(PaperFigure::Angle, "my-agent", &planner));
        assert!(applies(PaperFigure::Infeasible, "my-agent", &planner));
        assert!(!applies(PaperFigure::Slack, "my-agent", &planner));
        assert_eq!(
            or_na(PaperFigure::Slack, "my-agent", &planner, "0".into()),
            "n/a"
        );
        // A group: the runs' evidence together.
        assert_eq!(quiet.and(planner).max_bend_count, 1);
        assert_eq!(quiet.and(planner).infeasible, 4);
    }

    #[test]
    fn evidence_from_dotted_keys_and_from_metrics_agree() {
        let mut m = Metrics {
            infeasible_commands: 7,
            slack_commands: 2,
            ..Metrics::default()
        };
        m.monitor.path_bends.max_bend_count = 2;
        m.monitor.intention = Some(crate::metrics::monitor::IntentionStats {
            samples: 9,
            ..Default::default()
        });
        let json = serde_json::to_value(&m).expect("metrics serialise");
        let from_json = Evidence::from_keys(|k| {
            k.split('.')
                .try_fold(&json, |v, part| v.get(part))
                .and_then(serde_json::Value::as_f64)
        });
        assert_eq!(from_json, Evidence::of(&m));
        assert_eq!(from_json.angle_samples, 9);
    }

    #[test]
    fn keys_map_to_their_figure() {
        assert_eq!(
            figure_of_key("condition_violations"),
            Some(PaperFigure::Violations)
        );
        assert_eq!(
            figure_of_key("loss_classes.crossing"),
            Some(PaperFigure::Violations)
        );
        assert_eq!(
            figure_of_key("intention.angle_mean_deg"),
            Some(PaperFigure::Angle)
        );
        assert_eq!(figure_of_key("slack_commands"), Some(PaperFigure::Slack));
        assert_eq!(figure_of_key("collisions_drone_drone"), None);
        assert_eq!(figure_of_key("min_separation_m"), None);
    }
}
