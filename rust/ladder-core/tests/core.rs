//! The integration tests of ladder-core in one test binary: one optimised build and link
//! instead of one per file (each links the large generated crate; this halves CI's compile).
//! Run one group with `cargo test --release -p ladder-core --test core GROUP::`.

mod conformance_states;
mod conformance_statics;
mod dynamic_batch;
mod dynamics;
mod integrator_accuracy;
mod integrator_benchmarks;
mod integrator_contact;
mod integrator_sweep;
mod jacobians;
mod joint_dynamics;
mod joints;
mod ladder_mode;
mod liftoff;
mod safety;
mod test_data;
