//! The monitor metrics on real runs.
use std::sync::Arc;

use swarm_world::scenario::{load_str, Overrides};

use crate::metrics::{Metrics, MetricsAccumulator};

fn fly(text: &str, policy: &str, max_ticks: u64) -> Metrics {
    let o = Overrides {
        policy: Some(policy.into()),
        max_ticks: Some(max_ticks),
        ..Overrides::default()
    };
    let s = Arc::new(load_str(text, "t.toml", &o).expect("scenario"));
    let mut acc = MetricsAccumulator::new(&s);
    let registry = swarm_agent::PolicyRegistry::builtin();
    crate::inprocess::fly(s, &registry, false, |r| {
        acc.absorb(r);
        Ok::<(), ()>(())
    })
    .expect("policy")
    .expect("sink");
    acc.finish()
}

#[test]
fn counterexample_losses_come_with_violations() {
    // Bodies pass through: `straight` flies into the obstacles, and the losses are the subject.
    let text = format!(
        "{}\n[run]\non_contact = \"pass_through\"\n",
        include_str!("../../../../scenarios/counterexample.toml")
    );
    let m = fly(&text, "straight", 120);
    let w = &m.monitor;
    assert!(w.condition_violations > 0, "{w:?}");
    assert!(m.collisions_drone_drone >= 1);
    assert_eq!(
        w.separation_losses_with_violation + w.separation_losses_without_violation,
        m.collisions_drone_drone
    );
    assert!(w.separation_losses_with_violation >= 1, "{w:?}");
    let l = &w.loss_records[0];
    assert!(!l.conditions_held && l.last_violation_tick.is_some());
    assert_eq!(w.monitor_window_ticks, 20);
    // The straight policy flies exactly what the paper assumes of it when S = G.
    let i = w.intention.expect("intention");
    assert!(i.samples > 0 && i.angle_max_deg < 1e-3, "{i:?}");
}

#[test]
fn free_space_losses_hold_the_conditions() {
    // No obstacles: every segment is visible, so no loss can come with a violation.
    let text = include_str!("../../../../scenarios/open.toml");
    let m = fly(text, "straight", 120);
    assert_eq!(m.monitor.condition_violations, 0);
    assert_eq!(m.monitor.separation_losses_with_violation, 0);
    assert_eq!(
        m.monitor.separation_losses_without_violation,
        m.collisions_drone_drone
    );
    assert!(m.collisions_drone_drone > 0);
    assert!(m.monitor.loss_records.iter().all(|l| l.conditions_held));
}
