//! Bindings of the dynamic-excitation features: ladder mode, tabulated-load runs, linearisation.

use crate::results::{array2, dense, vector, ChassisRun, IntegratorStats};
use crate::{fixed, input_err, joints, model_of, rows, run_core, PyVehicle};
use ladder_core::integrator::Stats;
use ladder_core::ladder_mode::{
    elevation_acceleration, ladder_history as core_history, mode_frequency_hz,
    simulate_ladder as core_simulate_ladder, tabulated_load, Coupling, ElevationCommand,
    LadderMode, NX_LADDER,
};
use ladder_core::modal::{
    free_response, linearise as core_linearise, linearise_ladder as core_linearise_ladder,
};
use ladder_core::model::{Model, VecX};
use ladder_core::simulate::simulate_load_table as core_table;
use ladder_core::simulate::{DynamicOptions, LoadSource};
use numpy::ndarray::Array1;
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods,
};
use pyo3::prelude::*;

/// The integrator options of a dynamic run, each tolerance and the step bound > 0.
pub(crate) fn options(rtol: f64, atol: f64, h_max: f64) -> PyResult<DynamicOptions> {
    if !(rtol > 0.0 && atol > 0.0 && h_max > 0.0) {
        return Err(input_err(format!(
            "rtol, atol and h_max must be > 0 (got {rtol}, {atol}, {h_max})"
        )));
    }
    Ok(DynamicOptions {
        rtol,
        atol,
        h_max,
        ..DynamicOptions::default()
    })
}

/// The model of a dynamic run (stiffness, extensions, joint effects) and its integrator
/// options: the conversion every chassis run shares.
pub(crate) fn chassis_of(
    vehicle: &PyVehicle,
    p: Option<PyReadonlyArray1<'_, f64>>,
    e: Option<PyReadonlyArray1<'_, f64>>,
    joints: Option<PyReadonlyArray1<'_, f64>>,
    (rtol, atol, h_max): (f64, f64, f64),
) -> PyResult<(Model, DynamicOptions)> {
    let model = joints::with_joints(model_of(vehicle, p, e)?, joints)?;
    Ok((model, options(rtol, atol, h_max)?))
}

/// The ladder mode at the pose (theta, L, payload; `freq_hz` replaces the file's frequency)
/// and the elevation command (t_cmd, rate_cmd): the drive every ladder-side binding takes.
#[allow(clippy::too_many_arguments)]
pub(crate) fn drive_of(
    py: Python<'_>,
    vehicle: &PyVehicle,
    theta: f64,
    length: f64,
    payload: f64,
    freq_hz: Option<f64>,
    t_cmd: PyReadonlyArray1<'_, f64>,
    rate_cmd: PyReadonlyArray1<'_, f64>,
) -> PyResult<(LadderMode, ElevationCommand)> {
    let mode = ladder_of(py, vehicle, theta, length, payload, freq_hz)?;
    Ok((mode, command_of(py, t_cmd, rate_cmd)?))
}

/// Times of a history, at least one: `what` names the function in the error.
pub(crate) fn times_of(t: PyReadonlyArray1<'_, f64>, what: &str) -> PyResult<Vec<f64>> {
    let t = t.as_slice()?.to_vec();
    if t.is_empty() {
        return Err(input_err(format!("{what} needs at least one time")));
    }
    Ok(t)
}

fn ladder_of(
    py: Python<'_>,
    vehicle: &PyVehicle,
    theta: f64,
    length: f64,
    payload: f64,
    freq_hz: Option<f64>,
) -> PyResult<LadderMode> {
    run_core(py, || {
        let m = LadderMode::from_vehicle(&vehicle.inner, theta, length, payload)?;
        match freq_hz {
            Some(f) => m.with_frequency(f),
            None => Ok(m),
        }
    })
}

fn command_of(
    py: Python<'_>,
    t_cmd: PyReadonlyArray1<'_, f64>,
    rate: PyReadonlyArray1<'_, f64>,
) -> PyResult<ElevationCommand> {
    let (t_cmd, rate) = (t_cmd.as_slice()?.to_vec(), rate.as_slice()?.to_vec());
    run_core(py, || ElevationCommand::new(t_cmd, rate))
}

