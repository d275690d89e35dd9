//! `forward`, `inverse`, `reduced`, `energy` and `simulate`: the dynamics on single samples or
//! batches (the GIL is released while a batch is computed).

use numpy::IntoPyArray;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::arrays::{common_batch, output, rows, single, Rows};
use super::convert::Context;
use super::progress::Interrupts;
use super::{errors, params};
use crate::error::GimbalError;
use crate::math::{State, Vec2, Vec3};
use crate::model::energy::energy as mech_energy;
use crate::model::newton_euler::System;

/// One of `System::forward` / `System::inverse`: drive (or accelerations) in, the other and the
/// reactions out.
type Solve = fn(&System, &Vec2) -> Result<(Vec2, crate::math::Reactions), GimbalError>;
use crate::model::reduced::Reduced;
use crate::model::{BaseMotion, Formulation, Model};
use crate::plant::base_motion::ConstantAcceleration;
use crate::plant::integrator::{CurrentModel, Motors, DEFAULT_PHYSICS_DT};
use crate::plant::open_loop::{simulate as run_open_loop, InputKind, OpenLoop};

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(forward, m)?)?;
    m.add_function(wrap_pyfunction!(inverse, m)?)?;
    m.add_function(wrap_pyfunction!(reduced, m)?)?;
    m.add_function(wrap_pyfunction!(energy, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(t2v, m)?)?;
    m.add("DEFAULT_PHYSICS_DT", DEFAULT_PHYSICS_DT)?;
    Ok(())
}

const BASE_KEYS: [&str; 4] = ["euler321", "omega", "alpha", "acc"];

/// The `base` dict: any of `euler321, omega, alpha, acc`, each `(3,)` or `(N, 3)`.
struct BaseRows([Rows; 4]);

impl BaseRows {
    fn parse(base: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let mut out = [Rows::zeros(3), Rows::zeros(3), Rows::zeros(3), Rows::zeros(3)];
        if let Some(b) = base.filter(|b| !b.is_none()) {
            let d = b.cast::<PyDict>().map_err(|_| {
                let kind = b.get_type().name().map(|n| n.to_string()).unwrap_or_default();
                pyo3::exceptions::PyTypeError::new_err(format!(
                    "`base` must be a dict with any of euler321, omega, alpha, acc (3 values each), got {kind}"
                ))
            })?;
            for (k, v) in d.iter() {
                let key: String = k
                    .extract()
                    .map_err(|_| errors::invalid_config("base", "keys must be strings"))?;
                let Some(i) = BASE_KEYS.iter().position(|b| *b == key) else {
                    return Err(errors::invalid_config(
                        &format!("base.{key}"),
                        "unknown key; expected any of euler321, omega, alpha, acc",
                    ));
                };
                out[i] = rows(&v, &format!("base.{key}"), 3)?;
            }
        }
        Ok(Self(out))
    }
    fn at(&self, k: usize) -> BaseMotion {
        let v = |r: &Rows| {
            let s = r.row(k);
            Vec3::new(s[0], s[1], s[2])
        };
        BaseMotion {
            euler321: v(&self.0[0]),
            omega: v(&self.0[1]),
            alpha: v(&self.0[2]),
            acc: v(&self.0[3]),
        }
    }
}

fn model_of(params: Option<&Bound<'_, PyAny>>, model: &str) -> PyResult<Model> {
    let formulation = Formulation::parse(model)?;
    Model::new(&params::resolve(params)?, formulation).map_err(PyErr::from)
}

fn state_of(s: &[f64]) -> State {
    State {
        psi: s[0],
        psi_dot: s[1],
        theta: s[2],
        theta_dot: s[3],
    }
}

fn sample_context(batch: Option<usize>, k: usize) -> String {
    match batch {
        Some(_) => format!("sample {k}"),
        None => String::new(),
    }
}

/// What every sample of `forward`, `inverse` and `reduced` reads: the model, the state rows, the
/// input rows (`forward`'s torque, `inverse`'s qdd; zeros, and no part of the batch, for
/// `reduced`), the friction and base rows, and the batch size they share.
struct Samples {
    m: Model,
    x: Rows,
    u: Rows,
    fr: Rows,
    b: BaseRows,
    batch: Option<usize>,
}

