//! Bindings of the dynamic-excitation features: ladder mode, tabulated-load runs, linearisation.

use crate::{fixed, input_err, joints, model_of, rows, run_core, PyVehicle};
use ladder_core::integrator::Stats;
use ladder_core::ladder_mode::{
    elevation_acceleration, ladder_history as core_history, mode_frequency_hz,
    simulate_ladder as core_simulate_ladder, simulate_load_table as core_table, tabulated_load,
    Coupling, ElevationCommand, LadderMode, NX_LADDER,
};
use ladder_core::modal::{
    free_response, linearise as core_linearise, linearise_ladder as core_linearise_ladder,
};
use ladder_core::model::VecX;
use ladder_core::simulate::{ContactEvent, DynamicOptions, LoadSource};
use ladder_eom::{NQ, NY};
use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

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
        dense_error_control: false,
    })
}

pub(crate) fn stats_dict<'py>(py: Python<'py>, s: &Stats) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("steps", s.steps)?;
    d.set_item("rejected", s.rejected)?;
    d.set_item("rhs_evals", s.rhs_evals)?;
    d.set_item("jac_evals", s.jac_evals)?;
    d.set_item("lu_decomps", s.lu_decomps)?;
    d.set_item("events", s.events)?;
    d.set_item("event_steps", s.event_steps)?;
    Ok(d)
}

/// The counters with the number of joint stick / slip / play events added.
pub(crate) fn with_joint_events(d: Bound<'_, PyDict>, n: usize) -> PyResult<Bound<'_, PyDict>> {
    d.set_item("joint_events", n)?;
    Ok(d)
}

pub(crate) fn events_list(events: &[ContactEvent]) -> Vec<(f64, usize, bool)> {
    events
        .iter()
        .map(|e| (e.t, e.outrigger, e.liftoff))
        .collect()
}

pub(crate) fn ladder_of(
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

pub(crate) fn command_of(
    py: Python<'_>,
    t_cmd: PyReadonlyArray1<'_, f64>,
    rate: PyReadonlyArray1<'_, f64>,
) -> PyResult<ElevationCommand> {
    let (t_cmd, rate) = (t_cmd.as_slice()?.to_vec(), rate.as_slice()?.to_vec());
    run_core(py, || ElevationCommand::new(t_cmd, rate))
}

fn matrix<'py>(py: Python<'py>, m: &ladder_core::model::MatQ) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((NQ, NQ), |(r, c)| m[(r, c)]).into_pyarray(py)
}

fn dense<'py, const R: usize, const C: usize>(
    py: Python<'py>,
    m: &nalgebra::SMatrix<f64, R, C>,
) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((R, C), |(r, c)| m[(r, c)]).into_pyarray(py)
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
/// rest at alpha0. Returns a dict of arrays: alpha, alphadot, alphaddot, eta, etadot, a_perp,
/// strain (um/m), u (n, 3) (static load at alpha plus the mode's increments when with_mode).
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
) -> PyResult<Bound<'py, PyDict>> {
    let mode = ladder_of(py, vehicle, theta, length, payload, freq_hz)?;
    let cmd = command_of(py, t_cmd, rate_cmd)?;
    let t = t.as_slice()?.to_vec();
    if t.is_empty() {
        return Err(input_err("ladder_history needs at least one time"));
    }
    let t0 = t0.unwrap_or(t[0]);
    let states = run_core(py, || core_history(&mode, &cmd, alpha0, t0, &t, with_mode))?;
    let u = tabulated_load(&mode, &states, with_mode);
    let n = t.len();
    let col = |k: usize| Array1::from_iter(states.iter().map(|z| z[k]));
    let alphaddot = Array1::from_iter(
        states
            .iter()
            .zip(&t)
            .map(|(z, &ti)| elevation_acceleration(&mode, z[1], cmd.rate_at(ti))),
    );
    let a_perp = Array1::from_iter(
        states
            .iter()
            .map(|z| mode.perpendicular_acceleration(z[2], z[3])),
    );
    let strain = Array1::from_iter(states.iter().map(|z| mode.strain(z[2])));
    let mut ua = Array2::<f64>::zeros((n, 3));
    for (i, ui) in u.iter().enumerate() {
        for k in 0..3 {
            ua[[i, k]] = ui[k];
        }
    }
    let d = PyDict::new(py);
    d.set_item("alpha", col(0).into_pyarray(py))?;
    d.set_item("alphadot", col(1).into_pyarray(py))?;
    d.set_item("alphaddot", alphaddot.into_pyarray(py))?;
    d.set_item("eta", col(2).into_pyarray(py))?;
    d.set_item("etadot", col(3).into_pyarray(py))?;
    d.set_item("a_perp", a_perp.into_pyarray(py))?;
    d.set_item("strain", strain.into_pyarray(py))?;
    d.set_item("u", ua.into_pyarray(py))?;
    d.set_item("freq_hz", mode.frequency_hz())?;
    d.set_item("changes", cmd.changes())?;
    Ok(d)
}

