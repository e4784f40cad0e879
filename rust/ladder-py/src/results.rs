//! The result classes several features share: a contact event, the integrator's counters, a
//! chassis run (x, y, contact at the output times), a static path and its output sensitivities.
//! Each is frozen (its fields read-only) with numpy arrays for the per-sample data.

use ladder_core::integrator::Stats;
use ladder_core::model::{Contact, Model, VecY};
use ladder_core::simulate::{ContactEvent as CoreEvent, DynamicResult};
use ladder_core::statics::Equilibrium;
use ladder_eom::{NQ, NY};
use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyUntypedArrayMethods};
use pyo3::prelude::*;

/// Rows of `cols` values each (a state, an output vector, contact flags per sample) as an
/// (n, cols) numpy array.
pub(crate) fn array2<'a, T: numpy::Element + Copy + 'a>(
    py: Python<'_>,
    cols: usize,
    rows: impl ExactSizeIterator<Item = &'a [T]>,
) -> Py<PyArray2<T>> {
    let n = rows.len();
    let mut flat = Vec::with_capacity(n * cols);
    for r in rows {
        debug_assert_eq!(r.len(), cols);
        flat.extend_from_slice(r);
    }
    Array2::from_shape_vec((n, cols), flat)
        .expect("n * cols values")
        .into_pyarray(py)
        .unbind()
}

/// A matrix as an (R, C) numpy array.
pub(crate) fn dense<const R: usize, const C: usize>(
    py: Python<'_>,
    m: &nalgebra::SMatrix<f64, R, C>,
) -> Py<PyArray2<f64>> {
    Array2::from_shape_fn((R, C), |(r, c)| m[(r, c)])
        .into_pyarray(py)
        .unbind()
}

/// A vector as a numpy array.
pub(crate) fn vector(py: Python<'_>, v: &[f64]) -> Py<PyArray1<f64>> {
    v.to_vec().into_pyarray(py).unbind()
}

/// "(n, m)" of an array, for a `__repr__`.
pub(crate) fn shape_of<T: numpy::Element, D: numpy::ndarray::Dimension>(
    py: Python<'_>,
    a: &Py<numpy::PyArray<T, D>>,
) -> String {
    let dims: Vec<String> = a.bind(py).shape().iter().map(usize::to_string).collect();
    format!("({})", dims.join(", "))
}

/// An outrigger lifting off or touching down: time t (s), outrigger 0..3 (RR RL FR FL), liftoff
/// (true: contact lost, false: touch-down).
#[pyclass(frozen, get_all, module = "ladder_fast._core")]
pub(crate) struct ContactEvent {
    t: f64,
    outrigger: usize,
    liftoff: bool,
}

#[pymethods]
impl ContactEvent {
    fn __repr__(&self) -> String {
        let kind = if self.liftoff { "liftoff" } else { "touchdown" };
        format!(
            "ContactEvent(t={}, outrigger={}, {kind})",
            self.t, self.outrigger
        )
    }
}

/// The core's events as ContactEvent objects, in time order.
pub(crate) fn events_of(py: Python<'_>, events: &[CoreEvent]) -> PyResult<Vec<Py<ContactEvent>>> {
    events
        .iter()
        .map(|e| {
            Py::new(
                py,
                ContactEvent {
                    t: e.t,
                    outrigger: e.outrigger,
                    liftoff: e.liftoff,
                },
            )
        })
        .collect()
}

/// The counters of one integration: accepted and rejected steps, right-hand-side and Jacobian
/// evaluations, LU decompositions, located contact events and the steps spent locating them,
/// and the joint stick / slip / play events.
#[pyclass(frozen, get_all, module = "ladder_fast._core")]
pub(crate) struct IntegratorStats {
    steps: usize,
    rejected: usize,
    rhs_evals: usize,
    jac_evals: usize,
    lu_decomps: usize,
    events: usize,
    event_steps: usize,
    joint_events: usize,
}

impl IntegratorStats {
    pub(crate) fn new(s: &Stats, joint_events: usize) -> Self {
        IntegratorStats {
            steps: s.steps,
            rejected: s.rejected,
            rhs_evals: s.rhs_evals,
            jac_evals: s.jac_evals,
            lu_decomps: s.lu_decomps,
            events: s.events,
            event_steps: s.event_steps,
            joint_events,
        }
    }
}

#[pymethods]
impl IntegratorStats {
    fn __repr__(&self) -> String {
        format!(
            "IntegratorStats(steps={}, rejected={}, rhs_evals={}, jac_evals={}, lu_decomps={}, \
             events={}, event_steps={}, joint_events={})",
            self.steps,
            self.rejected,
            self.rhs_evals,
            self.jac_evals,
            self.lu_decomps,
            self.events,
            self.event_steps,
            self.joint_events
        )
    }
}

/// A dynamic run of the chassis at its m output times: x (m, 26) (q then qdot; (m, 30) with the
/// drive and the ladder mode: alpha, alphadot, eta, etadot), y (m, 16), contact (m, 4), the
/// contact events, the integrator's counters, and u (m, 3) the load where the run computes it
/// (the two-way ladder run), else None.
#[pyclass(frozen, get_all, module = "ladder_fast._core")]
pub(crate) struct ChassisRun {
    x: Py<PyArray2<f64>>,
    y: Py<PyArray2<f64>>,
    contact: Py<PyArray2<bool>>,
    events: Vec<Py<ContactEvent>>,
    stats: Py<IntegratorStats>,
    u: Option<Py<PyArray2<f64>>>,
}

