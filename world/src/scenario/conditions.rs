//! The conditions a built-in policy's separation guarantee rests on (docs/results.md, "What
//! is guaranteed, and when"), checked against a resolved scenario. A broken condition is a
//! warning, not an error: a study may break it on purpose, but it must know the guarantee
//! is then not claimed.
use super::{DynamicsModel, Scenario};
use crate::sensing::SensorFaultKind;

/// What a built-in policy claims about separation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SeparationClaim {
    /// No claim (`straight`, `fixed-compute`, `fixed-delay`, a user's agent).
    None,
    /// Reactive avoidance of the sensed neighbours (the ORCA family): no proof, but it can
    /// only avoid what it senses.
    Avoidance,
    /// A proof: `bvc` never loses separation under ideal dynamics and symmetric,
    /// undelayed, noise-free sensing with a range at least [`range_bound_m`].
    Proven,
    /// A proof under bounded imperfection: `bvc-robust` never loses separation under ideal
    /// dynamics while every sensed position is within its `noise_bound_m` of a true position
    /// at most `delay_ticks` old, each neighbour is sensed at least once every `memory_s`,
    /// and the range is at least [`robust_range_bound_m`]. Under a first-order lag it is
    /// tested (sweeps/robustness.toml), not proven.
    ProvenBuffered,
}

/// The claim of built-in policy `policy`.
pub fn separation_claim(policy: &str) -> SeparationClaim {
    match policy {
        "bvc" => SeparationClaim::Proven,
        "bvc-robust" => SeparationClaim::ProvenBuffered,
        "orca-alpha" | "vr-orca" | "orca-tracked" | "orca-zero" => SeparationClaim::Avoidance,
        _ => SeparationClaim::None,
    }
}

/// The smallest sensing range under which no neighbour can come within `r_min` unseen:
/// two drones at `v_max` close `2·v_max·dt` in one tick, so one first sensed farther than
/// `r_min + 2·v_max·dt` is still outside `r_min` at the next tick.
pub fn range_bound_m(s: &Scenario) -> f64 {
    s.r_min_m + 2.0 * s.v_max_mps * s.dt_s
}

/// `bvc-robust`'s bounds with their defaults (the policy's own `RobustParams::default()`;
/// a test of the agent crate keeps the two equal).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobustBounds {
    /// `noise_bound_m`, metres.
    pub noise_bound_m: f64,
    /// `delay_ticks`.
    pub delay_ticks: f64,
    /// `memory_s`, seconds.
    pub memory_s: f64,
    /// `whole_margin_ticks`.
    pub whole_margin_ticks: f64,
}

/// The defaults of `bvc-robust`'s `[policy.params]`.
pub const ROBUST_DEFAULTS: RobustBounds = RobustBounds {
    noise_bound_m: 0.2,
    delay_ticks: 2.0,
    memory_s: 1.0,
    whole_margin_ticks: 3.0,
};

impl RobustBounds {
    /// The bounds of `s.policy.params` (the defaults where a key is absent or not a number:
    /// the policy itself refuses a bad value by name when it starts).
    pub fn of(s: &Scenario) -> RobustBounds {
        let get = |key: &str, default: f64| {
            s.policy
                .params
                .get(key)
                .and_then(serde_json::Value::as_f64)
                .unwrap_or(default)
        };
        let d = ROBUST_DEFAULTS;
        RobustBounds {
            noise_bound_m: get("noise_bound_m", d.noise_bound_m),
            delay_ticks: get("delay_ticks", d.delay_ticks),
            memory_s: get("memory_s", d.memory_s),
            whole_margin_ticks: get("whole_margin_ticks", d.whole_margin_ticks),
        }
    }
}

/// `bvc-robust`'s range bound: a neighbour first sensed at this distance cannot come within
/// `r_min` during the `whole_margin_ticks + 1` ticks in which the drone keeps the whole margin
/// (both drones at `v_max`).
pub fn robust_range_bound_m(s: &Scenario, b: &RobustBounds) -> f64 {
    s.r_min_m + 2.0 * (b.whole_margin_ticks + 1.0) * s.v_max_mps * s.dt_s
}

