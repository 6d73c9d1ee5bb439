//! Separation losses are episodes with hysteresis: a pair hovering around `r_min` is one
//! loss; a new loss needs the pair back above `r_min + LOSS_HYSTERESIS_M` first.
use nalgebra::Vector3;
use swarm_world::geometry::ObstacleField;
use swarm_world::monitor::LOSS_HYSTERESIS_M;
use swarm_world::protocol::Event;
use swarm_world::scenario::{load_str, Overrides};
use swarm_world::sim::{step, Applied, SimState};

#[test]
fn a_pair_hovering_at_r_min_is_one_loss() {
    assert!((LOSS_HYSTERESIS_M - 0.05).abs() < 1e-12);
    let text = "r_min_m = 0.5\nv_max_mps = 2.0\ndt_s = 0.1\n[arena]\nmin_m = [0.0, 0.0, 0.0]\nmax_m = [100.0, 100.0, 20.0]\n[drones]\nstarts_m = [[10.0, 10.0, 5.0], [10.6, 10.0, 5.0]]\n[goal]\ncentre_m = [50.0, 50.0, 5.0]\nradius_m = 1.0\n";
    let s = load_str(text, "t.toml", &Overrides::default()).unwrap_or_else(|e| panic!("{e}"));
    let f = ObstacleField::new(&s.obstacles);
    let mut st = SimState::new(&s);
    // Drone 1's x velocity per tick (drone 0 hovers); the distance after each step:
    // 0.48 (loss), 0.52, 0.48, 0.52 (within the band: the same episode), 0.56, 0.60
    // (out of the band), 0.48 (the second loss).
    let plan = [-1.2, 0.4, -0.4, 0.4, 0.4, 0.4, -1.2];
    let mut losses = Vec::new();
    for vx in plan {
        let r = step(
            &mut st,
            &s,
            &f,
            &[
                Applied::Command(Vector3::zeros()),
                Applied::Command(Vector3::new(vx, 0.0, 0.0)),
            ],
        );
        let events = r
            .events
            .iter()
            .filter(|e| matches!(e, Event::SeparationLoss { .. }))
            .count() as u32;
        assert_eq!(events, r.collisions_drone_drone);
        losses.push(events);
    }
    assert_eq!(losses, vec![1, 0, 0, 0, 0, 0, 1]);
    assert_eq!(st.separation_losses, 2);
}