type TableArrays<'py> = (
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<bool>>,
    Vec<(f64, usize, bool)>,
    Bound<'py, PyDict>,
);

/// The chassis driven by a tabulated load (t (n,), load (n, 3), linear between rows) from the
/// static equilibrium at rest for load[0]; the integrator stops exactly at every time of
/// `tstops` (kinks of du/dt, e.g. elevation command changes). Returns x (m, 26), y (m, 16),
/// contact (m, 4) at t_out, events (t, outrigger, is_liftoff) and integrator statistics.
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
) -> PyResult<TableArrays<'py>> {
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
    let model = joints::with_joints(model_of(vehicle, p, e)?, joints)?;
    let opts = options(rtol, atol, h_max)?;
    let t0 = t[0];
    let source = LoadSource::Table { t, u };
    let (res, stats) = run_core(py, || {
        core_table(&model, &source, t0, &t_out, &stops, &opts)
    })?;
    let m = res.t.len();
    let x = Array2::from_shape_fn((m, 26), |(i, k)| res.x[i][k]);
    let y = Array2::from_shape_fn((m, NY), |(i, k)| res.y[i][k]);
    let c = Array2::from_shape_fn((m, 4), |(i, k)| res.contact[i][k]);
    Ok((
        x.into_pyarray(py),
        y.into_pyarray(py),
        c.into_pyarray(py),
        events_list(&res.events),
        with_joint_events(stats_dict(py, &stats)?, res.joint_events.len())?,
    ))
}

type LadderArrays<'py> = (
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<bool>>,
    Bound<'py, PyArray2<f64>>,
    Vec<(f64, usize, bool)>,
    Bound<'py, PyDict>,
);

/// The chassis with the elevation drive and the ladder mode as extra states (30: q, qd, alpha,
/// alphadot, eta, etadot), from the static equilibrium at rest at (t0, alpha0); coupling
/// "none" (static load at the driven alpha), "one-way" or "two-way". Returns x (m, 30),
/// y (m, 16), contact (m, 4), u (m, 3) at t_out, events and integrator statistics.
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
) -> PyResult<LadderArrays<'py>> {
    let mode = ladder_of(py, vehicle, theta, length, payload, freq_hz)?;
    let cmd = command_of(py, t_cmd, rate_cmd)?;
    let coupling = run_core(py, || Coupling::parse(coupling))?;
    let t_out = t_out.as_slice()?.to_vec();
    run_core(py, || {
        ladder_core::time_axis::check("t_out", &t_out, 1, ladder_core::time_axis::Order::Sorted)
    })?;
    let t0 = t0.unwrap_or(t_out[0]);
    let model = joints::with_joints(model_of(vehicle, p, e)?, joints)?;
    let opts = options(rtol, atol, h_max)?;
    let res = run_core(py, || {
        core_simulate_ladder(&model, &mode, &cmd, alpha0, t0, &t_out, coupling, &opts)
    })?;
    let m = res.t.len();
    let x = Array2::from_shape_fn((m, NX_LADDER), |(i, k)| res.x[i][k]);
    let y = Array2::from_shape_fn((m, NY), |(i, k)| res.y[i][k]);
    let c = Array2::from_shape_fn((m, 4), |(i, k)| res.contact[i][k]);
    let u = Array2::from_shape_fn((m, 3), |(i, k)| res.u[i][k]);
    Ok((
        x.into_pyarray(py),
        y.into_pyarray(py),
        c.into_pyarray(py),
        u.into_pyarray(py),
        events_list(&res.events),
        with_joint_events(stats_dict(py, &res.stats)?, res.joint_events.len())?,
    ))
}

