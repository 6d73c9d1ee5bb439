//! Solid bodies (`run.on_contact`, `body_radius_m`): a drone that flies into a tree or into
//! another drone crashes there, is never counted as arrived and stays as a hazard; with
//! `pass_through` bodies fly through as before; a run without a contact is the same bit for
//! bit either way.
use nalgebra::Vector3;
use swarm_world::digest::RunDigest;
use swarm_world::geometry::ObstacleField;
use swarm_world::protocol::{Collider, Event, DRONE_CRASHED, DRONE_FLYING};
use swarm_world::scenario::{load_str, OnContact, Overrides, Scenario};
use swarm_world::sim::{step, Applied, SimState};

/// Drones at `starts` flying to a goal at x = 30; a tree (cylinder of radius 0.5 at
/// x = 15, y = 10) with `tree`; `run` is the `[run]` table's body.
fn scenario(starts: &str, tree: bool, run: &str) -> Scenario {
    let tree = if tree {
        "[[obstacles]]\nkind = \"cylinder\"\nbase_m = [15.0, 10.0, 0.0]\nradius_m = 0.5\nheight_m = 8.0\n"
    } else {
        ""
    };
    let text = format!(
        "r_min_m = 0.5\nv_max_mps = 2.0\nmax_ticks = 400\n[arena]\nmin_m = [0.0, 0.0, 0.0]\nmax_m = [40.0, 20.0, 10.0]\n\
         [drones]\nstarts_m = {starts}\n[goal]\ncentre_m = [30.0, 10.0, 2.0]\nradius_m = 1.0\n[run]\n{run}\n{tree}"
    );
    load_str(&text, "t.toml", &Overrides::default()).unwrap_or_else(|e| panic!("{e}"))
}

/// Flies every drone straight at the goal at 2 m/s (what the `straight` policy commands)
/// for `ticks` ticks; every tick's report events and the digest.
fn fly_straight(s: &Scenario, ticks: usize) -> (SimState, Vec<Event>, String) {
    let field = ObstacleField::new(&s.obstacles);
    let mut st = SimState::new(s);
    let goal = Vector3::from(s.goal.centre_m);
    let mut events = Vec::new();
    let mut digest = RunDigest::new();
    for _ in 0..ticks {
        digest.absorb_tick(st.tick, &st.positions_array());
        let applied: Vec<Applied> = st
            .positions_m
            .iter()
            .map(|p| {
                let to = goal - p;
                Applied::Command(to / to.norm().max(1e-9) * 2.0)
            })
            .collect();
        events.extend(step(&mut st, s, &field, &applied).events);
    }
    (st, events, digest.hex())
}

#[test]
fn a_drone_flying_into_a_tree_crashes_at_its_bark_and_never_arrives() {
    let s = scenario("[[5.0, 10.0, 2.0]]", true, "");
    assert_eq!(s.run.on_contact, OnContact::Crash);
    assert_eq!(s.body_radius_m, 0.05);
    let (st, events, _) = fly_straight(&s, 200);
    assert_eq!(st.status[0], DRONE_CRASHED);
    assert_eq!((st.arrived, st.crashed), (0, 1));
    assert!(!events.iter().any(|e| matches!(e, Event::Arrived { .. })));
    let crashes: Vec<&Event> = events
        .iter()
        .filter(|e| matches!(e, Event::Crashed { .. }))
        .collect();
    assert_eq!(crashes.len(), 1, "one crash: {crashes:?}");
    let Event::Crashed {
        drone,
        hit,
        position_m,
    } = crashes[0]
    else {
        unreachable!()
    };
    assert_eq!((*drone, *hit), (0, Collider::Obstacle(0)));
    // The bark is at x = 14.5; the body (0.05 m) touches it with the centre at 14.45.
    assert!((position_m[0] - 14.45).abs() < 1e-9, "{position_m:?}");
    assert_eq!(
        st.positions_array()[0],
        *position_m,
        "it stays where it stopped"
    );
    assert_eq!(st.velocities_mps[0], Vector3::zeros());
    assert!(st.is_airborne(0), "a crashed drone stays in the airspace");
    // It also lost separation with the tree on the way (r_min), once.
    let contacts = events
        .iter()
        .filter(|e| matches!(e, Event::ObstacleContact { .. }))
        .count();
    assert_eq!(contacts, 1);
    assert!((st.min_obstacle_clearance_m - 0.05).abs() < 1e-9);
}

