//! `silent_swarm._engine.fly_agent`: the Python SDK's agent loop in Rust. The built-in
//! agent's own loop (`swarm_agent::node::run_with`: ports, HELLO, map, tick wake-ups,
//! checkpoint replays) flies a [`PyPolicy`], which calls the user's Python callable once per
//! tick with the same `silent_swarm.Observation` the pure-Python loop builds, and checks its
//! answer with the same `silent_swarm.policy.to_wire_fields`. Only the policy runs as
//! Python: the interpreter's per-tick work (iceoryx2's Python bindings, the frame decode and
//! the command pack) is gone (docs/performance.md, "User agents").
use std::sync::{Arc, Mutex};

use numpy::{PyArray1, PyArrayMethods};
use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyFloat, PyInt, PyList, PyTuple};
use swarm_agent::nalgebra::Vector3;
use swarm_agent::node::{run_with, AgentArgs, AgentError};
use swarm_agent::{Decision, DroneContext, Observation, Policy, NO_LATER_BENDS};
use swarm_world::protocol::{SenseFrame, FRAME_ARRIVED};

/// The Python error that ended the flight, kept for `fly_agent` to raise as it is (with
/// its traceback), as the pure-Python loop would.
type Failure = Arc<Mutex<Option<PyErr>>>;

/// The SDK's Python pieces a tick needs, looked up once.
struct Sdk {
    observation: Py<PyAny>,
    command: Py<PyAny>,
    to_wire_fields: Py<PyAny>,
    policy_raised: Py<PyAny>,
}

impl Sdk {
    fn import(py: Python<'_>) -> PyResult<Sdk> {
        let policy = py.import("silent_swarm.policy")?;
        Ok(Sdk {
            observation: policy.getattr("Observation")?.unbind(),
            command: policy.getattr("Command")?.unbind(),
            to_wire_fields: policy.getattr("to_wire_fields")?.unbind(),
            policy_raised: policy.getattr("policy_raised")?.unbind(),
        })
    }
}

/// A Python callable as a [`Policy`] of the agent loop.
struct PyPolicy {
    drone: u32,
    callable: Py<PyAny>,
    sdk: Sdk,
    /// The drone's `DroneMap` and `ObstacleField` (the same objects every tick), and the
    /// goal centre, the bend of an answer without one; `Err` when Python could not read the
    /// map: the first tick fails with it.
    map: PyResult<(Py<PyAny>, Py<PyAny>, Py<PyAny>)>,
    failure: Failure,
}

/// The map as the pure-Python loop decodes it: from the JSON the world sends (the Rust map
/// serialised again, the same fields and the same floats), by `silent_swarm.map.decode_map`.
fn python_map(
    py: Python<'_>,
    context: &DroneContext,
) -> PyResult<(Py<PyAny>, Py<PyAny>, Py<PyAny>)> {
    let json = serde_json::to_string(&*context.map).map_err(|e| {
        pyo3::exceptions::PyValueError::new_err(format!("the drone's map as JSON: {e}"))
    })?;
    let map = py
        .import("silent_swarm.map")?
        .getattr("decode_map")?
        .call1((json, context.drone))?;
    let field = py
        .import("silent_swarm.field")?
        .getattr("ObstacleField")?
        .call_method1("from_map", (&map,))?;
    let goal = map.getattr("goal")?.getattr("centre_m")?;
    Ok((map.unbind(), field.unbind(), goal.unbind()))
}

/// The wire fields of the answers most policies give, without a Python call: a `Command`
/// (the class itself) of three floats in a tuple or list for the velocity and for the bend
/// (or `None`: the goal), an `int` status below 2³², and float α and slack, all finite.
/// These are the values `to_wire_fields` returns for them (its fast paths take the same
/// exact types); anything else is `None`, for `to_wire_fields` to convert or refuse with
/// its message.
type WireFields = ([f64; 3], [f64; 3], u32, f64, f64);

fn plain_fields(
    decision: &Bound<'_, PyAny>,
    command: &Bound<'_, PyAny>,
    goal: &Bound<'_, PyAny>,
) -> Option<WireFields> {
    if !decision.get_type().is(command) {
        return None;
    }
    let finite = |v: &Bound<'_, PyAny>| -> Option<f64> {
        let x = v.cast_exact::<PyFloat>().ok()?.value();
        x.is_finite().then_some(x)
    };
    let vec3 = |v: &Bound<'_, PyAny>| -> Option<[f64; 3]> {
        let item = |i| v.get_item(i).ok();
        let exact = v.cast_exact::<PyTuple>().is_ok() || v.cast_exact::<PyList>().is_ok();
        (exact && v.len().ok()? == 3).then_some(())?;
        Some([finite(&item(0)?)?, finite(&item(1)?)?, finite(&item(2)?)?])
    };
    let velocity = vec3(&decision.getattr("velocity_mps").ok()?)?;
    let bend = decision.getattr("bend_m").ok()?;
    let bend = if bend.is_none() {
        vec3(goal)?
    } else {
        vec3(&bend)?
    };
    let status = decision.getattr("status").ok()?;
    let status: u32 = status.cast_exact::<PyInt>().ok()?.extract().ok()?;
    let alpha_mps = finite(&decision.getattr("alpha_mps").ok()?)?;
    let slack = finite(&decision.getattr("slack").ok()?)?;
    Some((velocity, bend, status, alpha_mps, slack))
}