impl Samples {
    fn parse(
        params: Option<&Bound<'_, PyAny>>,
        model: &str,
        state: &Bound<'_, PyAny>,
        input: Option<(&Bound<'_, PyAny>, &str)>,
        base: Option<&Bound<'_, PyAny>>,
        friction: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let m = model_of(params, model)?;
        let x = rows(state, "state", 4)?;
        let u = match input {
            Some((u, name)) => rows(u, name, 2)?,
            None => Rows::zeros(2),
        };
        let fr = match friction {
            Some(f) if !f.is_none() => rows(f, "friction", 2)?,
            _ => Rows::zeros(2),
        };
        let b = BaseRows::parse(base)?;
        let mut named: Vec<(&str, &Rows)> = vec![("state", &x)];
        if let Some((_, name)) = input {
            named.push((name, &u));
        }
        named.push(("friction", &fr));
        for (k, r) in BASE_KEYS.iter().zip(b.0.iter()) {
            named.push((k, r));
        }
        let batch = common_batch(&named)?;
        Ok(Self { m, x, u, fr, b, batch })
    }

    /// Sample `k`'s friction.
    fn friction(&self, k: usize) -> Vec2 {
        Vec2::new(self.fr.row(k)[0], self.fr.row(k)[1])
    }

    /// `sample(k, &mut out)` for every sample with the GIL released, checking for Ctrl-C every
    /// 1024 samples; an error stops the run, naming its sample in a batch.
    fn each<T: Send>(
        &self,
        py: Python<'_>,
        out: T,
        mut sample: impl FnMut(usize, &mut T) -> Result<(), GimbalError> + Send,
    ) -> PyResult<T> {
        let mut interrupts = Interrupts::new();
        let result = py.detach(|| -> Result<T, (usize, GimbalError)> {
            let mut out = out;
            for k in 0..self.batch.unwrap_or(1) {
                if k % 1024 == 0 {
                    interrupts.check().map_err(|e| (k, e))?;
                }
                sample(k, &mut out).map_err(|e| (k, e))?;
            }
            Ok(out)
        });
        interrupts.finish(result.map_err(|(k, e)| errors::to_py(e, &sample_context(self.batch, k))))
    }
}

/// Shared driver of `forward` and `inverse`: `solve(system, input)` per sample.
#[allow(clippy::too_many_arguments)]
fn solve_each<'py>(
    py: Python<'py>,
    state: &Bound<'py, PyAny>,
    input: &Bound<'py, PyAny>,
    input_name: &str,
    params: Option<&Bound<'py, PyAny>>,
    base: Option<&Bound<'py, PyAny>>,
    friction: Option<&Bound<'py, PyAny>>,
    model: &str,
    solve: Solve,
) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
    let s = Samples::parse(params, model, state, Some((input, input_name)), base, friction)?;
    let n = s.batch.unwrap_or(1);
    let (out, reactions) = s.each(
        py,
        (Vec::with_capacity(2 * n), Vec::with_capacity(10 * n)),
        |k, (out, reactions): &mut (Vec<f64>, Vec<f64>)| {
            let xs = state_of(s.x.row(k));
            let us = Vec2::new(s.u.row(k)[0], s.u.row(k)[1]);
            let sys = System::new(&s.m, &xs, &s.b.at(k), &s.friction(k));
            let (y, r) = solve(&sys, &us)?;
            out.extend_from_slice(y.as_slice());
            reactions.extend_from_slice(r.as_slice());
            Ok(())
        },
    )?;
    Ok((output(py, out, 2, s.batch)?, output(py, reactions, 10, s.batch)?))
}

