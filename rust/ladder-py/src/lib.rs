//! pyo3 bindings of ladder-core: convert inputs, call the core once with the GIL released,
//! convert outputs. No model logic lives here.

use ladder_core::batch::panic_message;
use ladder_core::batch::{static_path_batch_joints, with_workers};
use ladder_core::load::{LadderLoad, Pose, PoseHistory};
use ladder_core::model::{Model, VecQ, VecX};
use ladder_core::simulate::{simulate, DynamicOptions, LoadSource};
use ladder_core::statics::{output_sensitivity, static_path as core_static_path, StaticOptions};
use ladder_core::{time_axis, LadderError, Vehicle};
use ladder_eom::{NE, NP, NQ, NY};
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::panic::AssertUnwindSafe;
use std::sync::{Condvar, Mutex};

mod error;
pub(crate) use error::{input_err, to_py};

/// How often the calling thread looks for a pending signal (Ctrl-C) while the core works.
const SIGNAL_POLL: std::time::Duration = std::time::Duration::from_millis(40);

/// Stack of the worker thread: the integrator keeps a few 26 x 26 (30 x 30) matrices per frame.
const WORKER_STACK: usize = 64 << 20;

/// Every call into the core goes through here. `f` runs with the GIL released on a worker
/// thread while the calling thread waits in slices of SIGNAL_POLL and runs Python's signal
/// handlers in between (they run only on the main thread). A handler's exception (Ctrl-C:
/// KeyboardInterrupt) asks the core to stop (`ladder_core::interrupt`, polled at every step or
/// sample), waits for it and is then raised. A panic in the core (a bug) becomes a
/// SimulationError with its message, core errors their Python classes (`error::to_py`).
pub(crate) fn run_core<T: Send>(
    py: Python<'_>,
    f: impl FnOnce() -> Result<T, LadderError> + Send,
) -> PyResult<T> {
    let done = (Mutex::new(false), Condvar::new());
    let outcome = std::thread::scope(|scope| {
        let worker = std::thread::Builder::new()
            .name("ladder-core".into())
            .stack_size(WORKER_STACK)
            .spawn_scoped(scope, || {
                let r = std::panic::catch_unwind(AssertUnwindSafe(f));
                *done.0.lock().unwrap_or_else(|p| p.into_inner()) = true;
                done.1.notify_all();
                r
            });
        let worker = match worker {
            Ok(w) => w,
            Err(e) => {
                return Err(to_py(LadderError::Internal {
                    msg: format!("cannot start the core's thread: {e}"),
                }))
            }
        };
        let mut signal: Option<PyErr> = None;
        loop {
            let finished = py.detach(|| {
                let guard = done.0.lock().unwrap_or_else(|p| p.into_inner());
                let (guard, _) = done
                    .1
                    .wait_timeout_while(guard, SIGNAL_POLL, |d| !*d)
                    .unwrap_or_else(|p| p.into_inner());
                *guard
            });
            if finished {
                break;
            }
            if signal.is_none() {
                if let Err(e) = py.check_signals() {
                    ladder_core::interrupt::request();
                    signal = Some(e);
                }
            }
        }
        let joined = worker.join();
        if let Some(e) = signal {
            ladder_core::interrupt::clear();
            return Err(e);
        }
        Ok(joined)
    })?;
    match outcome {
        Ok(Ok(Ok(v))) => Ok(v),
        Ok(Ok(Err(e))) => Err(to_py(e)),
        Ok(Err(panic)) | Err(panic) => Err(to_py(LadderError::Internal {
            msg: format!(
                "internal error in the core (a bug, please report it): {}",
                panic_message(&*panic)
            ),
        })),
    }
}

/// `run_core` for a core function that cannot fail.
pub(crate) fn run_core_ok<T: Send>(py: Python<'_>, f: impl FnOnce() -> T + Send) -> PyResult<T> {
    run_core(py, || Ok(f()))
}

/// A vehicle file, parsed and validated by the core.
#[pyclass(name = "Vehicle", module = "ladder_fast._core", frozen)]
pub(crate) struct PyVehicle {
    pub(crate) inner: Vehicle,
}

#[pymethods]
impl PyVehicle {
    /// Parse and validate a vehicle TOML file.
    #[staticmethod]
    fn from_path(py: Python<'_>, path: std::path::PathBuf) -> PyResult<Self> {
        Ok(PyVehicle {
            inner: run_core(py, || Vehicle::from_path(&path))?,
        })
    }

