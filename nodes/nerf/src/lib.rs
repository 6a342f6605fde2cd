//! The object's NeRF: posed renders of its visual mesh (`render`, `mesh`, `camera`, `dataset`), and
//! an Instant-NGP style NeRF with candle: multiresolution hash encoding, a tiny density MLP, a colour
//! MLP fed with the spherical-harmonics encoded view direction, an occupancy grid that skips empty
//! space, volume rendering (report eqs. (1)-(2)), MSE loss and Adam. Saved as safetensors plus a JSON
//! sidecar (config, frame mapping, training log).
//!
//! One module per responsibility: `ops` (candle custom ops: the hash encoding, the compositing),
//! `sh` (the view encoding), `fused` (one training step, forward and backward by hand), `model`
//! (the architecture, `ModelConfig`, and the network's forward passes), `grid` (the occupancy grid), `march` (rays, marching, rendering), `priors`
//! (silhouettes, hulls, photo-consistency), `loss` (the training loss, autograd and fused), `optim`
//! (Adam), `settings` (how a model is trained, `TrainConfig`, and the log a run keeps), `train`
//! (the loop), `persist` (the model directory), `surface` (the density slice at a world height and
//! its largest contour), `eval` (the slice against the mesh's exact cross-section), `figures`
//! (their PNGs) and `bench` (density and surface-query throughput). The types a caller needs are re-exported here.
//!
//! A model's architecture and its training settings are apart: training reads the settings and
//! computes each step's loss weights from them (the carving schedule included); it never edits the
//! model's configuration.
pub mod bench;
pub mod camera;
pub mod dataset;
mod error;
pub mod eval;
pub mod figures;
pub mod fused;
mod grid;
mod loss;
mod march;
pub mod mesh;
mod model;
pub mod ops;
mod optim;
mod persist;
mod priors;
pub mod render;
mod settings;
pub mod sh;
pub mod surface;
mod train;

pub use error::{Error, Result};
pub use march::{ray_aabb, Marched, Opaque};
pub use model::{ModelConfig, Nerf};
pub use persist::{NerfConfig, Sidecar, SIDECAR_FILE, WEIGHTS_FILE};
pub use priors::{silhouette_pixels, DepthHull, PhotoConsistency, VisualHull, EDGE_RADIUS};
pub use settings::{LogEntry, TrainConfig};
pub use train::{psnr, test_psnr, train, train_until};
