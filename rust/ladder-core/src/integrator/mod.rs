//! Stiff Rosenbrock integrator (Rodas5P, Rodas4) with error control, dense output and contact events.
//!
//! Built for small fixed-size systems (the 26-state chassis) with an exact, cheap Jacobian: all
//! vectors and matrices are nalgebra fixed-size types, one LU of `I/(h gamma) - J` per step
//! attempt, the Jacobian is evaluated once per step start and reused on rejected attempts and
//! on the re-steps that locate events. Method and conventions follow Hairer & Wanner, *Solving
//! ODEs II*, sec. IV.7 (the "transformed" Rosenbrock form used by `rodas.f`); the tableaus are
//! the ones of OrdinaryDiffEq.jl (`rosenbrock_tableaus.jl`, Rodas5P of Steinebach, BIT 63:27,
//! 2023, and Hairer's Rodas4). Event location lives in [`events`].
//!
//! Files by job: `system` (the system trait, settings, results), `tableau` (the Rosenbrock
//! coefficients), `step` (one step attempt with its error estimate and dense output), `events`
//! (contact events on accepted steps), `driver` (step-size control, outputs, the loop).

mod driver;
pub mod events;
mod step;
mod system;
mod tableau;

pub use driver::{integrate, solve};
pub use system::{
    Crossing, Event, Method, OdeSystem, Options, Solution, State, Stats, Structure, Summary,
};
