//! Binding of slewing maneuvers: the maneuver history (both drives, both bending modes, the
//! slewing loads) and the chassis run under its one-way load.

use crate::dynamics::{command_of, events_list, ladder_of, options, stats_dict};
use crate::{input_err, model_of, run_core, PyVehicle};
use ladder_core::slewing::{
    horizontal_frequency_hz, simulate_maneuver as core_simulate, HorizontalMode, ManeuverSpec,
    ManeuverState, SlewCommand, SlewProfile,
};
use ladder_eom::NY;
use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;

fn slew_of(
    py: Python<'_>,
    t: PyReadonlyArray1<'_, f64>,
    rate: PyReadonlyArray1<'_, f64>,
    accel: PyReadonlyArray1<'_, f64>,
) -> PyResult<SlewCommand> {
    let (t, rate, accel) = (
        t.as_slice()?.to_vec(),
        rate.as_slice()?.to_vec(),
        accel.as_slice()?.to_vec(),
    );
    run_core(py, || SlewCommand::new(t, rate, accel))
}

/// The states, loads and slewing increments at the times of `states` as a dict of arrays.
fn history_dict<'py>(
    py: Python<'py>,
    spec: &ManeuverSpec<'_>,
    t: &[f64],
    states: &[ManeuverState],
    profile: &SlewProfile,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let col = |f: &dyn Fn(&ManeuverState) -> f64| Array1::from_iter(states.iter().map(f));
    d.set_item("alpha", col(&|s| s.alpha).into_pyarray(py))?;
    d.set_item("alphadot", col(&|s| s.alphadot).into_pyarray(py))?;
    d.set_item("alphaddot", col(&|s| s.alphaddot).into_pyarray(py))?;
    d.set_item("eta", col(&|s| s.eta).into_pyarray(py))?;
    d.set_item("etadot", col(&|s| s.etadot).into_pyarray(py))?;
    d.set_item("theta", col(&|s| s.theta).into_pyarray(py))?;
    d.set_item("thetadot", col(&|s| s.thetadot).into_pyarray(py))?;
    d.set_item("thetaddot", col(&|s| s.thetaddot).into_pyarray(py))?;
    d.set_item("xi", col(&|s| s.xi).into_pyarray(py))?;
    d.set_item("xidot", col(&|s| s.xidot).into_pyarray(py))?;
    let loads: Vec<_> = states
        .iter()
        .map(|s| spec.slew_load(s, s.thetaddot))
        .collect();
    let lcol = |k: usize| {
        Array1::from_iter(loads.iter().map(|l| match k {
            0 => l.tangential,
            1 => l.mode,
            2 => l.centrifugal,
            _ => l.xiddot,
        }))
    };
    d.set_item("tangential_moment", lcol(0).into_pyarray(py))?;
    d.set_item("mode_moment", lcol(1).into_pyarray(py))?;
    d.set_item("centrifugal_moment", lcol(2).into_pyarray(py))?;
    d.set_item("xiddot", lcol(3).into_pyarray(py))?;
    let u = Array2::from_shape_fn((states.len(), 3), |(i, k)| {
        spec.load(&states[i], states[i].thetaddot)[k]
    });
    d.set_item("u", u.into_pyarray(py))?;
    let t_end = t.last().copied().unwrap_or(spec.t0);
    let kinks: Vec<f64> = profile
        .kinks()
        .into_iter()
        .filter(|&k| k <= t_end)
        .collect();
    d.set_item("kinks", kinks)?;
    d.set_item(
        "horizontal_freq_hz",
        spec.horizontal.omega / (2.0 * std::f64::consts::PI),
    )?;
    Ok(d)
}

/// First horizontal bending frequency (Hz) of the vehicle's ladder set at length L (m).
#[pyfunction]
fn horizontal_mode_frequency(vehicle: &PyVehicle, length: f64) -> PyResult<f64> {
    if !(length > 0.0 && length.is_finite()) {
        return Err(input_err(format!(
            "ladder length L = {length} m must be > 0"
        )));
    }
    Ok(horizontal_frequency_hz(&vehicle.inner, length))
}

