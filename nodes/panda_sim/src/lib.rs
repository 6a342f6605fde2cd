//! panda_sim: the Franka Panda and one object on a table. This crate owns the arm's kinematics
//! (forward kinematics from the URDF chain, damped-least-squares IK for the finger tip), the
//! rapier3d world (table, arm, object), quasi-static pushes, the world without DDS (`headless`:
//! one push from rest, a picture, the speed benchmark), what the `panda_sim` node
//! publishes (`node`, no DDS), and the node on DDS (`server`; its binary, `main.rs`, only parses
//! and runs it).
pub mod description;
mod error;
pub mod headless;
pub mod kinematics;
pub mod lump;
pub mod node;
pub mod push;
pub mod replay;
pub mod server;
pub mod snapshot;
pub mod tf;
pub mod world;

pub use error::{Error, Result};
pub use kinematics::{Chain, IkError, IkOptions, IkSolution};
pub use push::{Outcome, PushParams, PushReport, PushSpec};
pub use world::{World, WorldConfig};
