//! pyo3 bindings of ladder-core: convert inputs, call the core once with the GIL released,
//! convert outputs. No model logic lives here.
//!
//! Files: `error` (core errors as the classes of `ladder_fast.errors`), `call` (the one path
//! into the core), `convert` (shared argument conversion), `vehicle` (the Vehicle class),
//! `results` (the result classes several features share: ChassisRun, ContactEvent,
//! IntegratorStats, StaticPath, PathSensitivity), and one file per feature, each registering
//! its functions and its own result classes: `statics`, `simulate`, `model`, `dynamics`,
//! `joints`, `liftoff`, `slewing`. Every result is a frozen class, never a tuple or a dict.

mod call;
mod convert;
mod dynamics;
mod error;
mod joints;
mod liftoff;
mod model;
mod results;
mod simulate;
mod slewing;
mod statics;
mod vehicle;

pub(crate) use call::{run_core, run_core_ok};
pub(crate) use convert::{fixed, model_of, path_loads, raw_rows, rows, stack_matrices};
pub(crate) use error::input_err;
pub(crate) use vehicle::PyVehicle;

use ladder_eom::NE;
use pyo3::prelude::*;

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
    m.add("CORNERS", ladder_core::model::CORNERS.to_vec())?;
    m.add("NE", NE)?;
    // The extension vector's fields (name, first index, length), as the generator emits them.
    m.add(
        "E_FIELDS",
        ladder_eom::generated::layout::e::FIELDS.to_vec(),
    )?;
    m.add_class::<PyVehicle>()?;
    results::register(m)?;
    statics::register(m)?;
    simulate::register(m)?;
    model::register(m)?;
    dynamics::register(m)?;
    joints::register(m)?;
    liftoff::register(m)?;
    slewing::register(m)?;
    Ok(())
}
