//! What can go wrong in training and evaluation.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum LearnError {
    /// The request does not make sense (the message names the option).
    #[error("{0}")]
    Invalid(String),
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {msg}")]
    Checkpoint { path: PathBuf, msg: String },
    #[error(transparent)]
    Policy(#[from] halo_flight::policy::PolicyError),
    #[error(transparent)]
    Setup(#[from] halo_flight::software::SetupError),
    #[error(transparent)]
    Rta(#[from] halo_rta::RtaError),
    #[error(transparent)]
    Scenario(#[from] halo_world::scenario::ScenarioError),
    #[error("cannot encode a report: {0}")]
    Json(#[from] serde_json::Error),
    #[error("{0} panicked")]
    Panicked(&'static str),
}

impl LearnError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        LearnError::Io {
            path: path.into(),
            source,
        }
    }
}

/// `Err(Invalid(msg))` unless `ok`.
pub(crate) fn ensure(ok: bool, msg: impl FnOnce() -> String) -> Result<(), LearnError> {
    if ok {
        Ok(())
    } else {
        Err(LearnError::Invalid(msg()))
    }
}
