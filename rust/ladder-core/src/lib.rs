//! Pure-Rust core of ladder_fast (no Python): vehicle files, model, integration, statics, batches.

pub mod batch;
pub mod error;
pub mod integrator;
pub mod interrupt;
pub mod joint_dynamics;
pub mod joint_laws;
pub mod joints;
pub mod ladder_mode;
pub mod liftoff;
pub mod linalg;
pub mod load;
pub mod modal;
pub mod model;
pub mod simulate;
pub mod slewing;
pub mod statics;
pub mod time_axis;
pub mod vehicle;

pub use error::LadderError;
/// The contact events of the integrator (`integrator::events`), by their old path.
pub use integrator::events;
pub use vehicle::Vehicle;
