//! The `surface_server` node over the `nerf` library: `node` answers a GetSurface request from a
//! loaded NeRF (no DDS), `server` puts it on `/surface/get_surface` and `/surface/contour`,
//! `query` is one query of a saved model without DDS (`nerfpush surface`), and `main` wires them.
mod error;
pub mod node;
pub mod query;
pub mod server;

pub use error::{Error, Result};
