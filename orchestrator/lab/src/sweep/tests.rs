use std::collections::BTreeSet;
use std::path::Path;
use std::sync::Arc;

use swarm_agent::PolicyRegistry;

use super::csv::{csv_field, parse_csv_line};
use super::grid::set_dotted;
use super::*;

#[test]
fn csv_round_trip_and_dotted_keys() {
    let line = ["a", "b,c", "d\"e", ""].map(csv_field).join(",");
    assert_eq!(parse_csv_line(&line), vec!["a", "b,c", "d\"e", ""]);
    let mut doc: toml::Value = toml::from_str("[forest]\ndensity = 1.0\n").expect("toml");
    set_dotted(&mut doc, "forest.density", toml::Value::Float(3.0)).expect("set");
    set_dotted(&mut doc, "wall.x_m", toml::Value::Float(5.0)).expect("set");
    assert_eq!(doc["forest"]["density"].as_float(), Some(3.0));
    assert_eq!(doc["wall"]["x_m"].as_float(), Some(5.0));
    let e = set_dotted(&mut doc, "forest.density.x", toml::Value::Float(1.0)).unwrap_err();
    assert_eq!(
        e,
        DottedKeyError::NotInATable {
            key: "forest.density.x".into(),
            part: "x".into()
        }
    );
    assert_eq!(
        e.to_string(),
        "`forest.density.x`: `x` is not inside a table"
    );
    let cols = metric_columns();
    for c in [
        "arrived",
        "condition_violations",
        "intention.angle_p95_deg",
        "latency_us.compute.p50",
    ] {
        assert!(cols.iter().any(|k| k == c), "{c} missing from {cols:?}");
    }
}

#[test]
fn tiny_sweep_writes_rows_and_resumes() {
    let dir = tempfile::tempdir().expect("tempdir");
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let sweep_file = dir.path().join("tiny.toml");
    let scenario = root.join("scenarios/counterexample.toml");
    std::fs::write(
        &sweep_file,
        format!(
            "name = \"tiny\"\npolicies = [\"straight\", \"orca-alpha\"]\nseeds = [1, 2]\nmax_ticks = 30\n\
             [[families]]\nname = \"ce\"\nscenario = {:?}\nparam = \"counterexample.jitter_m\"\nvalues = [0.1]\n",
            scenario.display().to_string()
        ),
    )
    .expect("write");
    let out = dir.path().join("out");
    let args = SweepArgs {
        file: sweep_file,
        out: Some(out.clone()),
        processes: false,
        jobs: Some(2),
        quiet: true,
    };
    let registry = Arc::new(PolicyRegistry::builtin());
    let first = sweep(&args, &registry).expect("sweep");
    assert_eq!((first.cases, first.ran, first.failed), (4, 4, 0));
    let (header, rows) = read_results(&out.join("results.csv")).expect("read");
    assert_eq!(rows.len(), 4);
    assert!(header
        .iter()
        .any(|h| h == "separation_losses_with_violation"));
    let keys: BTreeSet<&str> = rows.iter().map(|r| r["case"].as_str()).collect();
    assert!(keys.contains("ce|0.1|orca-alpha|-|2"), "{keys:?}");
    for r in &rows {
        assert_eq!(r["ticks"], "30");
        assert_eq!(r["drones"], "2");
        // The loss classes are columns and sum to the drone–drone losses.
        let n = |k: &str| {
            r[k].parse::<u64>()
                .unwrap_or_else(|_| panic!("{k}: {:?}", r[k]))
        };
        let classes: u64 = ["crossing", "shared_bend", "near_legs", "apart", "no_legs"]
            .iter()
            .map(|c| n(&format!("loss_classes.{c}")))
            .sum();
        assert_eq!(classes, n("collisions_drone_drone"));
    }
    let losses = std::fs::read_to_string(out.join("losses.csv")).expect("losses.csv");
    assert!(
        losses.lines().next().is_some_and(|h| h.contains(",class,")),
        "{losses}"
    );
    assert!(out.join("summary.md").exists());
    assert!(out.join("ce-success.svg").exists());
    // A rerun skips every finished case and leaves the rows alone.
    let again = sweep(&args, &registry).expect("rerun");
    assert_eq!((again.cases, again.ran), (4, 0));
    let (_, rows2) = read_results(&out.join("results.csv")).expect("read");
    assert_eq!(rows2, rows);
    // A lost row is run again.
    let text = std::fs::read_to_string(out.join("results.csv")).expect("csv");
    let kept: Vec<&str> = text.lines().take(3).collect();
    std::fs::write(out.join("results.csv"), kept.join("\n") + "\n").expect("trim");
    let third = sweep(&args, &registry).expect("third");
    assert_eq!(third.ran, 2);
    let (_, rows3) = read_results(&out.join("results.csv")).expect("read");
    assert_eq!(rows3.len(), 4);
}