#[test]
fn pass_through_keeps_the_old_flight_through_the_tree() {
    let crash = scenario("[[5.0, 10.0, 2.0]]", true, "");
    let pass = scenario("[[5.0, 10.0, 2.0]]", true, "on_contact = \"pass_through\"");
    let (st, events, _) = fly_straight(&pass, 200);
    assert_eq!(st.status[0], swarm_world::protocol::DRONE_ARRIVED);
    assert_eq!((st.arrived, st.crashed), (1, 0));
    assert!(!events.iter().any(|e| matches!(e, Event::Crashed { .. })));
    assert_eq!(
        st.min_obstacle_clearance_m, 0.0,
        "it flew through the trunk"
    );
    // Up to the crash both flights are the same bit for bit: 47 ticks of 0.2 m reach
    // x = 14.4, the 48th touches the bark.
    let (_, _, crash_47) = fly_straight(&crash, 47);
    let (_, _, pass_47) = fly_straight(&pass, 47);
    assert_eq!(crash_47, pass_47);
    let (_, _, crash_49) = fly_straight(&crash, 49);
    let (_, _, pass_49) = fly_straight(&pass, 49);
    assert_ne!(crash_49, pass_49);
}

#[test]
fn a_run_without_contacts_is_the_same_bit_for_bit_in_both_modes() {
    // Two drones converging on the goal from 10 m apart, no tree: they come no closer than
    // about 0.4 m before they arrive (side by side 1 m apart they would touch at the goal).
    let starts = "[[5.0, 5.0, 2.0], [5.0, 15.0, 2.0]]";
    let (crash, _, a) = fly_straight(&scenario(starts, false, ""), 200);
    let (pass, _, b) = fly_straight(
        &scenario(starts, false, "on_contact = \"pass_through\""),
        200,
    );
    assert_eq!(a, b);
    assert_eq!(crash, pass);
    assert_eq!(crash.arrived, 2);
}

#[test]
fn two_bodies_that_touch_crash_both_and_the_next_drone_hits_the_wreck() {
    // Drones 0 and 1 fly head-on along y = 10 (each commanded toward the other); drone 2
    // follows drone 0 and reaches the wreck.
    let s = scenario(
        "[[5.0, 10.0, 2.0], [9.0, 10.0, 2.0], [3.0, 10.0, 2.0]]",
        false,
        "",
    );
    let field = ObstacleField::new(&s.obstacles);
    let mut st = SimState::new(&s);
    let mut events = Vec::new();
    for _ in 0..40 {
        let applied = [
            Applied::Command(Vector3::new(2.0, 0.0, 0.0)),
            Applied::Command(Vector3::new(-2.0, 0.0, 0.0)),
            Applied::Command(Vector3::new(2.0, 0.0, 0.0)),
        ];
        events.extend(step(&mut st, &s, &field, &applied).events);
    }
    assert_eq!(st.status, vec![DRONE_CRASHED; 3]);
    assert_eq!(st.crashed, 3);
    let hits: Vec<(u32, Collider)> = events
        .iter()
        .filter_map(|e| match e {
            Event::Crashed { drone, hit, .. } => Some((*drone, *hit)),
            _ => None,
        })
        .collect();
    assert_eq!(
        hits,
        [
            (0, Collider::Drone(1)),
            (1, Collider::Drone(0)),
            (2, Collider::Drone(0))
        ]
    );
    // They touch with their centres 2 · body_radius_m apart: at x = 6.95 and 7.05.
    let p = st.positions_array();
    assert!(
        (p[0][0] - 6.95).abs() < 1e-9 && (p[1][0] - 7.05).abs() < 1e-9,
        "{p:?}"
    );
    assert!((p[0][0] - p[2][0] - 0.1).abs() < 1e-9, "{p:?}");
    // Nothing moves after a crash.
    let before = st.positions_array();
    step(&mut st, &s, &field, &[Applied::Missing; 3]);
    assert_eq!(st.positions_array(), before);
    assert_eq!(st.live(), 0);
}

