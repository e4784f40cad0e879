//! Binding of slewing maneuvers: the maneuver history (both drives, both bending modes, the
//! slewing loads) and the chassis run under its one-way load.

use crate::dynamics::{chassis_of, drive_of, times_of};
use crate::results::{array2, ChassisRun, IntegratorStats};
use crate::{input_err, run_core, PyVehicle};
use ladder_core::ladder_mode::{ElevationCommand, LadderMode};
use ladder_core::slewing::{
    horizontal_frequency_hz, simulate_maneuver as core_simulate, HorizontalMode, ManeuverSpec,
    ManeuverState, SlewCommand, SlewLoad, SlewProfile,
};
use numpy::ndarray::Array1;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyUntypedArrayMethods};
use pyo3::prelude::*;

/// The ladder side of a maneuver, converted: the vertical mode and the elevation command
/// (`dynamics::drive_of`, as the ladder-mode bindings take them), the horizontal mode and the
/// slew command.
struct Maneuver {
    ladder: LadderMode,
    horizontal: HorizontalMode,
    elevation: ElevationCommand,
    slew: SlewCommand,
}

impl Maneuver {
    #[allow(clippy::too_many_arguments)]
    fn of(
        py: Python<'_>,
        vehicle: &PyVehicle,
        (theta0, length, payload): (f64, f64, f64),
        t_cmd: PyReadonlyArray1<'_, f64>,
        rate_cmd: PyReadonlyArray1<'_, f64>,
        slew_t: PyReadonlyArray1<'_, f64>,
        slew_rate: PyReadonlyArray1<'_, f64>,
        slew_accel: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<Self> {
        let (ladder, elevation) =
            drive_of(py, vehicle, theta0, length, payload, None, t_cmd, rate_cmd)?;
        let horizontal = run_core(py, || HorizontalMode::from_vehicle(&vehicle.inner, length))?;
        let (t, rate, accel) = (
            slew_t.as_slice()?.to_vec(),
            slew_rate.as_slice()?.to_vec(),
            slew_accel.as_slice()?.to_vec(),
        );
        let slew = run_core(py, || SlewCommand::new(t, rate, accel))?;
        Ok(Maneuver {
            ladder,
            horizontal,
            elevation,
            slew,
        })
    }

    /// The maneuver from rest at (alpha0, theta0) at t0.
    fn spec(&self, alpha0: f64, theta0: f64, t0: f64, with_modes: bool) -> ManeuverSpec<'_> {
        ManeuverSpec {
            ladder: &self.ladder,
            horizontal: self.horizontal,
            elevation: &self.elevation,
            slew: &self.slew,
            alpha0,
            theta0,
            t0,
            with_modes,
        }
    }
}

/// The ladder side of a maneuver at n times: elevation alpha (rad) and its rates, vertical tip
/// deflection eta (m) and its rate, swing angle theta (rad) and its rates, horizontal tip
/// deflection xi (m) and its rates, the slewing moments (N m: tangential_moment,
/// mode_moment, centrifugal_moment), u (n, 3) the whole load, kinks (s, where the slew
/// drive's acceleration jumps) and the horizontal mode's frequency (Hz).
#[pyclass(frozen, get_all, module = "ladder_fast._core")]
pub(crate) struct ManeuverHistory {
    alpha: Py<PyArray1<f64>>,
    alphadot: Py<PyArray1<f64>>,
    alphaddot: Py<PyArray1<f64>>,
    eta: Py<PyArray1<f64>>,
    etadot: Py<PyArray1<f64>>,
    theta: Py<PyArray1<f64>>,
    thetadot: Py<PyArray1<f64>>,
    thetaddot: Py<PyArray1<f64>>,
    xi: Py<PyArray1<f64>>,
    xidot: Py<PyArray1<f64>>,
    xiddot: Py<PyArray1<f64>>,
    tangential_moment: Py<PyArray1<f64>>,
    mode_moment: Py<PyArray1<f64>>,
    centrifugal_moment: Py<PyArray1<f64>>,
    u: Py<PyArray2<f64>>,
    kinks: Vec<f64>,
    horizontal_freq_hz: f64,
}

#[pymethods]
impl ManeuverHistory {
    fn __repr__(&self, py: Python<'_>) -> String {
        format!(
            "ManeuverHistory({} times, {} kinks, horizontal_freq_hz={})",
            self.alpha.bind(py).shape()[0],
            self.kinks.len(),
            self.horizontal_freq_hz
        )
    }
}

