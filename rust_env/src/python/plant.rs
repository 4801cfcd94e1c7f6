//! The plant's `M`, `C xi_dot`, `G`, energy and forward dynamics, for cross-checks.

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::conversions::{array1, dict_arg, read, vec8};
use super::errors::{config_err, guard, input_err};
use crate::error::Loc;
use crate::plant::{BodyParams, Plant, State};
use crate::types::{Vec8, NDOF};

/// The plant of body parameters `params` (a dict of `BodyParams` fields; missing keys take
/// the paper's values), read and validated once; errors are located under `params`.
fn plant(params: Option<&Bound<'_, PyAny>>) -> PyResult<Plant> {
    let Some(obj) = params.filter(|p| !p.is_none()) else {
        return Ok(Plant::new(BodyParams::default()));
    };
    let dict = dict_arg(
        obj,
        "params",
        "a dict of body parameters (m_u, i_b, m_1, ...)",
    )?;
    let p: BodyParams =
        read(dict.as_any(), &Loc::root().key("params")).map_err(|e| config_err(&e))?;
    p.validate("params").map_err(|e| config_err(&e))?;
    Ok(Plant::new(p))
}

/// `M(xi)`, the 8x8 mass matrix.
#[pyfunction]
#[pyo3(signature = (xi, params=None))]
fn mass_matrix<'py>(
    py: Python<'py>,
    xi: &Bound<'py, PyAny>,
    params: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    guard(|| {
        let xi = vec8(xi, "xi")?;
        let m = plant(params)?.dynamics(&xi, &Vec8::zeros()).m;
        Ok(Array2::from_shape_fn((NDOF, NDOF), |(i, j)| m[(i, j)]).into_pyarray(py))
    })
}

/// `C(xi, xi_dot) xi_dot`, the Coriolis and centrifugal generalised force (8,).
#[pyfunction]
#[pyo3(signature = (xi, xi_dot, params=None))]
fn coriolis<'py>(
    py: Python<'py>,
    xi: &Bound<'py, PyAny>,
    xi_dot: &Bound<'py, PyAny>,
    params: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    guard(|| {
        let (xi, xi_dot) = (vec8(xi, "xi")?, vec8(xi_dot, "xi_dot")?);
        Ok(array1(
            py,
            plant(params)?.dynamics(&xi, &xi_dot).h.as_slice(),
        ))
    })
}

/// `G(xi)`, the gravity generalised force (8,).
#[pyfunction]
#[pyo3(signature = (xi, params=None))]
fn gravity<'py>(
    py: Python<'py>,
    xi: &Bound<'py, PyAny>,
    params: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    guard(|| {
        let xi = vec8(xi, "xi")?;
        Ok(array1(
            py,
            plant(params)?.dynamics(&xi, &Vec8::zeros()).g.as_slice(),
        ))
    })
}

/// Total mechanical energy `T + V`, J.
#[pyfunction]
#[pyo3(signature = (xi, xi_dot, params=None))]
fn energy(
    xi: &Bound<'_, PyAny>,
    xi_dot: &Bound<'_, PyAny>,
    params: Option<&Bound<'_, PyAny>>,
) -> PyResult<f64> {
    guard(|| {
        let (xi, xi_dot) = (vec8(xi, "xi")?, vec8(xi_dot, "xi_dot")?);
        Ok(plant(params)?.energy(&State { xi, xi_dot }))
    })
}

/// `xi_ddot = M^-1 (f - C xi_dot - G)` for the total generalised force `f` (8,).
#[pyfunction]
#[pyo3(signature = (xi, xi_dot, f, params=None))]
fn forward_dynamics<'py>(
    py: Python<'py>,
    xi: &Bound<'py, PyAny>,
    xi_dot: &Bound<'py, PyAny>,
    f: &Bound<'py, PyAny>,
    params: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    guard(|| {
        let (xi, xi_dot, f) = (vec8(xi, "xi")?, vec8(xi_dot, "xi_dot")?, vec8(f, "f")?);
        let acc = plant(params)?
            .acceleration(&xi, &xi_dot, &f)
            .ok_or_else(|| {
                input_err(
                    "xi",
                    "the mass matrix is not numerically positive definite here",
                )
            })?;
        Ok(array1(py, acc.as_slice()))
    })
}

/// Body parameters as a dict.
pub fn body_params_dict<'py>(py: Python<'py>, p: &BodyParams) -> PyResult<Bound<'py, PyDict>> {
    Ok(super::conversions::write(py, p)?.downcast_into::<PyDict>()?)
}

/// Registers the plant functions.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(mass_matrix, m)?)?;
    m.add_function(wrap_pyfunction!(coriolis, m)?)?;
    m.add_function(wrap_pyfunction!(gravity, m)?)?;
    m.add_function(wrap_pyfunction!(energy, m)?)?;
    m.add_function(wrap_pyfunction!(forward_dynamics, m)?)?;
    m.add(
        "PAPER_BODIES",
        super::conversions::write(m.py(), &BodyParams::default())?,
    )?;
    Ok(())
}
