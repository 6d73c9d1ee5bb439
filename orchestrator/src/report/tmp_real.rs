//! TEMPORARY (not committed): a real in-process run → recording → report.
use crate::metrics::MetricsAccumulator;
use crate::record::Recorder;
use std::sync::Arc;

#[test]
fn tmp_real_runs() {
    let Ok(base) = std::env::var("SWARM_REAL_SAMPLE") else {
        return;
    };
    for name in ["default", "wall-gap"] {
        let dir = std::path::Path::new(&base).join(name);
        std::fs::create_dir_all(&dir).unwrap();
        let path = std::path::PathBuf::from(format!(
            "{}/../scenarios/{name}.toml",
            env!("CARGO_MANIFEST_DIR")
        ));
        let sc = swarm_world::scenario::load(&path, &Default::default()).unwrap();
        std::fs::write(
            dir.join("scenario.toml"),
            swarm_world::scenario::to_toml(&sc),
        )
        .unwrap();
        let sc = Arc::new(sc);
        let mut rec =
            Recorder::create(&dir.join("recording.mcap"), &sc, &format!("tmp-{name}")).unwrap();
        let mut acc = MetricsAccumulator::new(&sc);
        let t0 = std::time::Instant::now();
        let mut rec_ns = 0u128;
        crate::inprocess::fly(sc.clone(), true, |r| -> Result<(), String> {
            acc.absorb(r);
            let t = std::time::Instant::now();
            rec.write_tick(r).map_err(|e| e.to_string())?;
            if r.tick == 50 {
                rec.write_event(
                    r.tick,
                    r.sim_time_s,
                    "fault.stall",
                    &serde_json::json!({"drone": 3, "ticks": 20}),
                )
                .unwrap();
            }
            rec_ns += t.elapsed().as_nanos();
            Ok(())
        })
        .unwrap()
        .unwrap();
        rec.finish().unwrap();
        let m = acc.finish();
        eprintln!(
            "{name}: {} ticks, {:.2} s total, recording {:.0} ms",
            m.ticks,
            t0.elapsed().as_secs_f64(),
            rec_ns as f64 / 1e6
        );
        std::fs::write(
            dir.join("metrics.json"),
            serde_json::to_vec_pretty(&m).unwrap(),
        )
        .unwrap();
        std::fs::write(
            dir.join("run.json"),
            serde_json::to_vec_pretty(
                &serde_json::json!({"run_id": format!("tmp-{name}"), "mode": "in-process"}),
            )
            .unwrap(),
        )
        .unwrap();
        let t = std::time::Instant::now();
        super::write_report(&dir).unwrap();
        eprintln!("report {:.0} ms", t.elapsed().as_secs_f64() * 1e3);
        let out = crate::replay::replay(&dir).unwrap();
        eprintln!("{}", out.summary());
    }
}

#[test]
fn tmp_real_profile() {
    let Ok(_) = std::env::var("SWARM_REAL_SAMPLE") else {
        return;
    };
    let path = std::path::PathBuf::from(format!(
        "{}/../scenarios/default.toml",
        env!("CARGO_MANIFEST_DIR")
    ));
    let sc = Arc::new(swarm_world::scenario::load(&path, &Default::default()).unwrap());
    let mut ticks = Vec::new();
    crate::inprocess::fly(sc.clone(), true, |r| -> Result<(), String> {
        ticks.push(r.clone());
        Ok(())
    })
    .unwrap()
    .unwrap();
    let dir = tempfile::tempdir().unwrap();
    for (p, s) in [(true, true), (true, false), (false, true), (false, false)] {
        let f = dir.path().join("x.mcap");
        let t = std::time::Instant::now();
        let mut rec = Recorder::create_with_options(
            &f,
            &sc,
            "x",
            crate::record::RecorderOptions {
                per_drone_topics: p,
                scene: s,
            },
        )
        .unwrap();
        for r in &ticks {
            rec.write_tick(r).unwrap();
        }
        rec.finish().unwrap();
        eprintln!(
            "per_drone {p} scene {s}: {:.1} ms for {} ticks, {} B",
            t.elapsed().as_secs_f64() * 1e3,
            ticks.len(),
            std::fs::metadata(&f).unwrap().len()
        );
    }
    let t = std::time::Instant::now();
    let mut n = 0;
    for r in &ticks {
        n += serde_json::to_vec(r).unwrap().len();
    }
    eprintln!(
        "tick json: {:.1} ms, {n} B",
        t.elapsed().as_secs_f64() * 1e3
    );
}
