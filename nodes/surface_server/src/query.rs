//! `nerfpush surface`: one query of a saved NeRF, as the node answers it, without DDS.
use crate::Result;
use candle_core::Device;
use nerf::{figures, surface, Nerf};
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

/// The surface at one height, and how long the query took.
#[derive(Debug, Clone, Serialize)]
pub struct SurfaceReport {
    pub z_m: f64,
    pub tau: f64,
    pub resolution: u32,
    /// Resampled along the largest contour, counter-clockwise, object frame (m).
    pub points: Vec<[f64; 2]>,
    pub extents_m: [f64; 2],
    pub r_g: f64,
    pub components: usize,
    pub area_m2: f64,
    pub centroid_m: [f64; 2],
    pub elapsed_ms: f64,
}

/// The surface of the NeRF saved in `model` at `z` (the model's object's slice height, from the
/// assets in `data`, when `None`); with `png`, the report's Fig. 2 (the density slice with the
/// contour beside a rendering).
pub fn surface_of(
    model: &Path,
    data: &Path,
    z: Option<f64>,
    tau: f64,
    resolution: u32,
    points: u32,
    png: Option<&Path>,
) -> Result<SurfaceReport> {
    let (nerf, _) = Nerf::load(model, &Device::Cpu)?;
    let z = crate::server::slice_height(&nerf, data, z, None)?;
    let t = Instant::now();
    let (slice, s) = surface::query(&nerf, z, tau, resolution, points)?;
    let elapsed_ms = t.elapsed().as_secs_f64() * 1e3;
    if let Some(png) = png {
        figures::fig2(&nerf, &slice, &s, png)?;
    }
    Ok(SurfaceReport {
        z_m: z,
        tau,
        resolution,
        points: s.points,
        extents_m: s.extents_m,
        r_g: s.r_g,
        components: s.components,
        area_m2: s.area_m2,
        centroid_m: s.centroid_m,
        elapsed_ms,
    })
}
