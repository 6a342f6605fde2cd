//! action_sampler: the report's push actions on the object's NeRF contour (Sec. III-B). It owns
//! the random (phi, theta, l) of data collection and its trajectories ([`explore`]), the
//! grounding of an action into a push command and, if asked, its height per push ([`plan`]), the
//! check of the finger's descent against the NeRF's slices ([`descent`], beyond the report), the
//! node's logic ([`node`]), and the node on DDS ([`server`]; `main.rs` parses and runs it). It
//! knows the object only through surface_server: no mesh is read here.
pub mod cli;
pub mod descent;
mod error;
pub mod explore;
pub mod node;
pub mod plan;
pub mod server;

pub use descent::{DescentCheck, Overhang, Slice};
pub use error::{Error, Result};
pub use node::{Output, Sampler, SamplerConfig, TipVeto};
pub use plan::{plan, PlanParams, PlannedPush};
