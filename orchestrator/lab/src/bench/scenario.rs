//! The benchmark scenario: N drones in open space on a square grid, flying in formation
//! toward a goal far away, so nobody arrives, collides or runs out of neighbours while the
//! tick loop is measured. Built as TOML text and loaded like any file, so it is validated.
use std::fmt::Write;

use swarm_world::scenario::{self, Overrides, Scenario, ScenarioError};

/// Grid spacing, metres: with the sensing range below every drone senses about 12 others.
pub const SPACING_M: f64 = 3.0;
/// Sensing range, metres.
pub const SENSING_RANGE_M: f64 = 6.5;
/// The goal's distance along x for short runs, metres.
pub const GOAL_DISTANCE_M: f64 = 300.0;

/// One benchmark case's scenario.
pub fn bench_scenario(
    drones: usize,
    ticks: u64,
    policy: &str,
    fixed_compute_us: u32,
    wake_yield_us: u32,
) -> Result<Scenario, ScenarioError> {
    let side = (drones as f64).sqrt().ceil().max(1.0) as usize;
    let width_m = side as f64 * SPACING_M + 10.0;
    // Far enough that nobody arrives within `ticks` even at full speed (dt 0.1 s, 2 m/s).
    let goal_x_m = (1.2 * ticks as f64 * 0.1 * 2.0).max(GOAL_DISTANCE_M);
    let mut t = String::new();
    let _ = writeln!(
        t,
        "name = \"bench-{drones}\"\nseed = 1\ndt_s = 0.1\nmax_ticks = {ticks}"
    );
    let _ = writeln!(
        t,
        "r_min_m = 0.5\nv_max_mps = 2.0\nsensing_range_m = {SENSING_RANGE_M}"
    );
    let _ = writeln!(
        t,
        "[arena]\nmin_m = [0.0, 0.0, 0.0]\nmax_m = [{}, {width_m}, 10.0]",
        goal_x_m + 100.0
    );
    let _ = writeln!(
        t,
        "[goal]\ncentre_m = [{goal_x_m}, {}, 5.0]\nradius_m = 1.0",
        width_m / 2.0
    );
    let _ = writeln!(
        t,
        "[policy]\nname = \"{policy}\"\nfixed_compute_us = {fixed_compute_us}"
    );
    // Generous: at N = 1024 on two cores a tick can take long, and a benchmark must not
    // declare a slow agent lost.
    let _ = writeln!(
        t,
        "[run]\nloss_timeout_s = 30.0\ncheckpoint_every_ticks = 0\nwake_yield_us = {wake_yield_us}"
    );
    let _ = writeln!(t, "[drones]\nstarts_m = [");
    for i in 0..drones {
        let (row, col) = (i / side, i % side);
        let _ = writeln!(
            t,
            "  [{}, {}, 5.0],",
            5.0 + col as f64 * SPACING_M,
            5.0 + row as f64 * SPACING_M
        );
    }
    let _ = writeln!(t, "]");
    scenario::load_str(
        &t,
        &format!("<bench scenario, {drones} drones>"),
        &Overrides::default(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bench_scenarios_are_valid_for_every_size() {
        for n in [1, 4, 16, 64, 256, 1024] {
            let s = bench_scenario(n, 50, "orca-alpha", 0, 0).expect("valid bench scenario");
            assert_eq!(s.drones(), n);
            assert!(s.obstacles.is_empty());
        }
    }

    #[test]
    fn nobody_can_arrive_within_the_benchmark() {
        for ticks in [50, 200, 10_000] {
            let s = bench_scenario(64, ticks, "orca-alpha", 0, 0).expect("valid");
            let reach_m = ticks as f64 * s.dt_s * s.v_max_mps;
            let gap_m = s.goal.centre_m[0] - s.goal.radius_m - SPACING_M * 8.0 - 5.0;
            assert!(
                gap_m > reach_m,
                "{ticks} ticks: goal {gap_m} m, reach {reach_m} m"
            );
            assert!(
                s.arena.max_m[0] > s.goal.centre_m[0],
                "the goal is inside the arena"
            );
        }
    }
}
