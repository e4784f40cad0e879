//! Binding of the model at one state (mass matrix, right-hand side, outputs, energies and their
//! parameter derivatives), for the conformance vectors.

use crate::results::{dense, vector};
use crate::{fixed, model_of, run_core, PyVehicle};
use ladder_core::model::{VecQ, VecX};
use ladder_core::LadderError;
use ladder_eom::{NP, NQ};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1};
use pyo3::prelude::*;

/// The model at one state x (26) under the load u with the contact flags: the mass matrix M
/// (13, 13), xdot (26), the outputs y (16), dy_dp (16, 10), dxdot_dp (26, 10), the kinetic
/// energy T and the potential energy V (J).
#[pyclass(frozen, get_all, module = "ladder_fast._core")]
pub(crate) struct StateEvaluation {
    #[pyo3(name = "M")]
    mass: Py<PyArray2<f64>>,
    xdot: Py<PyArray1<f64>>,
    y: Py<PyArray1<f64>>,
    dy_dp: Py<PyArray2<f64>>,
    dxdot_dp: Py<PyArray2<f64>>,
    #[pyo3(name = "T")]
    kinetic: f64,
    #[pyo3(name = "V")]
    potential: f64,
}

#[pymethods]
impl StateEvaluation {
    fn __repr__(&self) -> String {
        format!("StateEvaluation(T={}, V={})", self.kinetic, self.potential)
    }
}

/// Everything the model gives at one state, a StateEvaluation (conformance).
#[pyfunction]
#[pyo3(signature = (vehicle, x, u, contact, p=None, e=None))]
fn evaluate_state<'py>(
    py: Python<'py>,
    vehicle: &PyVehicle,
    x: PyReadonlyArray1<'py, f64>,
    u: PyReadonlyArray1<'py, f64>,
    contact: [bool; 4],
    p: Option<PyReadonlyArray1<'py, f64>>,
    e: Option<PyReadonlyArray1<'py, f64>>,
) -> PyResult<StateEvaluation> {
    let x = fixed::<26>(x.as_slice()?, "x")?;
    let u = fixed::<3>(u.as_slice()?, "u")?;
    let model = model_of(vehicle, p, e)?;
    let xv = VecX::from_column_slice(&x);
    let q: VecQ = xv.fixed_rows::<NQ>(0).into();
    let qd: VecQ = xv.fixed_rows::<NQ>(NQ).into();
    let (m, xdot, y, (t, v), dqdd_dp, dy_dp) = run_core(py, || {
        let m = model.mass_matrix(&q);
        let jr = model.rhs_jacobian(&q, &qd, &u, &contact);
        let dqdd_dp = m.lu().solve(&jr.dp).ok_or_else(|| LadderError::Singular {
            what: "mass matrix".into(),
        })?;
        Ok((
            m,
            model.xdot(&xv, &u, &contact),
            model.outputs(&q, &qd, &contact),
            model.energy(&q, &qd, &contact),
            dqdd_dp,
            model.outputs_jacobian_p(&q, &qd, &contact),
        ))
    })?;
    // the coordinates' rows of xdot (qd) do not depend on p
    let dxdot_dp = Array2::from_shape_fn(
        (26, NP),
        |(r, c)| {
            if r < NQ {
                0.0
            } else {
                dqdd_dp[(r - NQ, c)]
            }
        },
    );
    Ok(StateEvaluation {
        mass: dense(py, &m),
        xdot: vector(py, xdot.as_slice()),
        y: vector(py, y.as_slice()),
        dy_dp: dense(py, &dy_dp),
        dxdot_dp: dxdot_dp.into_pyarray(py).unbind(),
        kinetic: t,
        potential: v,
    })
}

/// Adds this module's functions to `ladder_fast._core`.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<StateEvaluation>()?;
    m.add_function(wrap_pyfunction!(evaluate_state, m)?)?;
    Ok(())
}
