//! The one error type of the core: every variant carries what a user needs to fix the input.

use thiserror::Error;

/// Errors of ladder-core. Messages name the file and key, the time, or the quantity at fault.
#[derive(Debug, Error)]
pub enum LadderError {
    /// A vehicle file that cannot be read, parsed or validated; `key` is the TOML key path,
    /// e.g. `outrigger[2].mass` (array indices 0-based).
    #[error("{file}: {key} {msg}")]
    Vehicle {
        file: String,
        key: String,
        msg: String,
    },

    /// A file that cannot be read or is not valid syntax (TOML, JSON, CSV).
    #[error("{file}: {msg}")]
    File { file: String, msg: String },

    /// Bad input to a core function (wrong length, non-finite value, ...).
    #[error("invalid input: {msg}")]
    Input { msg: String },

    /// The integrator failed at time `t` (s).
    #[error("integrator failed at t = {t} s: {msg}")]
    Integrator { t: f64, msg: String },

    /// The static equilibrium solver failed.
    #[error("static equilibrium: {msg}")]
    Statics { msg: String },

    /// The caller asked the call to stop (Ctrl-C, see `interrupt`).
    #[error("interrupted")]
    Interrupted,
}

/// Result of the core.
pub type Result<T> = std::result::Result<T, LadderError>;
