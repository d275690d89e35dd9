//! `gimbal_gym.Plant`: the disturbed plant for open-loop studies.

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use super::arrays::single;
use super::convert::{to_json_value, value_to_py, Context};
use super::randomize::resolve_spec;
use super::{errors, params, pickled};
use crate::math::{State, Vec2};
use crate::plant::{Plant, PlantConfig, PlantState, Signals};
use crate::randomize::RandomizationSpec;
use crate::seed::{key, Stream};

/// The real (disturbed) plant: command -> drive -> motors -> disturbed forward dynamics ->
/// sensors. `spec` (a `RandomizationSpec`, preset name, JSON string or dict; default "none")
/// samples the plant for `(seed, env_index, episode)`; `params` replaces the nominal gimbal's
/// parameters; `plant` gives a complete plant dict (as from `randomize.sample`) instead.
/// Commands are torques (N m) through T2V and the motors by default (see `actuator.actuation`).
/// A plant pickles (and copies) mid-episode: the copy goes on bitwise as the original. The pickle
/// holds how the plant was made (spec and seeds, or the plant dict) and its state (physical
/// state, currents, disturbance and sensor states, noise stream position, clock), whose size
/// does not grow with the steps it has taken.
#[pyclass(name = "Plant", module = "gimbal_gym._core")]
pub struct PyPlant {
    spec: RandomizationSpec,
    seed: u64,
    env_index: u64,
    episode: u64,
    fixed: bool,
    plant: Plant,
}

fn v2(a: &Vec2) -> Vec<f64> {
    vec![a.x, a.y]
}

fn signals_to_py<'py>(py: Python<'py>, s: &Signals) -> PyResult<Bound<'py, PyDict>> {
    use numpy::IntoPyArray;
    let d = PyDict::new(py);
    let arr = |v: Vec<f64>| v.into_pyarray(py);
    d.set_item("t", s.t)?;
    d.set_item("state", arr(s.state.to_array().to_vec()))?;
    d.set_item("qdd", arr(v2(&s.qdd)))?;
    d.set_item("current", arr(v2(&s.current)))?;
    d.set_item("voltage", arr(v2(&s.drive.voltage)))?;
    d.set_item("torque", arr(v2(&s.drive.torque)))?;
    d.set_item("saturated", s.drive.saturated.to_vec())?;
    d.set_item("shaft_torque", arr(v2(&s.shaft_torque)))?;
    let dist = PyDict::new(py);
    dist.set_item("polynomial", arr(v2(&s.disturbance.polynomial)))?;
    dist.set_item("friction", arr(v2(&s.disturbance.friction)))?;
    dist.set_item("cable", arr(v2(&s.disturbance.cable)))?;
    dist.set_item("constant", arr(v2(&s.disturbance.constant)))?;
    dist.set_item("total", arr(v2(&s.disturbance.total())))?;
    d.set_item("disturbance", dist)?;
    match &s.reactions {
        Some(r) => d.set_item("reactions", arr(r.iter().copied().collect()))?,
        None => d.set_item("reactions", py.None())?,
    }
    let base = PyDict::new(py);
    let v3 = |v: &crate::math::Vec3| vec![v.x, v.y, v.z];
    base.set_item("euler321", arr(v3(&s.base.euler321)))?;
    base.set_item("omega", arr(v3(&s.base.omega)))?;
    base.set_item("alpha", arr(v3(&s.base.alpha)))?;
    base.set_item("acc", arr(v3(&s.base.acc)))?;
    d.set_item("base", base)?;
    let m = PyDict::new(py);
    m.set_item("angles", arr(s.measured.angles.to_vec()))?;
    m.set_item("gyro_raw", arr(v3(&s.measured.gyro_raw)))?;
    m.set_item("gyro", arr(v3(&s.measured.gyro)))?;
    m.set_item("rates", arr(s.measured.rates.to_vec()))?;
    m.set_item("acc", arr(s.measured.acc.to_vec()))?;
    d.set_item("measured", m)?;
    d.set_item("delta_u_true", arr(v2(&s.delta_u_true)))?;
    d.set_item("delta_u_measured", arr(v2(&s.delta_u_measured)))?;
    Ok(d)
}

