//! The object's NeRF and its surface: posed renders of the visual mesh (`render`), Instant-NGP style
//! training with candle (`nerf`, `ops`), the density slice at push height and its largest contour
//! (`surface`), the evaluation against the mesh's exact cross-section (`eval`), and the PNG figures
//! of both (`figures`).
pub mod camera;
pub mod dataset;
pub mod eval;
pub mod figures;
pub mod fused;
pub mod mesh;
pub mod nerf;
pub mod node;
pub mod ops;
pub mod render;
pub mod surface;