/// `forward` and `inverse`: `$name(state, $input, params=None, base=None, friction=None,
/// model="consistent")`, `System::$name` on each sample through [`solve_each`].
macro_rules! solver {
    ($(#[$doc:meta])* $name:ident($input:ident)) => {
        $(#[$doc])*
        #[pyfunction]
        #[pyo3(signature = (state, $input, params=None, base=None, friction=None, model="consistent"))]
        fn $name<'py>(
            py: Python<'py>,
            state: &Bound<'py, PyAny>,
            $input: &Bound<'py, PyAny>,
            params: Option<&Bound<'py, PyAny>>,
            base: Option<&Bound<'py, PyAny>>,
            friction: Option<&Bound<'py, PyAny>>,
            model: &str,
        ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
            solve_each(py, state, $input, stringify!($input), params, base, friction, model, |s, u| s.$name(u))
        }
    };
}

solver!(
    /// Forward dynamics (Eqn 12): `(qdd, reactions)` for drive torques `torque = [T_a, T_e]` (N m) at
    /// `state = [psi_a, psi_a_dot, theta_m, theta_m_dot]` (rad, rad/s). One sample `(4,)`/`(2,)` or a
    /// batch `(N, 4)`/`(N, 2)`; single samples broadcast against a batch. `base`: dict with any of
    /// `euler321` (rad), `omega` (rad/s), `alpha` (rad/s^2), `acc` (m/s^2), base axes. `friction`:
    /// `[T_fra, T_frm]` (N m) opposing the drives. `model`: "consistent" or "paper". Returns `qdd`
    /// (rad/s^2) `(2,)`/`(N, 2)` and the reactions `F_a/m (3), F_a/b (3), M_amx, M_amz, M_abx, M_aby`
    /// (N, N m) `(10,)`/`(N, 10)`.
    forward(torque)
);

solver!(
    /// Inverse dynamics (Eqn 13): `(torque, reactions)` that produce the accelerations
    /// `qdd = [psi_dd, theta_dd]` (rad/s^2) at `state`. Arguments and shapes as in `forward`.
    inverse(qdd)
);

/// The reduced form `M qdd + h = T` at `state`: `(mass (2, 2) kg m^2, bias (2,) N m)`, or
/// `(N, 2, 2)` and `(N, 2)` for a batch. Arguments as in `forward`.
#[pyfunction]
#[pyo3(signature = (state, params=None, base=None, friction=None, model="consistent"))]
fn reduced<'py>(
    py: Python<'py>,
    state: &Bound<'py, PyAny>,
    params: Option<&Bound<'py, PyAny>>,
    base: Option<&Bound<'py, PyAny>>,
    friction: Option<&Bound<'py, PyAny>>,
    model: &str,
) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
    let s = Samples::parse(params, model, state, None, base, friction)?;
    let n = s.batch.unwrap_or(1);
    let (mass, bias) = s.each(
        py,
        (Vec::with_capacity(4 * n), Vec::with_capacity(2 * n)),
        |k, (mass, bias): &mut (Vec<f64>, Vec<f64>)| {
            let red = Reduced::new(&s.m, &state_of(s.x.row(k)), &s.b.at(k), &s.friction(k))?;
            // row-major 2x2
            mass.extend_from_slice(&[red.mass[(0, 0)], red.mass[(0, 1)], red.mass[(1, 0)], red.mass[(1, 1)]]);
            bias.extend_from_slice(red.bias.as_slice());
            Ok(())
        },
    )?;
    let mass_arr = output(py, mass, 4, s.batch)?;
    let shape: Vec<usize> = match s.batch {
        None => vec![2, 2],
        Some(n) => vec![n, 2, 2],
    };
    let mass_arr = mass_arr.call_method1("reshape", (shape,))?;
    Ok((mass_arr, output(py, bias, 2, s.batch)?))
}

/// Mechanical energy `(kinetic, potential)` (J) at `state` on a base at rest with attitude
/// `euler321` (rad). One sample gives floats; a batch gives two `(N,)` arrays.
#[pyfunction]
#[pyo3(signature = (state, params=None, euler321=None, model="consistent"))]
fn energy<'py>(
    py: Python<'py>,
    state: &Bound<'py, PyAny>,
    params: Option<&Bound<'py, PyAny>>,
    euler321: Option<&Bound<'py, PyAny>>,
    model: &str,
) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
    let m = model_of(params, model)?;
    let x = rows(state, "state", 4)?;
    let e = match euler321 {
        Some(e) if !e.is_none() => rows(e, "euler321", 3)?,
        _ => Rows::zeros(3),
    };
    let batch = common_batch(&[("state", &x), ("euler321", &e)])?;
    let n = batch.unwrap_or(1);
    let (mut ke, mut pe) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for k in 0..n {
        let r = e.row(k);
        let (a, b) = mech_energy(&m, &state_of(x.row(k)), &Vec3::new(r[0], r[1], r[2]));
        if !(a.is_finite() && b.is_finite()) {
            return Err(errors::to_py(
                GimbalError::non_finite("energy (overflow: the state is far out of range)"),
                &sample_context(batch, k),
            ));
        }
        ke.push(a);
        pe.push(b);
    }
    match batch {
        None => Ok((ke[0].into_pyobject(py)?.into_any(), pe[0].into_pyobject(py)?.into_any())),
        Some(_) => Ok((ke.into_pyarray(py).into_any(), pe.into_pyarray(py).into_any())),
    }
}

