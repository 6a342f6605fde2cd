//! mppi's error type: what fails in resolving the node's settings and model, planning, and the
//! mppi node on DDS.
use crate::controller::{ModelError, PlanError};

/// Everything that can fail in mppi.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A bad setting or argument (no model to roll out through, an r_g that is not a radius).
    #[error("{0}")]
    Invalid(String),
    /// A ros2-client/rustdds call failed; the text holds what was done and its Debug value.
    #[error("{0}")]
    Dds(String),
    /// The model could not predict.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// MPPI could not plan.
    #[error(transparent)]
    Plan(#[from] PlanError),
    /// The in-process dynamics model could not be loaded.
    #[error(transparent)]
    Dynamics(#[from] dynamics::Error),
    /// The node's endpoints on DDS or its config file failed.
    #[error(transparent)]
    Graph(#[from] graph::Error),
}

/// `Result` with mppi's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
