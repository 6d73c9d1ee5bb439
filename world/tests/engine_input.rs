//! What the engine does with commands it must not trust: one in another drone's name is
//! dropped and counted, one with bad bends is dropped naming the drone, and no command takes
//! a drone out of the arena.
use std::sync::Arc;

use swarm_world::engine::{Engine, Stamps};
use swarm_world::protocol::{Command, Event, Rejection};
use swarm_world::scenario::{load_str, Overrides};

fn engine(starts: &str) -> Engine {
    let text = format!(
        "r_min_m = 0.5\nv_max_mps = 2.0\ndt_s = 0.1\n[arena]\nmin_m = [0.0, 0.0, 0.0]\n\
         max_m = [20.0, 20.0, 10.0]\n[drones]\nstarts_m = {starts}\n[goal]\n\
         centre_m = [18.0, 10.0, 5.0]\nradius_m = 1.0\n"
    );
    let s = load_str(&text, "t.toml", &Overrides::default()).unwrap_or_else(|e| panic!("{e}"));
    Engine::new(Arc::new(s), false)
}

fn command(drone: u32, tick: u64, v: [f64; 3]) -> Command {
    Command {
        velocity_mps: v,
        ..Command::zero(drone, tick)
    }
}

fn tick(e: &mut Engine, commands: &[Option<Command>]) -> Vec<Event> {
    e.build_frames();
    let stamps = vec![Stamps::default(); commands.len()];
    let (record, _) = e.apply(commands, &stamps, &[], 0);
    record.events
}

#[test]
fn a_command_naming_another_drone_is_dropped_and_counted() {
    let mut e = engine("[[2.0, 5.0, 5.0], [2.0, 15.0, 5.0]]");
    let t = e.tick();
    // Drone 0's channel carries a command in drone 1's name.
    let events = tick(
        &mut e,
        &[
            Some(command(1, t, [2.0, 0.0, 0.0])),
            Some(command(1, t, [0.0, 0.0, 0.0])),
        ],
    );
    let rejected: Vec<u32> = events
        .iter()
        .filter_map(|ev| match ev {
            Event::CommandRejected { drone, reason } if *reason == Rejection::WrongDrone => {
                Some(*drone)
            }
            _ => None,
        })
        .collect();
    assert_eq!(rejected, vec![0], "{events:?}");
    // Not applied: drone 0 held its last (zero) command and did not move.
    assert_eq!(e.state().positions_m[0].x, 2.0);
    assert_eq!(e.state().positions_m[1].x, 2.0);
}

#[test]
fn a_drone_commanded_into_the_ground_is_held_there_with_one_contact() {
    let mut e = engine("[[5.0, 5.0, 1.0]]");
    let mut contacts = 0;
    for _ in 0..50 {
        let t = e.tick();
        let events = tick(&mut e, &[Some(command(0, t, [0.0, 0.0, -2.0]))]);
        contacts += events
            .iter()
            .filter(|ev| matches!(ev, Event::ArenaContact { drone: 0, face } if face == "ground"))
            .count();
        let z = e.state().positions_m[0].z;
        assert!(
            z >= 0.0,
            "tick {t}: the drone went below the ground to z = {z}"
        );
    }
    assert_eq!(e.state().positions_m[0].z, 0.0);
    assert_eq!(e.state().velocities_mps[0].z, 0.0);
    assert_eq!(contacts, 1, "one contact per episode, not per tick");
    assert_eq!(e.state().arena_contact_count, 1);
    // Leaving the ground and coming back is a second episode.
    for v in [2.0, -2.0, -2.0] {
        let t = e.tick();
        tick(&mut e, &[Some(command(0, t, [0.0, 0.0, v]))]);
    }
    assert_eq!(e.state().arena_contact_count, 2);
}

#[test]
fn walls_and_ceiling_hold_too() {
    let mut e = engine("[[1.0, 19.0, 9.0]]");
    for _ in 0..20 {
        let t = e.tick();
        tick(&mut e, &[Some(command(0, t, [-1.0, 1.0, 1.0]))]);
    }
    let p = e.state().positions_m[0];
    assert_eq!((p.x, p.y, p.z), (0.0, 20.0, 10.0));
    assert_eq!(e.state().arena_contact_count, 1);
}

#[test]
fn a_non_finite_later_bend_or_too_many_bends_drops_the_command_naming_the_drone() {
    let mut e = engine("[[2.0, 3.0, 5.0], [2.0, 10.0, 5.0], [2.0, 17.0, 5.0]]");
    let t = e.tick();
    let with_bends = |drone: u32, later: [f64; 3], count: u32| Command {
        bend_m: [10.0, 10.0, 5.0],
        later_bends_m: [later, [0.0; 3], [0.0; 3]],
        bend_count: count,
        ..command(drone, t, [1.0, 0.0, 0.0])
    };
    let events = tick(
        &mut e,
        &[
            // A NaN second bend: refused like a bad velocity.
            Some(with_bends(0, [f64::NAN, 1.0, 1.0], 2)),
            // A finite second bend: flown.
            Some(with_bends(1, [12.0, 3.0, 5.0], 2)),
            // Five bends do not fit in the command.
            Some(with_bends(2, [12.0, 3.0, 5.0], 5)),
        ],
    );
    let rejected: Vec<(u32, String)> = events
        .iter()
        .filter_map(|ev| match ev {
            Event::CommandRejected { drone, reason } => Some((*drone, reason.to_string())),
            _ => None,
        })
        .collect();
    assert_eq!(
        rejected,
        vec![
            (0, "non-finite bend: dropped".to_string()),
            (2, "bend_count over 4: dropped".to_string())
        ],
        "{events:?}"
    );
    // Drones 0 and 2 held their last (zero) command; drone 1 flew.
    assert_eq!(e.state().positions_m[0].x, 2.0);
    assert!(e.state().positions_m[1].x > 2.0);
    assert_eq!(e.state().positions_m[2].x, 2.0);
    // A NaN in an unused slot (bend_count 1) is not a bend: the command is flown.
    let t = e.tick();
    let one = Command {
        later_bends_m: [[f64::NAN; 3]; 3],
        bend_count: 1,
        ..command(0, t, [1.0, 0.0, 0.0])
    };
    let events = tick(&mut e, &[Some(one), None, None]);
    assert!(
        !events
            .iter()
            .any(|ev| matches!(ev, Event::CommandRejected { drone: 0, .. })),
        "{events:?}"
    );
    assert!(e.state().positions_m[0].x > 2.0);
}