/// Open-loop simulation from `state0` (4,) under `inputs` (K, 2), held for `dt` s each (ZOH).
///
/// `input`: "torque" (`[T_a, T_e]`, N m, ideal joint torques) or "voltage" (`[V_yaw, V_pitch]`, V,
/// through the motors of `params`). `base`: dict with the initial `euler321` (rad) and `omega`
/// (rad/s), and a constant `alpha` (rad/s^2) and `acc` (m/s^2), base axes; the attitude is
/// integrated from the rates. `friction`: constant `[T_fra, T_frm]` (N m). `physics_dt`: largest
/// physics step (default `DEFAULT_PHYSICS_DT`). `current0`: initial motor currents (A).
/// `current_model`: "exact" or "quasi_static". Returns a dict of arrays: `t` (K+1,), `state`
/// (K+1, 4), `current` (K+1, 2), `euler321` (K+1, 3), `qdd` (K, 2) and `torque` (K, 2, the mean
/// shaft torque of each sample), and `reactions` (K, 10) when `reactions=True`.
#[pyfunction]
#[pyo3(signature = (state0, inputs, dt=1e-3, input="torque", params=None, base=None, friction=None, model="consistent", physics_dt=None, current0=None, current_model="exact", reactions=false))]
#[allow(clippy::too_many_arguments)]
fn simulate<'py>(
    py: Python<'py>,
    state0: &Bound<'py, PyAny>,
    inputs: &Bound<'py, PyAny>,
    dt: f64,
    input: &str,
    params: Option<&Bound<'py, PyAny>>,
    base: Option<&Bound<'py, PyAny>>,
    friction: Option<&Bound<'py, PyAny>>,
    model: &str,
    physics_dt: Option<f64>,
    current0: Option<&Bound<'py, PyAny>>,
    current_model: &str,
    reactions: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let p = params::resolve(params)?;
    let m = model_of(
        Some(&params::PyParams { inner: p.clone() }.into_pyobject(py)?.into_any()),
        model,
    )?;
    let kind = match input {
        "torque" => InputKind::Torque,
        "voltage" => InputKind::Voltage,
        other => {
            return Err(errors::invalid_config(
                "input",
                &format!("unknown input kind {other:?}; expected \"torque\" or \"voltage\""),
            ))
        }
    };
    let x0 = single(state0, "state0", 4)?;
    let u = rows(inputs, "inputs", 2)?;
    if u.batch.is_none() {
        return Err(PyValueError::new_err(
            "`inputs` must have shape (K, 2): one row per sample",
        ));
    }
    let i0 = match current0 {
        Some(c) if !c.is_none() => single(c, "current0", 2)?,
        _ => vec![0.0, 0.0],
    };
    let fr = match friction {
        Some(f) if !f.is_none() => single(f, "friction", 2)?,
        _ => vec![0.0, 0.0],
    };
    let b = BaseRows::parse(base)?;
    if b.0.iter().any(|r| r.batch.is_some()) {
        return Err(PyValueError::new_err("`base` entries must have shape (3,) in simulate"));
    }
    let b0 = b.at(0);
    let opts = OpenLoop {
        dt,
        physics_dt: physics_dt.unwrap_or(DEFAULT_PHYSICS_DT),
        euler321: b0.euler321,
        base: ConstantAcceleration {
            omega0: b0.omega,
            alpha: b0.alpha,
            acc: b0.acc,
        },
        friction: Vec2::new(fr[0], fr[1]),
        motors: Motors {
            params: [p.motor_yaw, p.motor_pitch],
            current_model: CurrentModel::parse(current_model)?,
        },
        reactions,
    };
    let inputs_v: Vec<Vec2> = (0..u.batch.unwrap_or(0))
        .map(|k| Vec2::new(u.row(k)[0], u.row(k)[1]))
        .collect();
    let mut interrupts = Interrupts::new();
    let traj = py
        .detach(|| {
            run_open_loop(
                &m,
                state_of(&x0),
                Vec2::new(i0[0], i0[1]),
                &inputs_v,
                kind,
                &opts,
                || interrupts.check(),
            )
        })
        .context("simulate");
    let traj = interrupts.finish(traj)?;
    let n = inputs_v.len();
    let out = PyDict::new(py);
    out.set_item("t", traj.t.into_pyarray(py))?;
    out.set_item(
        "state",
        output(
            py,
            traj.states.iter().flat_map(|s| s.to_array()).collect(),
            4,
            Some(n + 1),
        )?,
    )?;
    out.set_item(
        "current",
        output(
            py,
            traj.currents.iter().flat_map(|c| [c.x, c.y]).collect(),
            2,
            Some(n + 1),
        )?,
    )?;
    out.set_item(
        "euler321",
        output(
            py,
            traj.euler321.iter().flat_map(|e| [e.x, e.y, e.z]).collect(),
            3,
            Some(n + 1),
        )?,
    )?;
    out.set_item(
        "qdd",
        output(py, traj.qdd.iter().flat_map(|a| [a.x, a.y]).collect(), 2, Some(n))?,
    )?;
    out.set_item(
        "torque",
        output(py, traj.torque.iter().flat_map(|a| [a.x, a.y]).collect(), 2, Some(n))?,
    )?;
    if reactions {
        out.set_item(
            "reactions",
            output(
                py,
                traj.reactions
                    .iter()
                    .flat_map(|r| r.iter().copied().collect::<Vec<_>>())
                    .collect(),
                10,
                Some(n),
            )?,
        )?;
    }
    Ok(out)
}

