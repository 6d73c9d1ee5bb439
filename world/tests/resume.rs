//! `resume::catch_up`: a checkpoint advanced through the records after it is the state the
//! world had when it stopped, losses, drift and sensor history included.
use std::sync::Arc;

use swarm_world::engine::{Engine, Stamps};
use swarm_world::protocol::{Command, TickRecord};
use swarm_world::resume::{catch_up, CatchUpError};
use swarm_world::scenario::{builtin_default, OnAgentLoss};
use swarm_world::sensing::SensorFault;

/// Flies `ticks` ticks with a fixed command per drone; drone 1 is lost at tick 3 and restored
/// at tick 6, drone 2 is lost at tick 4. The records and a checkpoint taken before tick 2.
fn fly(engine: &mut Engine, ticks: u64) -> (Vec<u8>, Vec<TickRecord>) {
    let n = engine.drones();
    let mut checkpoint = Vec::new();
    let mut records = Vec::new();
    for _ in 0..ticks {
        let t = engine.tick();
        if t == 2 {
            checkpoint = engine.to_checkpoint().unwrap();
        }
        if t == 6 {
            engine.mark_restored(1, 99);
        }
        engine.build_frames();
        let commands: Vec<Option<Command>> = (0..n)
            .map(|i| {
                engine.expects_command(i).then(|| Command {
                    velocity_mps: [0.5, 0.1 * i as f64, (t as f64 * 0.3).sin() * 0.2],
                    bend_m: [1.0, 2.0, 3.0],
                    ..Command::zero(i as u32, t)
                })
            })
            .collect();
        if t == 3 {
            engine.mark_lost(1, "agent process died");
        }
        if t == 4 {
            engine.mark_lost(2, "agent process died");
        }
        let stamps = vec![Stamps::default(); n];
        let (record, _) = engine.apply(&commands, &stamps, &[], 0);
        if t >= 2 {
            records.push(record);
        }
    }
    (checkpoint, records)
}

fn engine(on_loss: OnAgentLoss) -> Engine {
    let mut s = builtin_default();
    s.run.on_agent_loss = on_loss;
    let mut e = Engine::new(Arc::new(s), false);
    e.set_sensor_faults(vec![
        SensorFault::parse("delay:3@1..20").unwrap().unwrap(),
        SensorFault::parse("noise:0.1@2..9").unwrap().unwrap(),
    ]);
    e
}

#[test]
fn caught_up_checkpoint_is_the_state_at_the_last_record() {
    for on_loss in [OnAgentLoss::Hover, OnAgentLoss::Drift, OnAgentLoss::Land] {
        let mut e = engine(on_loss);
        let (checkpoint, records) = fly(&mut e, 12);
        let (bytes, tick, status) = catch_up(e.scenario().clone(), &checkpoint, &records).unwrap();
        assert_eq!(tick, 12, "{on_loss:?}");
        assert_eq!(status, e.state().status, "{on_loss:?}");
        assert_eq!(
            bytes,
            e.to_checkpoint().unwrap(),
            "{on_loss:?}: bit-identical"
        );
        // And the caught-up engine flies on exactly like the original.
        let mut resumed = Engine::from_checkpoint(e.scenario().clone(), &bytes, false).unwrap();
        let mut a = resumed.build_frames().to_vec();
        let b = e.build_frames().to_vec();
        for (x, y) in a.iter_mut().zip(&b) {
            assert_eq!(x.neighbours(), y.neighbours(), "{on_loss:?}: same frames");
        }
    }
}

#[test]
fn records_that_do_not_follow_the_checkpoint_are_refused() {
    let mut e = engine(OnAgentLoss::Hover);
    let (checkpoint, mut records) = fly(&mut e, 8);
    records.remove(1);
    let err = catch_up(e.scenario().clone(), &checkpoint, &records).unwrap_err();
    assert!(
        matches!(
            err,
            CatchUpError::Gap {
                expected: 3,
                found: 4
            }
        ),
        "{err}"
    );
    let (_, mut records) = fly(&mut engine(OnAgentLoss::Hover), 8);
    records[2].drones[0].position_m[0] += 1e-9;
    let err = catch_up(e.scenario().clone(), &checkpoint, &records).unwrap_err();
    assert!(
        matches!(
            err,
            CatchUpError::Diverged {
                tick: 4,
                drone: 0,
                ..
            }
        ),
        "{err}"
    );
}
