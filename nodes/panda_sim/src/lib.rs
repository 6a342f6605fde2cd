//! panda_sim: the Franka Panda and one object on a table. This crate owns the arm's kinematics
//! (forward kinematics from the URDF chain, damped-least-squares IK for the finger tip); the
//! rapier3d world, pushes and the node come next (issue: panda_sim).
pub mod kinematics;

pub use kinematics::{Chain, IkError, IkOptions, IkSolution};