impl PyPlant {
    fn build(spec: &RandomizationSpec, seed: u64, env_index: u64, episode: u64) -> PyResult<Plant> {
        let cfg = spec.sample(seed, env_index, episode).context("sample")?;
        Plant::new(cfg, key(seed, env_index, episode, Stream::Noise)).map_err(PyErr::from)
    }

    /// `call` on the plant; when it fails, the plant is put back as it was before the call (a
    /// refused call changes nothing: a diverged step, a reset to a state far out of range).
    fn as_before_if_refused<T>(&mut self, call: impl FnOnce(&mut Plant) -> crate::Result<T>) -> crate::Result<T> {
        let before = self.plant.clone();
        let result = call(&mut self.plant);
        if result.is_err() {
            self.plant = before;
        }
        result
    }
}

#[pymethods]
impl PyPlant {
    #[new]
    #[pyo3(signature = (params=None, spec=None, seed=0, env_index=0, plant=None))]
    fn new(
        params: Option<&Bound<'_, PyAny>>,
        spec: Option<&Bound<'_, PyAny>>,
        #[pyo3(from_py_with = super::arrays::seed_arg)] seed: u64,
        #[pyo3(from_py_with = super::arrays::env_index_arg)] env_index: u64,
        plant: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        if plant.is_some() && (params.is_some_and(|p| !p.is_none()) || spec.is_some_and(|p| !p.is_none())) {
            return Err(errors::invalid_config(
                "plant",
                "a complete plant dict excludes `params` and `spec` (they would be ignored)",
            ));
        }
        let mut s = resolve_spec(spec)?;
        if let Some(p) = params.filter(|p| !p.is_none()) {
            s.nominal.params = params::resolve(Some(p))?;
        }
        if let Some(d) = plant {
            let v = to_json_value(d.as_any(), "")?;
            let cfg = PlantConfig::from_value(&v)?;
            let p = Plant::new(cfg, key(seed, env_index, 0, Stream::Noise))?;
            return Ok(Self {
                spec: s,
                seed,
                env_index,
                episode: 0,
                fixed: true,
                plant: p,
            });
        }
        let p = Self::build(&s, seed, env_index, 0)?;
        Ok(Self {
            spec: s,
            seed,
            env_index,
            episode: 0,
            fixed: false,
            plant: p,
        })
    }