impl PyPolicy {
    /// Calls the policy on this tick's observation and checks its answer; a Python error is
    /// the tick's failure (`PolicyFailed` naming the drone and the tick, as in the
    /// pure-Python loop).
    fn answer(
        &self,
        py: Python<'_>,
        frame: &SenseFrame,
        o: &Observation<'_>,
    ) -> PyResult<Decision> {
        let (map, field, goal) = match &self.map {
            Ok(m) => m,
            Err(e) => return Err(e.clone_ref(py)),
        };
        let k = o.neighbours.len();
        let ids: Vec<u32> = o.neighbours.iter().map(|n| n.id).collect();
        let relative: Vec<f64> = o
            .neighbours
            .iter()
            .flat_map(|n| n.relative_position_m.iter().copied())
            .collect();
        let kwargs = PyDict::new(py);
        kwargs.set_item("tick", o.tick)?;
        kwargs.set_item("sim_time_s", o.sim_time_s)?;
        kwargs.set_item(
            "own_position_m",
            PyArray1::from_slice(py, o.own_position_m.as_slice()),
        )?;
        kwargs.set_item("neighbour_ids", PyArray1::from_vec(py, ids))?;
        kwargs.set_item(
            "neighbour_relative_m",
            PyArray1::from_vec(py, relative).reshape([k, 3])?,
        )?;
        kwargs.set_item("neighbours_dropped", frame.neighbours_dropped)?;
        kwargs.set_item("arrived", frame.flags & FRAME_ARRIVED != 0)?;
        kwargs.set_item("drone", self.drone)?;
        kwargs.set_item("map", map)?;
        kwargs.set_item("field", field)?;
        let observation = self.sdk.observation.call(py, (), Some(&kwargs))?;
        let decision = match self.callable.call1(py, (observation,)) {
            Ok(d) => d,
            // KeyboardInterrupt, SystemExit: not the policy's failure; they end the agent.
            Err(e) if !e.is_instance_of::<PyException>(py) => return Err(e),
            Err(e) => {
                let failed =
                    self.sdk
                        .policy_raised
                        .bind(py)
                        .call1((self.drone, o.tick, e.value(py)))?;
                let failed = PyErr::from_value(failed);
                failed.set_cause(py, Some(e));
                return Err(failed);
            }
        };
        let decision = decision.bind(py);
        let (velocity, bend, status, alpha_mps, slack) =
            match plain_fields(decision, self.sdk.command.bind(py), goal.bind(py)) {
                Some(f) => f,
                None => self
                    .sdk
                    .to_wire_fields
                    .call1(py, (decision, self.drone, o.tick, goal))?
                    .bind(py)
                    .cast::<PyTuple>()?
                    .extract()?,
            };
        // What the pure-Python loop puts on the wire: no later bends, bend count 0.
        Ok(Decision {
            velocity_mps: Vector3::from(velocity),
            bend_m: Vector3::from(bend),
            status,
            alpha_mps,
            slack,
            later_bends_m: NO_LATER_BENDS,
            bend_count: 0,
        })
    }
}

impl Policy for PyPolicy {
    fn name(&self) -> &'static str {
        "python"
    }

    fn decide(&mut self, _observation: &Observation<'_>) -> Decision {
        unreachable!("the agent process calls answer_frame")
    }

    fn answer_frame(
        &mut self,
        frame: &SenseFrame,
        observation: &Observation<'_>,
    ) -> Result<Decision, String> {
        Python::attach(|py| {
            self.answer(py, frame, observation).map_err(|e| {
                let text = e.value(py).str().map_or_else(
                    |_| "the policy failed".to_string(),
                    |s| s.to_string_lossy().into_owned(),
                );
                // Raised by `fly_agent` as it is, with its traceback.
                *self.failure.lock().unwrap_or_else(|p| p.into_inner()) = Some(e);
                text
            })
        })
    }
}

/// Flies drone `drone` of run `run_id` with `policy(observation) -> Command` until the run
/// ends (the pure-Python loop's contract: returns when the world says stop or is gone).
/// Raises the policy's `PolicyFailed` (with its cause), or `silent_swarm.SwarmError` when
/// the agent could not fly. The GIL is held only while Python runs (the policy, the
/// `Observation`, the answer's check).
#[pyfunction]
#[pyo3(signature = (policy, run_id, drone, token, attach_timeout_s, idle_timeout_s))]
pub fn fly_agent(
    py: Python<'_>,
    policy: Py<PyAny>,
    run_id: String,
    drone: u32,
    token: (u64, u64),
    attach_timeout_s: f64,
    idle_timeout_s: f64,
) -> PyResult<()> {
    let sdk = Sdk::import(py)?;
    let args = AgentArgs {
        run_id,
        drone,
        attach_timeout_s,
        idle_timeout_s,
        token: [token.0, token.1],
    };
    let failure: Failure = Arc::new(Mutex::new(None));
    let slot = failure.clone();
    // The GIL is released while the loop waits and taken for each call into Python, so the
    // policy's own threads (a logger, a worker) run between ticks.
    let result = py.detach(move || {
        run_with(&args, move |context| {
            let map = Python::attach(|py| python_map(py, &context));
            Ok(Box::new(PyPolicy {
                drone: context.drone,
                callable: policy,
                sdk,
                map,
                failure: slot,
            }))
        })
    });
    match result {
        Ok(()) => Ok(()),
        Err(e) => {
            if let AgentError::PolicyFailed { .. } = e {
                if let Some(err) = failure.lock().unwrap_or_else(|p| p.into_inner()).take() {
                    return Err(err);
                }
            }
            let swarm_error = py.import("silent_swarm.agent")?.getattr("SwarmError")?;
            Err(PyErr::from_value(swarm_error.call1((e.to_string(),))?))
        }
    }
}