/// One warning per condition of `s.policy`'s claim that `s` breaks; `sensing` holds the
/// kinds of the sensor faults (noise, dropout, delay) the run injects.
pub fn condition_warnings(s: &Scenario, sensing: &[SensorFaultKind]) -> Vec<String> {
    let policy = s.policy.name.as_str();
    let claim = separation_claim(policy);
    if claim == SeparationClaim::ProvenBuffered {
        return robust_warnings(s, sensing);
    }
    let mut out = Vec::new();
    if claim == SeparationClaim::None {
        return out;
    }
    let bound = range_bound_m(s);
    if s.sensing_range_m < bound {
        out.push(format!(
            "sensing_range_m = {:.3} m is below r_min_m + 2·v_max_mps·dt_s = {bound:.3} m: a neighbour \
             beyond range can come within r_min in one tick unseen, so {policy} cannot keep \
             separation from it{} (raise sensing_range_m to at least {bound:.3}; docs/results.md)",
            s.sensing_range_m,
            if claim == SeparationClaim::Proven {
                " and its guarantee does not hold"
            } else {
                ""
            }
        ));
    }
    if claim == SeparationClaim::Proven {
        if !s.dynamics.is_ideal() {
            out.push(format!(
                "[dynamics] model = \"{}\": {policy}'s guarantee holds for ideal dynamics only \
                 (the cell's buffer does not contain the braking distance; docs/results.md)",
                s.dynamics.model_name()
            ));
        }
        if !sensing.is_empty() {
            out.push(format!(
                "{} sensor fault(s): {policy}'s guarantee assumes symmetric, \
                 undelayed, noise-free sensing (bvc-robust is buffered for them; docs/results.md)",
                sensing.len()
            ));
        }
    }
    out
}

