//! The rotor model from Python, for cross-checks against independent computations: its
//! geometry, read-only (`rotor_geometry`: Python computes the body wrench of
//! `info["rotor_thrust"]` without the core), and the model driven open loop
//! (`rotor_open_loop`, `tests/test_mujoco_rotors.py`).

use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::conversions::{first_non_finite, fmt_shape, real_array};
use super::errors::{config_err, guard, input_err, raise};
use super::scenario::scenario_arg;
use crate::actuation::{ActuationModel, RotorSet};
use crate::error::{Category, ConfigError, Loc};
use crate::sim::Sim;
use crate::types::NDOF;

/// A real `(rows, cols)` array of finite values named `name` (`ValueError` otherwise);
/// `rows = None` takes any number of rows `>= 1`.
fn finite_rows(
    obj: &Bound<'_, PyAny>,
    name: &str,
    rows: Option<usize>,
    cols: usize,
) -> PyResult<(usize, Vec<f64>)> {
    let (shape, v) = real_array(obj, name)?;
    let ok =
        shape.len() == 2 && shape[0] >= 1 && shape[1] == cols && rows.is_none_or(|r| r == shape[0]);
    if !ok {
        let want = match rows {
            Some(r) => format!("({r}, {cols})"),
            None => format!("(n_updates >= 1, {cols})"),
        };
        return Err(input_err(
            name,
            format!("has shape {}: allowed {want}", fmt_shape(&shape)),
        ));
    }
    if let Some((k, x)) = first_non_finite(&v) {
        let loc = Loc::root().key(name).index(k / cols).index(k % cols);
        return Err(raise(&ConfigError::not_finite(loc, x), Category::Input));
    }
    Ok((shape[0], v))
}

/// Runs the scenario's plant open loop under given rotor and servo commands: no controller,
/// estimator, allocation or sensor. Row `k` of `rotor_commands` (N, one column per rotor of
/// the scenario's `actuation` model, in [`RotorSet`] order) and of `servo_commands` (N m,
/// joints 1 and 2) is held over control period `k`; each command is clamped to its limits
/// before the lag, as the allocated ones are (`saturated[k]` records it). The episode lasts
/// exactly the commands (`sim.duration` is replaced by `n_updates * dt * control_divisor`)
/// and starts from the scenario's initial state of episode `seed` (the scenario's own by
/// default), the motor and servo states at their first command. The external disturbance of
/// the scenario acts (switch its families off for a pure rotor run).
///
/// Returns a dict of arrays, one row per physics step (`n = n_updates * control_divisor`):
/// `t` (n+1,), `xi` and `xi_dot` (n+1, 8), `thrust` (n+1, n_rotors: motor states at `t`),
/// `servo_torque` (n+1, 2), `applied` (n, n_rotors: the thrust applied over each step, its
/// exact mean), `tau_applied` (n, 8), `saturated` (n_updates,), plus `terminated` (None, or
/// why the plant stopped early; the arrays then end there). The GIL is released meanwhile.
#[pyfunction]
#[pyo3(signature = (scenario, rotor_commands, servo_commands, seed=None))]
fn rotor_open_loop<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyAny>,
    rotor_commands: &Bound<'py, PyAny>,
    servo_commands: &Bound<'py, PyAny>,
    seed: Option<u64>,
) -> PyResult<Bound<'py, PyDict>> {
    guard(|| {
        let sc = scenario_arg(scenario)?;
        if sc.actuation.model == ActuationModel::Ideal {
            return Err(config_err(&ConfigError::invalid(
                Loc::root().key("actuation").key("model"),
                "is 'ideal': allowed 'hexarotor' or 'quadrotor' (open-loop rotor commands need rotors)",
            )));
        }
        let n_rotors = RotorSet::from_config(&sc.actuation).len();
        let (n_updates, rotor) = finite_rows(rotor_commands, "rotor_commands", None, n_rotors)?;
        let (_, servo) = finite_rows(servo_commands, "servo_commands", Some(n_updates), 2)?;
        let seed = seed.unwrap_or(sc.seed);
        let mut inner = sc.into_inner();
        inner.sim.duration = n_updates as f64 * inner.sim.control_period();
        let sc = inner.validated().map_err(|e| config_err(&e))?;
        let mut sim = Sim::from_valid(&sc, seed);

        let n_max = n_updates * sc.sim.control_divisor as usize;
        let out = py.detach(|| -> Result<Trace, ConfigError> {
            let mut tr = Trace::new(&sim, n_rotors, n_max);
            for k in 0..n_updates {
                if sim.done() {
                    break;
                }
                let cmd = &rotor[k * n_rotors..(k + 1) * n_rotors];
                let sat =
                    sim.step_open_loop(cmd, [servo[2 * k], servo[2 * k + 1]], |s| tr.push(s))?;
                if k == 0 {
                    // The motors and servos started at the first (clamped) command.
                    let act = sim.actuator().expect("a rotor model");
                    tr.thrust[..n_rotors].copy_from_slice(act.commands());
                    tr.servo[..2].copy_from_slice(&act.servo().commands());
                }
                tr.saturated.push(sat);
            }
            Ok(tr)
        });
        let tr = out.map_err(|e| raise(&e, Category::Input))?;
        let rows = tr.t.len();
        let d = PyDict::new(py);
        let mat = |v: Vec<f64>, r: usize, c: usize| Array2::from_shape_vec((r, c), v);
        let shape_err = |e: numpy::ndarray::ShapeError| {
            pyo3::exceptions::PyRuntimeError::new_err(format!("internal shape error: {e}"))
        };
        d.set_item("t", Array1::from_vec(tr.t).into_pyarray(py))?;
        d.set_item(
            "xi",
            mat(tr.xi, rows, NDOF).map_err(shape_err)?.into_pyarray(py),
        )?;
        let xi_dot = mat(tr.xi_dot, rows, NDOF).map_err(shape_err)?;
        d.set_item("xi_dot", xi_dot.into_pyarray(py))?;
        let thrust = mat(tr.thrust, rows, n_rotors).map_err(shape_err)?;
        d.set_item("thrust", thrust.into_pyarray(py))?;
        let servo = mat(tr.servo, rows, 2).map_err(shape_err)?;
        d.set_item("servo_torque", servo.into_pyarray(py))?;
        let applied = mat(tr.applied, rows - 1, n_rotors).map_err(shape_err)?;
        d.set_item("applied", applied.into_pyarray(py))?;
        let tau = mat(tr.tau_applied, rows - 1, NDOF).map_err(shape_err)?;
        d.set_item("tau_applied", tau.into_pyarray(py))?;
        d.set_item("saturated", Array1::from_vec(tr.saturated).into_pyarray(py))?;
        d.set_item("terminated", sim.terminated().map(|t| t.as_str()))?;
        Ok(d)
    })
}

