//! The object's NeRF and its surface: posed renders of the visual mesh (`render`), Instant-NGP style
//! training with candle (`nerf`, `ops`), the density slice at push height and its largest contour
//! (`surface`), and the evaluation against the mesh's exact cross-section (`eval`).
pub mod camera;
pub mod dataset;
pub mod mesh;
pub mod nerf;
pub mod ops;
pub mod render;
pub mod eval;
pub mod fused;
pub mod surface;
pub mod node;