/// `bvc-robust`'s conditions: its range bound, its dynamics, and each sensor fault against
/// the policy's bounds.
fn robust_warnings(s: &Scenario, sensing: &[SensorFaultKind]) -> Vec<String> {
    let b = RobustBounds::of(s);
    let mut out = Vec::new();
    let bound = robust_range_bound_m(s, &b);
    if s.sensing_range_m < bound {
        out.push(format!(
            "sensing_range_m = {:.3} m is below r_min_m + 2·(whole_margin_ticks + 1)·v_max_mps·dt_s \
             = {bound:.3} m: bvc-robust's guarantee does not hold (raise sensing_range_m to at \
             least {bound:.3}, or lower [policy.params] whole_margin_ticks; docs/results.md)",
            s.sensing_range_m
        ));
    }
    match s.dynamics {
        DynamicsModel::Ideal => {}
        DynamicsModel::FirstOrderLag { .. } => out.push(
            "[dynamics] model = \"first_order_lag\": bvc-robust keeps its braking path in its \
             cell, which the robustness sweep tests but does not prove (docs/results.md)"
                .to_string(),
        ),
        DynamicsModel::Quadrotor(_) => out.push(
            "[dynamics] model = \"quadrotor\": bvc-robust predicts it by its first-order \
             envelope, an approximation: its guarantee is not claimed (docs/results.md)"
                .to_string(),
        ),
    }
    for kind in sensing {
        match *kind {
            // Gaussian noise has no bound; 4σ per axis is exceeded in 6·10⁻⁵ of measurements.
            SensorFaultKind::Noise(sigma) if 4.0 * sigma > b.noise_bound_m => out.push(format!(
                "noise:{sigma}: 4σ = {:.3} m exceeds bvc-robust's noise_bound_m = {:.3} m, \
                 so its guarantee does not hold (raise [policy.params] noise_bound_m to at \
                 least {:.3})",
                4.0 * sigma,
                b.noise_bound_m,
                4.0 * sigma
            )),
            SensorFaultKind::Delay(ticks) if ticks as f64 > b.delay_ticks => out.push(format!(
                "delay:{ticks}: older than bvc-robust's delay_ticks = {}, so its guarantee \
                 does not hold (raise [policy.params] delay_ticks to at least {ticks})",
                b.delay_ticks
            )),
            SensorFaultKind::Dropout(p) if p > 0.0 && b.memory_s <= 0.0 => out.push(format!(
                "dropout:{p} with memory_s = 0: bvc-robust forgets a missed neighbour at once, \
                 so its guarantee does not hold (give [policy.params] memory_s > 0)"
            )),
            _ => {}
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::{load_str, DynamicsModel, Overrides, DEFAULT_TOML};

    const TWO: [SensorFaultKind; 2] = [SensorFaultKind::Noise(0.05), SensorFaultKind::Delay(2)];
    const THREE: [SensorFaultKind; 3] = [
        SensorFaultKind::Noise(0.05),
        SensorFaultKind::Dropout(0.1),
        SensorFaultKind::Delay(2),
    ];

    fn default_with(policy: &str, range_m: f64) -> Scenario {
        let mut s = load_str(DEFAULT_TOML, "default.toml", &Overrides::default()).unwrap();
        s.policy.name = policy.to_string();
        s.sensing_range_m = range_m;
        s
    }

    #[test]
    fn the_range_bound_is_r_min_plus_two_ticks_of_closing_speed() {
        let s = default_with("bvc", 10.0);
        let expect = s.r_min_m + 2.0 * s.v_max_mps * s.dt_s;
        assert!((range_bound_m(&s) - expect).abs() < 1e-12);
        assert!(expect > s.r_min_m);
    }

    #[test]
    fn a_short_range_warns_the_avoidance_policies_only() {
        let bound = range_bound_m(&default_with("bvc", 10.0));
        for p in ["bvc", "orca-alpha", "vr-orca", "orca-tracked", "orca-zero"] {
            let w = condition_warnings(&default_with(p, bound - 0.01), &[]);
            assert_eq!(w.len(), 1, "{p}: {w:?}");
            assert!(w[0].contains("sensing_range_m"), "{w:?}");
            assert!(
                condition_warnings(&default_with(p, bound), &[]).is_empty(),
                "{p}"
            );
        }
        for p in ["straight", "fixed-compute", "mine"] {
            assert!(
                condition_warnings(&default_with(p, 0.1), &THREE).is_empty(),
                "{p}"
            );
        }
    }

    #[test]
    fn bvc_is_warned_of_lag_and_sensor_faults() {
        let mut s = default_with("bvc", 10.0);
        assert!(condition_warnings(&s, &[]).is_empty());
        assert_eq!(condition_warnings(&s, &TWO).len(), 1);
        s.dynamics = DynamicsModel::FirstOrderLag {
            time_constant_s: 0.3,
            accel_limit_mps2: Some(4.0),
        };
        let w = condition_warnings(&s, &[]);
        assert!(w.len() == 1 && w[0].contains("first_order_lag"), "{w:?}");
        // A quadrotor is not ideal either.
        s.dynamics = DynamicsModel::Quadrotor(crate::scenario::defaults::CRAZYFLIE);
        let w = condition_warnings(&s, &[]);
        assert!(w.len() == 1 && w[0].contains("\"quadrotor\""), "{w:?}");
        s.dynamics = DynamicsModel::FirstOrderLag {
            time_constant_s: 0.3,
            accel_limit_mps2: Some(4.0),
        };
        s.policy.name = "orca-alpha".into();
        assert!(
            condition_warnings(&s, &TWO).is_empty(),
            "no claim of ORCA rests on them"
        );
    }

    #[test]
    fn every_shipped_scenario_keeps_the_range_bound() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
        for e in std::fs::read_dir(&dir).unwrap().flatten() {
            let p = e.path();
            if p.extension().is_some_and(|x| x == "toml") {
                let s = crate::scenario::load(&p, &Overrides::default()).unwrap();
                assert!(
                    s.sensing_range_m >= range_bound_m(&s),
                    "{}: range {} < bound {}",
                    p.display(),
                    s.sensing_range_m,
                    range_bound_m(&s)
                );
            }
        }
    }

    #[test]
    fn bvc_robust_is_warned_only_beyond_its_bounds() {
        let mut s = default_with("bvc-robust", 10.0);
        let bound = robust_range_bound_m(&s, &ROBUST_DEFAULTS);
        assert!(bound > range_bound_m(&s));
        // Within its bounds: the conditions (noise 0.05, dropout 0.1, delay 2).
        assert!(condition_warnings(&s, &THREE).is_empty());
        s.sensing_range_m = bound - 0.01;
        let w = condition_warnings(&s, &[]);
        assert!(w.len() == 1 && w[0].contains("whole_margin_ticks"), "{w:?}");
        s.sensing_range_m = 10.0;
        let beyond = [SensorFaultKind::Noise(0.06), SensorFaultKind::Delay(3)];
        let w = condition_warnings(&s, &beyond);
        assert!(w.len() == 2, "{w:?}");
        assert!(
            w[0].contains("noise_bound_m") && w[1].contains("delay_ticks"),
            "{w:?}"
        );
        // Its own params move the bounds.
        s.policy
            .params
            .insert("noise_bound_m".into(), serde_json::json!(0.3));
        s.policy
            .params
            .insert("delay_ticks".into(), serde_json::json!(3));
        assert!(condition_warnings(&s, &beyond).is_empty());
        s.policy
            .params
            .insert("memory_s".into(), serde_json::json!(0.0));
        let w = condition_warnings(&s, &[SensorFaultKind::Dropout(0.1)]);
        assert!(w.len() == 1 && w[0].contains("memory_s"), "{w:?}");
        s.policy.params.clear();
        s.dynamics = DynamicsModel::FirstOrderLag {
            time_constant_s: 0.3,
            accel_limit_mps2: Some(4.0),
        };
        let w = condition_warnings(&s, &[]);
        assert!(
            w.len() == 1 && w[0].contains("tests but does not prove"),
            "{w:?}"
        );
        s.dynamics = DynamicsModel::Quadrotor(crate::scenario::defaults::CRAZYFLIE);
        let w = condition_warnings(&s, &[]);
        assert!(w.len() == 1 && w[0].contains("not claimed"), "{w:?}");
    }
}