/// The drive and the ladder mode at n times: alpha, alphadot, alphaddot (rad, rad/s, rad/s^2),
/// eta, etadot (m, m/s), a_perp (m/s^2, the tip's acceleration perpendicular to the ladder),
/// strain (um/m), u (n, 3) the load, freq_hz the mode's frequency, changes (s) the times the
/// elevation command changes.
#[pyclass(frozen, get_all, module = "ladder_fast._core")]
pub(crate) struct LadderHistory {
    alpha: Py<PyArray1<f64>>,
    alphadot: Py<PyArray1<f64>>,
    alphaddot: Py<PyArray1<f64>>,
    eta: Py<PyArray1<f64>>,
    etadot: Py<PyArray1<f64>>,
    a_perp: Py<PyArray1<f64>>,
    strain: Py<PyArray1<f64>>,
    u: Py<PyArray2<f64>>,
    freq_hz: f64,
    changes: Vec<f64>,
}

#[pymethods]
impl LadderHistory {
    fn __repr__(&self, py: Python<'_>) -> String {
        format!(
            "LadderHistory({} times, freq_hz={}, {} command changes)",
            self.alpha.bind(py).shape()[0],
            self.freq_hz,
            self.changes.len()
        )
    }
}

/// The chassis linearised at a static equilibrium: q (13), contact (4 bools), y (16), M,
/// K = -dr/dq, D = -dr/dqd (13 x 13 each), dr_du (13 x 3), dy_dq, dy_dqd (16 x 13).
#[pyclass(frozen, get_all, module = "ladder_fast._core")]
pub(crate) struct Linearisation {
    q: Py<PyArray1<f64>>,
    contact: Vec<bool>,
    y: Py<PyArray1<f64>>,
    #[pyo3(name = "M")]
    mass: Py<PyArray2<f64>>,
    #[pyo3(name = "K")]
    stiffness: Py<PyArray2<f64>>,
    #[pyo3(name = "D")]
    damping: Py<PyArray2<f64>>,
    dr_du: Py<PyArray2<f64>>,
    dy_dq: Py<PyArray2<f64>>,
    dy_dqd: Py<PyArray2<f64>>,
}

impl Linearisation {
    fn new(py: Python<'_>, lin: &ladder_core::modal::Linearisation) -> Self {
        Linearisation {
            q: vector(py, lin.q.as_slice()),
            contact: lin.contact.to_vec(),
            y: vector(py, lin.y.as_slice()),
            mass: dense(py, &lin.mass),
            stiffness: dense(py, &lin.stiffness),
            damping: dense(py, &lin.damping),
            dr_du: dense(py, &lin.input),
            dy_dq: dense(py, &lin.output_q),
            dy_dqd: dense(py, &lin.output_qd),
        }
    }
}

#[pymethods]
impl Linearisation {
    fn __repr__(&self) -> String {
        format!("Linearisation(contact={:?})", self.contact)
    }
}

/// The chassis with the elevation drive and the ladder mode linearised: `chassis` the
/// chassis' Linearisation, A (30 x 30), B (30,) for the elevation-rate command, C (17 x 30:
/// the 16 outputs and the strain gauge, um/m) over q, qd, alpha, alphadot, eta, etadot, and
/// freq_hz the mode's frequency.
#[pyclass(frozen, get_all, module = "ladder_fast._core")]
pub(crate) struct LadderLinearisation {
    chassis: Py<Linearisation>,
    #[pyo3(name = "A")]
    a: Py<PyArray2<f64>>,
    #[pyo3(name = "B")]
    b: Py<PyArray1<f64>>,
    #[pyo3(name = "C")]
    c: Py<PyArray2<f64>>,
    freq_hz: f64,
}

#[pymethods]
impl LadderLinearisation {
    fn __repr__(&self) -> String {
        format!(
            "LadderLinearisation(freq_hz={}, contact={:?})",
            self.freq_hz,
            self.chassis.get().contact
        )
    }
}

/// First vertical bending frequency (Hz) of the vehicle's ladder set at length L (m).
#[pyfunction]
fn ladder_mode_frequency(vehicle: &PyVehicle, length: f64) -> PyResult<f64> {
    if !(length > 0.0 && length.is_finite()) {
        return Err(input_err(format!(
            "ladder length L = {length} m must be > 0"
        )));
    }
    Ok(mode_frequency_hz(&vehicle.inner.ladder, length))
}