    /// Parse and validate vehicle TOML text; `source` names it in error messages.
    #[staticmethod]
    fn from_toml_str(py: Python<'_>, text: &str, source: &str) -> PyResult<Self> {
        Ok(PyVehicle {
            inner: run_core(py, || Vehicle::from_toml_str(text, source))?,
        })
    }

    #[getter]
    fn name(&self) -> String {
        self.inner.name.clone()
    }

    #[getter]
    fn description(&self) -> String {
        self.inner.description.clone()
    }

    #[getter]
    fn source(&self) -> String {
        self.inner.source.clone()
    }

    /// Nominal stiffness p (10) of the file, in the order of PARAM_NAMES.
    #[getter]
    fn nominal_p<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner.nominal_p().to_vec().into_pyarray(py)
    }

    /// The `[ladder]` section (angles in rad).
    #[getter]
    fn ladder<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let l = &self.inner.ladder;
        let d = PyDict::new(py);
        for (k, v) in [
            ("mass", l.mass),
            ("com_at_min", l.com_at_min),
            ("com_per_length", l.com_per_length),
            ("cage_mass", l.cage_mass),
            ("pivot_offset", l.pivot_offset),
            ("length_min", l.length_min),
            ("length_max", l.length_max),
            ("elevation_min", l.elevation_min),
            ("elevation_max", l.elevation_max),
            ("mode_freq_ref", l.mode_freq_ref),
            ("mode_length_ref", l.mode_length_ref),
            ("mode_freq_exponent", l.mode_freq_exponent),
            ("mode_damping_ratio", l.mode_damping_ratio),
            ("mode_mass", l.mode_mass),
            ("elevation_rate_max", l.elevation_rate_max),
            ("elevation_time_constant", l.elevation_time_constant),
        ] {
            d.set_item(k, v)?;
        }
        Ok(d)
    }

    /// The `[sensors]` section.
    #[getter]
    fn sensors<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = &self.inner.sensors;
        let d = PyDict::new(py);
        for (k, v) in [
            ("scale_resolution_kg", s.scale_resolution_kg),
            ("scale_period", s.scale_period),
            ("scale_noise", s.scale_noise),
            ("plate_weight", s.plate_weight),
            ("incl_resolution", s.incl_resolution),
            ("incl_period", s.incl_period),
            ("incl_noise", s.incl_noise),
            ("strain_per_deflection", s.strain_per_deflection),
        ] {
            d.set_item(k, v)?;
        }
        Ok(d)
    }

    /// The `[damping]` section.
    #[getter]
    fn damping<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = &self.inner.damping;
        let d = PyDict::new(py);
        for (k, v) in [
            ("dL", s.d_l),
            ("dG", s.d_g),
            ("dWR", s.d_wr),
            ("dWF", s.d_wf),
        ] {
            d.set_item(k, v)?;
        }
        Ok(d)
    }

    /// Contact points at q = 0 in the ground frame: (8, 3), outriggers RR RL FR FL then wheels.
    fn contact_points<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let pts = ladder_core::model::contact_points(&self.inner.vehicle_data());
        let mut a = Array2::<f64>::zeros((8, 3));
        for (i, p) in pts.iter().enumerate() {
            for k in 0..3 {
                a[[i, k]] = p[k];
            }
        }
        a.into_pyarray(py)
    }

    fn __repr__(&self) -> String {
        format!(
            "Vehicle({:?} from {:?})",
            self.inner.name, self.inner.source
        )
    }
}

pub(crate) fn fixed<const N: usize>(a: &[f64], what: &str) -> PyResult<[f64; N]> {
    if a.len() != N {
        return Err(input_err(format!(
            "{what} must have {N} entries, got {}",
            a.len()
        )));
    }
    if let Some(i) = a.iter().position(|x| !x.is_finite()) {
        return Err(input_err(format!("{what}[{i}] is not finite ({})", a[i])));
    }
    let mut out = [0.0; N];
    out.copy_from_slice(a);
    Ok(out)
}

pub(crate) fn rows<const N: usize>(
    a: &PyReadonlyArray2<f64>,
    what: &str,
) -> PyResult<Vec<[f64; N]>> {
    let v = a.as_array();
    if v.ncols() != N {
        return Err(input_err(format!(
            "{what} must have shape (n, {N}), got {:?}",
            v.shape()
        )));
    }
    v.rows()
        .into_iter()
        .enumerate()
        .map(|(i, r)| fixed::<N>(&r.to_vec(), &format!("{what} row {i}")))
        .collect()
}