/// The maneuver's ladder-side history at the sorted times t (>= t0, default t[0]): elevation
/// command (t_cmd, rate_cmd held) and slew command (slew_t, slew_rate (rad/s) reached with
/// slew_accel (rad/s^2), held), from rest at (alpha0, theta0). Returns a dict of arrays: alpha,
/// alphadot, alphaddot, eta, etadot, theta, thetadot, thetaddot, xi, xidot, xiddot,
/// tangential_moment, mode_moment, centrifugal_moment (N m), u (n, 3), kinks, horizontal_freq_hz.
#[pyfunction]
#[pyo3(signature = (vehicle, theta0, length, payload, t_cmd, rate_cmd, slew_t, slew_rate, slew_accel, alpha0, t, with_modes=true, t0=None))]
#[allow(clippy::too_many_arguments)]
fn maneuver_history<'py>(
    py: Python<'py>,
    vehicle: &PyVehicle,
    theta0: f64,
    length: f64,
    payload: f64,
    t_cmd: PyReadonlyArray1<'py, f64>,
    rate_cmd: PyReadonlyArray1<'py, f64>,
    slew_t: PyReadonlyArray1<'py, f64>,
    slew_rate: PyReadonlyArray1<'py, f64>,
    slew_accel: PyReadonlyArray1<'py, f64>,
    alpha0: f64,
    t: PyReadonlyArray1<'py, f64>,
    with_modes: bool,
    t0: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let ladder = ladder_of(py, vehicle, theta0, length, payload, None)?;
    let horizontal = run_core(py, || HorizontalMode::from_vehicle(&vehicle.inner, length))?;
    let elevation = command_of(py, t_cmd, rate_cmd)?;
    let slew = slew_of(py, slew_t, slew_rate, slew_accel)?;
    let t = t.as_slice()?.to_vec();
    if t.is_empty() {
        return Err(input_err("maneuver_history needs at least one time"));
    }
    let spec = ManeuverSpec {
        ladder: &ladder,
        horizontal,
        elevation: &elevation,
        slew: &slew,
        alpha0,
        theta0,
        t0: t0.unwrap_or(t[0]),
        with_modes,
    };
    let (states, profile) = run_core(py, || spec.history(&t))?;
    history_dict(py, &spec, &t, &states, &profile)
}

type ManeuverArrays<'py> = (
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<bool>>,
    Vec<(f64, usize, bool)>,
    Bound<'py, PyDict>,
    Bound<'py, PyDict>,
);

/// The chassis under the maneuver's one-way load from the static equilibrium at rest at t0
/// (default t_out[0]): the load tabulated every table_dt s, at the elevation command's changes
/// and on both sides of each slew kink. Returns x (m, 26), y (m, 16), contact (m, 4) at t_out,
/// events (t, outrigger, is_liftoff), integrator statistics (with `table_rows`) and the
/// history dict of `maneuver_history` at t_out.
#[pyfunction]
#[pyo3(signature = (vehicle, theta0, length, payload, t_cmd, rate_cmd, slew_t, slew_rate, slew_accel, alpha0, t_out, t0=None, p=None, e=None, rtol=1e-6, atol=1e-9, h_max=1.0, table_dt=0.002, with_modes=true, joints=None))]
#[allow(clippy::too_many_arguments)]
fn simulate_maneuver<'py>(
    py: Python<'py>,
    vehicle: &PyVehicle,
    theta0: f64,
    length: f64,
    payload: f64,
    t_cmd: PyReadonlyArray1<'py, f64>,
    rate_cmd: PyReadonlyArray1<'py, f64>,
    slew_t: PyReadonlyArray1<'py, f64>,
    slew_rate: PyReadonlyArray1<'py, f64>,
    slew_accel: PyReadonlyArray1<'py, f64>,
    alpha0: f64,
    t_out: PyReadonlyArray1<'py, f64>,
    t0: Option<f64>,
    p: Option<PyReadonlyArray1<'py, f64>>,
    e: Option<PyReadonlyArray1<'py, f64>>,
    rtol: f64,
    atol: f64,
    h_max: f64,
    table_dt: f64,
    with_modes: bool,
    joints: Option<PyReadonlyArray1<'py, f64>>,
) -> PyResult<ManeuverArrays<'py>> {
    let ladder = ladder_of(py, vehicle, theta0, length, payload, None)?;
    let horizontal = run_core(py, || HorizontalMode::from_vehicle(&vehicle.inner, length))?;
    let elevation = command_of(py, t_cmd, rate_cmd)?;
    let slew = slew_of(py, slew_t, slew_rate, slew_accel)?;
    let t_out = t_out.as_slice()?.to_vec();
    if t_out.is_empty() {
        return Err(input_err(
            "simulate_maneuver needs at least one output time",
        ));
    }
    // joint friction and play ride on the model (the one-way run carries their events)
    let model = crate::joints::with_joints(model_of(vehicle, p, e)?, joints)?;
    let opts = options(rtol, atol, h_max)?;
    let spec = ManeuverSpec {
        ladder: &ladder,
        horizontal,
        elevation: &elevation,
        slew: &slew,
        alpha0,
        theta0,
        t0: t0.unwrap_or(t_out[0]),
        with_modes,
    };
    let res = run_core(py, || core_simulate(&model, &spec, &t_out, table_dt, &opts))?;
    let r = &res.dynamic;
    let m = r.t.len();
    let x = Array2::from_shape_fn((m, 26), |(i, k)| r.x[i][k]);
    let y = Array2::from_shape_fn((m, NY), |(i, k)| r.y[i][k]);
    let c = Array2::from_shape_fn((m, 4), |(i, k)| r.contact[i][k]);
    let stats = stats_dict(py, &r.stats)?;
    stats.set_item("table_rows", res.table_rows)?;
    let profile = slew.profile(spec.theta0, spec.t0, t_out[t_out.len() - 1]);
    let hist = history_dict(py, &spec, &t_out, &res.states, &profile)?;
    Ok((
        x.into_pyarray(py),
        y.into_pyarray(py),
        c.into_pyarray(py),
        events_list(&r.events),
        stats,
        hist,
    ))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(horizontal_mode_frequency, m)?)?;
    m.add_function(wrap_pyfunction!(maneuver_history, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_maneuver, m)?)?;
    Ok(())
}
