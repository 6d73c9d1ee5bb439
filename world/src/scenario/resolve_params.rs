//! Resolving the parameter tables: `[dynamics]`, `[policy]`, `[run]`.
use toml::Spanned;

use super::defaults as d;
use super::error::ScenarioError;
use super::file::{RawDynamics, RawPolicy, RawRun};
use super::resolve::{choice, non_negative_int, take, u32_key, Ctx, Spans};
use super::types::*;
use super::Overrides;

/// `[dynamics]`.
pub(super) fn dynamics(
    ctx: &Ctx,
    spans: &mut Spans,
    raw: Option<Spanned<RawDynamics>>,
) -> Result<Dynamics, ScenarioError> {
    let Some(raw) = raw else {
        return Ok(Dynamics::Ideal);
    };
    spans.key("dynamics", raw.span());
    let span = raw.span();
    let raw = raw.into_inner();
    let lag = choice(
        ctx,
        "dynamics.model",
        raw.model,
        &[("ideal", false), ("first_order_lag", true)],
        false,
    )?;
    let tc = take(
        spans,
        "dynamics.time_constant_s",
        raw.time_constant_s,
        d::TIME_CONSTANT_S,
    );
    let accel = raw.accel_limit_mps2.map(|a| {
        spans.key("dynamics.accel_limit_mps2", a.span());
        a.into_inner()
    });
    if lag {
        Ok(Dynamics::FirstOrderLag {
            time_constant_s: tc,
            accel_limit_mps2: accel,
        })
    } else if spans.keys.contains_key("dynamics.time_constant_s") || accel.is_some() {
        let msg = "time_constant_s and accel_limit_mps2 apply only to \
                   model = \"first_order_lag\": set the model or remove them";
        Err(ctx.err(Some(span), "dynamics", msg))
    } else {
        Ok(Dynamics::Ideal)
    }
}

/// `[policy]`, with the `--policy` override.
pub(super) fn policy(
    ctx: &Ctx,
    spans: &mut Spans,
    raw: Option<Spanned<RawPolicy>>,
    overrides: &Overrides,
) -> Result<PolicyParams, ScenarioError> {
    let raw = match raw {
        Some(r) => {
            spans.key("policy", r.span());
            r.into_inner()
        }
        None => RawPolicy {
            name: None,
            time_horizon_s: None,
            tracking_margin_m: None,
            planner_samples: None,
            fixed_compute_us: None,
        },
    };
    let name = take(spans, "policy.name", raw.name, d::POLICY.to_string());
    Ok(PolicyParams {
        name: overrides.policy.clone().unwrap_or(name),
        time_horizon_s: take(
            spans,
            "policy.time_horizon_s",
            raw.time_horizon_s,
            d::TIME_HORIZON_S,
        ),
        tracking_margin_m: take(
            spans,
            "policy.tracking_margin_m",
            raw.tracking_margin_m,
            d::TRACKING_MARGIN_M,
        ),
        planner_samples: u32_key(
            ctx,
            "policy.planner_samples",
            raw.planner_samples,
            d::PLANNER_SAMPLES,
        )?,
        fixed_compute_us: u32_key(
            ctx,
            "policy.fixed_compute_us",
            raw.fixed_compute_us,
            d::FIXED_COMPUTE_US,
        )?,
    })
}

/// `[run]`.
pub(super) fn run(
    ctx: &Ctx,
    spans: &mut Spans,
    raw: Option<Spanned<RawRun>>,
) -> Result<RunParams, ScenarioError> {
    let Some(raw) = raw else {
        return Ok(RunParams {
            loss_timeout_s: d::LOSS_TIMEOUT_S,
            on_agent_loss: OnAgentLoss::Hover,
            on_miss: OnMiss::Hold,
            checkpoint_every_ticks: d::CHECKPOINT_EVERY_TICKS,
            wake_yield_us: d::WAKE_YIELD_US,
        });
    };
    spans.key("run", raw.span());
    let raw = raw.into_inner();
    Ok(RunParams {
        loss_timeout_s: take(
            spans,
            "run.loss_timeout_s",
            raw.loss_timeout_s,
            d::LOSS_TIMEOUT_S,
        ),
        on_agent_loss: choice(
            ctx,
            "run.on_agent_loss",
            raw.on_agent_loss,
            &[
                ("hover", OnAgentLoss::Hover),
                ("drift", OnAgentLoss::Drift),
                ("land", OnAgentLoss::Land),
            ],
            OnAgentLoss::Hover,
        )?,
        on_miss: choice(
            ctx,
            "run.on_miss",
            raw.on_miss,
            &[("hold", OnMiss::Hold), ("zero", OnMiss::Zero)],
            OnMiss::Hold,
        )?,
        checkpoint_every_ticks: non_negative_int(
            ctx,
            "run.checkpoint_every_ticks",
            raw.checkpoint_every_ticks,
            d::CHECKPOINT_EVERY_TICKS,
        )?,
        wake_yield_us: non_negative_int(
            ctx,
            "run.wake_yield_us",
            raw.wake_yield_us,
            u64::from(d::WAKE_YIELD_US),
        )?
        .min(1_000_000) as u32,
    })
}