impl ManeuverHistory {
    /// The states, loads and slewing increments at the times `t` of `states`.
    fn new(
        py: Python<'_>,
        spec: &ManeuverSpec<'_>,
        t: &[f64],
        states: &[ManeuverState],
        profile: &SlewProfile,
    ) -> Self {
        let col = |f: &dyn Fn(&ManeuverState) -> f64| {
            Array1::from_iter(states.iter().map(f))
                .into_pyarray(py)
                .unbind()
        };
        let loads: Vec<_> = states
            .iter()
            .map(|s| spec.slew_load(s, s.thetaddot))
            .collect();
        let lcol = |f: &dyn Fn(&SlewLoad) -> f64| {
            Array1::from_iter(loads.iter().map(f))
                .into_pyarray(py)
                .unbind()
        };
        let u: Vec<[f64; 3]> = states.iter().map(|s| spec.load(s, s.thetaddot)).collect();
        let t_end = t.last().copied().unwrap_or(spec.t0);
        ManeuverHistory {
            alpha: col(&|s| s.alpha),
            alphadot: col(&|s| s.alphadot),
            alphaddot: col(&|s| s.alphaddot),
            eta: col(&|s| s.eta),
            etadot: col(&|s| s.etadot),
            theta: col(&|s| s.theta),
            thetadot: col(&|s| s.thetadot),
            thetaddot: col(&|s| s.thetaddot),
            xi: col(&|s| s.xi),
            xidot: col(&|s| s.xidot),
            xiddot: lcol(&|l| l.xiddot),
            tangential_moment: lcol(&|l| l.tangential),
            mode_moment: lcol(&|l| l.mode),
            centrifugal_moment: lcol(&|l| l.centrifugal),
            u: array2(py, 3, u.iter().map(|r| &r[..])),
            kinks: profile
                .kinks()
                .into_iter()
                .filter(|&k| k <= t_end)
                .collect(),
            horizontal_freq_hz: spec.horizontal.omega / (2.0 * std::f64::consts::PI),
        }
    }
}

/// A chassis run under a maneuver: `run` the ChassisRun at t_out, `history` the ladder side
/// at t_out (ManeuverHistory), `table_rows` the rows of the tabulated load.
#[pyclass(frozen, get_all, module = "ladder_fast._core")]
pub(crate) struct ManeuverRun {
    run: Py<ChassisRun>,
    history: Py<ManeuverHistory>,
    table_rows: usize,
}

#[pymethods]
impl ManeuverRun {
    fn __repr__(&self, py: Python<'_>) -> String {
        format!(
            "ManeuverRun({}, table_rows={})",
            self.run
                .bind(py)
                .repr()
                .map_or_else(|_| "?".into(), |r| r.to_string()),
            self.table_rows
        )
    }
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
/// slew_accel (rad/s^2), held), from rest at (alpha0, theta0). Returns a ManeuverHistory.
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
) -> PyResult<ManeuverHistory> {
    let maneuver = Maneuver::of(
        py,
        vehicle,
        (theta0, length, payload),
        t_cmd,
        rate_cmd,
        slew_t,
        slew_rate,
        slew_accel,
    )?;
    let t = times_of(t, "maneuver_history")?;
    let spec = maneuver.spec(alpha0, theta0, t0.unwrap_or(t[0]), with_modes);
    let (states, profile) = run_core(py, || spec.history(&t))?;
    Ok(ManeuverHistory::new(py, &spec, &t, &states, &profile))
}

/// The chassis under the maneuver's one-way load from the static equilibrium at rest at t0
/// (default t_out[0]): the load tabulated every table_dt s, at the elevation command's changes
/// and on both sides of each slew kink. Returns a ManeuverRun: the ChassisRun at t_out, the
/// ManeuverHistory at t_out and the number of table rows.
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
) -> PyResult<ManeuverRun> {
    let maneuver = Maneuver::of(
        py,
        vehicle,
        (theta0, length, payload),
        t_cmd,
        rate_cmd,
        slew_t,
        slew_rate,
        slew_accel,
    )?;
    let t_out = t_out.as_slice()?.to_vec();
    if t_out.is_empty() {
        return Err(input_err(
            "simulate_maneuver needs at least one output time",
        ));
    }
    // joint friction and play ride on the model (the one-way run carries their events)
    let (model, opts) = chassis_of(vehicle, p, e, joints, (rtol, atol, h_max))?;
    let spec = maneuver.spec(alpha0, theta0, t0.unwrap_or(t_out[0]), with_modes);
    let res = run_core(py, || core_simulate(&model, &spec, &t_out, table_dt, &opts))?;
    let r = &res.dynamic;
    let stats = IntegratorStats::new(&r.stats, r.joint_events.len());
    let profile = maneuver
        .slew
        .profile(spec.theta0, spec.t0, t_out[t_out.len() - 1]);
    let history = ManeuverHistory::new(py, &spec, &t_out, &res.states, &profile);
    Ok(ManeuverRun {
        run: Py::new(py, ChassisRun::of(py, r, stats)?)?,
        history: Py::new(py, history)?,
        table_rows: res.table_rows,
    })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<ManeuverHistory>()?;
    m.add_class::<ManeuverRun>()?;
    m.add_function(wrap_pyfunction!(horizontal_mode_frequency, m)?)?;
    m.add_function(wrap_pyfunction!(maneuver_history, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_maneuver, m)?)?;
    Ok(())
}
