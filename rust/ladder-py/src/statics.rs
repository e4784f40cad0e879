//! Bindings of the statics: the load model of poses, static paths (one, a batch of stiffness
//! sets, with output sensitivities).

use crate::results::{shape_of, PathSensitivity, StaticPath};
use crate::{
    input_err, joints, model_of, path_loads, raw_rows, rows, run_core, run_core_ok, stack_matrices,
    PyVehicle,
};
use ladder_core::batch::{static_path_batch_joints, with_workers};
use ladder_core::load::{LadderLoad, Pose};
use ladder_core::statics::{
    output_sensitivity, row_model, static_path as core_static_path, static_path_rows, StaticOptions,
};
use ladder_eom::{NE, NP, NY};
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;

/// Loads u = [Fz, Mx, My] (n, 3) of poses (n, 4): theta, alpha (rad), L (m), payload (kg).
#[pyfunction]
fn pose_loads<'py>(
    py: Python<'py>,
    vehicle: &PyVehicle,
    poses: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let poses = rows::<4>(&poses, "poses")?;
    let ladder = LadderLoad::from_vehicle(&vehicle.inner);
    let loads = run_core_ok(py, || {
        poses
            .iter()
            .map(|p| ladder.load(&Pose::from_slice(p)))
            .collect::<Vec<_>>()
    })?;
    Ok(Array2::from_shape_fn((loads.len(), 3), |(i, k)| loads[i][k]).into_pyarray(py))
}

/// Static equilibria along a path of loads (n, 3), or of poses (n, 4) whose loads the core
/// computes, warm-started: a StaticPath (q (n, 13),
/// y (n, 16), contact (n, 4), slip, friction_torque). `joints` (9,): joint friction and play
/// (see `joints.rs`).
#[pyfunction]
#[pyo3(signature = (vehicle, loads, p=None, e=None, joints=None))]
fn static_path<'py>(
    py: Python<'py>,
    vehicle: &PyVehicle,
    loads: PyReadonlyArray2<'py, f64>,
    p: Option<PyReadonlyArray1<'py, f64>>,
    e: Option<PyReadonlyArray1<'py, f64>>,
    joints: Option<PyReadonlyArray1<'py, f64>>,
) -> PyResult<StaticPath> {
    let loads = path_loads(vehicle, &loads)?;
    let model = joints::with_joints(model_of(vehicle, p, e)?, joints)?;
    let path = run_core(py, || {
        core_static_path(&model, &loads, &StaticOptions::default())
    })?;
    Ok(StaticPath::new(py, &model, &path))
}

/// Static paths of one load history for k stiffness sets: y (k, n, 16) (NaN where a set
/// failed), ok (k,), messages (k, "" where ok).
#[pyclass(frozen, get_all, module = "ladder_fast._core")]
pub(crate) struct StaticPathBatch {
    y: Py<PyArray3<f64>>,
    ok: Py<PyArray1<bool>>,
    messages: Vec<String>,
}

#[pymethods]
impl StaticPathBatch {
    fn __repr__(&self, py: Python<'_>) -> String {
        let failed = self.messages.iter().filter(|m| !m.is_empty()).count();
        format!(
            "StaticPathBatch(y {}, {failed} failed)",
            shape_of(py, &self.y)
        )
    }
}

