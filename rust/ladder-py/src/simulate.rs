//! Binding of the dynamic simulation of a logged pose history (or a tabulated load at its times).

use crate::{input_err, joints, model_of, rows, run_core, PyVehicle};
use ladder_core::load::{LadderLoad, Pose, PoseHistory};
use ladder_core::simulate::{simulate, DynamicOptions, LoadSource};
use ladder_core::time_axis;
use ladder_eom::NY;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

type DynamicArrays<'py> = (
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<bool>>,
    Vec<(f64, usize, bool)>,
    Bound<'py, PyDict>,
);

/// Dynamic simulation of a logged pose history (times t (n,), poses (n, 4)) from the static
/// equilibrium at t[0]: returns x (m, 26), y (m, 16), contact (m, 4) at t_out, the events
/// (t, outrigger index, is_liftoff) and integrator statistics. `t`: finite, strictly
/// increasing, 2 to 1,000,000 samples (`time_axis::MAX_SAMPLES`) over at most 10,000 s
/// (`time_axis::MAX_DURATION`); `t_out`: sorted, from t[0], at most as many and as long.
#[pyfunction]
#[pyo3(signature = (vehicle, t, poses, t_out, p=None, e=None, rtol=1e-6, atol=1e-9, h_max=1.0, load=None, joints=None))]
#[allow(clippy::too_many_arguments)]
fn simulate_dynamic<'py>(
    py: Python<'py>,
    vehicle: &PyVehicle,
    t: PyReadonlyArray1<'py, f64>,
    poses: PyReadonlyArray2<'py, f64>,
    t_out: PyReadonlyArray1<'py, f64>,
    p: Option<PyReadonlyArray1<'py, f64>>,
    e: Option<PyReadonlyArray1<'py, f64>>,
    rtol: f64,
    atol: f64,
    h_max: f64,
    load: Option<PyReadonlyArray2<'py, f64>>,
    joints: Option<PyReadonlyArray1<'py, f64>>,
) -> PyResult<DynamicArrays<'py>> {
    joints::require_no_joints(py, joints, "the dynamic simulation")?;
    let t = t.as_slice()?.to_vec();
    let t_out = t_out.as_slice()?.to_vec();
    run_core(py, || {
        time_axis::check("t", &t, 2, time_axis::Order::Strict)
    })?;
    let model = model_of(vehicle, p, e)?;
    let source = match load {
        // A tabulated load u(t) (n, 3) at the times t replaces the static load model.
        Some(u) => {
            let u = rows::<3>(&u, "load")?;
            if u.len() != t.len() {
                return Err(input_err(format!(
                    "load has {} rows but t has {}",
                    u.len(),
                    t.len()
                )));
            }
            LoadSource::Table { t: t.clone(), u }
        }
        None => {
            let poses = rows::<4>(&poses, "poses")?;
            let history = run_core(py, || {
                PoseHistory::new(
                    t.clone(),
                    poses.iter().map(|r| Pose::from_slice(r)).collect(),
                )
            })?;
            LoadSource::Poses {
                history,
                ladder: LadderLoad::from_vehicle(&vehicle.inner),
            }
        }
    };
    if !(rtol > 0.0 && atol > 0.0 && h_max > 0.0) {
        return Err(input_err(format!(
            "rtol, atol and h_max must be > 0 (got {rtol}, {atol}, {h_max})"
        )));
    }
    let opts = DynamicOptions {
        rtol,
        atol,
        h_max,
        dense_error_control: false,
    };
    let t0 = t[0];
    let res = run_core(py, || simulate(&model, &source, t0, &t_out, &opts))?;
    let m = res.t.len();
    let mut x = Array2::<f64>::zeros((m, 26));
    let mut y = Array2::<f64>::zeros((m, NY));
    let mut c = Array2::<bool>::from_elem((m, 4), false);
    for i in 0..m {
        for k in 0..26 {
            x[[i, k]] = res.x[i][k];
        }
        for k in 0..NY {
            y[[i, k]] = res.y[i][k];
        }
        for k in 0..4 {
            c[[i, k]] = res.contact[i][k];
        }
    }
    let events = res
        .events
        .iter()
        .map(|ev| (ev.t, ev.outrigger, ev.liftoff))
        .collect();
    let stats = PyDict::new(py);
    stats.set_item("steps", res.steps)?;
    stats.set_item("rejected", res.rejected)?;
    Ok((
        x.into_pyarray(py),
        y.into_pyarray(py),
        c.into_pyarray(py),
        events,
        stats,
    ))
}

/// Adds this module's functions to `ladder_fast._core`.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(simulate_dynamic, m)?)?;
    Ok(())
}