/// The ladder's coupling row J(alpha) over the 13 coordinates q: the tip's displacement
/// perpendicular to the ladder per unit of each coordinate (only z1, phi1, psi1 are non-zero).
#[pyfunction]
fn ladder_coupling_row<'py>(
    py: Python<'py>,
    vehicle: &PyVehicle,
    theta: f64,
    length: f64,
    payload: f64,
    alpha: f64,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let m = ladder_of(py, vehicle, theta, length, payload, None)?;
    Ok(m.coupling_vector(alpha)
        .as_slice()
        .to_vec()
        .into_pyarray(py))
}

/// Exact drive-and-mode history at the times t (sorted, >= t0; t0 defaults to t[0]) for the
/// elevation command (t_cmd, rate_cmd: each rate held from its time to the next), starting at
/// rest at alpha0. Returns a LadderHistory (u (n, 3): the static load at alpha plus the mode's
/// increments when with_mode).
/// `freq_hz` replaces the vehicle file's mode frequency at this length.
#[pyfunction]
#[pyo3(signature = (vehicle, theta, length, payload, t_cmd, rate_cmd, alpha0, t, with_mode=true, t0=None, freq_hz=None))]
#[allow(clippy::too_many_arguments)]
fn ladder_history<'py>(
    py: Python<'py>,
    vehicle: &PyVehicle,
    theta: f64,
    length: f64,
    payload: f64,
    t_cmd: PyReadonlyArray1<'py, f64>,
    rate_cmd: PyReadonlyArray1<'py, f64>,
    alpha0: f64,
    t: PyReadonlyArray1<'py, f64>,
    with_mode: bool,
    t0: Option<f64>,
    freq_hz: Option<f64>,
) -> PyResult<LadderHistory> {
    let (mode, cmd) = drive_of(
        py, vehicle, theta, length, payload, freq_hz, t_cmd, rate_cmd,
    )?;
    let t = times_of(t, "ladder_history")?;
    let t0 = t0.unwrap_or(t[0]);
    let states = run_core(py, || core_history(&mode, &cmd, alpha0, t0, &t, with_mode))?;
    let u = tabulated_load(&mode, &states, with_mode);
    let col = |k: usize| Array1::from_iter(states.iter().map(|z| z[k]));
    let alphaddot = states
        .iter()
        .zip(&t)
        .map(|(z, &ti)| elevation_acceleration(&mode, z[1], cmd.rate_at(ti)));
    let a_perp = states
        .iter()
        .map(|z| mode.perpendicular_acceleration(z[2], z[3]));
    let strain = states.iter().map(|z| mode.strain(z[2]));
    let array = |a: Array1<f64>| a.into_pyarray(py).unbind();
    Ok(LadderHistory {
        alpha: array(col(0)),
        alphadot: array(col(1)),
        alphaddot: array(Array1::from_iter(alphaddot)),
        eta: array(col(2)),
        etadot: array(col(3)),
        a_perp: array(Array1::from_iter(a_perp)),
        strain: array(Array1::from_iter(strain)),
        u: array2(py, 3, u.iter().map(|r| &r[..])),
        freq_hz: mode.frequency_hz(),
        changes: cmd.changes(),
    })
}

/// The chassis driven by a tabulated load (t (n,), load (n, 3), linear between rows) from the
/// static equilibrium at rest for load[0]; the integrator stops exactly at every time of
/// `tstops` (kinks of du/dt, e.g. elevation command changes). Returns the ChassisRun at t_out.
/// `t`: finite, strictly increasing, 2 to 1,000,000 rows over at most 10,000 s; `t_out`:
/// sorted, from t[0], as bounded (`ladder_core::time_axis`).
#[pyfunction]
#[pyo3(signature = (vehicle, t, load, t_out, tstops=None, p=None, e=None, rtol=1e-6, atol=1e-9, h_max=1.0, joints=None))]
#[allow(clippy::too_many_arguments)]
fn simulate_load_table<'py>(
    py: Python<'py>,
    vehicle: &PyVehicle,
    t: PyReadonlyArray1<'py, f64>,
    load: PyReadonlyArray2<'py, f64>,
    t_out: PyReadonlyArray1<'py, f64>,
    tstops: Option<PyReadonlyArray1<'py, f64>>,
    p: Option<PyReadonlyArray1<'py, f64>>,
    e: Option<PyReadonlyArray1<'py, f64>>,
    rtol: f64,
    atol: f64,
    h_max: f64,
    joints: Option<PyReadonlyArray1<'py, f64>>,
) -> PyResult<ChassisRun> {
    let t = t.as_slice()?.to_vec();
    let u = rows::<3>(&load, "load")?;
    if u.len() != t.len() {
        return Err(input_err(format!(
            "load has {} rows but t has {}",
            u.len(),
            t.len()
        )));
    }
    run_core(py, || {
        ladder_core::time_axis::check("t", &t, 2, ladder_core::time_axis::Order::Strict)
    })?;
    let t_out = t_out.as_slice()?.to_vec();
    let stops = match tstops {
        Some(s) => s.as_slice()?.to_vec(),
        None => Vec::new(),
    };
    let (model, opts) = chassis_of(vehicle, p, e, joints, (rtol, atol, h_max))?;
    let t0 = t[0];
    let source = LoadSource::Table { t, u };
    let res = run_core(py, || {
        core_table(&model, &source, t0, &t_out, &stops, &opts)
    })?;
    ChassisRun::of(
        py,
        &res,
        IntegratorStats::new(&res.stats, res.joint_events.len()),
    )
}

