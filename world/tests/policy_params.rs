//! `[policy.params]`: free-form keys that reach every drone's map unchanged, survive the
//! resolved scenario file the world reads and the bincode of checkpoints, and refuse what JSON
//! cannot carry (datetimes, nan, inf) naming the key.
use serde_json::json;
use swarm_world::protocol::{codec, DroneMap};
use swarm_world::scenario::{load_str, to_toml, Overrides, Scenario};

const BASE: &str = r#"
name = "p"
[arena]
min_m = [0.0, 0.0, 0.0]
max_m = [20.0, 20.0, 10.0]
[drones]
starts_m = [[2.0, 5.0, 2.0], [2.0, 8.0, 2.0]]
[goal]
centre_m = [18.0, 10.0, 3.0]
"#;

const PARAMS: &str = r#"
[policy]
name = "straight"
[policy.params]
gain = 3
big = -9223372036854775808
ratio = 0.30000000000000004
tiny = 5e-324
label = "a \"quoted\" ünïcode"
"key with spaces" = true
off = false
list = [1, 2.5, "x", [true], { k = 1 }]
empty = []
[policy.params.nested]
depth = -4
deeper = { x = 0.1 }
"#;

fn load(text: &str) -> Result<Scenario, String> {
    load_str(text, "x.toml", &Overrides::default()).map_err(|e| e.to_string())
}

fn with_params() -> Scenario {
    load(&format!("{BASE}{PARAMS}")).unwrap()
}

#[test]
fn params_reach_the_map_with_their_types() {
    let s = with_params();
    let map = DroneMap::from_json(&swarm_world::scenario::drone_map(&s, "r", 1).to_json()).unwrap();
    let p = &map.policy.params;
    assert_eq!(p["gain"], json!(3));
    assert!(p["gain"].is_i64(), "an integer stays an integer");
    assert_eq!(p["big"].as_i64(), Some(i64::MIN));
    assert!(p["ratio"].is_f64());
    assert_eq!(
        p["ratio"].as_f64().map(f64::to_bits),
        Some((0.1f64 + 0.2).to_bits())
    );
    assert_eq!(
        p["tiny"].as_f64().map(f64::to_bits),
        Some(5e-324f64.to_bits())
    );
    assert_eq!(p["label"], "a \"quoted\" ünïcode");
    assert_eq!(p["key with spaces"], true);
    assert_eq!(p["off"], false);
    assert_eq!(p["list"], json!([1, 2.5, "x", [true], {"k": 1}]));
    assert_eq!(p["empty"], json!([]));
    assert_eq!(p["nested"], json!({"depth": -4, "deeper": {"x": 0.1}}));
    assert_eq!(*p, s.policy.params);
}

#[test]
fn no_params_is_an_empty_table() {
    let s = load(BASE).unwrap();
    assert!(s.policy.params.is_empty());
    let json = String::from_utf8(swarm_world::scenario::drone_map(&s, "r", 0).to_json()).unwrap();
    assert!(json.contains(r#""params":{}"#), "{json}");
}

#[test]
fn params_survive_the_resolved_file_and_bincode() {
    let s = with_params();
    // The world reads the resolved file the orchestrator writes.
    let back = load(&to_toml(&s)).unwrap();
    assert_eq!(back, s);
    assert_eq!(
        back.policy.params["ratio"].as_f64().map(f64::to_bits),
        s.policy.params["ratio"].as_f64().map(f64::to_bits)
    );
    // bincode cannot hold a JSON value itself: the scenario stays encodable.
    let bytes = codec::encode("scenario", &s).unwrap();
    let decoded: Scenario = codec::decode("scenario", &bytes).unwrap();
    assert_eq!(decoded, s);
    // Human-readable formats (recordings) see the table itself.
    let v = serde_json::to_value(&s).unwrap();
    assert_eq!(v["policy"]["params"]["gain"], json!(3));
    let from_json: Scenario = serde_json::from_value(v).unwrap();
    assert_eq!(from_json, s);
}

#[test]
fn a_datetime_is_refused_naming_the_key() {
    let e = load(&format!(
        "{BASE}[policy.params]\nwhen = 1979-05-27T07:32:00Z\n"
    ))
    .unwrap_err();
    assert!(e.contains("policy.params.when"), "{e}");
    assert!(e.contains("datetime"), "{e}");
    assert!(e.contains("string"), "the fix is named: {e}");
    let e = load(&format!(
        "{BASE}[policy.params.deep]\nlist = [1, 07:32:00]\n"
    ))
    .unwrap_err();
    assert!(e.contains("policy.params.deep.list[1]"), "{e}");
}

#[test]
fn nan_and_inf_are_refused_naming_the_key() {
    for v in ["nan", "inf", "-inf"] {
        let e = load(&format!("{BASE}[policy.params]\nx = {v}\n")).unwrap_err();
        assert!(e.contains("policy.params.x"), "{v}: {e}");
    }
}
