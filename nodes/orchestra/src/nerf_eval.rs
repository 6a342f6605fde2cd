//! `nerfpush nerf eval`: a NeRF model against its object, the test views' PSNR and, at a world
//! height, the density slice's contour against the mesh's exact cross-section.
use crate::stages::object_mesh;
use crate::{Error, Result};
use candle_core::Device;
use nerf::{figures, surface, Nerf};
use serde::Serialize;
use std::path::PathBuf;
use std::time::Instant;
use surface_server::server::slice_height;

/// The object a model is of: `explicit`, or the one it was trained on.
pub fn model_object(model: &Nerf, explicit: Option<&str>) -> Option<String> {
    explicit
        .map(str::to_string)
        .or_else(|| model.frame.object.clone())
}

/// What to evaluate.
#[derive(Debug, Clone)]
pub struct NerfEvalConfig {
    pub model: PathBuf,
    /// The dataset; its test split gives the PSNR.
    pub dataset: PathBuf,
    /// World height of the slice (default: the object's slice_z_m).
    pub z: Option<f64>,
    pub tau: f64,
    pub res: u32,
    /// The object whose mesh gives the exact cross-section (default: the model's).
    pub object: Option<String>,
    pub data_dir: PathBuf,
    /// The slice figure, when asked for.
    pub png: Option<PathBuf>,
}

/// The evaluation (`--json`; keys in alphabetical order, as the command has always written them).
#[derive(Debug, Clone, Serialize)]
pub struct NerfEvalReport {
    pub exact_area_m2: f64,
    pub hausdorff_mm: f64,
    pub iou: f64,
    pub mesh_to_nerf_mm: f64,
    pub nerf_area_m2: f64,
    pub nerf_to_mesh_mm: f64,
    pub object: String,
    pub outer_hausdorff_mm: f64,
    pub outer_iou: f64,
    pub psnr_db: f64,
    pub psnr_views_db: Vec<f64>,
    pub render_seconds: f64,
    pub res: u32,
    pub steps: usize,
    pub tau: f64,
    pub test_views: usize,
    pub train_seconds: f64,
    pub worst_mesh_point_m: [f64; 2],
    pub worst_nerf_point_m: [f64; 2],
    pub worst_outer_point_m: [f64; 2],
    pub z_m: f64,
}

pub fn evaluate(c: &NerfEvalConfig) -> Result<NerfEvalReport> {
    let (model, sidecar) = Nerf::load(&c.model, &Device::Cpu)?;
    let test = nerf::dataset::Dataset::load(&c.dataset, "test")?;
    let t = Instant::now();
    let (psnr_db, views) = nerf::test_psnr(&model, &test)?;
    let render_seconds = t.elapsed().as_secs_f64();
    let z = slice_height(&model, &c.data_dir, c.z, c.object.as_deref())?;
    let (slice, s) = surface::query(&model, z, c.tau, c.res, 64)?;
    let name = model_object(&model, c.object.as_deref()).ok_or_else(|| {
        Error::Invalid(
            "the model names no object: give --object for the exact cross-section".to_string(),
        )
    })?;
    let (_, mesh) = object_mesh(&c.data_dir, &name)?;
    let object_z = model.frame.world_z_to_object(z);
    let m = nerf::eval::compare(&slice, c.tau, &s.loops, &mesh, object_z);
    if let Some(png) = &c.png {
        figures::eval_figure(&slice, c.tau, &s, &m, png)?;
    }
    Ok(NerfEvalReport {
        exact_area_m2: m.exact_area_m2,
        hausdorff_mm: m.hausdorff_mm,
        iou: m.iou,
        mesh_to_nerf_mm: m.mesh_to_nerf_mm,
        nerf_area_m2: m.nerf_area_m2,
        nerf_to_mesh_mm: m.nerf_to_mesh_mm,
        object: name,
        outer_hausdorff_mm: m.outer_hausdorff_mm,
        outer_iou: m.outer_iou,
        psnr_db,
        psnr_views_db: views,
        render_seconds,
        res: c.res,
        steps: sidecar.steps,
        tau: c.tau,
        test_views: test.images.len(),
        train_seconds: sidecar.train_seconds,
        worst_mesh_point_m: m.worst_mesh_point,
        worst_nerf_point_m: m.worst_nerf_point,
        worst_outer_point_m: m.worst_outer_point,
        z_m: z,
    })
}