/// The chassis with the elevation drive and the ladder mode as extra states (30: q, qd, alpha,
/// alphadot, eta, etadot), from the static equilibrium at rest at (t0, alpha0); coupling
/// "none" (static load at the driven alpha), "one-way" or "two-way". Returns the ChassisRun at
/// t_out with x (m, 30) and the load u (m, 3).
/// `freq_hz` replaces the vehicle file's mode frequency at this length. `t_cmd` strictly
/// increasing, `t_out` sorted from t0; each finite, at most 1,000,000 times over at most
/// 10,000 s (`ladder_core::time_axis`).
#[pyfunction]
#[pyo3(signature = (vehicle, theta, length, payload, t_cmd, rate_cmd, alpha0, t_out, coupling="one-way", t0=None, p=None, e=None, rtol=1e-6, atol=1e-9, h_max=1.0, freq_hz=None, joints=None))]
#[allow(clippy::too_many_arguments)]
fn simulate_ladder<'py>(
    py: Python<'py>,
    vehicle: &PyVehicle,
    theta: f64,
    length: f64,
    payload: f64,
    t_cmd: PyReadonlyArray1<'py, f64>,
    rate_cmd: PyReadonlyArray1<'py, f64>,
    alpha0: f64,
    t_out: PyReadonlyArray1<'py, f64>,
    coupling: &str,
    t0: Option<f64>,
    p: Option<PyReadonlyArray1<'py, f64>>,
    e: Option<PyReadonlyArray1<'py, f64>>,
    rtol: f64,
    atol: f64,
    h_max: f64,
    freq_hz: Option<f64>,
    joints: Option<PyReadonlyArray1<'py, f64>>,
) -> PyResult<ChassisRun> {
    let (mode, cmd) = drive_of(
        py, vehicle, theta, length, payload, freq_hz, t_cmd, rate_cmd,
    )?;
    let coupling = run_core(py, || Coupling::parse(coupling))?;
    let t_out = t_out.as_slice()?.to_vec();
    run_core(py, || {
        ladder_core::time_axis::check("t_out", &t_out, 1, ladder_core::time_axis::Order::Sorted)
    })?;
    let t0 = t0.unwrap_or(t_out[0]);
    let (model, opts) = chassis_of(vehicle, p, e, joints, (rtol, atol, h_max))?;
    let res = run_core(py, || {
        core_simulate_ladder(&model, &mode, &cmd, alpha0, t0, &t_out, coupling, &opts)
    })?;
    let x = res.x.iter().map(|x| x.as_slice()).collect();
    let stats = IntegratorStats::new(&res.stats, res.joint_events.len());
    Ok(
        ChassisRun::new(py, (NX_LADDER, x), &res.y, &res.contact, &res.events, stats)?
            .with_load(py, &res.u),
    )
}

/// The chassis linearised at the static equilibrium of the load u = [Fz, Mx, My]: a
/// Linearisation.
#[pyfunction]
#[pyo3(signature = (vehicle, u, p=None, e=None))]
fn linearise<'py>(
    py: Python<'py>,
    vehicle: &PyVehicle,
    u: PyReadonlyArray1<'py, f64>,
    p: Option<PyReadonlyArray1<'py, f64>>,
    e: Option<PyReadonlyArray1<'py, f64>>,
) -> PyResult<Linearisation> {
    let u = fixed::<3>(u.as_slice()?, "u")?;
    let model = model_of(vehicle, p, e)?;
    let lin = run_core(py, || core_linearise(&model, &u))?;
    Ok(Linearisation::new(py, &lin))
}

