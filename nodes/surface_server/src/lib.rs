//! The `surface_server` node over the `nerf` library: `node` answers a GetSurface request from a
//! loaded NeRF (no DDS), `main` wires it to `/surface/get_surface` and `/surface/contour`.
pub mod node;
