//! Core errors as Python exceptions: the one mapping of `LadderError` onto `ladder_fast.errors`.

use ladder_core::LadderError;
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyModule, PyType};

/// The classes of `ladder_fast.errors` the binding raises; `_core` exports them under these
/// names, so `except ladder_fast.errors.LadderError` catches every error of the core and the
/// exceptions pickle.
pub(crate) const CLASSES: [&str; 4] = [
    "VehicleError",
    "InputError",
    "SimulationError",
    "LadderError",
];

/// `ladder_fast.errors`, imported once.
static ERRORS: PyOnceLock<Py<PyModule>> = PyOnceLock::new();

/// The class `name` (one of CLASSES) of `ladder_fast.errors`.
pub(crate) fn class<'py>(py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyType>> {
    let module = ERRORS.get_or_try_init(py, || {
        Ok::<_, PyErr>(py.import("ladder_fast.errors")?.unbind())
    })?;
    Ok(module.bind(py).getattr(name)?.cast_into::<PyType>()?)
}

/// The class of `ladder_fast.errors` each core error is raised as: bad input an InputError
/// (a bad vehicle file its subclass VehicleError), a failed or stopped computation a
/// SimulationError. No wildcard: a new variant must be placed here.
pub(crate) fn class_name(e: &LadderError) -> &'static str {
    match e {
        LadderError::Vehicle { .. } | LadderError::File { .. } => "VehicleError",
        LadderError::Input { .. } | LadderError::Argument { .. } => "InputError",
        LadderError::Integrator { .. }
        | LadderError::NoEquilibrium { .. }
        | LadderError::NoStartEquilibrium { .. }
        | LadderError::Singular { .. }
        | LadderError::Interrupted { .. }
        | LadderError::Internal { .. } => "SimulationError",
    }
}

/// The one conversion point from core errors into Python exceptions (message unchanged).
pub(crate) fn to_py(e: LadderError) -> PyErr {
    let msg = e.to_string();
    Python::attach(|py| match class(py, class_name(&e)) {
        Ok(class) => PyErr::from_type(class, msg),
        Err(err) => err,
    })
}

/// A bad argument the binding finds while converting it (shape, length, finiteness).
pub(crate) fn input_err(msg: impl Into<String>) -> PyErr {
    to_py(LadderError::Argument { msg: msg.into() })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run_core;

    /// One error of each variant with the class it must raise.
    fn table() -> Vec<(LadderError, &'static str)> {
        let s = || "x".to_string();
        vec![
            (
                LadderError::Vehicle {
                    file: s(),
                    key: s(),
                    msg: s(),
                },
                "VehicleError",
            ),
            (
                LadderError::File {
                    file: s(),
                    msg: s(),
                },
                "VehicleError",
            ),
            (LadderError::Input { msg: s() }, "InputError"),
            (LadderError::Argument { msg: s() }, "InputError"),
            (
                LadderError::Integrator { t: 1.0, msg: s() },
                "SimulationError",
            ),
            (LadderError::NoEquilibrium { msg: s() }, "SimulationError"),
            (
                LadderError::NoStartEquilibrium { msg: s() },
                "SimulationError",
            ),
            (LadderError::Singular { what: s() }, "SimulationError"),
            (LadderError::Interrupted { at: None }, "SimulationError"),
            (LadderError::Internal { msg: s() }, "SimulationError"),
        ]
    }

    #[test]
    fn every_variant_has_its_class() {
        for (e, want) in table() {
            assert_eq!(class_name(&e), want, "{e:?}");
            assert!(CLASSES.contains(&want));
        }
    }

    /// Runs `f` in the test binary's embedded interpreter with the worktree's package first on
    /// sys.path (`import ladder_fast.errors` loads no native code).
    fn with_python<R>(f: impl FnOnce(Python<'_>) -> R) -> R {
        Python::initialize();
        Python::attach(|py| {
            let package = concat!(env!("CARGO_MANIFEST_DIR"), "/../../python");
            py.import("sys")
                .and_then(|sys| sys.getattr("path"))
                .and_then(|path| path.call_method1("insert", (0, package)))
                .expect("sys.path");
            f(py)
        })
    }

    /// "module.Class" of an exception.
    fn class_of(py: Python<'_>, e: &PyErr) -> String {
        let t = e.get_type(py);
        format!(
            "{}.{}",
            t.module().expect("module"),
            t.name().expect("name")
        )
    }

    #[test]
    fn core_errors_raise_the_classes_of_ladder_fast_errors() {
        with_python(|py| {
            for (e, want) in table() {
                let msg = e.to_string();
                let err = to_py(e);
                assert_eq!(class_of(py, &err), format!("ladder_fast.errors.{want}"));
                assert_eq!(err.value(py).to_string(), msg);
            }
            // InputError is a ValueError, SimulationError a RuntimeError, both LadderErrors.
            let builtins = py.import("builtins").expect("builtins");
            let base = class(py, "LadderError").expect("LadderError");
            for (name, parent) in [
                ("InputError", "ValueError"),
                ("SimulationError", "RuntimeError"),
            ] {
                let c = class(py, name).expect("class");
                let parent = builtins.getattr(parent).expect("parent");
                assert!(c.is_subclass(&parent).expect("issubclass"), "{name}");
                assert!(c.is_subclass(&base).expect("issubclass"), "{name}");
            }
        });
    }

    #[test]
    fn run_core_converts_errors_and_panics() {
        with_python(|py| {
            let ok = run_core(py, || Ok(41 + 1)).expect("ok");
            assert_eq!(ok, 42);
            let err = run_core(py, || -> Result<(), LadderError> {
                Err(LadderError::Input {
                    msg: "u is bad".into(),
                })
            })
            .unwrap_err();
            assert_eq!(class_of(py, &err), "ladder_fast.errors.InputError");
            assert_eq!(err.value(py).to_string(), "invalid input: u is bad");
            let err = run_core(py, || -> Result<(), LadderError> { panic!("a bug") }).unwrap_err();
            assert_eq!(class_of(py, &err), "ladder_fast.errors.SimulationError");
            assert_eq!(
                err.value(py).to_string(),
                "internal error in the core (a bug, please report it): a bug"
            );
        });
    }
}