/// The chassis with the elevation drive and the ladder mode linearised at the static
/// equilibrium of elevation alpha0 (rad) at rest: a LadderLinearisation. coupling "one-way" | "two-way"; `freq_hz`
/// replaces the vehicle file's mode frequency at this length.
#[pyfunction]
#[pyo3(signature = (vehicle, theta, length, payload, alpha0, coupling="one-way", p=None, e=None, freq_hz=None))]
#[allow(clippy::too_many_arguments)]
fn linearise_ladder<'py>(
    py: Python<'py>,
    vehicle: &PyVehicle,
    theta: f64,
    length: f64,
    payload: f64,
    alpha0: f64,
    coupling: &str,
    p: Option<PyReadonlyArray1<'py, f64>>,
    e: Option<PyReadonlyArray1<'py, f64>>,
    freq_hz: Option<f64>,
) -> PyResult<LadderLinearisation> {
    let coupling = run_core(py, || Coupling::parse(coupling))?;
    if coupling == Coupling::NoMode {
        return Err(input_err(
            "linearise_ladder: coupling must be \"one-way\" or \"two-way\"",
        ));
    }
    let mode = ladder_of(py, vehicle, theta, length, payload, freq_hz)?;
    let model = model_of(vehicle, p, e)?;
    let lin = run_core(py, || {
        core_linearise_ladder(&model, &mode, alpha0, coupling)
    })?;
    Ok(LadderLinearisation {
        chassis: Py::new(py, Linearisation::new(py, &lin.chassis))?,
        a: dense(py, &lin.a),
        b: vector(py, lin.b.as_slice()),
        c: dense(py, &lin.c),
        freq_hz: mode.frequency_hz(),
    })
}

/// Free response of the chassis from the state x0 (26: q, qd) under the constant load u
/// (e.g. an equilibrium displaced along a mode shape), with contact events; the starting flags
/// follow x0's plate gaps. Returns the ChassisRun at t_out (t_out[0] is the start; of the
/// counters only steps and rejected are kept).
#[pyfunction]
#[pyo3(signature = (vehicle, x0, u, t_out, p=None, e=None, rtol=1e-6, atol=1e-9, h_max=1.0))]
#[allow(clippy::too_many_arguments)]
fn simulate_free<'py>(
    py: Python<'py>,
    vehicle: &PyVehicle,
    x0: PyReadonlyArray1<'py, f64>,
    u: PyReadonlyArray1<'py, f64>,
    t_out: PyReadonlyArray1<'py, f64>,
    p: Option<PyReadonlyArray1<'py, f64>>,
    e: Option<PyReadonlyArray1<'py, f64>>,
    rtol: f64,
    atol: f64,
    h_max: f64,
) -> PyResult<ChassisRun> {
    let x0 = VecX::from_column_slice(&fixed::<26>(x0.as_slice()?, "x0")?);
    let u = fixed::<3>(u.as_slice()?, "u")?;
    let t_out = t_out.as_slice()?.to_vec();
    let model = model_of(vehicle, p, e)?;
    let opts = options(rtol, atol, h_max)?;
    let res = run_core(py, || free_response(&model, &x0, &u, &t_out, &opts))?;
    let stats = Stats {
        steps: res.steps,
        rejected: res.rejected,
        ..Stats::default()
    };
    ChassisRun::of(py, &res, IntegratorStats::new(&stats, 0))
}

/// Adds this module's functions to `ladder_fast._core`.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("NX_LADDER", NX_LADDER)?;
    m.add_class::<LadderHistory>()?;
    m.add_class::<Linearisation>()?;
    m.add_class::<LadderLinearisation>()?;
    m.add_function(wrap_pyfunction!(ladder_mode_frequency, m)?)?;
    m.add_function(wrap_pyfunction!(ladder_coupling_row, m)?)?;
    m.add_function(wrap_pyfunction!(ladder_history, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_load_table, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_ladder, m)?)?;
    m.add_function(wrap_pyfunction!(linearise, m)?)?;
    m.add_function(wrap_pyfunction!(linearise_ladder, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_free, m)?)?;
    Ok(())
}
