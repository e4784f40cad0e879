//! The one error type of the core: every variant carries what a user needs to fix the input.
//!
//! Variants are named by what went wrong; the binding maps each onto a class of
//! `ladder_fast.errors` (ladder-py `error.rs`, tested there). Several variants show their message
//! as is: the texts predate this enum and tests and users know them.

use thiserror::Error;

/// Errors of ladder-core. Messages name the file and key, the time, or the quantity at fault.
#[derive(Debug, Clone, PartialEq, Error)]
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

    /// An argument that fails its check (a stiffness set, an extension vector, a pose history,
    /// an array's shape); `msg` names the argument and is shown as is.
    #[error("{msg}")]
    Argument { msg: String },

    /// The integrator failed at time `t` (s).
    #[error("integrator failed at t = {t} s: {msg}")]
    Integrator { t: f64, msg: String },

    /// The static solver found no equilibrium (the vehicle tips, a singular support), or the
    /// sensitivity of one cannot be solved; `msg` names the load.
    #[error("{msg}")]
    NoEquilibrium { msg: String },

    /// A dynamic run or a linearisation has no static equilibrium to start from.
    #[error("static equilibrium: {msg}")]
    NoStartEquilibrium { msg: String },

    /// A matrix the computation must invert is singular; `what` names it.
    #[error("{what} is singular")]
    Singular { what: String },

    /// The caller asked the call to stop (Ctrl-C, see `interrupt`); `at` says where, if known.
    #[error("interrupted{}", at.as_ref().map_or(String::new(), |at| format!(" at {at}")))]
    Interrupted { at: Option<String> },

    /// The core itself failed: a panic (a bug) caught at a boundary, or no thread to run on;
    /// `msg` is the whole message.
    #[error("{msg}")]
    Internal { msg: String },
}

impl LadderError {
    /// The start of a dynamic run (or a linearisation) failed to find its static equilibrium.
    pub fn at_start(e: LadderError) -> LadderError {
        LadderError::NoStartEquilibrium { msg: e.to_string() }
    }
}

/// Result of the core.
pub type Result<T> = std::result::Result<T, LadderError>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_keep_their_texts() {
        let at = Some("load 3 of the path".to_string());
        assert_eq!(
            LadderError::Interrupted { at }.to_string(),
            "interrupted at load 3 of the path"
        );
        assert_eq!(
            LadderError::Interrupted { at: None }.to_string(),
            "interrupted"
        );
        let inner = LadderError::NoEquilibrium {
            msg: "load 0 of the path: x".into(),
        };
        assert_eq!(
            LadderError::at_start(inner).to_string(),
            "static equilibrium: load 0 of the path: x"
        );
        let what = "mass matrix".to_string();
        assert_eq!(
            LadderError::Singular { what }.to_string(),
            "mass matrix is singular"
        );
    }
}