/// Rows of an (n, N) array, checked for shape only: a batch checks each row on its own.
pub(crate) fn raw_rows<const N: usize>(
    a: &PyReadonlyArray2<f64>,
    what: &str,
) -> PyResult<Vec<[f64; N]>> {
    let v = a.as_array();
    if v.ncols() != N {
        return Err(input_err(format!(
            "{what} must have shape (n, {N}), got {:?}",
            v.shape()
        )));
    }
    Ok(v.rows()
        .into_iter()
        .map(|r| {
            let mut out = [0.0; N];
            for (o, x) in out.iter_mut().zip(r.iter()) {
                *o = *x;
            }
            out
        })
        .collect())
}

pub(crate) fn model_of(
    vehicle: &PyVehicle,
    p: Option<PyReadonlyArray1<f64>>,
    e: Option<PyReadonlyArray1<f64>>,
) -> PyResult<Model> {
    let p = match p {
        Some(p) => fixed::<NP>(p.as_slice()?, "p")?,
        None => vehicle.inner.nominal_p(),
    };
    ladder_core::model::check_stiffness(&p).map_err(to_py)?;
    let mut model = Model::new(&vehicle.inner.vehicle_data(), p);
    if let Some(e) = e {
        model = model.with_extensions(fixed::<NE>(e.as_slice()?, "e")?);
    }
    Ok(model)
}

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

type StaticArrays<'py> = (
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<bool>>,
);

/// Static equilibria along a path of loads (n, 3), warm-started: returns q (n, 13), y (n, 16),
/// contact (n, 4). `joints` (9,): joint friction and play (see `joints.rs`).
#[pyfunction]
#[pyo3(signature = (vehicle, loads, p=None, e=None, joints=None))]
fn static_path<'py>(
    py: Python<'py>,
    vehicle: &PyVehicle,
    loads: PyReadonlyArray2<'py, f64>,
    p: Option<PyReadonlyArray1<'py, f64>>,
    e: Option<PyReadonlyArray1<'py, f64>>,
    joints: Option<PyReadonlyArray1<'py, f64>>,
) -> PyResult<StaticArrays<'py>> {
    let loads = rows::<3>(&loads, "loads")?;
    let model = joints::with_joints(model_of(vehicle, p, e)?, joints)?;
    let path = run_core(py, || {
        core_static_path(&model, &loads, &StaticOptions::default())
    })?;
    let n = path.len();
    let mut q = Array2::<f64>::zeros((n, NQ));
    let mut y = Array2::<f64>::zeros((n, NY));
    let mut c = Array2::<bool>::from_elem((n, 4), false);
    for (i, eq) in path.iter().enumerate() {
        for k in 0..NQ {
            q[[i, k]] = eq.q[k];
        }
        for k in 0..NY {
            y[[i, k]] = eq.y[k];
        }
        for k in 0..4 {
            c[[i, k]] = eq.contact[k];
        }
    }
    Ok((q.into_pyarray(py), y.into_pyarray(py), c.into_pyarray(py)))
}

type BatchArrays<'py> = (
    Bound<'py, PyArray3<f64>>,
    Bound<'py, PyArray1<bool>>,
    Vec<String>,
);

/// Static paths of one load history (n, 3) for k stiffness sets (k, 10), in parallel:
/// returns y (k, n, 16) (NaN where a set failed), ok (k,), messages (k, "" where ok).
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
) -> PyResult<BatchArrays<'py>> {
    let loads = rows::<3>(&loads, "loads")?;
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
    Ok((y.into_pyarray(py), ok.into_pyarray(py), msgs))
}

type SensitivityArrays<'py> = (
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray3<f64>>,
    Bound<'py, PyArray3<f64>>,
    Bound<'py, PyArray2<bool>>,
);

