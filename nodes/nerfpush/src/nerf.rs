//! `nerfpush nerf render|train|eval` and `nerfpush surface`: the object's NeRF and its surface.
use anyhow::Result;
use candle_core::Device;
use clap::{Args, Subcommand};
use nerf::render::RenderOptions;
use nerf::{ModelConfig, Nerf, TrainConfig};
use orchestra::nerf_eval::{self, NerfEvalConfig};
use orchestra::stages;
use std::path::{Path, PathBuf};

#[derive(Subcommand, Debug)]
pub enum NerfCommand {
    /// Render posed views of an object's visual mesh in the NeRF-synthetic (Blender) format.
    Render(RenderArgs),
    /// Train an Instant-NGP style NeRF on a transforms_*.json dataset.
    Train(TrainArgs),
    /// Test-view PSNR, and the slice's IoU and Hausdorff distance against the mesh's cross-section.
    Eval(EvalArgs),
}

#[derive(Args, Debug)]
pub struct RenderArgs {
    #[arg(long)]
    pub object: String,
    #[arg(long)]
    pub out: PathBuf,
    /// Training views (validation and test views are 10 and 20).
    #[arg(long, default_value_t = RenderOptions::default().train_views)]
    pub views: usize,
    /// Image width and height in pixels.
    #[arg(long, default_value_t = RenderOptions::default().size)]
    pub size: u32,
    #[arg(long)]
    pub data_dir: Option<PathBuf>,
}

#[derive(Args, Debug)]
pub struct TrainArgs {
    /// A directory with transforms_train.json (ours, or any NeRF-synthetic / instant-ngp dataset).
    #[arg(long)]
    pub data: PathBuf,
    /// Model directory to write (model.safetensors + model.json).
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long, default_value_t = TrainConfig::default().steps)]
    pub steps: usize,
    /// Stop training at this wall time (s).
    #[arg(long, default_value_t = TrainConfig::default().max_seconds)]
    pub max_seconds: f64,
    /// log2 of the hash table size per level.
    #[arg(long, default_value_t = ModelConfig::default().log2_table_size)]
    pub log2_table_size: u32,
    /// Finest hash-grid resolution (cells per side of the NeRF box); the 16 levels grow
    /// geometrically from 16 to it.
    #[arg(long, default_value_t = ModelConfig::default().max_resolution)]
    pub max_resolution: u32,
    /// Samples per step (after dropping those behind opaque surfaces).
    #[arg(long, default_value_t = TrainConfig::default().target_samples)]
    pub samples: usize,
    #[arg(long, default_value_t = TrainConfig::default().seed)]
    pub seed: u64,
    /// Added to sigma's logit at the start (sigma starts at e^bias everywhere).
    #[arg(long, default_value_t = ModelConfig::default().density_bias, allow_hyphen_values = true)]
    pub density_bias: f32,
    /// Weight of the solid-object prior (0: off).
    #[arg(long, default_value_t = TrainConfig::default().solid_prior_weight)]
    pub solid_prior: f64,
    /// Weight of the penalty on thin density in front of surfaces (0: off).
    #[arg(long, default_value_t = TrainConfig::default().haze_weight)]
    pub haze_weight: f64,
    /// Weight of the L1 loss between each ray's opacity and its pixel's alpha (0: off).
    #[arg(long, default_value_t = TrainConfig::default().alpha_weight)]
    pub alpha_weight: f64,
    /// Weight of the multi-view photo-consistency cost along object pixels' rays (0: off).
    #[arg(long, default_value_t = TrainConfig::default().photo_weight)]
    pub photo_weight: f64,
    /// Share of the run before the alpha loss and the solid prior start (0: from the start).
    #[arg(long, default_value_t = TrainConfig::default().carve_fraction)]
    pub carve_fraction: f64,
    /// Share of rays drawn from pixels near the images' silhouettes (0: uniform over pixels).
    #[arg(long, default_value_t = TrainConfig::default().edge_fraction)]
    pub edge_fraction: f64,
    /// Depth (NeRF units) of the solid prior's second, random-depth point inside the visual hull (0: off;
    /// with --carve-fraction > 0 that point is drawn anywhere in the space the NeRF hides from every view).
    #[arg(long, default_value_t = TrainConfig::default().solid_prior_max_depth)]
    pub solid_depth: f32,
    /// Decay the learning rate on the wall-time budget too.
    #[arg(long)]
    pub time_schedule: bool,
    /// Keep the occupied space that is not connected to the object (by default it is cleared after
    /// training: right for one rigid object, not for a scene of several).
    #[arg(long)]
    pub keep_floaters: bool,
    #[arg(long)]
    pub json: bool,
}

#[derive(Args, Debug)]
pub struct EvalArgs {
    #[arg(long)]
    pub model: PathBuf,
    /// The dataset; its test split gives the PSNR.
    #[arg(long)]
    pub data: PathBuf,
    /// World height of the slice (default: the object's slice_z_m).
    #[arg(long)]
    pub z: Option<f64>,
    #[arg(long, default_value_t = 1.0)]
    pub tau: f64,
    #[arg(long, default_value_t = 256)]
    pub res: u32,
    /// The object whose mesh gives the exact cross-section (default: the one the model was trained on).
    #[arg(long)]
    pub object: Option<String>,
    #[arg(long)]
    pub data_dir: Option<PathBuf>,
    /// Draw the slice with the NeRF's iso-lines (red) over the mesh's exact cross-section (green its
    /// outline, dark green faces inside it), and circles where the Hausdorff distances are reached.
    #[arg(long)]
    pub png: Option<PathBuf>,
    #[arg(long)]
    pub json: bool,
}