/// Read a float, a 1-D float64 array or a sequence of numbers; also whether it was a scalar.
fn scalar_or_vector(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<(Vec<f64>, bool)> {
    // a numpy scalar or 0-d array is the number it holds (a masked one is refused: its
    // value is not there)
    let np = obj.py().import("numpy")?;
    if obj.is_instance(&np.getattr("ma")?.getattr("MaskedArray")?)? {
        return Err(pyo3::exceptions::PyTypeError::new_err(format!(
            "`{name}` must be a number or a 1-D float64 array, got a masked array"
        )));
    }
    let zero_d = obj
        .cast::<numpy::PyUntypedArray>()
        .is_ok_and(|a| numpy::PyUntypedArrayMethods::ndim(a) == 0);
    let item;
    let obj = if zero_d || obj.is_instance(&np.getattr("generic")?)? {
        item = obj.call_method0("item")?;
        &item
    } else {
        obj
    };
    let (v, scalar) = if super::arrays::is_sequence(obj)? {
        let flat = super::arrays::vector(obj, name)?;
        (flat, false)
    } else if obj.is_instance_of::<pyo3::types::PyBool>() {
        return Err(pyo3::exceptions::PyTypeError::new_err(format!(
            "`{name}` must be a number or an array of numbers, got bool"
        )));
    } else {
        let x: f64 = obj.extract().map_err(|_| {
            pyo3::exceptions::PyTypeError::new_err(format!("`{name}` must be a number or a 1-D float64 array"))
        })?;
        (vec![x], true)
    };
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(errors::non_finite(&if scalar {
            name.to_string()
        } else {
            format!("{name}[{i}]")
        }));
    }
    Ok((v, scalar))
}

/// T2V (Fig. 9): the motor voltage (V) whose steady state gives shaft torque `torque` (N m) at
/// joint rate `rate` (rad/s): `V = R (T + b w) / Kt + Kb w`, with the `axis` ("yaw" or "pitch")
/// motor of `params`. Floats give a float; arrays (broadcast) give an array.
#[pyfunction]
#[pyo3(signature = (torque, rate, axis="yaw", params=None))]
pub(crate) fn t2v<'py>(
    py: Python<'py>,
    torque: &Bound<'py, PyAny>,
    rate: &Bound<'py, PyAny>,
    axis: &str,
    params: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let p = params::resolve(params)?;
    let motor = match axis {
        "yaw" | "azimuth" => p.motor_yaw,
        "pitch" | "elevation" => p.motor_pitch,
        other => {
            return Err(errors::invalid_config(
                "axis",
                &format!("unknown axis {other:?}; expected \"yaw\" or \"pitch\""),
            ))
        }
    };
    let (t, ts) = scalar_or_vector(torque, "torque")?;
    let (w, ws) = scalar_or_vector(rate, "rate")?;
    let n = match (t.len(), w.len()) {
        (a, b) if a == b => a,
        (1, b) => b,
        (a, 1) => a,
        (a, b) => {
            return Err(PyValueError::new_err(format!(
                "`torque` ({a}) and `rate` ({b}) have different lengths"
            )))
        }
    };
    let pick = |v: &Vec<f64>, k: usize| if v.len() == 1 { v[0] } else { v[k] };
    let out: Vec<f64> = (0..n)
        .map(|k| crate::plant::motor::t2v(&motor, pick(&t, k), pick(&w, k)))
        .collect();
    if let Some(k) = out.iter().position(|v| !v.is_finite()) {
        return Err(errors::non_finite(&format!("t2v result[{k}] (overflow)")));
    }
    if ts && ws {
        Ok(out[0].into_pyobject(py)?.into_any())
    } else {
        Ok(out.into_pyarray(py).into_any())
    }
}