impl ChassisRun {
    /// The run of the core's states x (each of `nx` values), outputs, contact flags and events.
    pub(crate) fn new(
        py: Python<'_>,
        (nx, x): (usize, Vec<&[f64]>),
        y: &[VecY],
        contact: &[Contact],
        events: &[CoreEvent],
        stats: IntegratorStats,
    ) -> PyResult<Self> {
        Ok(ChassisRun {
            x: array2(py, nx, x.into_iter()),
            y: array2(py, NY, y.iter().map(|r| r.as_slice())),
            contact: array2(py, 4, contact.iter().map(|c| &c[..])),
            events: events_of(py, events)?,
            stats: Py::new(py, stats)?,
            u: None,
        })
    }

    /// A chassis run (26 states) of the core, with these counters.
    pub(crate) fn of(py: Python<'_>, r: &DynamicResult, stats: IntegratorStats) -> PyResult<Self> {
        let x = r.x.iter().map(|x| x.as_slice()).collect();
        Self::new(py, (26, x), &r.y, &r.contact, &r.events, stats)
    }

    /// The run with the load u (m, 3) at its output times.
    pub(crate) fn with_load(mut self, py: Python<'_>, u: &[[f64; 3]]) -> Self {
        self.u = Some(array2(py, 3, u.iter().map(|r| &r[..])));
        self
    }
}

#[pymethods]
impl ChassisRun {
    fn __repr__(&self, py: Python<'_>) -> String {
        let s = self.stats.get();
        format!(
            "ChassisRun(x {}, {} events, {} steps)",
            shape_of(py, &self.x),
            self.events.len(),
            s.steps
        )
    }
}

/// Static equilibria along a path of n loads: q (n, 13), y (n, 16), contact (n, 4), slip (n, 4)
/// (rad, the friction elements' history after each load; 0 without joint effects) and
/// friction_torque (n, 4) (N m, the torque T each friction element carries, |T| <= Tf).
#[pyclass(frozen, get_all, module = "ladder_fast._core")]
pub(crate) struct StaticPath {
    pub(crate) q: Py<PyArray2<f64>>,
    pub(crate) y: Py<PyArray2<f64>>,
    pub(crate) contact: Py<PyArray2<bool>>,
    pub(crate) slip: Py<PyArray2<f64>>,
    pub(crate) friction_torque: Py<PyArray2<f64>>,
}

impl StaticPath {
    /// The path of `model`'s equilibria (the friction torques from its joint effects).
    pub(crate) fn new(py: Python<'_>, model: &Model, path: &[Equilibrium]) -> Self {
        let torque: Vec<[f64; 4]> = path
            .iter()
            .map(|eq| model.joints.friction_torques(&eq.q, &eq.slip))
            .collect();
        StaticPath {
            q: array2(py, NQ, path.iter().map(|eq| eq.q.as_slice())),
            y: array2(py, NY, path.iter().map(|eq| eq.y.as_slice())),
            contact: array2(py, 4, path.iter().map(|eq| &eq.contact[..])),
            slip: array2(py, 4, path.iter().map(|eq| &eq.slip[..])),
            friction_torque: array2(py, 4, torque.iter().map(|t| &t[..])),
        }
    }
}

#[pymethods]
impl StaticPath {
    fn __repr__(&self, py: Python<'_>) -> String {
        format!("StaticPath(q {})", shape_of(py, &self.q))
    }
}

/// A static path (n loads) with total output derivatives: y (n, 16), dy_dp (n, 16, 10), dy_de
/// (n, 16, NE), contact (n, 4); dy_dj (n, 16, 9) w.r.t. the joint array through the slip
/// history where it was asked for (`static_path_joint_sensitivity`), else None.
#[pyclass(frozen, get_all, module = "ladder_fast._core")]
pub(crate) struct PathSensitivity {
    pub(crate) y: Py<PyArray2<f64>>,
    pub(crate) dy_dp: Py<PyArray3<f64>>,
    pub(crate) dy_de: Py<PyArray3<f64>>,
    pub(crate) contact: Py<PyArray2<bool>>,
    pub(crate) dy_dj: Option<Py<PyArray3<f64>>>,
}

impl PathSensitivity {
    pub(crate) fn new(
        py: Python<'_>,
        path: &[Equilibrium],
        dy_dp: Array3<f64>,
        dy_de: Array3<f64>,
        dy_dj: Option<Array3<f64>>,
    ) -> Self {
        PathSensitivity {
            y: array2(py, NY, path.iter().map(|eq| eq.y.as_slice())),
            dy_dp: dy_dp.into_pyarray(py).unbind(),
            dy_de: dy_de.into_pyarray(py).unbind(),
            contact: array2(py, 4, path.iter().map(|eq| &eq.contact[..])),
            dy_dj: dy_dj.map(|a| a.into_pyarray(py).unbind()),
        }
    }
}

#[pymethods]
impl PathSensitivity {
    fn __repr__(&self, py: Python<'_>) -> String {
        format!(
            "PathSensitivity(dy_dp {}, dy_de {}, dy_dj {})",
            shape_of(py, &self.dy_dp),
            shape_of(py, &self.dy_de),
            self.dy_dj
                .as_ref()
                .map_or("None".to_string(), |a| shape_of(py, a))
        )
    }
}

/// Registers the shared result classes.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<ContactEvent>()?;
    m.add_class::<IntegratorStats>()?;
    m.add_class::<ChassisRun>()?;
    m.add_class::<StaticPath>()?;
    m.add_class::<PathSensitivity>()?;
    Ok(())
}
