//! The plane, shared by every nerfpush node: SE(2) poses ([`Pose2`]), closed contours and their
//! measures ([`Contour`], [`polygon`]), oriented segments and their winding numbers
//! ([`segments`]), raster masks ([`grid`]), the report's SE(2) loss ([`loss`]), the push action
//! space with the (phi, theta, l) -> push mapping ([`action`]), the pusher seen from above
//! ([`pusher`]), and the object's body from its slices with the tip check ([`body`]).
//!
//! It depends on nalgebra alone (and, with the `msgs` feature, on the message crate for
//! conversions), so the sampler, the dynamics and MPPI use it without the simulator or the NeRF.
pub mod action;
pub mod body;
pub mod grid;
pub mod hull;
pub mod loss;
pub mod polygon;
pub mod pose;
pub mod pusher;
pub mod segments;

pub use action::{
    check_placement, ActionError, GroundedPush, PlacementError, PushAction, Workspace, ARM_REACH_M,
    CONTACT_WORKSPACE, MAX_PUSH_LENGTH_M, OBJECT_WORKSPACE, TABLE,
};
pub use body::{Body, BodyError, Slice, TipCheck};
pub use hull::convex_hull;
pub use loss::{se2_loss, se2_loss_mean};
pub use polygon::Contour;
pub use pose::{parse_numbers, wrap_angle, Pose2};
pub use pusher::{Pusher, PusherBox, PANDA_HAND};