#[test]
fn bodies_that_pass_close_but_do_not_touch_fly_on() {
    // Head-on with 0.12 m between their lines: a separation loss, no contact of 0.05 m bodies.
    let s = scenario("[[5.0, 10.0, 2.0], [8.0, 10.12, 2.0]]", false, "");
    let field = ObstacleField::new(&s.obstacles);
    let mut st = SimState::new(&s);
    let mut events = Vec::new();
    for _ in 0..15 {
        let applied = [
            Applied::Command(Vector3::new(2.0, 0.0, 0.0)),
            Applied::Command(Vector3::new(-2.0, 0.0, 0.0)),
        ];
        events.extend(step(&mut st, &s, &field, &applied).events);
    }
    assert_eq!(st.status, vec![DRONE_FLYING; 2]);
    assert_eq!((st.crashed, st.separation_losses), (0, 1));
    assert!(
        (st.min_separation_m - 0.12).abs() < 1e-9,
        "{}",
        st.min_separation_m
    );
    assert!(!events.iter().any(|e| matches!(e, Event::Crashed { .. })));
}

#[test]
fn a_body_larger_than_half_r_min_is_refused_with_the_key_and_the_fix() {
    let text = "r_min_m = 0.5\nbody_radius_m = 0.3\n[arena]\nmin_m = [0.0, 0.0, 0.0]\nmax_m = [40.0, 20.0, 10.0]\n[drones]\nstarts_m = [[5.0, 10.0, 2.0]]\n[goal]\ncentre_m = [30.0, 10.0, 2.0]\n";
    let e = load_str(text, "t.toml", &Overrides::default())
        .expect_err("refused")
        .to_string();
    assert!(
        e.contains("t.toml:2:") && e.contains("body_radius_m"),
        "{e}"
    );
    assert!(e.contains("at most r_min_m / 2"), "{e}");
    let zero = text.replace("0.3", "0.0");
    let e = load_str(&zero, "t.toml", &Overrides::default())
        .expect_err("refused")
        .to_string();
    assert!(e.contains("body_radius_m") && e.contains("> 0"), "{e}");
}

#[test]
fn a_misspelt_on_contact_names_the_values_and_the_closest() {
    let text = "[arena]\nmin_m = [0.0, 0.0, 0.0]\nmax_m = [40.0, 20.0, 10.0]\n[drones]\nstarts_m = [[5.0, 10.0, 2.0]]\n[goal]\ncentre_m = [30.0, 10.0, 2.0]\n[run]\non_contact = \"pass-through\"\n";
    let e = load_str(text, "t.toml", &Overrides::default())
        .expect_err("refused")
        .to_string();
    assert!(
        e.contains("t.toml:9:") && e.contains("run.on_contact"),
        "{e}"
    );
    assert!(e.contains("\"crash\", \"pass_through\""), "{e}");
    assert!(e.contains("did you mean \"pass_through\""), "{e}");
}

#[test]
fn the_resolved_scenario_writes_both_keys_back() {
    let s = scenario("[[5.0, 10.0, 2.0]]", true, "on_contact = \"pass_through\"");
    let text = swarm_world::scenario::to_toml(&s);
    assert!(text.contains("body_radius_m = 0.05\n"), "{text}");
    assert!(text.contains("on_contact = \"pass_through\"\n"), "{text}");
    let back = load_str(&text, "scenario.toml", &Overrides::default()).expect("reads back");
    assert_eq!(back, s);
}
