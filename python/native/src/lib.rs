//! `silent_swarm._engine`: the learning environment's Rust core (`swarm-env`) for Python.
//!
//! One class, [`VecEngine`]: `E` environments × `N` drones stepped in one call. Actions come
//! in and observations go out as numpy arrays; the engines step with the GIL released, in
//! parallel. Everything else (PettingZoo's and Gymnasium's APIs, rewards a user plugs in,
//! rendering) is Python, in `silent_swarm/env/`.
//!
//! And [`fly::fly_agent`], the agent SDK's native loop (`silent_swarm.fly` uses it when this
//! module is built, the pure-Python loop otherwise).
use std::collections::BTreeMap;
use std::path::PathBuf;

use numpy::{PyArray1, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::{PyIndexError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use swarm_env::{Batch, EnvError, EnvOptions, EnvSpec, RewardWeights};

mod fly;

fn py_err(e: EnvError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// E environments of one scenario, stepped together.
#[pyclass(module = "silent_swarm._engine")]
struct VecEngine {
    batch: Batch,
}

fn weights(given: Option<BTreeMap<String, f64>>) -> PyResult<RewardWeights> {
    let mut w = RewardWeights::default();
    for (name, value) in given.unwrap_or_default() {
        let slot = match name.as_str() {
            "progress_per_m" => &mut w.progress_per_m,
            "arrival" => &mut w.arrival,
            "separation_loss" => &mut w.separation_loss,
            "obstacle_contact" => &mut w.obstacle_contact,
            "crash" => &mut w.crash,
            "time_per_tick" => &mut w.time_per_tick,
            other => {
                return Err(PyValueError::new_err(format!(
                    "rewards: unknown weight `{other}`: give progress_per_m, arrival, \
                     separation_loss, obstacle_contact, crash or time_per_tick"
                )))
            }
        };
        *slot = value;
    }
    Ok(w)
}

impl VecEngine {
    fn episode(&self, env: usize) -> PyResult<&swarm_env::Episode> {
        self.batch.episode(env).ok_or_else(|| {
            PyIndexError::new_err(format!(
                "environment {env}: not reset, or not one of 0..{}",
                self.batch.layout().envs
            ))
        })
    }
}

#[pymethods]
impl VecEngine {
    /// `VecEngine(scenario=None, num_envs=1, **options)`; options: agents, max_ticks,
    /// faults, max_neighbours, rewards (a dict of weights), full_metrics.
    #[new]
    #[pyo3(signature = (scenario=None, num_envs=1, **options))]
    fn new(
        scenario: Option<PathBuf>,
        num_envs: usize,
        options: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let mut o = EnvOptions::default();
        for (key, value) in options.into_iter().flat_map(|d| d.iter()) {
            let key: String = key.extract()?;
            if value.is_none() {
                continue;
            }
            match key.as_str() {
                "agents" => o.agents = Some(value.extract()?),
                "max_ticks" => o.max_ticks = Some(value.extract()?),
                "faults" => o.faults = value.extract()?,
                "max_neighbours" => o.max_neighbours = Some(value.extract()?),
                "rewards" => o.rewards = weights(Some(value.extract()?))?,
                "full_metrics" => o.full_metrics = value.extract()?,
                other => {
                    return Err(PyValueError::new_err(format!(
                        "unknown option `{other}`: give agents, max_ticks, faults, \
                         max_neighbours, rewards or full_metrics"
                    )))
                }
            }
        }
        let spec = EnvSpec::new(scenario.as_deref(), o).map_err(py_err)?;
        Ok(VecEngine {
            batch: Batch::new(spec, num_envs).map_err(py_err)?,
        })
    }

    #[getter]
    fn num_envs(&self) -> usize {
        self.batch.layout().envs
    }

    #[getter]
    fn num_drones(&self) -> usize {
        self.batch.layout().drones
    }

    #[getter]
    fn max_neighbours(&self) -> usize {
        self.batch.layout().max_neighbours
    }

    /// The scenario's limits and name, as a dict (dt_s, max_ticks, v_max_mps, r_min_m,
    /// sensing_range_m, seed, name).
    fn limits<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = &self.batch.spec().base;
        let d = PyDict::new(py);
        d.set_item("name", &s.name)?;
        d.set_item("seed", s.seed)?;
        d.set_item("dt_s", s.dt_s)?;
        d.set_item("max_ticks", s.max_ticks)?;
        d.set_item("v_max_mps", s.v_max_mps)?;
        d.set_item("r_min_m", s.r_min_m)?;
        d.set_item("sensing_range_m", s.sensing_range_m)?;
        Ok(d)
    }

    /// New episodes in every environment (`seeds[e]` for environment e).
    fn reset(&mut self, py: Python<'_>, seeds: Vec<u64>) -> PyResult<()> {
        let batch = &mut self.batch;
        py.detach(|| batch.reset(&seeds)).map_err(py_err)
    }

    /// A new episode in environment `env` alone.
    fn reset_one(&mut self, py: Python<'_>, env: usize, seed: u64) -> PyResult<()> {
        let batch = &mut self.batch;
        py.detach(|| batch.reset_one(env, seed)).map_err(py_err)
    }

    /// One tick of every environment; `actions` holds E × N × 3 velocities (m/s, C order).
    fn step(&mut self, py: Python<'_>, actions: PyReadonlyArrayDyn<'_, f64>) -> PyResult<()> {
        let slice = actions.as_slice().map_err(|_| {
            PyValueError::new_err(format!(
                "actions: a C-contiguous float64 array is needed (shape {:?}): pass \
                 numpy.ascontiguousarray(actions, dtype=numpy.float64)",
                actions.shape()
            ))
        })?;
        let batch = &mut self.batch;
        py.detach(|| batch.step(slice)).map_err(py_err)
    }

    /// The observation arrays: own_position_m (E, N, 3), goal_m (E, N, 3), neighbours_m
    /// (E, N, K, 3), neighbour_mask (E, N, K), neighbours_dropped (E, N), active (E, N).
    fn observation<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let l = self.batch.layout();
        let (e, n, k) = (l.envs, l.drones, l.max_neighbours);
        let o = self.batch.obs();
        let d = PyDict::new(py);
        d.set_item(
            "own_position_m",
            PyArray1::from_slice(py, &o.own_position_m).reshape([e, n, 3])?,
        )?;
        d.set_item(
            "goal_m",
            PyArray1::from_slice(py, &o.goal_m).reshape([e, n, 3])?,
        )?;
        d.set_item(
            "neighbours_m",
            PyArray1::from_slice(py, &o.neighbours_m).reshape([e, n, k, 3])?,
        )?;
        d.set_item(
            "neighbour_mask",
            PyArray1::from_slice(py, &o.neighbour_mask).reshape([e, n, k])?,
        )?;
        d.set_item(
            "neighbours_dropped",
            PyArray1::from_slice(py, &o.neighbours_dropped).reshape([e, n])?,
        )?;
        d.set_item(
            "active",
            PyArray1::from_slice(py, &o.active).reshape([e, n])?,
        )?;
        Ok(d)
    }

    /// The last step's per-drone results, each (E, N): reward, terminated, truncated,
    /// separation_losses, obstacle_contacts, rejected.
    fn step_result<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let l = self.batch.layout();
        let shape = [l.envs, l.drones];
        let o = self.batch.out();
        let d = PyDict::new(py);
        d.set_item(
            "reward",
            PyArray1::from_slice(py, &o.rewards).reshape(shape)?,
        )?;
        d.set_item(
            "terminated",
            PyArray1::from_slice(py, &o.terminated).reshape(shape)?,
        )?;
        d.set_item(
            "truncated",
            PyArray1::from_slice(py, &o.truncated).reshape(shape)?,
        )?;
        d.set_item(
            "separation_losses",
            PyArray1::from_slice(py, &o.separation_losses).reshape(shape)?,
        )?;
        d.set_item(
            "obstacle_contacts",
            PyArray1::from_slice(py, &o.obstacle_contacts).reshape(shape)?,
        )?;
        d.set_item(
            "rejected",
            PyArray1::from_slice(py, &o.rejected).reshape(shape)?,
        )?;
        Ok(d)
    }

    /// True once environment `env`'s episode is over.
    fn done(&self, env: usize) -> PyResult<bool> {
        Ok(self.episode(env)?.is_done())
    }

    /// True once every environment's episode is over.
    fn all_done(&self) -> bool {
        self.batch.all_done()
    }

    /// Environment `env`'s current tick.
    fn tick(&self, env: usize) -> PyResult<u64> {
        Ok(self.episode(env)?.tick())
    }

    /// Environment `env`'s seed.
    fn seed(&self, env: usize) -> PyResult<u64> {
        Ok(self.episode(env)?.seed())
    }

    /// The run digest of environment `env` so far (the run's once done): `swarm run`'s
    /// `digest` for the same flight.
    fn digest(&self, env: usize) -> PyResult<String> {
        Ok(self.episode(env)?.digest())
    }

    /// Once environment `env` is done: the run's metrics (metrics.json's text) with
    /// `full_metrics`, else the episode's summary (the same names, `"metrics": "summary"`);
    /// None before.
    fn metrics_json(&self, env: usize) -> PyResult<Option<String>> {
        Ok(self
            .episode(env)?
            .finished()
            .map(swarm_env::Finished::to_json))
    }

    /// Drone `drone`'s map in environment `env` (the JSON an agent receives).
    fn map_json(&self, env: usize, drone: u32) -> PyResult<String> {
        let ep = self.episode(env)?;
        let s = ep.engine().scenario();
        if drone as usize >= s.drones() {
            return Err(PyIndexError::new_err(format!(
                "drone {drone}: the scenario has {} drones",
                s.drones()
            )));
        }
        Ok(
            String::from_utf8_lossy(&swarm_world::scenario::drone_map(s, "env", drone).to_json())
                .into_owned(),
        )
    }

    /// Ground truth of environment `env` (for rendering, not for policies): positions (N, 3)
    /// and statuses (N,).
    fn truth<'py>(&self, py: Python<'py>, env: usize) -> PyResult<Bound<'py, PyDict>> {
        let st = self.episode(env)?.engine().state();
        let flat: Vec<f64> = st
            .positions_m
            .iter()
            .flat_map(|p| [p.x, p.y, p.z])
            .collect();
        let d = PyDict::new(py);
        d.set_item(
            "position_m",
            PyArray1::from_slice(py, &flat).reshape([st.status.len(), 3])?,
        )?;
        d.set_item("status", PyArray1::from_slice(py, &st.status))?;
        Ok(d)
    }
}

#[pymodule]
fn _engine(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<VecEngine>()?;
    m.add_function(wrap_pyfunction!(fly::fly_agent, m)?)?;
    m.add("MAX_NEIGHBOURS", swarm_world::protocol::MAX_NEIGHBOURS)?;
    Ok(())
}