#[derive(Args, Debug)]
pub struct SurfaceArgs {
    #[arg(long)]
    pub model: PathBuf,
    /// World height (m); the object's slice_z_m by default.
    #[arg(long, allow_hyphen_values = true)]
    pub z: Option<f64>,
    #[arg(long, default_value_t = 1.0, allow_hyphen_values = true)]
    pub tau: f64,
    #[arg(long, default_value_t = 256)]
    pub res: u32,
    #[arg(long, default_value_t = 64)]
    pub points: u32,
    /// Draw the density slice with the contour beside a NeRF rendering (the report's Fig. 2).
    #[arg(long)]
    pub png: Option<PathBuf>,
    #[arg(long)]
    pub data_dir: Option<PathBuf>,
    #[arg(long)]
    pub json: bool,
}

pub fn run(cmd: NerfCommand) -> Result<()> {
    match cmd {
        NerfCommand::Render(a) => render_cmd(a),
        NerfCommand::Train(a) => train_cmd(a),
        NerfCommand::Eval(a) => eval_cmd(a),
    }
}

fn render_cmd(a: RenderArgs) -> Result<()> {
    let data = a.data_dir.unwrap_or_else(assets::data_dir);
    let opt = RenderOptions {
        train_views: a.views,
        size: a.size,
        ..Default::default()
    };
    Ok(stages::render_dataset(&data, &a.object, &a.out, &opt)?)
}

fn train_cmd(a: TrainArgs) -> Result<()> {
    let model = ModelConfig {
        log2_table_size: a.log2_table_size,
        max_resolution: a.max_resolution,
        density_bias: a.density_bias,
        ..Default::default()
    };
    let settings = TrainConfig {
        steps: a.steps,
        max_seconds: a.max_seconds,
        target_samples: a.samples,
        seed: a.seed,
        haze_weight: a.haze_weight,
        alpha_weight: a.alpha_weight,
        photo_weight: a.photo_weight,
        carve_fraction: a.carve_fraction,
        edge_fraction: a.edge_fraction,
        time_schedule: a.time_schedule,
        prune_floaters: !a.keep_floaters,
        solid_prior_max_depth: a.solid_depth,
        solid_prior_weight: a.solid_prior,
        ..Default::default()
    };
    let stop = graph::process::stop_flag()?;
    let r = stages::train_nerf(&a.data, &a.out, model, settings, &stop)?;
    if a.json {
        println!("{}", serde_json::to_string(&r)?);
    } else {
        println!(
            "trained {} steps in {:.1} s, PSNR {:.2} dB; model in {}",
            r.steps,
            r.train_seconds,
            r.final_psnr_db,
            a.out.display()
        );
    }
    Ok(())
}

fn eval_cmd(a: EvalArgs) -> Result<()> {
    let r = nerf_eval::evaluate(&NerfEvalConfig {
        model: a.model,
        dataset: a.data,
        z: a.z,
        tau: a.tau,
        res: a.res,
        object: a.object,
        data_dir: a.data_dir.unwrap_or_else(assets::data_dir),
        png: a.png,
    })?;
    if a.json {
        println!("{}", serde_json::to_string(&r)?);
    } else {
        println!(
            "{}: test PSNR {:.2} dB over {} views; at z = {:.4} m IoU {:.4}, Hausdorff {:.2} mm; outer contour IoU {:.4}, Hausdorff {:.2} mm",
            r.object,
            r.psnr_db,
            r.test_views,
            r.z_m,
            r.iou,
            r.hausdorff_mm,
            r.outer_iou,
            r.outer_hausdorff_mm
        );
    }
    Ok(())
}

pub fn surface_cmd(a: SurfaceArgs) -> Result<()> {
    let data_dir = a.data_dir.clone().unwrap_or_else(assets::data_dir);
    let s = surface_server::query::surface_of(
        &a.model,
        &data_dir,
        a.z,
        a.tau,
        a.res,
        a.points,
        a.png.as_deref(),
    )?;
    if a.json {
        println!("{}", serde_json::to_string(&s)?);
    } else {
        println!(
            "z = {:.4} m, tau {}: {} points, extents {:.4} x {:.4} m, r_g {:.4} m, {} component(s), {:.1} ms",
            s.z_m,
            s.tau,
            s.points.len(),
            s.extents_m[0],
            s.extents_m[1],
            s.r_g,
            s.components,
            s.elapsed_ms
        );
    }
    Ok(())
}

/// `nerfpush bench nerf`: hash-encoding and density throughput on random points of the NeRF box, and
/// the wall time of a 256 x 256 surface query (check, slice, contour), medians of repeated runs.
pub fn bench(model_dir: &Path, points: usize, json: bool) -> Result<()> {
    let (model, _) = Nerf::load(model_dir, &Device::Cpu)?;
    let out = nerf::bench::run(&model, points)?;
    if json {
        println!("{}", serde_json::to_string(&out)?);
    } else {
        println!("{}", serde_json::to_string_pretty(&out)?);
    }
    Ok(())
}