    /// Pickling: `(Plant, (), state)`, the state being the JSON text of how the plant was made
    /// (`spec`, `seed`, `env_index`, `episode`, or the explicit `plant`) and its `state`, which
    /// `__setstate__` restores.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let me = slf.borrow();
        let mut head = serde_json::Map::new();
        head.insert("spec".into(), crate::config::to_value(&me.spec));
        head.insert("seed".into(), me.seed.into());
        head.insert("env_index".into(), me.env_index.into());
        head.insert("episode".into(), me.episode.into());
        let fixed = me.fixed.then(|| me.plant.config().to_value());
        head.insert("plant".into(), fixed.into());
        head.insert("state".into(), pickled::state_value(&me.plant.state(), "plant")?);
        PyTuple::new(
            py,
            [
                slf.get_type().into_any(),
                PyTuple::empty(py).into_any(),
                pickled::dump(head).into_pyobject(py)?.into_any(),
            ],
        )
    }

    /// Restore a pickled plant: rebuild it as it was made, then give it its state. A malformed
    /// state, one that does not fit the plant or of another pickle version is refused, naming
    /// what is wrong, and leaves this plant as it was.
    fn __setstate__(&mut self, state: &Bound<'_, PyAny>) -> PyResult<()> {
        const WHAT: &str = "Plant";
        let head = pickled::load(state, WHAT)?;
        let seed: u64 = pickled::field(&head, "seed", WHAT)?;
        let env_index: u64 = pickled::field(&head, "env_index", WHAT)?;
        let episode: u64 = pickled::field(&head, "episode", WHAT)?;
        let spec_value: serde_json::Value = pickled::field(&head, "spec", WHAT)?;
        let spec = RandomizationSpec::from_json(&spec_value.to_string()).context("state.spec")?;
        let fixed: Option<serde_json::Value> = pickled::field(&head, "plant", WHAT)?;
        let s: PlantState = pickled::field(&head, "state", WHAT)?;
        let mut plant = match &fixed {
            None => Self::build(&spec, seed, env_index, episode)?,
            Some(v) => Plant::new(
                PlantConfig::from_value(v).context("state.plant")?,
                key(seed, env_index, 0, Stream::Noise),
            )?,
        };
        plant.set_state(&s).context("not this plant's state")?;
        *self = Self {
            spec,
            seed,
            env_index,
            episode,
            fixed: fixed.is_some(),
            plant,
        };
        Ok(())
    }

    /// The plant's configuration as a dict (the sampled `Params` keys plus `disturbance`,
    /// `base_motion`, `sensors`, `actuator` and `options`).
    #[getter]
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        value_to_py(py, &self.plant.config().to_value())
    }

    /// The episode index the plant was sampled for.
    #[getter]
    fn episode(&self) -> u64 {
        self.episode
    }

    /// Restart from `state` (default: zeros). With `episode`, first re-sample the plant for
    /// `(seed, env_index, episode)`. Returns the signals at t = 0.
    #[pyo3(signature = (state=None, episode=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        state: Option<&Bound<'py, PyAny>>,
        #[pyo3(from_py_with = super::arrays::optional_episode_arg)] episode: Option<u64>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let x = match state.filter(|s| !s.is_none()) {
            Some(s) => {
                let v = single(s, "state", 4)?;
                State {
                    psi: v[0],
                    psi_dot: v[1],
                    theta: v[2],
                    theta_dot: v[3],
                }
            }
            None => State::default(),
        };
        // a refused reset leaves the plant as it was: the new episode's plant is kept only once
        // it has reset, and a reset of this one that fails is undone
        if let Some(ep) = episode {
            if self.fixed {
                return Err(errors::invalid_config(
                    "episode",
                    "this plant was given explicitly (plant=...); it has no spec to re-sample",
                ));
            }
            let mut fresh = Self::build(&self.spec, self.seed, self.env_index, ep)?;
            let s = *fresh.reset(x).context("reset")?;
            self.plant = fresh;
            self.episode = ep;
            return signals_to_py(py, &s);
        }
        let s = self.as_before_if_refused(|p| p.reset(x).copied()).context("reset")?;
        signals_to_py(py, &s)
    }

    /// Advance one control period under `command` (`[T_a, T_e]` N m, or V for voltage
    /// actuation). Returns the signals at the end of the period. A refused step (the simulation
    /// diverged) leaves the plant as it was before it.
    fn step<'py>(&mut self, py: Python<'py>, command: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyDict>> {
        let c = single(command, "command", 2)?;
        let s = self
            .as_before_if_refused(|p| p.step(&Vec2::new(c[0], c[1])).copied())
            .context("step")?;
        signals_to_py(py, &s)
    }

    /// Run `commands` (K, 2) and return the signals stacked: arrays of shape (K, ...) for `t`,
    /// `state`, `qdd`, `current`, `voltage`, `torque`, `saturated` (bool), `shaft_torque`,
    /// `disturbance` (the total), `measured_angles`, `measured_rates`, `measured_acc`, `gyro`,
    /// `base_euler321`, `base_omega`, `base_alpha`, `base_acc`, `delta_u_true` and
    /// `delta_u_measured`. A run refused at a step (a diverged simulation, a Ctrl-C) leaves the
    /// plant as it was before the run.
    fn run<'py>(&mut self, py: Python<'py>, commands: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyDict>> {
        let u = super::arrays::rows(commands, "commands", 2)?;
        let n = u
            .batch
            .ok_or_else(|| pyo3::exceptions::PyValueError::new_err("`commands` must have shape (K, 2)"))?;
        let mut out: Vec<Signals> = Vec::with_capacity(n);
        let before = self.plant.clone();
        let plant = &mut self.plant;
        let mut interrupts = super::progress::Interrupts::new();
        let r = py
            .detach(|| -> Result<(), (usize, crate::GimbalError)> {
                for k in 0..n {
                    if k % 256 == 0 {
                        interrupts.check().map_err(|e| (k, e))?;
                    }
                    let r = u.row(k);
                    out.push(*plant.step(&Vec2::new(r[0], r[1])).map_err(|e| (k, e))?);
                }
                Ok(())
            })
            .map_err(|(k, e)| errors::to_py(e, &format!("step {k}")));
        if let Err(e) = interrupts.finish(r) {
            self.plant = before;
            return Err(e);
        }
        let np = py.import("numpy")?;
        let d = PyDict::new(py);
        let stack = |f: &dyn Fn(&Signals) -> Vec<f64>, w: usize| -> PyResult<Bound<'py, PyAny>> {
            let flat: Vec<f64> = out.iter().flat_map(f).collect();
            super::arrays::output(py, flat, w, Some(n))
        };
        d.set_item(
            "t",
            np.call_method1("asarray", (out.iter().map(|s| s.t).collect::<Vec<_>>(),))?,
        )?;
        d.set_item("state", stack(&|s| s.state.to_array().to_vec(), 4)?)?;
        d.set_item("qdd", stack(&|s| v2(&s.qdd), 2)?)?;
        d.set_item("current", stack(&|s| v2(&s.current), 2)?)?;
        d.set_item("voltage", stack(&|s| v2(&s.drive.voltage), 2)?)?;
        d.set_item("torque", stack(&|s| v2(&s.drive.torque), 2)?)?;
        let saturated: Vec<bool> = out.iter().flat_map(|s| s.drive.saturated).collect();
        let saturated = numpy::ndarray::Array2::from_shape_vec((n, 2), saturated)
            .map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))?;
        d.set_item("saturated", numpy::IntoPyArray::into_pyarray(saturated, py))?;
        d.set_item("shaft_torque", stack(&|s| v2(&s.shaft_torque), 2)?)?;
        d.set_item("disturbance", stack(&|s| v2(&s.disturbance.total()), 2)?)?;
        d.set_item("measured_angles", stack(&|s| s.measured.angles.to_vec(), 2)?)?;
        d.set_item("measured_rates", stack(&|s| s.measured.rates.to_vec(), 2)?)?;
        d.set_item("measured_acc", stack(&|s| s.measured.acc.to_vec(), 2)?)?;
        d.set_item(
            "gyro",
            stack(&|s| vec![s.measured.gyro.x, s.measured.gyro.y, s.measured.gyro.z], 3)?,
        )?;
        let v3 = |v: &crate::math::Vec3| vec![v.x, v.y, v.z];
        d.set_item("base_euler321", stack(&|s| v3(&s.base.euler321), 3)?)?;
        d.set_item("base_omega", stack(&|s| v3(&s.base.omega), 3)?)?;
        d.set_item("base_alpha", stack(&|s| v3(&s.base.alpha), 3)?)?;
        d.set_item("base_acc", stack(&|s| v3(&s.base.acc), 3)?)?;
        d.set_item("delta_u_true", stack(&|s| v2(&s.delta_u_true), 2)?)?;
        d.set_item("delta_u_measured", stack(&|s| v2(&s.delta_u_measured), 2)?)?;
        Ok(d)
    }

    /// The signals of the latest step (or reset).
    #[getter]
    fn signals<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        signals_to_py(py, self.plant.signals())
    }

    fn __repr__(&self) -> String {
        format!(
            "Plant(seed={}, env_index={}, episode={})",
            self.seed, self.env_index, self.episode
        )
    }
}
