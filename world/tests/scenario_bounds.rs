//! Sane bounds of the scenario scalars: values that would hang a run, overflow, or describe
//! no wall are refused with the field named and the accepted range.
use swarm_world::scenario::{load_str, Overrides};

const BASE: &str = r#"
name = "t"
r_min_m = 0.5

[arena]
min_m = [0.0, 0.0, 0.0]
max_m = [40.0, 20.0, 10.0]

[drones]
starts_m = [[2.0, 5.0, 2.0], [2.0, 8.0, 2.0]]

[goal]
centre_m = [36.0, 10.0, 3.0]
"#;

fn err(text: &str) -> String {
    match load_str(text, "x.toml", &Overrides::default()) {
        Ok(_) => panic!("expected an error for:\n{text}"),
        Err(e) => e.to_string(),
    }
}

fn with_top(line: &str) -> String {
    format!("{line}\n{BASE}")
}

#[test]
fn base_loads() {
    load_str(BASE, "x.toml", &Overrides::default()).expect("base");
}

#[test]
fn tick_length_out_of_range_is_refused() {
    for dt in ["1e-300", "1e300", "0.00001", "11.0"] {
        let msg = err(&with_top(&format!("dt_s = {dt}")));
        assert!(msg.contains("x.toml:1:8: dt_s"), "{dt}: {msg}");
        assert!(msg.contains("between 0.0001 and 10 seconds"), "{dt}: {msg}");
    }
    for dt in ["0.0001", "10.0"] {
        load_str(
            &with_top(&format!("dt_s = {dt}")),
            "x.toml",
            &Overrides::default(),
        )
        .unwrap_or_else(|e| panic!("dt_s = {dt} must load: {e}"));
    }
}

#[test]
fn huge_speed_limit_is_refused() {
    for v in ["1e308", "1000.5"] {
        let msg = err(&with_top(&format!("v_max_mps = {v}")));
        assert!(msg.contains("v_max_mps"), "{v}: {msg}");
        assert!(msg.contains("at most 1000 m/s"), "{v}: {msg}");
    }
}

#[test]
fn huge_fixed_compute_is_refused() {
    let text = format!("{BASE}\n[policy]\nname = \"fixed-compute\"\nfixed_compute_us = 4294967295");
    let msg = err(&text);
    assert!(msg.contains("policy.fixed_compute_us"), "{msg}");
    assert!(msg.contains("10000000 µs"), "{msg}");
}

#[test]
fn max_bends_outside_one_to_four_is_refused() {
    for v in ["0", "5", "-1"] {
        let msg = err(&format!("{BASE}\n[policy]\nmax_bends = {v}"));
        assert!(msg.contains("policy.max_bends"), "{v}: {msg}");
    }
    for v in ["0", "5"] {
        let msg = err(&format!("{BASE}\n[policy]\nmax_bends = {v}"));
        assert!(msg.contains("outside 1 ..= 4"), "{v}: {msg}");
    }
}

#[test]
fn wall_gap_larger_than_the_arena_is_refused() {
    let wall = "\n[wall]\nx_m = 20.0\ngap_size_m = [30.0, 4.0]\n";
    let msg = err(&format!("{BASE}{wall}"));
    assert!(msg.contains("wall.gap_size_m"), "{msg}");
    assert!(msg.contains("does not fit the arena"), "{msg}");
    let wall = "\n[wall]\nx_m = 20.0\ngap_size_m = [3.0, 12.0]\n";
    let msg = err(&format!("{BASE}{wall}"));
    assert!(msg.contains("wall.gap_size_m"), "{msg}");
}
