//! No allocation per steady-state tick on the agent's frame → command path:
//! `node::try_command_for` (frame → observation → policy → command, as the agent process
//! calls it) plus the replay ring
//! (`answered::Answered`), with neighbours in range. The world half (frames, step) runs
//! between the measured calls and is not counted here (`world/tests/alloc.rs` counts it).
//!
//! Which policies allocate, and why: `straight` never does (measured in the forest).
//! `orca-alpha` does not once its buffers hold a full frame, as long as the planner's plan
//! is the straight line to the goal (measured with the trees removed: neighbours, ORCA-α
//! rows and the LP are all exercised). With an obstacle in the way its planner re-plans
//! every tick (there is no cached plan to keep warm) and allocates its candidate list,
//! refinement rows and closed-loop points (`agent/src/planner`); that is not covered yet.
//!
//! The counting global allocator (`swarm_world::alloc_count`) counts on the current thread
//! only, so the test harness's other threads do not count.
use std::sync::Arc;

use swarm_world::alloc_count::{allocations, Counting};

use swarm_agent::answered::Answered;
use swarm_agent::node::try_command_for;
use swarm_agent::{make_policy, DroneContext, Policy};
use swarm_world::engine::Engine;
use swarm_world::protocol::{Command, MAX_NEIGHBOURS};
use swarm_world::scenario::builtin_default;

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations of the frame → command path over `measured` ticks after `warm_up` ticks, and
/// the number of commands computed in that window.
fn frame_to_command_allocations(policy: &str, obstacles: bool) -> (u64, usize) {
    let (warm_up, measured) = (10, 50);
    let mut s = builtin_default();
    s.policy.name = policy.to_string();
    if !obstacles {
        s.obstacles.clear();
    }
    let scenario = Arc::new(s);
    let mut engine = Engine::new(scenario.clone(), false);
    let n = engine.drones();
    let mut policies: Vec<Box<dyn Policy>> = (0..n as u32)
        .map(|drone| {
            make_policy(DroneContext::from_map(swarm_world::scenario::drone_map(
                &scenario, "test", drone,
            )))
            .expect("the policy exists")
        })
        .collect();
    let mut answered: Vec<Answered> = (0..n)
        .map(|_| Answered::new(116, scenario.max_ticks))
        .collect();
    let mut scratch = Vec::with_capacity(MAX_NEIGHBOURS);
    let mut commands: Vec<Option<Command>> = vec![None; n];
    let (mut total, mut computed, mut first) = (0, 0, None);
    for tick in 0..warm_up + measured {
        engine.build_frames();
        for i in 0..n {
            commands[i] = None;
            if !engine.expects_command(i) {
                continue;
            }
            let before = allocations();
            // As `node::run` does it: the replay ring first, the policy on a miss.
            let frame = engine.frame(i);
            let c = match answered[i].get(frame.tick) {
                Some(c) => c,
                None => {
                    let c = try_command_for(frame, policies[i].as_mut(), &mut scratch)
                        .expect("a built-in policy always answers");
                    answered[i].insert(c);
                    c
                }
            };
            commands[i] = Some(c);
            if tick >= warm_up {
                let a = allocations() - before;
                if a > 0 && first.is_none() {
                    first = Some((tick, i));
                }
                total += a;
                computed += 1;
            }
        }
        let (record, _) = engine.apply(&commands, &[], &[], 0);
        engine.recycle(record);
    }
    assert!(!engine.is_finished());
    assert_eq!(
        total, 0,
        "{policy}: first allocation at (tick, drone) {first:?}"
    );
    (total, computed)
}

#[test]
fn straight_answers_frames_without_allocating() {
    let (allocations, computed) = frame_to_command_allocations("straight", true);
    assert_eq!(allocations, 0);
    assert!(computed >= 16 * 50 / 2, "most drones still fly: {computed}");
}

#[test]
fn orca_alpha_answers_frames_without_allocating() {
    let (allocations, computed) = frame_to_command_allocations("orca-alpha", false);
    assert_eq!(allocations, 0);
    assert!(computed >= 16 * 50 / 2, "most drones still fly: {computed}");
}

#[test]
fn a_replayed_tick_gets_the_same_command_without_the_policy() {
    let mut a = Answered::new(116, 800);
    let mut c = Command::zero(2, 40);
    c.velocity_mps = [1.0, 2.0, 3.0];
    a.insert(c);
    let before = allocations();
    assert_eq!(a.get(40), Some(c));
    assert_eq!(allocations() - before, 0);
}