/// The rows `rotor_open_loop` returns, row-major.
struct Trace {
    n_rotors: usize,
    t: Vec<f64>,
    xi: Vec<f64>,
    xi_dot: Vec<f64>,
    thrust: Vec<f64>,
    servo: Vec<f64>,
    applied: Vec<f64>,
    tau_applied: Vec<f64>,
    saturated: Vec<bool>,
}

impl Trace {
    /// Room for `n_max` steps, with the initial row (its motor and servo states are filled
    /// in once the first command is known).
    fn new(sim: &Sim, n_rotors: usize, n_max: usize) -> Self {
        let rows = n_max + 1;
        let s = sim.state();
        let mut t = Vec::with_capacity(rows);
        t.push(sim.t());
        let mut xi = Vec::with_capacity(rows * NDOF);
        xi.extend_from_slice(s.xi.as_slice());
        let mut xi_dot = Vec::with_capacity(rows * NDOF);
        xi_dot.extend_from_slice(s.xi_dot.as_slice());
        let mut thrust = Vec::with_capacity(rows * n_rotors);
        thrust.resize(n_rotors, 0.0);
        let mut servo = Vec::with_capacity(rows * 2);
        servo.resize(2, 0.0);
        Trace {
            n_rotors,
            t,
            xi,
            xi_dot,
            thrust,
            servo,
            applied: Vec::with_capacity(n_max * n_rotors),
            tau_applied: Vec::with_capacity(n_max * NDOF),
            saturated: Vec::new(),
        }
    }

    /// The row after a physics step.
    fn push(&mut self, sim: &Sim) {
        let act = sim.actuator().expect("a rotor model");
        let s = sim.state();
        self.t.push(sim.t());
        self.xi.extend_from_slice(s.xi.as_slice());
        self.xi_dot.extend_from_slice(s.xi_dot.as_slice());
        self.thrust
            .extend_from_slice(&act.thrust_states()[..self.n_rotors]);
        self.servo.extend_from_slice(&act.servo().torques());
        self.applied.extend_from_slice(act.applied_thrusts());
        self.tau_applied
            .extend_from_slice(act.tau_applied().as_slice());
    }
}

/// The rotors of `scenario`'s actuation (a `Scenario` or anything `Scenario()` takes;
/// validated): `{"model", "thrust_max_n", "position" (n, 3) m, "axis" (n, 3) unit,
/// "spin" (n,) +1 counter-clockwise about the axis / -1 clockwise, "torque_coefficient"
/// (n,) m}`, body axes about the base origin; `n = 0` for `"ideal"`. Rotor `i` pushes with
/// `f_i axis_i` at `position_i` and its drag torque is `-spin_i torque_coefficient_i f_i
/// axis_i`.
#[pyfunction]
fn rotor_geometry<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyDict>> {
    guard(|| {
        let sc = scenario_arg(scenario)?;
        let cfg = &sc.actuation;
        let set = RotorSet::from_config(cfg);
        let rotors = set.rotors();
        let n = rotors.len();
        let d = PyDict::new(py);
        let model = match cfg.model {
            ActuationModel::Ideal => "ideal",
            ActuationModel::Hexarotor => "hexarotor",
            ActuationModel::Quadrotor => "quadrotor",
        };
        d.set_item("model", model)?;
        d.set_item("thrust_max_n", cfg.thrust_max_n)?;
        let rows =
            |f: &dyn Fn(usize, usize) -> f64| Array2::from_shape_fn((n, 3), |(i, j)| f(i, j));
        d.set_item(
            "position",
            rows(&|i, j| rotors[i].position[j]).into_pyarray(py),
        )?;
        d.set_item("axis", rows(&|i, j| rotors[i].axis[j]).into_pyarray(py))?;
        let per = |f: &dyn Fn(usize) -> f64| PyArray1::from_iter(py, (0..n).map(f));
        d.set_item("spin", per(&|i| rotors[i].spin))?;
        d.set_item("torque_coefficient", per(&|i| rotors[i].kappa))?;
        Ok(d)
    })
}

/// Registers `rotor_geometry` and `rotor_open_loop`.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(rotor_geometry, m)?)?;
    m.add_function(wrap_pyfunction!(rotor_open_loop, m)?)?;
    Ok(())
}
