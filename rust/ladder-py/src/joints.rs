//! Bindings of the joint effects (friction and play of the outrigger joints): conversion of the
//! joint arrays (the dynamic runs take them too), the static path with its slip history, and
//! the path sensitivity including the derivatives w.r.t. the joint parameters.
//!
//! Joint array layout (9,): [friction_torque RR RL FR FL (N m), stick_stiffness (N m/rad),
//! play RR RL FR FL (rad)]; a batch takes one row per set (k, 9).

use crate::results::{PathSensitivity, StaticPath};
use crate::{
    fixed, input_err, model_of, path_loads, raw_rows, rows, run_core, stack_matrices, PyVehicle,
};
use ladder_core::joints::{path_sensitivity_rows, JointEffects, JOINT_PARAM_NAMES, NJ};
use ladder_core::model::Model;
use ladder_core::statics::{static_path_rows, StaticOptions};
use ladder_eom::NE;
use numpy::{PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;

fn checked(a: &[f64; NJ], what: &str) -> PyResult<JointEffects> {
    let j = JointEffects::from_array(a);
    j.validate()
        .map_err(|e| input_err(format!("{what}: {e}")))?;
    Ok(j)
}

/// Joint effects from an optional (9,) array (None = no joint effects).
pub(crate) fn joints_of(j: Option<PyReadonlyArray1<'_, f64>>) -> PyResult<Option<JointEffects>> {
    match j {
        None => Ok(None),
        Some(j) => Ok(Some(checked(
            &fixed::<NJ>(j.as_slice()?, "joints")?,
            "joints",
        )?)),
    }
}

/// Joint effects per set from an optional (k, 9) array; `k` rows required.
pub(crate) fn joint_sets_of(
    j: Option<PyReadonlyArray2<'_, f64>>,
    k: usize,
) -> PyResult<Option<Vec<JointEffects>>> {
    let Some(j) = j else { return Ok(None) };
    // Each row is validated by the batch itself (a bad row fails alone).
    let r = raw_rows::<NJ>(&j, "j_sets")?;
    if r.len() != k {
        return Err(input_err(format!(
            "j_sets has {} rows but p_sets has {k}",
            r.len()
        )));
    }
    Ok(Some(r.iter().map(JointEffects::from_array).collect()))
}

/// The model with the joint effects of an optional (9,) array.
pub(crate) fn with_joints(model: Model, j: Option<PyReadonlyArray1<'_, f64>>) -> PyResult<Model> {
    Ok(match joints_of(j)? {
        Some(j) => model.with_joints(j),
        None => model,
    })
}

/// Static equilibria along a path of loads (n, 3) or poses (n, 4) with joint effects (9,): a StaticPath of
/// q (n, 13), y (n, 16), contact (n, 4), slip (n, 4) (rad, the friction elements' history after each
/// load) and friction_torque (n, 4) (N m, the torque T each friction element carries,
/// |T| <= Tf; it acts as -T on dbeta). `e_rows` (n, NE): the extensions of each load instead
/// of `e` (a set-up that changes during the test).
#[pyfunction]
#[pyo3(signature = (vehicle, loads, p=None, e=None, joints=None, e_rows=None))]
fn static_path_joints<'py>(
    py: Python<'py>,
    vehicle: &PyVehicle,
    loads: PyReadonlyArray2<'py, f64>,
    p: Option<PyReadonlyArray1<'py, f64>>,
    e: Option<PyReadonlyArray1<'py, f64>>,
    joints: Option<PyReadonlyArray1<'py, f64>>,
    e_rows: Option<PyReadonlyArray2<'py, f64>>,
) -> PyResult<StaticPath> {
    let loads = path_loads(vehicle, &loads)?;
    let e_rows = e_rows_of(e_rows, loads.len())?;
    let model = with_joints(model_of(vehicle, p, e)?, joints)?;
    let path = run_core(py, || {
        static_path_rows(&model, &loads, e_rows.as_deref(), &StaticOptions::default())
    })?;
    Ok(StaticPath::new(py, &model, &path))
}

/// Static path (loads (n, 3) or poses (n, 4)) with total output derivatives through the slip history, a
/// PathSensitivity: y (n, 16),
/// dy/dp (n, 16, 10), dy/de (n, 16, NE), dy/dj (n, 16, 9) (j as the joint array), contact
/// (n, 4). Flags held. At zero friction or play dy/dj is the one-sided derivative. `e_rows` as
/// in `static_path_joints`.
#[pyfunction]
#[pyo3(signature = (vehicle, loads, p=None, e=None, joints=None, e_rows=None))]
fn static_path_joint_sensitivity<'py>(
    py: Python<'py>,
    vehicle: &PyVehicle,
    loads: PyReadonlyArray2<'py, f64>,
    p: Option<PyReadonlyArray1<'py, f64>>,
    e: Option<PyReadonlyArray1<'py, f64>>,
    joints: Option<PyReadonlyArray1<'py, f64>>,
    e_rows: Option<PyReadonlyArray2<'py, f64>>,
) -> PyResult<PathSensitivity> {
    let loads = path_loads(vehicle, &loads)?;
    let e_rows = e_rows_of(e_rows, loads.len())?;
    let model = with_joints(model_of(vehicle, p, e)?, joints)?;
    let (path, sens) = run_core(py, || {
        path_sensitivity_rows(&model, &loads, e_rows.as_deref(), &StaticOptions::default())
    })?;
    let dp = stack_matrices(sens.iter().map(|s| &s.dy_dp));
    let de = stack_matrices(sens.iter().map(|s| &s.dy_de));
    let dj = stack_matrices(sens.iter().map(|s| &s.dy_dj));
    Ok(PathSensitivity::new(py, &path, dp, de, Some(dj)))
}

/// Per-load extension vectors (n, NE), one per load, every value finite.
pub(crate) fn e_rows_of(
    e_rows: Option<PyReadonlyArray2<'_, f64>>,
    n: usize,
) -> PyResult<Option<Vec<[f64; NE]>>> {
    let Some(a) = e_rows else { return Ok(None) };
    let r = rows::<NE>(&a, "e_rows")?;
    if r.len() != n {
        return Err(input_err(format!(
            "e_rows has {} rows but loads has {n}",
            r.len()
        )));
    }
    Ok(Some(r))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("NJ", NJ)?;
    m.add("JOINT_PARAM_NAMES", JOINT_PARAM_NAMES.to_vec())?;
    m.add_function(wrap_pyfunction!(static_path_joints, m)?)?;
    m.add_function(wrap_pyfunction!(static_path_joint_sensitivity, m)?)?;
    Ok(())
}
