//! mppi: pushes the object to a goal pose with MPPI over the learned dynamics ([`controller`]),
//! the episode around it (goals checked, pushes counted, tolerances, the status and the action's
//! feedback and result: [`episode`]), and the graph path's model, `/dynamics/predict` as a
//! [`controller::Model`] ([`remote`]), and the node on DDS ([`server`]; `main.rs` parses and
//! runs it).
pub mod cli;
pub mod controller;
pub mod episode;
pub mod remote;
pub mod server;

pub use controller::{Model, Mppi, MppiConfig, Plan};
pub use episode::{Controller, EpisodeConfig, Output, Source};