/// The chassis linearised at the static equilibrium of the load u = [Fz, Mx, My]: dict with
/// q (13), contact (4 bools), y (16), M, K = -dr/dq, D = -dr/dqd (13 x 13 each).
#[pyfunction]
#[pyo3(signature = (vehicle, u, p=None, e=None))]
fn linearise<'py>(
    py: Python<'py>,
    vehicle: &PyVehicle,
    u: PyReadonlyArray1<'py, f64>,
    p: Option<PyReadonlyArray1<'py, f64>>,
    e: Option<PyReadonlyArray1<'py, f64>>,
) -> PyResult<Bound<'py, PyDict>> {
    let u = fixed::<3>(u.as_slice()?, "u")?;
    let model = model_of(vehicle, p, e)?;
    let lin = run_core(py, || core_linearise(&model, &u))?;
    let d = PyDict::new(py);
    d.set_item("q", lin.q.as_slice().to_vec().into_pyarray(py))?;
    d.set_item("contact", lin.contact.to_vec())?;
    d.set_item("y", lin.y.as_slice().to_vec().into_pyarray(py))?;
    d.set_item("M", matrix(py, &lin.mass))?;
    d.set_item("K", matrix(py, &lin.stiffness))?;
    d.set_item("D", matrix(py, &lin.damping))?;
    d.set_item("dr_du", dense(py, &lin.input))?;
    d.set_item("dy_dq", dense(py, &lin.output_q))?;
    d.set_item("dy_dqd", dense(py, &lin.output_qd))?;
    Ok(d)
}

/// The chassis with the elevation drive and the ladder mode linearised at the static
/// equilibrium of elevation alpha0 (rad) at rest: dict with the chassis linearisation's keys
/// (q, contact, y, M, K, D, dr_du, dy_dq, dy_dqd) and A (30 x 30), B (30,) for the
/// elevation-rate command, C (17 x 30: the 16 outputs and the strain gauge, um/m), over the
/// states q, qd, alpha, alphadot, eta, etadot. coupling "one-way" | "two-way"; `freq_hz`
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
) -> PyResult<Bound<'py, PyDict>> {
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
    let c = &lin.chassis;
    let d = PyDict::new(py);
    d.set_item("q", c.q.as_slice().to_vec().into_pyarray(py))?;
    d.set_item("contact", c.contact.to_vec())?;
    d.set_item("y", c.y.as_slice().to_vec().into_pyarray(py))?;
    d.set_item("M", matrix(py, &c.mass))?;
    d.set_item("K", matrix(py, &c.stiffness))?;
    d.set_item("D", matrix(py, &c.damping))?;
    d.set_item("dr_du", dense(py, &c.input))?;
    d.set_item("dy_dq", dense(py, &c.output_q))?;
    d.set_item("dy_dqd", dense(py, &c.output_qd))?;
    d.set_item("A", dense(py, &lin.a))?;
    d.set_item("B", lin.b.as_slice().to_vec().into_pyarray(py))?;
    d.set_item("C", dense(py, &lin.c))?;
    d.set_item("freq_hz", mode.frequency_hz())?;
    Ok(d)
}

/// Free response of the chassis from the state x0 (26: q, qd) under the constant load u
/// (e.g. an equilibrium displaced along a mode shape), with contact events; the starting flags
/// follow x0's plate gaps. Returns x (m, 26), y (m, 16), contact (m, 4) at t_out (t_out[0] is
/// the start), events and integrator statistics.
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
) -> PyResult<TableArrays<'py>> {
    let x0 = VecX::from_column_slice(&fixed::<26>(x0.as_slice()?, "x0")?);
    let u = fixed::<3>(u.as_slice()?, "u")?;
    let t_out = t_out.as_slice()?.to_vec();
    let model = model_of(vehicle, p, e)?;
    let opts = options(rtol, atol, h_max)?;
    let res = run_core(py, || free_response(&model, &x0, &u, &t_out, &opts))?;
    let m = res.t.len();
    let x = Array2::from_shape_fn((m, 26), |(i, k)| res.x[i][k]);
    let y = Array2::from_shape_fn((m, NY), |(i, k)| res.y[i][k]);
    let c = Array2::from_shape_fn((m, 4), |(i, k)| res.contact[i][k]);
    let stats = Stats {
        steps: res.steps,
        rejected: res.rejected,
        ..Stats::default()
    };
    Ok((
        x.into_pyarray(py),
        y.into_pyarray(py),
        c.into_pyarray(py),
        events_list(&res.events),
        stats_dict(py, &stats)?,
    ))
}

/// Adds this module's functions to `ladder_fast._core`.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("NX_LADDER", NX_LADDER)?;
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
