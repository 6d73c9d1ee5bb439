//! Recorder throughput (docs/performance.md, "World and recorder benchmarks"): 16 drones ×
//! 1000 ticks with every topic on, written to a finished MCAP file. This was a wall-time bound
//! in `record/tests.rs`; timing belongs here.
//! `cargo bench -p swarm-orchestrator --bench recorder -- --warm-up-time 1 --measurement-time 3`
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use swarm_runtime::record::{Recorder, RecorderOptions, RECORDING_FILE};

// The tests' synthetic run, shared by path: it is test-only code of the library.
#[path = "../src/record/synthetic.rs"]
mod synthetic;

fn bench_recorder(c: &mut Criterion) {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join(RECORDING_FILE);
    let sc = synthetic::synthetic_scenario(16);
    let ticks = synthetic::synthetic_ticks(&sc, 1000);
    let mut g = c.benchmark_group("recorder");
    g.throughput(Throughput::Elements(ticks.len() as u64));
    g.bench_function("16_drones_1000_ticks_all_topics", |b| {
        b.iter(|| {
            let mut rec =
                Recorder::create_with_options(&path, &sc, "bench", RecorderOptions::default())
                    .expect("create recording");
            for r in &ticks {
                rec.write_tick(r).expect("write tick");
            }
            rec.finish().expect("finish recording");
        });
    });
    g.finish();
    let size = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
    eprintln!("recording size: {:.1} MiB", size as f64 / 1048576.0);
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = bench_recorder
}
criterion_main!(benches);
