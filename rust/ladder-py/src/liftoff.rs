//! Bindings of ladder_core::liftoff: critical ladder length and moment, one pose or a batch.

use crate::{fixed, input_err, model_of, run_core_ok, PyVehicle};
use ladder_core::batch::with_workers;
use ladder_core::liftoff::{
    critical_load as core_critical_load, critical_load_batch_into, liftoff_by_bisection, Liftoff,
    LiftoffOptions, LiftoffPose, LiftoffSample,
};
use ladder_core::load::LadderLoad;
use ladder_core::model::nominal_extensions;
use ladder_eom::{NE, NP};
use numpy::ndarray::Array1;
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

/// [length_min, length_max] of the vehicle, or the given range.
fn range_of(vehicle: &PyVehicle, range: Option<(f64, f64)>) -> PyResult<[f64; 2]> {
    let r = match range {
        Some((a, b)) => [a, b],
        None => [
            vehicle.inner.ladder.length_min,
            vehicle.inner.ladder.length_max,
        ],
    };
    if !(r[0].is_finite() && r[1].is_finite() && r[1] > r[0]) {
        return Err(input_err(format!(
            "length_range must be finite (m) with end > start, got [{}, {}]",
            r[0], r[1]
        )));
    }
    Ok(r)
}

/// Rows of a contiguous (n, N) float64 array, copied without a per-row allocation; errors name
/// the array. Values are not checked here: the core checks every sample on its own (a bad row
/// is a failed sample, never a failed batch).
fn flat_rows<const N: usize>(a: &PyReadonlyArray2<f64>, what: &str) -> PyResult<Vec<[f64; N]>> {
    let view = a.as_array();
    let shape = view.shape();
    if shape.len() != 2 || shape[1] != N {
        return Err(input_err(format!(
            "{what} must have shape (n, {N}), got {shape:?}"
        )));
    }
    let flat = a.as_slice().map_err(|_| {
        input_err(format!(
            "{what} must be a C-contiguous float64 array (use numpy.ascontiguousarray)"
        ))
    })?;
    Ok(flat
        .chunks_exact(N)
        .map(|row| {
            let mut r = [0.0; N];
            r.copy_from_slice(row);
            r
        })
        .collect())
}

/// The critical load of one pose: status ("liftoff", "no_liftoff", "unloaded_at_start",
/// "failed"), outrigger (0..3 RR RL FR FL or None), L_crit (m), M_crit (N m), q (13) at the
/// event, steps, newton_iterations, message (why it failed, else None).
#[pyclass(frozen, get_all, module = "ladder_fast._core")]
pub(crate) struct CriticalLoad {
    status: &'static str,
    outrigger: Option<usize>,
    #[pyo3(name = "L_crit")]
    length: f64,
    #[pyo3(name = "M_crit")]
    moment: f64,
    q: Py<PyArray1<f64>>,
    steps: usize,
    newton_iterations: usize,
    message: Option<String>,
}

#[pymethods]
impl CriticalLoad {
    fn __repr__(&self) -> String {
        format!(
            "CriticalLoad({}, outrigger={:?}, L_crit={}, M_crit={})",
            self.status, self.outrigger, self.length, self.moment
        )
    }
}

/// Critical loads of n samples: status (n,) int8 (0 liftoff, 1 no_liftoff, 2
/// unloaded_at_start, 3 failed), outrigger (n,) int8 (-1 none), L_crit (n,) m, M_crit (n,)
/// N m (NaN where none), failures [(index, message)] of the failed samples.
#[pyclass(frozen, get_all, module = "ladder_fast._core")]
pub(crate) struct CriticalLoadBatch {
    status: Py<PyArray1<i8>>,
    outrigger: Py<PyArray1<i8>>,
    #[pyo3(name = "L_crit")]
    length: Py<PyArray1<f64>>,
    #[pyo3(name = "M_crit")]
    moment: Py<PyArray1<f64>>,
    failures: Vec<(usize, String)>,
}

#[pymethods]
impl CriticalLoadBatch {
    fn __repr__(&self, py: Python<'_>) -> String {
        format!(
            "CriticalLoadBatch({} samples, {} failed)",
            self.status.bind(py).shape()[0],
            self.failures.len()
        )
    }
}

