//! The sensor fault grammar (`noise:…`, `dropout:…`, `delay:…`) and its typed errors.
use super::{SensorFault, SensorFaultKind, MAX_SENSOR_DELAY_TICKS};

/// A sensor fault spec that names a sensor fault but is malformed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{spec:?}: {problem}")]
pub struct SensorFaultError {
    /// The spec as given.
    pub spec: String,
    /// What is wrong with it.
    pub problem: SensorFaultProblem,
}

/// What is wrong with a sensor fault spec.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SensorFaultProblem {
    /// `@` without `FROM..TO`.
    #[error("the tick range must be FROM..TO")]
    Range,
    /// FROM is not a tick.
    #[error("FROM {0:?} is not a tick number")]
    From(String),
    /// TO is not a tick.
    #[error("TO {0:?} is not a tick number")]
    To(String),
    /// TO <= FROM.
    #[error("the tick range {from}..{to} is empty")]
    Empty { from: u64, to: u64 },
    /// The value (named) is not a number.
    #[error("{0} {1:?} is not a number")]
    NotANumber(&'static str, String),
    /// A negative or non-finite noise.
    #[error("SIGMA_M must be finite and >= 0")]
    Sigma,
    /// A dropout probability outside 0..=1.
    #[error("P must be within 0..=1")]
    Probability,
    /// A delay that is not a whole number.
    #[error("TICKS {0:?} is not a whole number")]
    Ticks(String),
    /// A delay beyond the engine's history.
    #[error("TICKS must be at most {MAX_SENSOR_DELAY_TICKS}")]
    TooLong,
}

fn bad(spec: &str, problem: SensorFaultProblem) -> SensorFaultError {
    SensorFaultError {
        spec: spec.to_string(),
        problem,
    }
}

/// The grammar of the sensor faults, for error messages.
pub const SENSOR_FAULT_GRAMMAR: &str =
    "noise:SIGMA_M[@FROM..TO] | dropout:P[@FROM..TO] | delay:TICKS[@FROM..TO]";

impl SensorFault {
    /// Parses `noise:0.05@100..200`, `dropout:0.3`, `delay:5@0..50` (the tick range is
    /// optional: without it the fault lasts the whole run). `Ok(None)` if `spec` is not a
    /// sensor fault at all.
    pub fn parse(spec: &str) -> Result<Option<SensorFault>, SensorFaultError> {
        let Some((name, rest)) = spec.split_once(':') else {
            return Ok(None);
        };
        if !matches!(name, "noise" | "dropout" | "delay") {
            return Ok(None);
        }
        let (value, range) = match rest.split_once('@') {
            Some((v, r)) => (v, Some(r)),
            None => (rest, None),
        };
        let (from_tick, to_tick) = match range {
            None => (0, u64::MAX),
            Some(r) => {
                let (a, b) = r
                    .split_once("..")
                    .ok_or_else(|| bad(spec, SensorFaultProblem::Range))?;
                let a: u64 = a
                    .parse()
                    .map_err(|_| bad(spec, SensorFaultProblem::From(a.to_string())))?;
                let b: u64 = b
                    .parse()
                    .map_err(|_| bad(spec, SensorFaultProblem::To(b.to_string())))?;
                if b <= a {
                    return Err(bad(spec, SensorFaultProblem::Empty { from: a, to: b }));
                }
                (a, b)
            }
        };
        let kind = match name {
            "noise" => {
                let s: f64 = value.parse().map_err(|_| {
                    bad(
                        spec,
                        SensorFaultProblem::NotANumber("SIGMA_M", value.to_string()),
                    )
                })?;
                if !(s.is_finite() && s >= 0.0) {
                    return Err(bad(spec, SensorFaultProblem::Sigma));
                }
                SensorFaultKind::Noise(s)
            }
            "dropout" => {
                let p: f64 = value.parse().map_err(|_| {
                    bad(spec, SensorFaultProblem::NotANumber("P", value.to_string()))
                })?;
                if !(0.0..=1.0).contains(&p) {
                    return Err(bad(spec, SensorFaultProblem::Probability));
                }
                SensorFaultKind::Dropout(p)
            }
            _ => {
                let d: u64 = value
                    .parse()
                    .map_err(|_| bad(spec, SensorFaultProblem::Ticks(value.to_string())))?;
                if d > MAX_SENSOR_DELAY_TICKS {
                    return Err(bad(spec, SensorFaultProblem::TooLong));
                }
                SensorFaultKind::Delay(d)
            }
        };
        Ok(Some(SensorFault {
            kind,
            from_tick,
            to_tick,
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_refusal_is_a_typed_problem_with_the_spec() {
        for (spec, problem) in [
            ("noise:-1", SensorFaultProblem::Sigma),
            ("dropout:2", SensorFaultProblem::Probability),
            ("delay:1000", SensorFaultProblem::TooLong),
            ("delay:x", SensorFaultProblem::Ticks("x".into())),
            ("noise:0.1@5", SensorFaultProblem::Range),
            (
                "noise:0.1@9..3",
                SensorFaultProblem::Empty { from: 9, to: 3 },
            ),
        ] {
            let e = SensorFault::parse(spec).expect_err(spec);
            assert_eq!(e.problem, problem, "{spec}");
            assert!(e.to_string().starts_with(&format!("{spec:?}: ")), "{e}");
        }
    }
}
