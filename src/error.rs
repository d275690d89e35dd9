//! The crate's error type. The core never panics on user input: it returns these.

use thiserror::Error;

/// Everything that can go wrong in the core, named so that a user can fix it.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum GimbalError {
    /// A configuration value (parameter, spec, option) is invalid; `field` names it.
    #[error("invalid `{field}`: {reason}")]
    InvalidConfig {
        /// The offending field, e.g. `J_a` or `motor_yaw.R`.
        field: String,
        /// What is wrong with it.
        reason: String,
    },
    /// An input or a computed quantity is NaN or infinite.
    #[error("non-finite value in {what}")]
    NonFinite {
        /// Which input or quantity.
        what: String,
    },
    /// A linear system could not be solved (the configuration is degenerate).
    #[error("singular system: {what}")]
    Singular {
        /// Which system.
        what: String,
    },
    /// An input has the wrong shape or length.
    #[error("wrong shape for `{what}`: expected {expected}, got {got}")]
    Shape {
        /// Which input.
        what: String,
        /// The shape that was expected.
        expected: String,
        /// The shape that was given.
        got: String,
    },
    /// A step of env `env`, whose episode has ended, under DISABLED autoreset: the env must be
    /// reset first (a masked reset). Python: `InvalidConfigError` naming `reset_mask`; the
    /// server: `FAILED_PRECONDITION`, each in its own words.
    #[error("env {env} has ended: reset it before stepping it (autoreset_mode DISABLED)")]
    Ended {
        /// The env's index in its batch.
        env: usize,
    },
    /// A long computation was stopped by its caller (the Python bindings: Ctrl-C).
    #[error("interrupted")]
    Interrupted,
}

impl GimbalError {
    /// Shorthand for [`GimbalError::InvalidConfig`].
    pub fn config(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self::InvalidConfig {
            field: field.into(),
            reason: reason.into(),
        }
    }
    /// Shorthand for [`GimbalError::NonFinite`].
    pub fn non_finite(what: impl Into<String>) -> Self {
        Self::NonFinite { what: what.into() }
    }
}

/// The crate's result type.
pub type Result<T, E = GimbalError> = std::result::Result<T, E>;