/// The first lift-off on the static path found by bisection: L_crit (m) and the outrigger
/// (0..3 RR RL FR FL).
#[pyclass(frozen, get_all, module = "ladder_fast._core")]
pub(crate) struct BisectedLiftoff {
    #[pyo3(name = "L_crit")]
    length: f64,
    outrigger: usize,
}

#[pymethods]
impl BisectedLiftoff {
    fn __repr__(&self) -> String {
        format!(
            "BisectedLiftoff(L_crit={}, outrigger={})",
            self.length, self.outrigger
        )
    }
}

/// Critical load of one pose (theta, alpha in rad, payload in kg) over `length_range` (m,
/// default the vehicle's [length_min, length_max]): a CriticalLoad.
#[pyfunction]
#[pyo3(signature = (vehicle, theta, alpha, payload, p=None, e=None, length_range=None, joints=None))]
#[allow(clippy::too_many_arguments)]
fn critical_load<'py>(
    py: Python<'py>,
    vehicle: &PyVehicle,
    theta: f64,
    alpha: f64,
    payload: f64,
    p: Option<PyReadonlyArray1<'py, f64>>,
    e: Option<PyReadonlyArray1<'py, f64>>,
    length_range: Option<(f64, f64)>,
    joints: Option<PyReadonlyArray1<'py, f64>>,
) -> PyResult<CriticalLoad> {
    let pose = fixed::<3>(&[theta, alpha, payload], "pose (theta, alpha, payload)")?;
    // joint friction and play: the path with its slip (`liftoff::critical_load_with_joints`)
    let model = crate::joints::with_joints(model_of(vehicle, p, e)?, joints)?;
    let range = range_of(vehicle, length_range)?;
    let ladder = LadderLoad::from_vehicle(&vehicle.inner);
    let pose = LiftoffPose {
        theta: pose[0],
        alpha: pose[1],
        payload: pose[2],
    };
    let r = run_core_ok(py, || {
        core_critical_load(&model, &ladder, &pose, range, &LiftoffOptions::default())
    })?;
    Ok(CriticalLoad {
        status: r.status.name(),
        outrigger: r.outrigger,
        length: r.length,
        moment: r.moment,
        q: r.q.as_slice().to_vec().into_pyarray(py).unbind(),
        steps: r.steps,
        newton_iterations: r.newton_iterations,
        message: r.failure,
    })
}