/// Static paths of one load history (n, 3) or pose history (n, 4) for k stiffness sets (k, 10),
/// in parallel:
/// a StaticPathBatch: y (k, n, 16) (NaN where a set failed), ok (k,), messages (k, "" where ok).
/// `j_sets` (k, 9): joint friction and play per set. Each set is checked as the single call
/// checks its arguments (stiffness finite and > 0, extensions finite, joint effects valid): a
/// bad set fails alone with its reason, the others are computed.
#[pyfunction]
#[pyo3(signature = (vehicle, loads, p_sets, e_sets=None, workers=None, j_sets=None))]
fn static_path_batch_y<'py>(
    py: Python<'py>,
    vehicle: &PyVehicle,
    loads: PyReadonlyArray2<'py, f64>,
    p_sets: PyReadonlyArray2<'py, f64>,
    e_sets: Option<PyReadonlyArray2<'py, f64>>,
    workers: Option<usize>,
    j_sets: Option<PyReadonlyArray2<'py, f64>>,
) -> PyResult<StaticPathBatch> {
    let loads = path_loads(vehicle, &loads)?;
    // Rows are checked one by one in the core: a bad row fails alone, with its reason.
    let p_sets = raw_rows::<NP>(&p_sets, "p_sets")?;
    let e_sets = match e_sets {
        Some(e) => {
            let e = raw_rows::<NE>(&e, "e_sets")?;
            if e.len() != p_sets.len() {
                return Err(input_err(format!(
                    "e_sets has {} rows but p_sets has {}",
                    e.len(),
                    p_sets.len()
                )));
            }
            Some(e)
        }
        None => None,
    };
    let j_sets = joints::joint_sets_of(j_sets, p_sets.len())?;
    let base = model_of(vehicle, None, None)?;
    let results = run_core_ok(py, || {
        with_workers(workers, || {
            static_path_batch_joints(
                &base,
                &loads,
                &p_sets,
                e_sets.as_deref(),
                j_sets.as_deref(),
                &StaticOptions::default(),
            )
        })
    })?;
    let (k, n) = (p_sets.len(), loads.len());
    let mut y = Array3::<f64>::from_elem((k, n, NY), f64::NAN);
    let mut ok = Array1::<bool>::from_elem(k, false);
    let mut msgs = Vec::with_capacity(k);
    for (i, r) in results.iter().enumerate() {
        match r {
            Ok(path) => {
                ok[i] = true;
                for (j, eq) in path.iter().enumerate() {
                    for c in 0..NY {
                        y[[i, j, c]] = eq.y[c];
                    }
                }
                msgs.push(String::new());
            }
            Err(f) => msgs.push(f.to_string()),
        }
    }
    Ok(StaticPathBatch {
        y: y.into_pyarray(py).unbind(),
        ok: ok.into_pyarray(py).unbind(),
        messages: msgs,
    })
}

/// Static path with output sensitivities, a PathSensitivity: y (n, 16), dy/dp (n, 16, 10),
/// dy/de (n, 16, NE), contact (n, 4), dy_dj None. Derivatives are total (through the equilibrium), flags held. With `joints`
/// (9,) through the slip history too (dy/dj: `static_path_joint_sensitivity`). `e_rows`
/// (n, NE): the extensions of each load instead of `e`.
#[pyfunction]
#[pyo3(signature = (vehicle, loads, p=None, e=None, joints=None, e_rows=None))]
fn static_path_sensitivity<'py>(
    py: Python<'py>,
    vehicle: &PyVehicle,
    loads: PyReadonlyArray2<'py, f64>,
    p: Option<PyReadonlyArray1<'py, f64>>,
    e: Option<PyReadonlyArray1<'py, f64>>,
    joints: Option<PyReadonlyArray1<'py, f64>>,
    e_rows: Option<PyReadonlyArray2<'py, f64>>,
) -> PyResult<PathSensitivity> {
    let loads = path_loads(vehicle, &loads)?;
    let e_rows = joints::e_rows_of(e_rows, loads.len())?;
    let model = joints::with_joints(model_of(vehicle, p, e)?, joints)?;
    let e_rows = e_rows.as_deref();
    let result = run_core(py, || {
        if !model.joints.is_none() {
            let (path, sens) = ladder_core::joints::path_sensitivity_rows(
                &model,
                &loads,
                e_rows,
                &StaticOptions::default(),
            )?;
            let sens = sens
                .into_iter()
                .map(|s| ladder_core::statics::OutputSensitivity {
                    dy_dp: s.dy_dp,
                    dy_de: s.dy_de,
                })
                .collect();
            return Ok((path, sens));
        }
        let path = static_path_rows(&model, &loads, e_rows, &StaticOptions::default())?;
        let sens = path
            .iter()
            .zip(&loads)
            .enumerate()
            .map(|(i, (eq, u))| output_sensitivity(&row_model(&model, e_rows, i), eq, u))
            .collect::<Result<Vec<_>, _>>()?;
        Ok((path, sens))
    })?;
    let (path, sens) = result;
    let dp = stack_matrices(sens.iter().map(|s| &s.dy_dp));
    let de = stack_matrices(sens.iter().map(|s| &s.dy_de));
    Ok(PathSensitivity::new(py, &path, dp, de, None))
}

/// Adds this module's functions to `ladder_fast._core`.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<StaticPathBatch>()?;
    m.add_function(wrap_pyfunction!(pose_loads, m)?)?;
    m.add_function(wrap_pyfunction!(static_path, m)?)?;
    m.add_function(wrap_pyfunction!(static_path_batch_y, m)?)?;
    m.add_function(wrap_pyfunction!(static_path_sensitivity, m)?)?;
    Ok(())
}
