//! The rotor geometry of a scenario's actuation (`_core.rotor_geometry`), read-only, so that
//! Python can compute the body wrench of `info["rotor_thrust"]` independently of the core.

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::errors::guard;
use super::scenario::scenario_arg;
use crate::actuation::{ActuationModel, RotorSet};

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

/// Registers `rotor_geometry`.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(rotor_geometry, m)?)
}