/// Critical loads of n samples in parallel on `workers` cores (default all), the GIL released:
/// poses (n, 3) = theta, alpha (rad), payload (kg); p_sets (n, 10) (default: nominal for all);
/// e_sets (n, 20) (default: nominal). Returns a CriticalLoadBatch. Every sample is checked
/// as `critical_load` checks its arguments (finite pose, stiffness finite and > 0, extensions
/// finite): a bad one is a failed sample with its reason, the others are computed.
#[pyfunction]
#[pyo3(signature = (vehicle, poses, p_sets=None, e_sets=None, length_range=None, workers=None))]
fn critical_load_batch<'py>(
    py: Python<'py>,
    vehicle: &PyVehicle,
    poses: PyReadonlyArray2<'py, f64>,
    p_sets: Option<PyReadonlyArray2<'py, f64>>,
    e_sets: Option<PyReadonlyArray2<'py, f64>>,
    length_range: Option<(f64, f64)>,
    workers: Option<usize>,
) -> PyResult<CriticalLoadBatch> {
    let poses = flat_rows::<3>(&poses, "poses")?;
    let n = poses.len();
    let base = model_of(vehicle, None, None)?;
    let p_rows = match p_sets {
        Some(a) => Some(flat_rows::<NP>(&a, "p_sets")?),
        None => None,
    };
    let e_rows = match e_sets {
        Some(a) => Some(flat_rows::<NE>(&a, "e_sets")?),
        None => None,
    };
    for (what, len) in [
        ("p_sets", p_rows.as_ref().map(Vec::len)),
        ("e_sets", e_rows.as_ref().map(Vec::len)),
    ] {
        if let Some(len) = len {
            if len != n {
                return Err(input_err(format!(
                    "{what} has {len} rows but poses has {n}"
                )));
            }
        }
    }
    let range = range_of(vehicle, length_range)?;
    let ladder = LadderLoad::from_vehicle(&vehicle.inner);
    let e0 = nominal_extensions();
    let samples: Vec<LiftoffSample> = (0..n)
        .map(|i| LiftoffSample {
            p: p_rows.as_ref().map_or(base.p, |r| r[i]),
            e: e_rows.as_ref().map_or(e0, |r| r[i]),
            pose: LiftoffPose {
                theta: poses[i][0],
                alpha: poses[i][1],
                payload: poses[i][2],
            },
        })
        .collect();
    let mut out = vec![Liftoff::pending(); n];
    run_core_ok(py, || {
        with_workers(workers, || {
            critical_load_batch_into(
                &base,
                &ladder,
                &samples,
                range,
                &LiftoffOptions::default(),
                &mut out,
            )
        })
    })?;
    let status = Array1::from_iter(out.iter().map(|r| r.status as i8));
    let outrigger = Array1::from_iter(out.iter().map(|r| r.outrigger.map_or(-1, |m| m as i8)));
    let length = Array1::from_iter(out.iter().map(|r| r.length));
    let moment = Array1::from_iter(out.iter().map(|r| r.moment));
    let failures = out
        .iter()
        .enumerate()
        .filter_map(|(i, r)| r.failure.clone().map(|m| (i, m)))
        .collect();
    Ok(CriticalLoadBatch {
        status: status.into_pyarray(py).unbind(),
        outrigger: outrigger.into_pyarray(py).unbind(),
        length: length.into_pyarray(py).unbind(),
        moment: moment.into_pyarray(py).unbind(),
        failures,
    })
}

/// Reference for tests: the first lift-off on the static path by bisection of the contact flag
/// (grid of `n_grid` lengths, then bisection to `tol` m). Returns a BisectedLiftoff or None.
#[pyfunction]
#[pyo3(signature = (vehicle, theta, alpha, payload, p=None, e=None, length_range=None, n_grid=200, tol=1e-11))]
#[allow(clippy::too_many_arguments)]
fn liftoff_bisection<'py>(
    py: Python<'py>,
    vehicle: &PyVehicle,
    theta: f64,
    alpha: f64,
    payload: f64,
    p: Option<PyReadonlyArray1<'py, f64>>,
    e: Option<PyReadonlyArray1<'py, f64>>,
    length_range: Option<(f64, f64)>,
    n_grid: usize,
    tol: f64,
) -> PyResult<Option<BisectedLiftoff>> {
    let pose = fixed::<3>(&[theta, alpha, payload], "pose (theta, alpha, payload)")?;
    if n_grid == 0 || tol.is_nan() || tol <= 0.0 {
        return Err(input_err(format!(
            "n_grid must be >= 1 and tol > 0 (got {n_grid}, {tol})"
        )));
    }
    let model = model_of(vehicle, p, e)?;
    let range = range_of(vehicle, length_range)?;
    let ladder = LadderLoad::from_vehicle(&vehicle.inner);
    let pose = LiftoffPose {
        theta: pose[0],
        alpha: pose[1],
        payload: pose[2],
    };
    let found = run_core_ok(py, || {
        liftoff_by_bisection(
            &model,
            &ladder,
            &pose,
            range,
            n_grid,
            tol,
            &ladder_core::statics::StaticOptions::default(),
        )
    })?;
    Ok(found.map(|(length, outrigger)| BisectedLiftoff { length, outrigger }))
}

/// Add this module's functions to `ladder_fast._core`.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<CriticalLoad>()?;
    m.add_class::<CriticalLoadBatch>()?;
    m.add_class::<BisectedLiftoff>()?;
    m.add_function(wrap_pyfunction!(critical_load, m)?)?;
    m.add_function(wrap_pyfunction!(critical_load_batch, m)?)?;
    m.add_function(wrap_pyfunction!(liftoff_bisection, m)?)?;
    m.add(
        "LIFTOFF_STATUS",
        vec!["liftoff", "no_liftoff", "unloaded_at_start", "failed"],
    )?;
    Ok(())
}
