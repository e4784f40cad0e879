//! Binding of the dynamic simulation of a logged pose history (or a tabulated load at its times),
//! one run or a batch of runs on all cores.

use crate::dynamics::{stats_dict, with_joint_events};
use crate::{input_err, joints, model_of, raw_rows, rows, run_core, run_core_ok, PyVehicle};
use ladder_core::batch::{simulate_batch, DynamicRun};
use ladder_core::load::{LadderLoad, Pose, PoseHistory};
use ladder_core::simulate::{simulate, DynamicOptions, DynamicResult, LoadSource};
use ladder_core::time_axis;
use ladder_eom::{NE, NP, NY};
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
/// (t, outrigger index, is_liftoff) and integrator statistics (with `joint_events`, the number
/// of stick, slip and play events; `joints`: the joint array, friction and play). `t`: finite, strictly
/// increasing, 2 to 1,000,000 samples (`time_axis::MAX_SAMPLES`) over at most 10,000 s
/// (`time_axis::MAX_DURATION`); `t_out`: sorted, from t[0], at most as many and as long.
#[pyfunction]
#[pyo3(signature = (vehicle, t, poses, t_out, p=None, e=None, rtol=1e-5, atol=3e-9, h_max=1.0, load=None, joints=None))]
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
    let t = t.as_slice()?.to_vec();
    let t_out = t_out.as_slice()?.to_vec();
    run_core(py, || {
        time_axis::check("t", &t, 2, time_axis::Order::Strict)
    })?;
    // Joint friction and play (the joint array of `joints.rs`) are carried by the integrator.
    let model = joints::with_joints(model_of(vehicle, p, e)?, joints)?;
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
    arrays_of(py, &res)
}

/// The arrays of one dynamic result (see `simulate_dynamic`).
fn arrays_of<'py>(py: Python<'py>, res: &DynamicResult) -> PyResult<DynamicArrays<'py>> {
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
    Ok((
        x.into_pyarray(py),
        y.into_pyarray(py),
        c.into_pyarray(py),
        events,
        with_joint_events(stats_dict(py, &res.stats)?, res.joint_events.len())?,
    ))
}

/// The arguments of one batch run, converted; a bad shape is that run's error.
fn batch_run(
    vehicle: &PyVehicle,
    t: &PyReadonlyArray1<'_, f64>,
    poses: &PyReadonlyArray2<'_, f64>,
    t_out: &PyReadonlyArray1<'_, f64>,
    p: Option<&PyReadonlyArray1<'_, f64>>,
    e: Option<&PyReadonlyArray1<'_, f64>>,
) -> PyResult<DynamicRun> {
    let p = match p {
        Some(p) => raw_fixed::<NP>(p.as_slice()?, "p")?,
        None => vehicle.inner.nominal_p(),
    };
    let e = match e {
        Some(e) => Some(raw_fixed::<NE>(e.as_slice()?, "e")?),
        None => None,
    };
    Ok(DynamicRun {
        p,
        e,
        t: t.as_slice()?.to_vec(),
        poses: raw_rows::<4>(poses, "poses")?,
        t_out: t_out.as_slice()?.to_vec(),
    })
}

/// `a` as `[f64; N]`, checked for length only (the core checks the values of each run).
fn raw_fixed<const N: usize>(a: &[f64], what: &str) -> PyResult<[f64; N]> {
    <[f64; N]>::try_from(a)
        .map_err(|_| input_err(format!("{what} must have {N} entries, got {}", a.len())))
}

type BatchItem<'py> = (String, Option<DynamicArrays<'py>>);

/// Many dynamic simulations at once on `workers` threads (None: all cores), the GIL released:
/// run i has times `t[i]`, poses `poses[i]` (n, 4), output times `t_out[i]`, stiffness set
/// `p[i]` (None: the vehicle's nominal one) and extensions `e[i]`; the lists have one entry per
/// run. Returns one `(status, arrays)` per run, in order: `("ok", (x, y, contact, events,
/// stats))` as `simulate_dynamic` returns them, or `(message, None)` for a run that failed
/// (bad arguments, no start equilibrium, integrator failure); the other runs are unaffected.
#[pyfunction]
#[pyo3(signature = (vehicle, t, poses, t_out, p, e, rtol=1e-5, atol=3e-9, h_max=1.0, workers=None))]
#[allow(clippy::too_many_arguments)]
fn simulate_dynamic_batch<'py>(
    py: Python<'py>,
    vehicle: &PyVehicle,
    t: Vec<PyReadonlyArray1<'py, f64>>,
    poses: Vec<PyReadonlyArray2<'py, f64>>,
    t_out: Vec<PyReadonlyArray1<'py, f64>>,
    p: Vec<Option<PyReadonlyArray1<'py, f64>>>,
    e: Vec<Option<PyReadonlyArray1<'py, f64>>>,
    rtol: f64,
    atol: f64,
    h_max: f64,
    workers: Option<usize>,
) -> PyResult<Vec<BatchItem<'py>>> {
    let k = t.len();
    if [poses.len(), t_out.len(), p.len(), e.len()] != [k; 4] {
        return Err(input_err(format!(
            "t, poses, t_out, p and e need one entry per run (got {}, {}, {}, {}, {})",
            k,
            poses.len(),
            t_out.len(),
            p.len(),
            e.len()
        )));
    }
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
    // Conversion errors (a wrong shape) fail their run only.
    let converted: Vec<Result<DynamicRun, String>> = (0..k)
        .map(|i| {
            batch_run(
                vehicle,
                &t[i],
                &poses[i],
                &t_out[i],
                p[i].as_ref(),
                e[i].as_ref(),
            )
            .map_err(|err| err.value(py).to_string())
        })
        .collect();
    let runs: Vec<DynamicRun> = converted.iter().filter_map(|r| r.clone().ok()).collect();
    let base = model_of(vehicle, None, None)?;
    let ladder = LadderLoad::from_vehicle(&vehicle.inner);
    let mut results =
        run_core_ok(py, || simulate_batch(&base, &ladder, &runs, &opts, workers))?.into_iter();
    let mut out = Vec::with_capacity(k);
    for c in converted {
        match c {
            Err(msg) => out.push((msg, None)),
            Ok(_) => match results.next() {
                Some(Ok(res)) => out.push(("ok".to_string(), Some(arrays_of(py, &res)?))),
                Some(Err(err)) => out.push((err.to_string(), None)),
                None => out.push(("internal error: a run without a result".to_string(), None)),
            },
        }
    }
    Ok(out)
}

/// Adds this module's functions to `ladder_fast._core`.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(simulate_dynamic, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_dynamic_batch, m)?)?;
    Ok(())
}