/// Static path with output sensitivities: y (n, 16), dy/dp (n, 16, 10), dy/de (n, 16, 20),
/// contact (n, 4). Derivatives are total (through the equilibrium), flags held. With `joints`
/// (9,) through the slip history too (dy/dj: `static_path_joint_sensitivity`).
#[pyfunction]
#[pyo3(signature = (vehicle, loads, p=None, e=None, joints=None))]
fn static_path_sensitivity<'py>(
    py: Python<'py>,
    vehicle: &PyVehicle,
    loads: PyReadonlyArray2<'py, f64>,
    p: Option<PyReadonlyArray1<'py, f64>>,
    e: Option<PyReadonlyArray1<'py, f64>>,
    joints: Option<PyReadonlyArray1<'py, f64>>,
) -> PyResult<SensitivityArrays<'py>> {
    let loads = rows::<3>(&loads, "loads")?;
    let model = joints::with_joints(model_of(vehicle, p, e)?, joints)?;
    let result = run_core(py, || {
        if !model.joints.is_none() {
            let (path, sens) =
                ladder_core::joints::path_sensitivity(&model, &loads, &StaticOptions::default())?;
            let sens = sens
                .into_iter()
                .map(|s| ladder_core::statics::OutputSensitivity {
                    dy_dp: s.dy_dp,
                    dy_de: s.dy_de,
                })
                .collect();
            return Ok((path, sens));
        }
        let path = core_static_path(&model, &loads, &StaticOptions::default())?;
        let sens = path
            .iter()
            .zip(&loads)
            .map(|(eq, u)| output_sensitivity(&model, eq, u))
            .collect::<Result<Vec<_>, _>>()?;
        Ok((path, sens))
    })?;
    let (path, sens) = result;
    let n = path.len();
    let mut y = Array2::<f64>::zeros((n, NY));
    let mut dp = Array3::<f64>::zeros((n, NY, NP));
    let mut de = Array3::<f64>::zeros((n, NY, NE));
    let mut c = Array2::<bool>::from_elem((n, 4), false);
    for i in 0..n {
        for r in 0..NY {
            y[[i, r]] = path[i].y[r];
            for k in 0..NP {
                dp[[i, r, k]] = sens[i].dy_dp[(r, k)];
            }
            for k in 0..NE {
                de[[i, r, k]] = sens[i].dy_de[(r, k)];
            }
        }
        for k in 0..4 {
            c[[i, k]] = path[i].contact[k];
        }
    }
    Ok((
        y.into_pyarray(py),
        dp.into_pyarray(py),
        de.into_pyarray(py),
        c.into_pyarray(py),
    ))
}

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

/// Everything the model gives at one state: M, xdot, y, dy/dp, dxdot/dp, T, V (conformance).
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
) -> PyResult<Bound<'py, PyDict>> {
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
    let d = PyDict::new(py);
    let to2 = |rows: usize, cols: usize, f: &dyn Fn(usize, usize) -> f64| {
        Array2::from_shape_fn((rows, cols), |(r, c)| f(r, c))
    };
    d.set_item("M", to2(NQ, NQ, &|r, c| m[(r, c)]).into_pyarray(py))?;
    d.set_item("xdot", xdot.as_slice().to_vec().into_pyarray(py))?;
    d.set_item("y", y.as_slice().to_vec().into_pyarray(py))?;
    d.set_item("dy_dp", to2(NY, NP, &|r, c| dy_dp[(r, c)]).into_pyarray(py))?;
    d.set_item(
        "dxdot_dp",
        to2(26, NP, &|r, c| {
            if r < NQ {
                0.0
            } else {
                dqdd_dp[(r - NQ, c)]
            }
        })
        .into_pyarray(py),
    )?;
    d.set_item("T", t)?;
    d.set_item("V", v)?;
    Ok(d)
}

// Binding modules of the other features register their functions here (one line each).
mod dynamics;
mod joints;
mod liftoff;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    for name in error::CLASSES {
        m.add(name, error::class(py, name)?)?;
    }
    m.add("PARAM_NAMES", ladder_core::model::PARAM_NAMES.to_vec())?;
    m.add("Q_NAMES", ladder_core::model::Q_NAMES.to_vec())?;
    m.add("Y_NAMES", ladder_core::model::Y_NAMES.to_vec())?;
    m.add("NE", NE)?;
    m.add_class::<PyVehicle>()?;
    m.add_function(wrap_pyfunction!(pose_loads, m)?)?;
    m.add_function(wrap_pyfunction!(static_path, m)?)?;
    m.add_function(wrap_pyfunction!(static_path_batch_y, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate_state, m)?)?;
    m.add_function(wrap_pyfunction!(static_path_sensitivity, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_dynamic, m)?)?;
    dynamics::register(m)?;
    joints::register(m)?;
    liftoff::register(m)?;
    Ok(())
}
