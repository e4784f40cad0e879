//! The vehicle class: a vehicle file parsed and validated by the core, and its sections.

use crate::run_core;
use ladder_core::Vehicle;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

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
            ("slew_rate_max", l.slew_rate_max),
            ("slew_ramp_time", l.slew_ramp_time),
            ("slew_emergency_ramp_time", l.slew_emergency_ramp_time),
            ("horizontal_mode_freq_ref", l.horizontal_mode_freq_ref),
            (
                "horizontal_mode_freq_exponent",
                l.horizontal_mode_freq_exponent,
            ),
            (
                "horizontal_mode_damping_ratio",
                l.horizontal_mode_damping_ratio,
            ),
            ("horizontal_mode_mass", l.horizontal_mode_mass),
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
