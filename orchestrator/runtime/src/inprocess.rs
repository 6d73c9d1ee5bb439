//! The in-process twin: the same engine and the same policies in one process, no IPC. The
//! drones' policy steps run in parallel on every core and are gathered in drone order, so
//! the digest equals the lockstep multi-process run's.
use std::sync::Arc;
use std::time::Instant;

use rayon::prelude::*;
use swarm_agent::node::command_for;
use swarm_agent::{DroneContext, Policy, PolicyError, PolicyRegistry};
use swarm_world::engine::{Engine, Stamps};
use swarm_world::protocol::{Command, DroneMap, TickRecord, MAX_NEIGHBOURS};
use swarm_world::scenario::Scenario;
use swarm_world::sensing::SensorFault;

/// Every drone's context, built from the very JSON bytes the world sends agent i (so both
/// modes feed policies identical values). The obstacle field is built once and shared when a
/// drone's obstacles equal the first drone's (they are the same list in every map).
pub fn contexts(scenario: &Scenario) -> Result<Vec<DroneContext>, PolicyError> {
    let mut out: Vec<DroneContext> = Vec::with_capacity(scenario.drones());
    for drone in 0..scenario.drones() as u32 {
        let json = swarm_world::scenario::drone_map(scenario, IN_PROCESS_RUN_ID, drone).to_json();
        let map = DroneMap::from_json(&json)?;
        let context = match out.first() {
            Some(first) if first.map.obstacles == map.obstacles => DroneContext {
                drone,
                map: Arc::new(map),
                field: first.field.clone(),
            },
            _ => DroneContext::from_map(map),
        };
        out.push(context);
    }
    Ok(out)
}

/// The run id the in-process twin writes into its maps (it has no iceoryx2 run).
pub const IN_PROCESS_RUN_ID: &str = "in-process";

/// Flies `scenario` to the end with the policies of `registry`, handing every tick record
/// to `sink` in order.
pub fn fly<E>(
    scenario: Arc<Scenario>,
    registry: &PolicyRegistry,
    record_frames: bool,
    sink: impl FnMut(&TickRecord) -> Result<(), E>,
) -> Result<Result<(), E>, PolicyError> {
    fly_with(scenario, registry, record_frames, Vec::new(), sink)
}

/// [`fly`] with sensor fault bursts, applied by the engine exactly as the world applies
/// them (so a lockstep run with the same faults gives the same digest).
pub fn fly_with<E>(
    scenario: Arc<Scenario>,
    registry: &PolicyRegistry,
    record_frames: bool,
    sensor_faults: Vec<SensorFault>,
    mut sink: impl FnMut(&TickRecord) -> Result<(), E>,
) -> Result<Result<(), E>, PolicyError> {
    let mut engine = Engine::new(scenario.clone(), record_frames);
    engine.set_sensor_faults(sensor_faults);
    let n = scenario.drones();
    let mut policies: Vec<Box<dyn Policy>> = contexts(&scenario)?
        .into_iter()
        .map(|context| registry.build(context))
        .collect::<Result<_, _>>()?;
    while !engine.is_finished() {
        engine.build_frames();
        let expects: Vec<bool> = (0..n).map(|i| engine.expects_command(i)).collect();
        let started = Instant::now();
        let engine_ref = &engine;
        let answers: Vec<Option<(Command, u64)>> = policies
            .par_iter_mut()
            .enumerate()
            .map_init(
                || Vec::with_capacity(MAX_NEIGHBOURS),
                |scratch, (i, policy)| {
                    expects[i].then(|| {
                        let t0 = Instant::now();
                        let cmd = command_for(engine_ref.frame(i), policy.as_mut(), scratch);
                        (cmd, t0.elapsed().as_nanos() as u64)
                    })
                },
            )
            .collect();
        let makespan_ns = started.elapsed().as_nanos() as u64;
        let commands: Vec<Option<Command>> = answers.iter().map(|a| a.map(|(c, _)| c)).collect();
        let stamps: Vec<Stamps> = answers
            .iter()
            .map(|a| Stamps {
                agent_done_ns: a.map_or(0, |(_, ns)| ns.max(1)),
                ..Stamps::default()
            })
            .collect();
        let step_started = Instant::now();
        let (mut record, _) = engine.apply(&commands, &stamps, &[], 0);
        record.world_step_ns = step_started.elapsed().as_nanos() as u64;
        record.makespan_ns = makespan_ns;
        if let Err(e) = sink(&record) {
            return Ok(Err(e));
        }
        // The next tick refills this record's buffers instead of allocating new ones.
        engine.recycle(record);
    }
    Ok(Ok(()))
}
