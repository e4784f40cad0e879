//! Binding of the dynamic simulation of a logged pose history (or a tabulated load at its times),
//! one run or a batch of runs on all cores.

use crate::dynamics::options;
use crate::results::{ChassisRun, IntegratorStats};
use crate::{input_err, joints, model_of, raw_rows, rows, run_core, run_core_ok, PyVehicle};
use ladder_core::batch::{simulate_batch, DynamicRun};
use ladder_core::load::{LadderLoad, Pose, PoseHistory};
use ladder_core::simulate::LoadSource;
use ladder_core::simulate::{simulate, DynamicResult};
use ladder_core::time_axis;
use ladder_eom::{NE, NP};
use numpy::{PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::IntoPyObjectExt;

/// Dynamic simulation of a logged pose history (times t (n,), poses (n, 4)) from the static
/// equilibrium at t[0]: a ChassisRun at t_out (x (m, 26), y (m, 16), contact (m, 4), the
/// contact events, the counters with `joint_events`, the number of stick, slip and play events;
/// `joints`: the joint array, friction and play). `t`: finite, strictly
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
) -> PyResult<ChassisRun> {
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
    let opts = options(rtol, atol, h_max)?;
    let t0 = t[0];
    let res = run_core(py, || simulate(&model, &source, t0, &t_out, &opts))?;
    run_of(py, &res)
}

/// The ChassisRun of one dynamic result (see `simulate_dynamic`).
fn run_of(py: Python<'_>, res: &DynamicResult) -> PyResult<ChassisRun> {
    let stats = IntegratorStats::new(&res.stats, res.joint_events.len());
    ChassisRun::of(py, res, stats)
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

/// Many dynamic simulations at once on `workers` threads (None: all cores), the GIL released:
/// run i has times `t[i]`, poses `poses[i]` (n, 4), output times `t_out[i]`, stiffness set
/// `p[i]` (None: the vehicle's nominal one) and extensions `e[i]`; the lists have one entry per
/// run. Returns one entry per run, in order: its ChassisRun as `simulate_dynamic` returns it,
/// or the error message (str) of a run that failed (bad arguments, no start equilibrium,
/// integrator failure); the other runs are unaffected.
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
) -> PyResult<Vec<Py<PyAny>>> {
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
    let opts = options(rtol, atol, h_max)?;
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
        let item = match c {
            Err(msg) => msg.into_py_any(py)?,
            Ok(_) => match results.next() {
                Some(Ok(res)) => run_of(py, &res)?.into_py_any(py)?,
                Some(Err(err)) => err.to_string().into_py_any(py)?,
                None => "internal error: a run without a result".into_py_any(py)?,
            },
        };
        out.push(item);
    }
    Ok(out)
}

/// Adds this module's functions to `ladder_fast._core`.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(simulate_dynamic, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_dynamic_batch, m)?)?;
    Ok(())
}
