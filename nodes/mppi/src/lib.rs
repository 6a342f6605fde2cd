//! mppi: pushes the object to a goal pose with MPPI over the learned dynamics ([`controller`]),
//! the episode around it (goals checked, pushes counted, tolerances, the status and the action's
//! feedback and result: [`episode`]), and the graph path's model, `/dynamics/predict` as a
//! [`controller::Model`] ([`remote`]), the tuning as ROS parameters ([`tuning`]), and the node
//! on DDS ([`server`]; `main.rs` parses and runs it).
pub mod cli;
pub mod controller;
pub mod episode;
mod error;
pub mod remote;
pub mod server;
pub mod tuning;

pub use controller::{Model, ModelError, Mppi, MppiConfig, Plan, PlanError};
pub use episode::{Controller, EpisodeConfig, Output, Source};
pub use error::{Error, Result};
