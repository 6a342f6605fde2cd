//! An Instant-NGP style NeRF with candle: multiresolution hash encoding, a tiny density MLP, a colour
//! MLP fed with the spherical-harmonics encoded view direction, an occupancy grid that skips empty
//! space, volume rendering (report eqs. (1)-(2)), MSE loss and Adam. Saved as safetensors plus a JSON
//! sidecar (config, frame mapping, training log).
use crate::camera::{Camera, FrameMap};
use crate::dataset::Dataset;
use crate::fused;
use crate::ops::{levels, Composite, HashEncode, Level, RaySamples};
use anyhow::{bail, Context, Result};
use candle_core::{DType, Device, Tensor, Var};
use nalgebra::{Point3, Vector3};
use rand::{Rng, SeedableRng};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::Arc;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NerfConfig {
    pub levels: usize,
    pub features_per_level: usize,
    pub log2_table_size: u32,
    pub base_resolution: u32,
    pub max_resolution: u32,
    pub hidden: usize,
    /// Outputs of the density MLP: sigma's logit, then features for the colour MLP.
    pub geo_features: usize,
    pub grid_resolution: usize,
    /// Ray-marching steps along the NeRF box's diagonal.
    pub steps_per_diagonal: usize,
    /// Samples per training step, after dropping those behind opaque surfaces.
    pub target_samples: usize,
    /// Added to sigma's logit, so space starts dense (sigma = e^bias) and is carved by the rays: parts
    /// no camera sees, like the inside of a solid, stay above tau.
    pub density_bias: f32,
    /// Weight of the solid-object prior: a penalty on density below SOLID_SIGMA at a point
    /// `solid_prior_depth_steps` ray steps behind where each training ray became opaque. 0 turns it off.
    pub solid_prior_weight: f64,
    pub solid_prior_depth_steps: f32,
    /// With this > 0 (NeRF units), a second solid-prior point per opaque ray at a random depth up to
    /// it behind the surface, kept where the silhouettes' visual hull holds it (with
    /// `carve_fraction` > 0: one point per opaque ray anywhere in the NeRF's [`DepthHull`]): it keeps
    /// the inside of a solid filled deeper than the first point reaches, which long runs otherwise let
    /// drift below tau. 0 turns it off.
    pub solid_prior_max_depth: f32,
    /// Weight of the L1 penalty on the optical depth of samples thinner than HAZE_SIGMA. 0 turns it off.
    pub haze_weight: f64,
    /// Weight of the L1 loss between each ray's opacity and its pixel's alpha. 0 turns it off.
    pub alpha_weight: f64,
    /// Weight of the multi-view photo-consistency cost ([`PhotoConsistency`]) composited along
    /// the rays of wholly covered pixels. 0 turns it off.
    pub photo_weight: f64,
    /// Share of the run (of the steps, or of the wall time when that ends it first) before the alpha
    /// loss and the solid prior start, so that the colour and photo-consistency losses carve the
    /// concavities first. The deep solid-prior points are then drawn throughout the space the NeRF's
    /// depth maps hide from every view ([`DepthHull`]) rather than along the rays within the
    /// silhouettes' visual hull, which holds the concavities. 0: the priors from the start.
    pub carve_fraction: f64,
    /// Share of each batch's rays drawn from pixels near a silhouette (alpha changes within
    /// EDGE_RADIUS pixels), where the object's outline is decided. 0: every pixel alike.
    pub edge_fraction: f64,
    /// Decay the learning rate on the share of the wall-time budget spent too.
    pub time_schedule: bool,
    /// After training, clear the occupied cells not connected to the largest group of them
    /// ([`Nerf::prune_floaters`]): right for one rigid object, wrong for a scene of several.
    pub prune_floaters: bool,
    pub lr: f64,
    pub steps: usize,
    /// Stop at this wall time even if `steps` are not done.
    pub max_seconds: f64,
    pub seed: u64,
}

impl Default for NerfConfig {
    fn default() -> Self {
        NerfConfig {
            levels: 16,
            features_per_level: 2,
            log2_table_size: 16,
            base_resolution: 16,
            max_resolution: 512,
            hidden: 64,
            geo_features: 16,
            grid_resolution: 64,
            steps_per_diagonal: 384,
            target_samples: 1 << 15,
            density_bias: 3.0,
            solid_prior_weight: 3e-3,
            solid_prior_depth_steps: 2.0,
            solid_prior_max_depth: 0.6,
            haze_weight: 0.0,
            alpha_weight: 0.1,
            photo_weight: 0.0,
            carve_fraction: 0.0,
            edge_fraction: 0.3,
            time_schedule: false,
            prune_floaters: true,
            lr: 1e-2,
            steps: 2000,
            max_seconds: 300.0,
            seed: 0,
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LogEntry {
    pub step: usize,
    pub seconds: f64,
    pub loss: f64,
    pub psnr_db: f64,
    pub rays: usize,
    pub samples: usize,
}

/// The JSON sidecar next to the weights.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sidecar {
    pub format: String,
    pub config: NerfConfig,
    pub frame: FrameMap,
    pub dataset: String,
    pub train_seconds: f64,
    pub steps: usize,
    pub log: Vec<LogEntry>,
}

/// The density the solid prior asks for just inside a surface (well above the report's tau = 1).
pub const SOLID_SIGMA: f32 = 20.0;

/// Densities below this count as haze for `haze_weight`.
pub const HAZE_SIGMA: f32 = 10.0;

/// Pixels within this many pixels of an alpha change are silhouette pixels for `edge_fraction`.
pub const EDGE_RADIUS: i64 = 2;

/// Every pixel, as (image, index), whose (2 EDGE_RADIUS + 1)^2 neighbourhood holds both alpha < 0.5
/// and alpha >= 0.5: the band around each image's silhouette.
pub fn silhouette_pixels(data: &Dataset) -> Vec<(u32, u32)> {
    let mut out = Vec::new();
    for (img, (cam, px)) in data.cameras.iter().zip(&data.images).enumerate() {
        let (w, h) = (cam.width as i64, cam.height as i64);
        let inside = |x: i64, y: i64| px[(y * w + x) as usize][3] >= 0.5;
        for y in 0..h {
            for x in 0..w {
                let me = inside(x, y);
                let mixed = (-EDGE_RADIUS..=EDGE_RADIUS).any(|dy| {
                    (-EDGE_RADIUS..=EDGE_RADIUS).any(|dx| {
                        let (u, v) = (x + dx, y + dy);
                        (0..w).contains(&u) && (0..h).contains(&v) && inside(u, v) != me
                    })
                });
                if mixed {
                    out.push((img as u32, (y * w + x) as u32));
                }
            }
        }
    }
    out
}

pub const WEIGHTS_FILE: &str = "model.safetensors";
pub const SIDECAR_FILE: &str = "model.json";
const FORMAT: &str = "nerfpush-ngp-1";

pub struct Nerf {
    pub config: NerfConfig,
    pub frame: FrameMap,
    levels: Arc<Vec<Level>>,
    table: Var,
    dw1: Var,
    dw2: Var,
    cw1: Var,
    cw2: Var,
    cw3: Var,
    /// Per cell, a decaying maximum of the density seen there; cells above the threshold are marched.
    pub grid: Vec<f32>,
    /// Cells wholly outside the frame's `bound_radius`: empty for good (0 in `grid`).
    outside_bound: Vec<bool>,
    device: Device,
}

fn uniform(rng: &mut impl Rng, n: usize, a: f32) -> Vec<f32> {
    (0..n).map(|_| rng.random_range(-a..a)).collect()
}

/// Spherical harmonics of degree 4 (16 coefficients) of a unit direction, as Instant-NGP encodes it.
pub fn sh4(d: [f32; 3], out: &mut [f32]) {
    let [x, y, z] = d;
    let (xy, yz, xz, x2, y2, z2) = (x * y, y * z, x * z, x * x, y * y, z * z);
    out[0] = 0.282_094_8;
    out[1] = -0.488_602_5 * y;
    out[2] = 0.488_602_5 * z;
    out[3] = -0.488_602_5 * x;
    out[4] = 1.092_548_4 * xy;
    out[5] = -1.092_548_4 * yz;
    out[6] = 0.946_174_7 * z2 - 0.315_391_57;
    out[7] = -1.092_548_4 * xz;
    out[8] = 0.546_274_2 * (x2 - y2);
    out[9] = 0.590_043_6 * y * (-3.0 * x2 + y2);
    out[10] = 2.890_611_4 * xy * z;
    out[11] = 0.457_045_8 * y * (1.0 - 5.0 * z2);
    out[12] = 0.373_176_33 * z * (5.0 * z2 - 3.0);
    out[13] = 0.457_045_8 * x * (1.0 - 5.0 * z2);
    out[14] = 1.445_305_7 * z * (x2 - y2);
    out[15] = 0.590_043_6 * x * (-x2 + 3.0 * y2);
}

/// The samples a set of rays gives through the occupied cells: positions (NeRF frame), directions and
/// the per-ray layout.
pub struct Marched {
    pub pos: Vec<f32>,
    pub dirs: Vec<f32>,
    pub samples: RaySamples,
}

/// Where a marched ray became opaque (NeRF frame), its direction, and its index among the rays
/// marched.
#[derive(Debug, Clone, Copy)]
pub struct Opaque {
    pub at: [f32; 3],
    pub dir: [f32; 3],
    pub ray: usize,
}

/// The visual hull of a dataset's silhouettes: a point is inside when no training image that sees it
/// shows background (alpha < 0.5) there. It holds the object, and only the concavities no
/// silhouette reveals besides; it is built from the images alone.
pub struct VisualHull {
    views: Vec<(Camera, Vec<bool>)>,
}

impl VisualHull {
    /// The hull of the silhouettes eroded by `erode` pixels, so that it lies inside the object's
    /// outline by about that much rather than up to half a pixel outside it.
    pub fn new(data: &Dataset, erode: usize) -> VisualHull {
        let views = data
            .cameras
            .iter()
            .zip(&data.images)
            .map(|(c, px)| {
                let (w, h) = (c.width as usize, c.height as usize);
                let mut mask: Vec<bool> = px.iter().map(|p| p[3] >= 0.5).collect();
                // A square erosion, one axis at a time.
                for axis in 0..2 {
                    let src = mask.clone();
                    for y in 0..h {
                        for x in 0..w {
                            let (i, n) = if axis == 0 { (x, w) } else { (y, h) };
                            let lo = i.saturating_sub(erode);
                            let hi = (i + erode).min(n - 1);
                            mask[y * w + x] = (lo..=hi).all(|j| if axis == 0 { src[y * w + j] } else { src[j * w + x] });
                        }
                    }
                }
                (c.clone(), mask)
            })
            .collect();
        VisualHull { views }
    }

    pub fn contains(&self, p: [f32; 3]) -> bool {
        let p = Point3::new(p[0] as f64, p[1] as f64, p[2] as f64);
        self.views.iter().all(|(cam, mask)| match cam.project(&p) {
            Some((u, v, _)) if u >= 0.0 && v >= 0.0 && u < cam.width as f64 && v < cam.height as f64 => mask[v as usize * cam.width as usize + u as usize],
            _ => true,
        })
    }
}

/// The space no training camera sees, by the NeRF's own depth maps: a point is inside when, in every
/// training view it projects into, it lies behind that pixel's surface (where the transmittance falls
/// to 0.5) by more than a margin; a pixel the silhouette shows as background, or whose ray the NeRF
/// lets through, sees all of its ray. Unlike the silhouettes' visual hull, it leaves out concavities
/// the cameras see into, once the NeRF has carved them.
pub struct DepthHull {
    views: Vec<(Camera, usize, Vec<f32>)>,
    margin: f32,
    /// The lower corners of the occupancy-grid cells whose centre the hull holds, and their size.
    cells: Vec<[f32; 3]>,
    cell: [f32; 3],
}

impl DepthHull {
    /// From the NeRF's depth maps, every `stride` pixels of every view of `data`.
    pub fn new(nerf: &Nerf, data: &Dataset, stride: usize, margin: f32) -> Result<DepthHull> {
        let mut views = Vec::new();
        for (cam, img) in data.cameras.iter().zip(&data.images) {
            let (w, h) = (cam.width as usize, cam.height as usize);
            let (ws, hs) = (w.div_ceil(stride), h.div_ceil(stride));
            let mut depth = vec![f32::INFINITY; ws * hs];
            let mut rays = Vec::new();
            let mut slots = Vec::new();
            for j in 0..hs {
                for i in 0..ws {
                    let (u, v) = (i * stride + stride / 2, j * stride + stride / 2);
                    if u < w && v < h && img[v * w + u][3] >= 0.5 {
                        rays.push((cam.origin, cam.ray_dir(u as f64 + 0.5, v as f64 + 0.5)));
                        slots.push(j * ws + i);
                    }
                }
            }
            let (_, opaque) = nerf.march_until_opaque(&rays, None, 0.5)?;
            for o in opaque {
                let d = [0, 1, 2].map(|c| o.at[c] as f64 - cam.origin[c]);
                depth[slots[o.ray]] = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt() as f32;
            }
            views.push((cam.clone(), stride, depth));
        }
        Ok(DepthHull::from_depths(views, margin, nerf.frame.aabb, nerf.config.grid_resolution))
    }

    /// From depth maps (distance along each pixel's ray; infinite where the ray meets nothing), one
    /// per camera, each sampled every `stride` pixels; the cells to draw points from are those of a
    /// `g`^3 grid over `aabb`.
    pub fn from_depths(views: Vec<(Camera, usize, Vec<f32>)>, margin: f32, aabb: [[f64; 3]; 2], g: usize) -> DepthHull {
        let [lo, hi] = aabb;
        let cell = [0, 1, 2].map(|k| ((hi[k] - lo[k]) / g as f64) as f32);
        let mut hull = DepthHull { views, margin, cells: Vec::new(), cell };
        let corners: Vec<[f32; 3]> = (0..g * g * g).map(|i| [i % g, (i / g) % g, i / (g * g)]).map(|c| [0, 1, 2].map(|k| lo[k] as f32 + c[k] as f32 * cell[k])).collect();
        hull.cells = corners.into_par_iter().filter(|c| hull.contains([0, 1, 2].map(|k| c[k] + 0.5 * cell[k]))).collect();
        hull
    }

    /// Up to `n` random points the hull holds, drawn uniformly in the cells whose centre it holds.
    pub fn sample(&self, rng: &mut rand::rngs::StdRng, n: usize) -> Vec<f32> {
        let mut out = Vec::with_capacity(3 * n);
        if self.cells.is_empty() {
            return out;
        }
        for _ in 0..n {
            let c = self.cells[rng.random_range(0..self.cells.len())];
            let p = [0, 1, 2].map(|k| c[k] + rng.random::<f32>() * self.cell[k]);
            if self.contains(p) {
                out.extend(p);
            }
        }
        out
    }

    pub fn contains(&self, p: [f32; 3]) -> bool {
        let q = Point3::new(p[0] as f64, p[1] as f64, p[2] as f64);
        self.views.iter().all(|(cam, stride, depth)| match cam.project(&q) {
            Some((u, v, _)) if u >= 0.0 && v >= 0.0 && u < cam.width as f64 && v < cam.height as f64 => {
                let ws = (cam.width as usize).div_ceil(*stride);
                let d = depth[(v as usize / stride) * ws + u as usize / stride];
                (q - cam.origin).norm() as f32 > d + self.margin
            }
            _ => true,
        })
    }
}

/// Multi-view photo-consistency of points along the training rays, from the posed images alone: a
/// point on a ray of view i that lies on the (Lambertian) surface shows the same colour in the views
/// near i that see it; one in front of a concavity's floor, such as a lid over the clamp's
/// channels, projects onto different parts of the floor in different views. The cost of a point is
/// the mean of the two smallest of its colour differences to its pixel in the four nearest views
/// (the smallest two, as an MVS matcher does, so that a view in which the point is occluded does not
/// count against it); training penalises the ray weights on costly points.
pub struct PhotoConsistency {
    neighbours: Vec<Vec<usize>>,
    images: Vec<Vec<[f32; 4]>>,
}

impl PhotoConsistency {
    pub const VIEWS: usize = 4;

    pub fn new(data: &Dataset) -> PhotoConsistency {
        let centre = Point3::origin();
        let dirs: Vec<Vector3<f64>> = data.cameras.iter().map(|c| (c.origin - centre).normalize()).collect();
        let neighbours = dirs
            .iter()
            .enumerate()
            .map(|(i, d)| {
                let mut by: Vec<(f64, usize)> = dirs.iter().enumerate().filter(|&(j, _)| j != i).map(|(j, e)| (-d.dot(e), j)).collect();
                by.sort_by(|a, b| a.0.total_cmp(&b.0));
                by.iter().take(Self::VIEWS).map(|&(_, j)| j).collect()
            })
            .collect();
        // A 3 x 3 box blur, so that a point's colour does not alias between pixels.
        let images = data
            .cameras
            .iter()
            .zip(&data.images)
            .map(|(c, px)| {
                let (w, h) = (c.width as i64, c.height as i64);
                let mut out = vec![[0f32; 4]; px.len()];
                for y in 0..h {
                    for x in 0..w {
                        let mut acc = [0f32; 4];
                        let mut n = 0f32;
                        for dy in -1..=1 {
                            for dx in -1..=1 {
                                let (u, v) = (x + dx, y + dy);
                                if (0..w).contains(&u) && (0..h).contains(&v) {
                                    let p = px[(v * w + u) as usize];
                                    // Premultiplied, so background pixels add no colour.
                                    for c in 0..3 {
                                        acc[c] += p[c] * p[3];
                                    }
                                    acc[3] += p[3];
                                    n += 1.0;
                                }
                            }
                        }
                        out[(y * w + x) as usize] = [acc[0] / n, acc[1] / n, acc[2] / n, acc[3] / n];
                    }
                }
                out
            })
            .collect();
        PhotoConsistency { neighbours, images }
    }

    fn sample(&self, data: &Dataset, view: usize, p: &Point3<f64>) -> Option<[f32; 4]> {
        let cam = &data.cameras[view];
        let (u, v, _) = cam.project(p)?;
        let (x, y) = (u - 0.5, v - 0.5);
        if x < 0.0 || y < 0.0 || x >= cam.width as f64 - 1.0 || y >= cam.height as f64 - 1.0 {
            return None;
        }
        let (x0, y0) = (x as usize, y as usize);
        let (fx, fy) = ((x - x0 as f64) as f32, (y - y0 as f64) as f32);
        let w = cam.width as usize;
        let img = &self.images[view];
        let at = |xx: usize, yy: usize| img[yy * w + xx];
        let (a, b, c, d) = (at(x0, y0), at(x0 + 1, y0), at(x0, y0 + 1), at(x0 + 1, y0 + 1));
        Some(std::array::from_fn(|k| (a[k] * (1.0 - fx) + b[k] * fx) * (1.0 - fy) + (c[k] * (1.0 - fx) + d[k] * fx) * fy))
    }

    /// The cost of point `p` (NeRF frame) on a ray of view `view` whose pixel (blurred,
    /// premultiplied) is `px`.
    pub fn cost(&self, data: &Dataset, view: usize, px: [f32; 4], p: [f32; 3]) -> f32 {
        let p = Point3::new(p[0] as f64, p[1] as f64, p[2] as f64);
        let mut costs = [f32::INFINITY; Self::VIEWS];
        for (slot, &j) in costs.iter_mut().zip(&self.neighbours[view]) {
            if let Some(q) = self.sample(data, j, &p) {
                *slot = (0..4).map(|c| (q[c] - px[c]).abs()).sum::<f32>() / 4.0;
            }
        }
        costs.sort_by(|a, b| a.total_cmp(b));
        match (costs[0].is_finite(), costs[1].is_finite()) {
            (true, true) => 0.5 * (costs[0] + costs[1]),
            (true, false) => costs[0],
            // Out of frame in every neighbour: nothing to compare.
            _ => 0.0,
        }
    }

    /// The blurred pixel `k` of view `view`.
    pub fn pixel(&self, view: usize, k: usize) -> [f32; 4] {
        self.images[view][k]
    }
}

/// Ray-box intersection: the entry and exit distances, if any.
pub fn ray_aabb(o: &Point3<f64>, d: &Vector3<f64>, lo: [f64; 3], hi: [f64; 3]) -> Option<(f64, f64)> {
    let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
    for k in 0..3 {
        let inv = 1.0 / d[k];
        let (a, b) = ((lo[k] - o[k]) * inv, (hi[k] - o[k]) * inv);
        t0 = t0.max(a.min(b));
        t1 = t1.min(a.max(b));
    }
    (t1 > t0).then_some((t0, t1))
}

impl Nerf {
    pub fn new(config: NerfConfig, frame: FrameMap, device: &Device) -> Result<Nerf> {
        validate(&config)?;
        frame.check()?;
        let mut rng = rand::rngs::StdRng::seed_from_u64(config.seed);
        let t = 1usize << config.log2_table_size;
        let lv = levels(config.levels, config.base_resolution, config.max_resolution, t);
        let enc = config.levels * config.features_per_level;
        let (h, g) = (config.hidden, config.geo_features);
        let var = |data: Vec<f32>, shape: (usize, usize)| Var::from_vec(data, shape, device);
        let table = var(uniform(&mut rng, config.levels * t * config.features_per_level, 1e-4), (config.levels * t, config.features_per_level))?;
        let kaiming = |fan_in: usize| (6.0 / fan_in as f32).sqrt();
        let dw1 = var(uniform(&mut rng, enc * h, kaiming(enc)), (enc, h))?;
        let dw2 = var(uniform(&mut rng, h * g, kaiming(h) * 0.5), (h, g))?;
        let cw1 = var(uniform(&mut rng, (g + 16) * h, kaiming(g + 16)), (g + 16, h))?;
        let cw2 = var(uniform(&mut rng, h * h, kaiming(h)), (h, h))?;
        let cw3 = var(uniform(&mut rng, h * 3, kaiming(h) * 0.5), (h, 3))?;
        let g = config.grid_resolution;
        let [lo, hi] = frame.aabb;
        let outside_bound: Vec<bool> = (0..g * g * g)
            .map(|c| {
                let Some(r) = frame.bound_radius else { return false };
                let (mut d2, mut h2) = (0.0, 0.0);
                for (k, i) in [c % g, c / g % g, c / (g * g)].into_iter().enumerate() {
                    let size = (hi[k] - lo[k]) / g as f64;
                    d2 += (lo[k] + (i as f64 + 0.5) * size).powi(2);
                    h2 += (size / 2.0).powi(2);
                }
                d2.sqrt() - h2.sqrt() > r
            })
            .collect();
        let grid = outside_bound.iter().map(|&out| if out { 0.0 } else { f32::MAX }).collect();
        Ok(Nerf { levels: Arc::new(lv), table, dw1, dw2, cw1, cw2, cw3, grid, outside_bound, frame, config, device: device.clone() })
    }

    fn encoder(&self) -> HashEncode {
        HashEncode { levels: self.levels.clone(), table_size: 1 << self.config.log2_table_size, features: self.config.features_per_level }
    }

    fn vars(&self) -> [&Var; 6] {
        [&self.table, &self.dw1, &self.dw2, &self.cw1, &self.cw2, &self.cw3]
    }

    const NAMES: [&'static str; 6] = ["hash_table", "density.w1", "density.w2", "color.w1", "color.w2", "color.w3"];

    pub fn step_size(&self) -> f32 {
        let [lo, hi] = self.frame.aabb;
        let diag = ((hi[0] - lo[0]).powi(2) + (hi[1] - lo[1]).powi(2) + (hi[2] - lo[2]).powi(2)).sqrt();
        (diag / self.config.steps_per_diagonal as f64) as f32
    }

    /// NeRF-frame points to the unit cube the hash grid covers.
    fn unit(&self, p: &[f32]) -> Vec<f32> {
        let [lo, hi] = self.frame.aabb;
        let lo = lo.map(|v| v as f32);
        let inv = [0, 1, 2].map(|k| (1.0 / (hi[k] - self.frame.aabb[0][k])) as f32);
        let mut out = p.to_vec();
        out.par_chunks_mut(3 * 4096).for_each(|c| {
            for (k, v) in c.iter_mut().enumerate() {
                *v = (*v - lo[k % 3]) * inv[k % 3];
            }
        });
        out
    }

    /// Density MLP output [N, geo] for NeRF-frame points: column 0 is sigma's logit.
    fn density_head(&self, pos: &[f32]) -> Result<Tensor> {
        let n = pos.len() / 3;
        let p = Tensor::from_vec(self.unit(pos), (n, 3), &self.device)?;
        let enc = p.apply_op2(self.table.as_tensor(), self.encoder())?;
        Ok(enc.matmul(self.dw1.as_tensor())?.relu()?.matmul(self.dw2.as_tensor())?)
    }

    fn sigma_of(&self, head: &Tensor) -> Result<Tensor> {
        // exp, with the logit clamped so neither it nor its gradient overflows.
        Ok((head.narrow(1, 0, 1)? + self.config.density_bias as f64)?.clamp(-15f32, 15f32)?.exp()?.squeeze(1)?)
    }

    fn rgb_of(&self, head: &Tensor, dirs: &[f32]) -> Result<Tensor> {
        let n = dirs.len() / 3;
        let mut sh = vec![0f32; n * 16];
        sh.par_chunks_mut(16).zip(dirs.par_chunks(3)).for_each(|(o, d)| sh4([d[0], d[1], d[2]], o));
        let sh = Tensor::from_vec(sh, (n, 16), &self.device)?;
        let x = Tensor::cat(&[head, &sh], 1)?;
        let h = x.matmul(self.cw1.as_tensor())?.relu()?.matmul(self.cw2.as_tensor())?.relu()?;
        let logits = h.matmul(self.cw3.as_tensor())?;
        // sigmoid(x) = (tanh(x / 2) + 1) / 2
        Ok((((logits * 0.5)?.tanh()? + 1.0)? * 0.5)?)
    }

    /// The loss weights `fused::train_step` takes, from the config.
    fn loss_weights(&self) -> fused::LossWeights {
        fused::LossWeights { alpha: self.config.alpha_weight, haze: self.config.haze_weight, haze_dt: self.step_size(), solid: self.config.solid_prior_weight, photo: self.config.photo_weight }
    }

    /// `fused::train_step` on this network's parameters (read in place): the loss `graph_loss` builds,
    /// with its gradients left in `ws.grads`.
    #[allow(clippy::too_many_arguments)]
    pub fn fused_step(&self, pos: &[f32], dirs: &[f32], composite: &Composite, target: &[f32], bg: &[f32], alpha_gt: &[f32], inside: &[f32], photo: &[f32], ws: &mut fused::Workspace) -> Result<fused::StepLoss> {
        let (pos, inside) = (self.unit(pos), self.unit(inside));
        let batch = fused::Batch { pos: &pos, dirs, composite, target, bg, alpha: alpha_gt, inside: &inside, photo };
        let guards: Vec<_> = self.vars().iter().map(|v| v.storage_and_layout()).collect();
        let host: Vec<&[f32]> = guards.iter().map(|(s, l)| cpu_slice(s, l)).collect::<Result<_>>()?;
        let encoder = self.encoder();
        let net = fused::Net { encoder: &encoder, table: host[0], w1: host[1], w2: host[2], c1: host[3], c2: host[4], c3: host[5], hidden: self.config.hidden, geo: self.config.geo_features, density_bias: self.config.density_bias };
        Ok(fused::train_step(&net, &batch, self.loss_weights(), ws))
    }

    /// The training loss as a candle graph (for autograd): the photometric MSE over each ray's
    /// background, plus the alpha, haze and solid-prior terms the config turns on. Returns the total
    /// and the MSE alone. `fused::train_step` computes the same loss and its gradients by hand; this
    /// is the reference it is tested against, and the path for non-CPU devices.
    #[allow(clippy::too_many_arguments)]
    pub fn graph_loss(&self, pos: &[f32], dirs: &[f32], composite: &Composite, target: &[f32], bg: &[f32], alpha_gt: &[f32], inside: &[f32], photo: &[f32]) -> Result<(Tensor, f64)> {
        let config = &self.config;
        let n_rays = composite.samples.rays.len();
        let device = &self.device;
        let head = self.density_head(pos)?;
        let sigma = self.sigma_of(&head)?;
        let rgb = self.rgb_of(&head, dirs)?;
        let comp = sigma.apply_op2(&rgb, composite.clone())?;
        let color = comp.narrow(1, 0, 3)?;
        let alpha = comp.narrow(1, 3, 1)?;
        let bg_t = Tensor::from_slice(bg, (n_rays, 3), device)?;
        let pred = (color + bg_t.broadcast_mul(&(1.0 - &alpha)?)?)?;
        let target_t = Tensor::from_slice(target, (n_rays, 3), device)?;
        let mse = (pred - target_t)?.sqr()?.mean_all()?;
        let mut loss = mse.clone();
        if config.alpha_weight > 0.0 {
            // The pixel's alpha says how much of it the object covers: on background pixels an L1
            // loss pulls stray opacity to zero, where the colour loss over a random background
            // barely sees it.
            let a_t = Tensor::from_slice(alpha_gt, (n_rays, 1), device)?;
            loss = (loss + ((alpha - a_t)?.abs()?.mean_all()? * config.alpha_weight)?)?;
        }
        if config.haze_weight > 0.0 {
            // Haze: thin density (below HAZE_SIGMA) barely changes a rendering when its colour
            // matches the surface behind it, yet it moves the tau = 1 level set outwards. An L1
            // penalty on the optical depth of thin samples clears it.
            let thin = sigma.clamp(0f32, HAZE_SIGMA)?;
            loss = (loss + (thin.mean_all()? * (config.haze_weight * self.step_size() as f64))?)?;
        }
        if config.photo_weight > 0.0 && photo.len() == pos.len() / 3 {
            // Each ray's expected photo-consistency cost: the samples' costs composited as a colour.
            let cost: Vec<f32> = photo.iter().flat_map(|&c| [c, 0.0, 0.0]).collect();
            let cost = Tensor::from_vec(cost, (photo.len(), 3), device)?;
            let expected = sigma.apply_op2(&cost, composite.clone())?.narrow(1, 0, 1)?;
            loss = (loss + (expected.mean_all()? * config.photo_weight)?)?;
        }
        if config.solid_prior_weight > 0.0 && !inside.is_empty() {
            // Solid objects: just behind where a ray turned opaque the density stays high, so the
            // inside, which no camera sees, slices as filled rather than as noise.
            let logit = (self.density_head(inside)?.narrow(1, 0, 1)? + config.density_bias as f64)?;
            let short = (logit.neg()? + (SOLID_SIGMA.ln() as f64))?.relu()?;
            loss = (&loss + (short.sqr()?.mean_all()? * config.solid_prior_weight)?)?;
        }
        let mse = mse.to_scalar::<f32>()? as f64;
        Ok((loss, mse))
    }

    /// The hash encoding alone ([N, L * F], row-major), forward only.
    pub fn encode(&self, pos: &[f32]) -> Result<Vec<f32>> {
        let n = pos.len() / 3;
        let mut out = vec![0f32; n * self.config.levels * self.config.features_per_level];
        with_host(&self.table, |table| self.encoder().forward_slice(&self.unit(pos), table, &mut out))?;
        Ok(out)
    }

    /// Density at NeRF-frame points, forward only, through the fused kernels (no autograd graph).
    pub fn density(&self, pos: &[f32]) -> Result<Vec<f32>> {
        let enc_dim = self.config.levels * self.config.features_per_level;
        let w2: Vec<f32> = self.dw2.narrow(1, 0, 1)?.flatten_all()?.to_vec1::<f32>()?;
        let encoder = self.encoder();
        let mut out = Vec::with_capacity(pos.len() / 3);
        let mut enc = Vec::new();
        // The table (megabytes) and W1 are read in place: this runs several times per training step.
        with_host(&self.table, |table| {
            with_host(&self.dw1, |w1| {
                for chunk in pos.chunks(3 * (1 << 16)) {
                    enc.resize(chunk.len() / 3 * enc_dim, 0.0);
                    encoder.forward_slice(&self.unit(chunk), table, &mut enc);
                    out.extend(crate::ops::density_mlp(&enc, enc_dim, w1, &w2, self.config.density_bias));
                }
            })
        })??;
        Ok(out)
    }

    /// The density the NeRF renders with: `density`, and 0 in the cells its occupancy grid holds
    /// empty (which rays skip, so training never sees or corrects them). Only the points in occupied
    /// cells are evaluated.
    pub fn rendered_density(&self, pos: &[f32]) -> Result<Vec<f32>> {
        let thr = self.grid_threshold();
        let occupied: Vec<usize> = (0..pos.len() / 3).filter(|&i| self.cell_of([pos[3 * i], pos[3 * i + 1], pos[3 * i + 2]]).is_some_and(|c| self.grid[c] > thr)).collect();
        let pts: Vec<f32> = occupied.iter().flat_map(|&i| [pos[3 * i], pos[3 * i + 1], pos[3 * i + 2]]).collect();
        let sigma = self.density(&pts)?;
        let mut out = vec![0f32; pos.len() / 3];
        for (&i, s) in occupied.iter().zip(sigma) {
            out[i] = s;
        }
        Ok(out)
    }

    /// Density and colour at NeRF-frame points seen along `dirs`, forward only.
    pub fn query(&self, pos: &[f32], dirs: &[f32]) -> Result<(Vec<f32>, Vec<f32>)> {
        let (mut s, mut c) = (Vec::new(), Vec::new());
        for (p, d) in pos.chunks(3 * (1 << 16)).zip(dirs.chunks(3 * (1 << 16))) {
            let head = self.density_head(p)?;
            s.extend(self.sigma_of(&head)?.to_vec1::<f32>()?);
            c.extend(self.rgb_of(&head, d)?.flatten_all()?.to_vec1::<f32>()?);
        }
        Ok((s, c))
    }

    fn grid_threshold(&self) -> f32 {
        let mean = self.grid.iter().map(|&v| v.min(1e6) as f64).sum::<f64>() / self.grid.len() as f64;
        (mean as f32).min(0.5)
    }

    fn cell_of(&self, p: [f32; 3]) -> Option<usize> {
        let [lo, hi] = self.frame.aabb;
        let g = self.config.grid_resolution;
        let mut idx = [0usize; 3];
        for k in 0..3 {
            let u = (p[k] as f64 - lo[k]) / (hi[k] - lo[k]);
            if !(0.0..1.0).contains(&u) {
                return None;
            }
            idx[k] = (u * g as f64) as usize;
        }
        Some(idx[0] + g * (idx[1] + g * idx[2]))
    }

    /// March rays through the occupied cells in rounds of a few samples per ray, with densities from a
    /// forward pass, and keep each ray's samples up to where its transmittance falls below `eps`: the
    /// samples behind an opaque surface carry no gradient and are never evaluated. Also returns, for
    /// each ray that became opaque, that sample and the ray's direction.
    pub fn march_until_opaque(&self, rays: &[(Point3<f64>, Vector3<f64>)], jitter: Option<&mut rand::rngs::StdRng>, eps: f32) -> Result<(Marched, Vec<Opaque>)> {
        const ROUND: usize = 24;
        let dt = self.step_size() as f64;
        let thr = self.grid_threshold();
        let [lo, hi] = self.frame.aabb;
        struct Ray {
            t: f64,
            t1: f64,
            trans: f32,
            active: bool,
            kept: Vec<[f32; 3]>,
            opaque: Option<Opaque>,
        }
        let mut state: Vec<Ray> = rays
            .iter()
            .map(|(o, d)| match ray_aabb(o, d, lo, hi) {
                Some((t0, t1)) => Ray { t: t0, t1, trans: 1.0, active: true, kept: Vec::new(), opaque: None },
                None => Ray { t: 0.0, t1: 0.0, trans: 1.0, active: false, kept: Vec::new(), opaque: None },
            })
            .collect();
        match jitter {
            Some(rng) => state.iter_mut().for_each(|r| r.t += rng.random::<f64>() * dt),
            None => state.iter_mut().for_each(|r| r.t += 0.5 * dt),
        }
        loop {
            // The next occupied samples of every active ray.
            let round: Vec<Vec<[f32; 3]>> = state
                .par_iter_mut()
                .zip(rays.par_iter())
                .map(|(r, (o, d))| {
                    let mut pts = Vec::new();
                    while r.active && pts.len() < ROUND {
                        if r.t >= r.t1 {
                            r.active = false;
                            break;
                        }
                        let p = o + d * r.t;
                        let q = [p.x as f32, p.y as f32, p.z as f32];
                        if self.cell_of(q).is_some_and(|c| self.grid[c] > thr) {
                            pts.push(q);
                        }
                        r.t += dt;
                    }
                    pts
                })
                .collect();
            let flat: Vec<f32> = round.iter().flatten().flatten().copied().collect();
            if flat.is_empty() {
                break;
            }
            let sigma = self.density(&flat)?;
            let mut k = 0;
            for (i, ((r, pts), (_, d))) in state.iter_mut().zip(&round).zip(rays).enumerate() {
                for q in pts {
                    if r.opaque.is_none() {
                        r.kept.push(*q);
                        r.trans *= (-sigma[k] * dt as f32).exp();
                        if r.trans < eps {
                            r.active = false;
                            r.opaque = Some(Opaque { at: *q, dir: [d.x as f32, d.y as f32, d.z as f32], ray: i });
                        }
                    }
                    k += 1;
                }
            }
        }
        let total: usize = state.iter().map(|r| r.kept.len()).sum();
        let mut m = Marched { pos: Vec::with_capacity(3 * total), dirs: Vec::with_capacity(3 * total), samples: RaySamples { rays: Vec::with_capacity(rays.len()), deltas: vec![dt as f32; total] } };
        let mut opaque = Vec::new();
        for (r, (_, d)) in state.iter().zip(rays) {
            m.samples.rays.push((m.pos.len() as u32 / 3, r.kept.len() as u32));
            for q in &r.kept {
                m.pos.extend_from_slice(q);
                m.dirs.extend_from_slice(&[d.x as f32, d.y as f32, d.z as f32]);
            }
            opaque.extend(r.opaque);
        }
        Ok((m, opaque))
    }

    /// Render rays (NeRF frame): straight RGB and opacity per ray.
    pub fn render_rays(&self, rays: &[(Point3<f64>, Vector3<f64>)]) -> Result<Vec<[f32; 4]>> {
        let mut out = Vec::with_capacity(rays.len());
        for chunk in rays.chunks(1 << 13) {
            let (m, _) = self.march_until_opaque(chunk, None, 1e-4)?;
            let (sigma, rgb) = self.query(&m.pos, &m.dirs)?;
            let comp = Composite { samples: Arc::new(m.samples) }.forward_slice(&sigma, &rgb);
            out.extend(comp.chunks(4).map(|c| [c[0], c[1], c[2], c[3]]));
        }
        Ok(out)
    }

    /// A whole image over a background colour.
    pub fn render_image(&self, cam: &Camera, background: [f32; 3]) -> Result<Vec<[f32; 3]>> {
        let rays: Vec<_> = (0..cam.height).flat_map(|v| (0..cam.width).map(move |u| (u, v))).map(|(u, v)| (cam.origin, cam.ray_dir(u as f64 + 0.5, v as f64 + 0.5))).collect();
        Ok(self.render_rays(&rays)?.into_iter().map(|c| [c[0] + (1.0 - c[3]) * background[0], c[1] + (1.0 - c[3]) * background[1], c[2] + (1.0 - c[3]) * background[2]]).collect())
    }

    /// Re-estimate the occupancy grid: the density at a random point of every cell, against the old
    /// value decayed. Instant-NGP decays by 0.95 over tens of thousands of steps; our runs are a few
    /// thousand steps, so the memory is shorter (0.8 per update, one update every 16 steps).
    fn update_grid(&mut self, rng: &mut rand::rngs::StdRng) -> Result<()> {
        let g = self.config.grid_resolution;
        let [lo, hi] = self.frame.aabb;
        let mut pts = Vec::with_capacity(3 * g * g * g);
        for z in 0..g {
            for y in 0..g {
                for x in 0..g {
                    for (k, i) in [x, y, z].into_iter().enumerate() {
                        let u = (i as f64 + rng.random::<f64>()) / g as f64;
                        pts.push((lo[k] + u * (hi[k] - lo[k])) as f32);
                    }
                }
            }
        }
        let sigma = self.density(&pts)?;
        for ((c, s), &out) in self.grid.iter_mut().zip(sigma).zip(&self.outside_bound) {
            *c = if out { 0.0 } else if *c == f32::MAX { s } else { (*c * 0.8).max(s) };
        }
        Ok(())
    }

    /// Clear the occupied cells that are not 26-connected to the largest group of them. A rigid object
    /// is one piece, so the rest are floaters: specks that training cannot clear, because no view
    /// sees them against the background often enough and they are below the images' noise (sigma = 1
    /// over a millimetre is 1 % opacity) but above tau in a slice. Returns how many cells it cleared.
    pub fn prune_floaters(&mut self) -> usize {
        let g = self.config.grid_resolution;
        let thr = self.grid_threshold();
        let occupied: Vec<bool> = self.grid.iter().map(|&v| v > thr).collect();
        let mut label = vec![usize::MAX; occupied.len()];
        let mut sizes = Vec::new();
        let mut stack = Vec::new();
        for start in 0..occupied.len() {
            if !occupied[start] || label[start] != usize::MAX {
                continue;
            }
            let id = sizes.len();
            label[start] = id;
            stack.push(start);
            let mut n = 0;
            while let Some(c) = stack.pop() {
                n += 1;
                let at = [c % g, c / g % g, c / (g * g)];
                for d in 0..27 {
                    let step = [d % 3, d / 3 % 3, d / 9];
                    let Some(nb) = (0..3).try_fold(0, |acc, k| {
                        let i = (at[k] + step[k]).checked_sub(1).filter(|&i| i < g)?;
                        Some(acc + i * g.pow(k as u32))
                    }) else {
                        continue;
                    };
                    if occupied[nb] && label[nb] == usize::MAX {
                        label[nb] = id;
                        stack.push(nb);
                    }
                }
            }
            sizes.push(n);
        }
        let Some(keep) = (0..sizes.len()).max_by_key(|&i| sizes[i]) else { return 0 };
        let mut cleared = 0;
        for (c, v) in self.grid.iter_mut().enumerate() {
            if occupied[c] && label[c] != keep {
                *v = 0.0;
                cleared += 1;
            }
        }
        cleared
    }

    pub fn occupied_fraction(&self) -> f64 {
        let thr = self.grid_threshold();
        self.grid.iter().filter(|&&v| v > thr).count() as f64 / self.grid.len() as f64
    }

    pub fn save(&self, dir: &Path, sidecar: &Sidecar) -> Result<()> {
        std::fs::create_dir_all(dir).with_context(|| format!("creating model directory {}", dir.display()))?;
        let mut tensors: Vec<(String, Tensor)> = Self::NAMES.iter().zip(self.vars()).map(|(n, v)| (n.to_string(), v.as_tensor().clone())).collect();
        tensors.push(("occupancy_grid".into(), Tensor::from_vec(self.grid.clone(), self.grid.len(), &self.device)?));
        let map: std::collections::HashMap<String, Tensor> = tensors.into_iter().collect();
        let weights = dir.join(WEIGHTS_FILE);
        candle_core::safetensors::save(&map, &weights).with_context(|| format!("writing {}", weights.display()))?;
        let side = dir.join(SIDECAR_FILE);
        std::fs::write(&side, serde_json::to_string_pretty(sidecar)?).with_context(|| format!("writing {}", side.display()))?;
        Ok(())
    }

    pub fn load(dir: &Path, device: &Device) -> Result<(Nerf, Sidecar)> {
        let side_path = dir.join(SIDECAR_FILE);
        let text = std::fs::read_to_string(&side_path).with_context(|| format!("reading {} (is --model a directory written by `nerfpush nerf train`?)", side_path.display()))?;
        let sidecar: Sidecar = serde_json::from_str(&text).with_context(|| format!("{} is not a valid model sidecar", side_path.display()))?;
        if sidecar.format != FORMAT {
            bail!("{}: format {:?}, this build reads {FORMAT:?}", side_path.display(), sidecar.format);
        }
        let mut nerf = Nerf::new(sidecar.config.clone(), sidecar.frame.clone(), device).with_context(|| format!("in {}", side_path.display()))?;
        let weights = dir.join(WEIGHTS_FILE);
        let map = candle_core::safetensors::load(&weights, device).with_context(|| format!("reading weights {} (missing or corrupt)", weights.display()))?;
        for (name, var) in Self::NAMES.iter().zip(nerf.vars()) {
            let t = map.get(*name).with_context(|| format!("{}: no tensor {name:?}", weights.display()))?;
            if t.dims() != var.dims() || t.dtype() != DType::F32 {
                bail!("{}: tensor {name:?} is {:?} {:?}, the sidecar's config needs {:?} f32", weights.display(), t.dims(), t.dtype(), var.dims());
            }
            let v = t.flatten_all()?.to_vec1::<f32>()?;
            if v.iter().any(|x| !x.is_finite()) {
                bail!("{}: tensor {name:?} has non-finite values", weights.display());
            }
            var.set(t)?;
        }
        let grid = map.get("occupancy_grid").with_context(|| format!("{}: no occupancy_grid", weights.display()))?;
        let grid = grid.to_vec1::<f32>().with_context(|| format!("{}: bad occupancy_grid", weights.display()))?;
        if grid.len() != nerf.grid.len() {
            bail!("{}: occupancy grid has {} cells, expected {}", weights.display(), grid.len(), nerf.grid.len());
        }
        nerf.grid = grid;
        Ok((nerf, sidecar))
    }
}

/// A contiguous f32 CPU tensor's values, from its storage guard.
fn cpu_slice<'a>(storage: &'a candle_core::Storage, layout: &candle_core::Layout) -> Result<&'a [f32]> {
    match (storage, layout.contiguous_offsets()) {
        (candle_core::Storage::Cpu(cpu), Some((a, b))) => Ok(&cpu.as_slice::<f32>()?[a..b]),
        _ => bail!("the fused training step needs contiguous f32 tensors on the CPU"),
    }
}

/// Run `f` on a tensor's values, in place when it is a contiguous CPU tensor, else on a host copy.
fn with_host<R>(t: &Tensor, f: impl FnOnce(&[f32]) -> R) -> Result<R> {
    {
        let (storage, layout) = t.storage_and_layout();
        if let (candle_core::Storage::Cpu(cpu), Some((a, b))) = (&*storage, layout.contiguous_offsets()) {
            return Ok(f(&cpu.as_slice::<f32>()?[a..b]));
        }
    }
    Ok(f(&t.flatten_all()?.to_vec1::<f32>()?))
}

fn validate(c: &NerfConfig) -> Result<()> {
    if !(1..=32).contains(&c.levels) || !(1..=8).contains(&c.features_per_level) || !(8..=24).contains(&c.log2_table_size) {
        bail!("config: levels 1..32, features_per_level 1..8 and log2_table_size 8..24 (got {}, {}, {})", c.levels, c.features_per_level, c.log2_table_size);
    }
    if c.base_resolution < 2 || c.max_resolution < c.base_resolution || c.hidden == 0 || c.geo_features < 1 || c.grid_resolution < 4 || c.steps_per_diagonal < 8 {
        bail!("config: resolutions, hidden width, geo features, grid resolution or steps out of range: {c:?}");
    }
    if !(c.lr > 0.0 && c.lr.is_finite()) || !(c.max_seconds > 0.0) {
        bail!("config: lr and max_seconds must be positive");
    }
    for (name, w) in [("alpha_weight", c.alpha_weight), ("haze_weight", c.haze_weight), ("solid_prior_weight", c.solid_prior_weight), ("photo_weight", c.photo_weight)] {
        if !(w >= 0.0 && w.is_finite()) {
            bail!("config: {name} must be a finite weight >= 0 (got {w})");
        }
    }
    if !(c.solid_prior_max_depth >= 0.0 && c.solid_prior_max_depth.is_finite()) {
        bail!("config: solid_prior_max_depth must be a finite depth >= 0 (got {})", c.solid_prior_max_depth);
    }
    if !(0.0..=1.0).contains(&c.carve_fraction) {
        bail!("config: carve_fraction must be in [0, 1] (got {})", c.carve_fraction);
    }
    if !(0.0..=1.0).contains(&c.edge_fraction) {
        bail!("config: edge_fraction must be in [0, 1] (got {})", c.edge_fraction);
    }
    Ok(())
}

const ADAM_B1: f32 = 0.9;
const ADAM_B2: f32 = 0.99;
const ADAM_EPS: f32 = 1e-15;

/// One Adam update of parameters `p` with moments `m`, `v`, gradient `g` and bias corrections `c1`, `c2`.
fn adam_update(p: &mut [f32], m: &mut [f32], v: &mut [f32], g: &[f32], lr: f32, c1: f32, c2: f32) {
    p.par_iter_mut().zip(m.par_iter_mut()).zip(v.par_iter_mut()).zip(g.par_iter()).with_min_len(4096).for_each(|(((p, m), v), g)| {
        *m = ADAM_B1 * *m + (1.0 - ADAM_B1) * g;
        *v = ADAM_B2 * *v + (1.0 - ADAM_B2) * g * g;
        *p -= lr * (*m / c1) / ((*v / c2).sqrt() + ADAM_EPS);
    });
}

/// Adam with bias correction (Kingma and Ba); eps 1e-15 and betas (0.9, 0.99) as Instant-NGP uses.
struct Adam {
    m: Vec<Vec<f32>>,
    v: Vec<Vec<f32>>,
    t: i32,
}

impl Adam {
    fn step(&mut self, vars: &[&Var], grads: &candle_core::backprop::GradStore, lr: f64) -> Result<()> {
        self.t += 1;
        let (c1, c2) = (1.0 - ADAM_B1.powi(self.t), 1.0 - ADAM_B2.powi(self.t));
        for (i, var) in vars.iter().enumerate() {
            let Some(g) = grads.get(var) else { continue };
            let g = g.flatten_all()?.to_vec1::<f32>()?;
            let mut p = var.flatten_all()?.to_vec1::<f32>()?;
            if self.m.len() <= i {
                self.m.push(vec![0.0; p.len()]);
                self.v.push(vec![0.0; p.len()]);
            }
            adam_update(&mut p, &mut self.m[i], &mut self.v[i], &g, lr as f32, c1, c2);
            var.set(&Tensor::from_vec(p, var.shape(), var.device())?)?;
        }
        Ok(())
    }

    /// The same update on each parameter's storage in place, from gradients in host vectors.
    fn step_in_place(&mut self, vars: &[&Var], grads: [&[f32]; 6], lr: f64) -> Result<()> {
        self.t += 1;
        let (c1, c2) = (1.0 - ADAM_B1.powi(self.t), 1.0 - ADAM_B2.powi(self.t));
        for (i, (var, g)) in vars.iter().zip(grads).enumerate() {
            if self.m.len() <= i {
                self.m.push(vec![0.0; g.len()]);
                self.v.push(vec![0.0; g.len()]);
            }
            let op = AdamInPlace { grad: g, m: std::cell::RefCell::new(&mut self.m[i]), v: std::cell::RefCell::new(&mut self.v[i]), lr: lr as f32, c1, c2 };
            var.inplace_op1(&op)?;
        }
        Ok(())
    }
}

/// One parameter's Adam update as a candle in-place op, so the parameter is never copied.
struct AdamInPlace<'a> {
    grad: &'a [f32],
    m: std::cell::RefCell<&'a mut Vec<f32>>,
    v: std::cell::RefCell<&'a mut Vec<f32>>,
    lr: f32,
    c1: f32,
    c2: f32,
}

impl candle_core::InplaceOp1 for AdamInPlace<'_> {
    fn name(&self) -> &'static str {
        "adam"
    }

    fn cpu_fwd(&self, storage: &mut candle_core::CpuStorage, layout: &candle_core::Layout) -> candle_core::Result<()> {
        let candle_core::CpuStorage::F32(data) = storage else { return Err(candle_core::Error::Msg("adam: parameters must be f32".into())) };
        let Some((a, b)) = layout.contiguous_offsets() else { return Err(candle_core::Error::Msg("adam: parameters must be contiguous".into())) };
        let p = &mut data[a..b];
        let (mut m, mut v) = (self.m.borrow_mut(), self.v.borrow_mut());
        if p.len() != self.grad.len() || m.len() != p.len() {
            return Err(candle_core::Error::Msg(format!("adam: {} parameters, {} gradients", p.len(), self.grad.len())));
        }
        adam_update(p, &mut m, &mut v, self.grad, self.lr, self.c1, self.c2);
        Ok(())
    }
}

pub fn psnr(mse: f64) -> f64 {
    -10.0 * mse.max(1e-12).log10()
}

/// Train on `data`; `progress` is called after every step with the latest log entry.
pub fn train(data: &Dataset, mut config: NerfConfig, device: &Device, mut progress: impl FnMut(&LogEntry)) -> Result<(Nerf, Sidecar)> {
    if (config.alpha_weight > 0.0 || config.solid_prior_max_depth > 0.0) && data.images.iter().all(|img| img.iter().all(|p| p[3] >= 1.0)) {
        // RGB images (a user's capture): alpha 1 everywhere says nothing about where the object is,
        // and the silhouettes' visual hull would be the whole box.
        tracing::warn!("the training images have no transparency: the alpha loss and the deep solid prior are off for this run");
        config.alpha_weight = 0.0;
        config.solid_prior_max_depth = 0.0;
    }
    let mut nerf = Nerf::new(config.clone(), data.frame.clone(), device)?;
    let mut rng = rand::rngs::StdRng::seed_from_u64(config.seed ^ 0x9e37_79b9);
    let mut adam = Adam { m: Vec::new(), v: Vec::new(), t: 0 };
    let mut workspace = fused::Workspace::default();
    let started = std::time::Instant::now();
    let mut log = Vec::new();
    let mut n_rays = 1024usize;
    let sizes: Vec<usize> = data.images.iter().map(|i| i.len()).collect();
    let total: usize = sizes.iter().sum();
    let edges = if config.edge_fraction > 0.0 { silhouette_pixels(data) } else { Vec::new() };
    let hull = (config.solid_prior_max_depth > 0.0 && config.carve_fraction == 0.0).then(|| VisualHull::new(data, EDGE_RADIUS as usize));
    let mut depth_hull: Option<DepthHull> = None;
    let mut carving = config.carve_fraction > 0.0;
    let (alpha_w, solid_w) = (config.alpha_weight, config.solid_prior_weight);
    if carving {
        nerf.config.alpha_weight = 0.0;
        nerf.config.solid_prior_weight = 0.0;
    }
    let photo = (config.photo_weight > 0.0).then(|| PhotoConsistency::new(data));
    let mut step = 0;
    let mut last: Option<LogEntry> = None;
    // Seconds spent in: grid updates, ray generation, marching, forward (the fused step: forward and
    // backward), autograd's backward, Adam.
    let mut prof = [0f64; 6];
    while step < config.steps && started.elapsed().as_secs_f64() < config.max_seconds {
        if step % 16 == 0 {
            let t = std::time::Instant::now();
            nerf.update_grid(&mut rng)?;
            prof[0] += t.elapsed().as_secs_f64();
        }
        // The share of the run used: of the steps, or of the wall time when that ends the run first.
        let used = (step as f64 / config.steps as f64).max(started.elapsed().as_secs_f64() / config.max_seconds);
        if carving && used >= config.carve_fraction {
            carving = false;
            nerf.config.alpha_weight = alpha_w;
            nerf.config.solid_prior_weight = solid_w;
            let t = std::time::Instant::now();
            if config.solid_prior_max_depth > 0.0 {
                depth_hull = Some(DepthHull::new(&nerf, data, 2, 2.0 * nerf.step_size())?);
            }
            tracing::info!("step {step}: carving done, alpha loss and solid prior on (depth hull: {} cells, {:.1} s)", depth_hull.as_ref().map_or(0, |h| h.cells.len()), t.elapsed().as_secs_f64());
        }
        let t_rays = std::time::Instant::now();
        // Rays through random pixels of random images, over a random background colour.
        let mut rays = Vec::with_capacity(n_rays);
        let mut target = Vec::with_capacity(3 * n_rays);
        let mut bg = Vec::with_capacity(3 * n_rays);
        let mut alpha_gt = Vec::with_capacity(n_rays);
        let mut source = Vec::with_capacity(n_rays);
        for _ in 0..n_rays {
            let (img, k) = if !edges.is_empty() && rng.random::<f64>() < config.edge_fraction {
                let (img, k) = edges[rng.random_range(0..edges.len())];
                (img as usize, k as usize)
            } else {
                let mut k = rng.random_range(0..total);
                let mut img = 0;
                while k >= sizes[img] {
                    k -= sizes[img];
                    img += 1;
                }
                (img, k)
            };
            let cam = &data.cameras[img];
            let (u, v) = ((k as u32 % cam.width) as f64 + rng.random::<f64>(), (k as u32 / cam.width) as f64 + rng.random::<f64>());
            rays.push((cam.origin, cam.ray_dir(u, v)));
            let px = data.images[img][k];
            source.push((img, k));
            let b: [f32; 3] = [rng.random(), rng.random(), rng.random()];
            alpha_gt.push(px[3]);
            for c in 0..3 {
                target.push(px[c] * px[3] + b[c] * (1.0 - px[3]));
                bg.push(b[c]);
            }
        }
        prof[1] += t_rays.elapsed().as_secs_f64();
        let t_compact = std::time::Instant::now();
        let (marched, opaque) = nerf.march_until_opaque(&rays, Some(&mut rng), 1e-3)?;
        // The solid prior's points: a fixed depth behind where each ray turned opaque, and with
        // `solid_prior_max_depth`, one more at a random depth up to it where the visual hull holds it.
        let behind = config.solid_prior_depth_steps * nerf.step_size();
        let mut inside = Vec::with_capacity(6 * opaque.len());
        for o in opaque.iter().filter(|_| !carving) {
            inside.extend((0..3).map(|c| o.at[c] + behind * o.dir[c]));
            if let Some(hull) = &hull {
                let depth = behind + rng.random::<f32>() * config.solid_prior_max_depth;
                let p = [0, 1, 2].map(|c| o.at[c] + depth * o.dir[c]);
                if hull.contains(p) {
                    inside.extend(p);
                }
            }
        }
        if let Some(hull) = &depth_hull {
            // The hidden inside, throughout: as many points as there were opaque rays.
            inside.extend(hull.sample(&mut rng, opaque.len()));
        }
        // The photo-consistency cost of every sample on the ray of a wholly covered pixel (the
        // rays' samples lie back to back, in order).
        let photo_cost: Vec<f32> = match &photo {
            Some(pc) => marched
                .samples
                .rays
                .par_iter()
                .enumerate()
                .map(|(ray, &(start, count))| {
                    let samples = start as usize..(start + count) as usize;
                    if alpha_gt[ray] < 0.999 {
                        return vec![0.0; samples.len()];
                    }
                    let (img, k) = source[ray];
                    let px = pc.pixel(img, k);
                    samples.map(|s| pc.cost(data, img, px, [marched.pos[3 * s], marched.pos[3 * s + 1], marched.pos[3 * s + 2]])).collect()
                })
                .collect::<Vec<Vec<f32>>>()
                .concat(),
            None => Vec::new(),
        };
        prof[2] += t_compact.elapsed().as_secs_f64();
        let t_fwd = std::time::Instant::now();
        let m = marched.samples.deltas.len();
        // The learning-rate schedule counts the wall time too only with `time_schedule`.
        let spent = if config.time_schedule { used } else { step as f64 / config.steps as f64 };
        let lr = config.lr * if spent >= 0.9 { 0.1 } else if spent >= 0.75 { 0.33 } else { 1.0 };
        let loss = if m == 0 {
            // Every ray missed the occupied cells: the prediction is the background, exactly.
            target.iter().zip(&bg).map(|(t, b)| ((t - b) as f64).powi(2)).sum::<f64>() / target.len() as f64
        } else if device.is_cpu() {
            let composite = Composite { samples: Arc::new(marched.samples) };
            let step_loss = nerf.fused_step(&marched.pos, &marched.dirs, &composite, &target, &bg, &alpha_gt, &inside, &photo_cost, &mut workspace)?;
            prof[3] += t_fwd.elapsed().as_secs_f64();
            let t_adam = std::time::Instant::now();
            let g = &workspace.grads;
            adam.step_in_place(&nerf.vars(), [&g.table, &g.w1, &g.w2, &g.c1, &g.c2, &g.c3], lr)?;
            prof[5] += t_adam.elapsed().as_secs_f64();
            step_loss.mse
        } else {
            let composite = Composite { samples: Arc::new(marched.samples) };
            let (loss, mse) = nerf.graph_loss(&marched.pos, &marched.dirs, &composite, &target, &bg, &alpha_gt, &inside, &photo_cost)?;
            prof[3] += t_fwd.elapsed().as_secs_f64();
            let t_bwd = std::time::Instant::now();
            let grads = loss.backward()?;
            prof[4] += t_bwd.elapsed().as_secs_f64();
            let t_adam = std::time::Instant::now();
            adam.step(&nerf.vars(), &grads, lr)?;
            prof[5] += t_adam.elapsed().as_secs_f64();
            mse
        };
        step += 1;
        let entry = LogEntry { step, seconds: started.elapsed().as_secs_f64(), loss, psnr_db: psnr(loss), rays: n_rays, samples: m };
        progress(&entry);
        if step % 50 == 0 || step == 1 {
            log.push(entry.clone());
        }
        last = Some(entry);
        // Aim the next batch at the sample budget.
        let per_ray = (m.max(1) as f64 / n_rays as f64).max(1.0);
        n_rays = ((config.target_samples as f64 / per_ray) as usize).clamp(256, 1 << 14);
    }
    if let Some(e) = last.filter(|e| log.last().is_none_or(|l: &LogEntry| l.step != e.step)) {
        log.push(e);
    }
    tracing::info!(
        "training time: grid {:.1} s, rays {:.1} s, marching {:.1} s, forward and backward {:.1} s (of which autograd's backward {:.1} s), adam {:.1} s",
        prof[0],
        prof[1],
        prof[2],
        prof[3] + prof[4],
        prof[4],
        prof[5]
    );
    nerf.update_grid(&mut rng)?;
    if config.prune_floaters {
        let cleared = nerf.prune_floaters();
        tracing::info!("cleared {cleared} occupancy cells not connected to the object");
    }
    let train_seconds = started.elapsed().as_secs_f64();
    let sidecar = Sidecar { format: FORMAT.into(), config, frame: data.frame.clone(), dataset: data.dir.display().to_string(), train_seconds, steps: step, log };
    Ok((nerf, sidecar))
}

/// Mean test-view PSNR over a white background (Blender convention), with the per-view figures.
pub fn test_psnr(nerf: &Nerf, data: &Dataset) -> Result<(f64, Vec<f64>)> {
    let mut views = Vec::new();
    for (cam, img) in data.cameras.iter().zip(&data.images) {
        let pred = nerf.render_image(cam, [1.0; 3])?;
        let mse = pred.iter().zip(img).map(|(p, t)| (0..3).map(|c| ((p[c] - (t[c] * t[3] + 1.0 - t[3])) as f64).powi(2)).sum::<f64>()).sum::<f64>() / (3 * pred.len()) as f64;
        views.push(psnr(mse));
    }
    let mean = views.iter().sum::<f64>() / views.len().max(1) as f64;
    Ok((mean, views))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lcg(seed: &mut u64) -> f32 {
        *seed = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        ((*seed >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
    }

    #[test]
    fn floaters_apart_from_the_object_are_pruned() {
        let config = NerfConfig { levels: 4, log2_table_size: 10, max_resolution: 32, grid_resolution: 8, hidden: 16, ..Default::default() };
        let mut nerf = Nerf::new(config, FrameMap::nerf_synthetic(), &Device::Cpu).unwrap();
        let cell = |x: usize, y: usize, z: usize| x + 8 * (y + 8 * z);
        nerf.grid.iter_mut().for_each(|v| *v = 0.0);
        // The object: a 3 x 3 x 3 block, with a cell touching it only at a corner. A floater of two
        // cells apart from it.
        for (x, y, z) in (0..27).map(|i| (2 + i % 3, 2 + i / 3 % 3, 2 + i / 9)) {
            nerf.grid[cell(x, y, z)] = 50.0;
        }
        nerf.grid[cell(5, 5, 5)] = 50.0;
        nerf.grid[cell(7, 0, 7)] = 50.0;
        nerf.grid[cell(7, 1, 7)] = 50.0;
        assert_eq!(nerf.prune_floaters(), 2);
        assert_eq!((nerf.grid[cell(7, 0, 7)], nerf.grid[cell(7, 1, 7)]), (0.0, 0.0));
        assert_eq!((nerf.grid[cell(3, 3, 3)], nerf.grid[cell(5, 5, 5)]), (50.0, 50.0));
        assert_eq!(nerf.prune_floaters(), 0);
    }

    #[test]
    fn space_outside_the_bound_sphere_stays_empty() {
        let config = NerfConfig { levels: 4, log2_table_size: 10, max_resolution: 32, grid_resolution: 8, hidden: 16, ..Default::default() };
        let frame = FrameMap { bound_radius: Some(1.0), aabb: [[-1.05; 3], [1.05; 3]], ..FrameMap::nerf_synthetic() };
        let mut nerf = Nerf::new(config.clone(), frame, &Device::Cpu).unwrap();
        let mut rng = rand::rngs::StdRng::seed_from_u64(1);
        nerf.update_grid(&mut rng).unwrap();
        // Space starts dense (sigma = e^3): inside the sphere, not in the box's corners.
        let pts = [0.0, 0.0, 0.0, 0.7, 0.0, 0.0, 1.0, 1.0, 0.0, 1.0, 1.0, 1.0];
        let sigma = nerf.rendered_density(&pts).unwrap();
        assert!(sigma[0] > 5.0 && sigma[1] > 5.0, "{sigma:?}");
        assert_eq!(&sigma[2..], &[0.0, 0.0]);
        // The cells cut by the sphere stay live, so nothing inside it is lost.
        let g = config.grid_resolution;
        let cut = (0..g * g * g).filter(|&c| !nerf.outside_bound[c]).count();
        assert!(cut as f64 > (4.0 / 3.0 * std::f64::consts::PI) / 2.1f64.powi(3) * (g * g * g) as f64, "{cut}");
        // Without a bound, every cell is live.
        let free = Nerf::new(config.clone(), FrameMap::nerf_synthetic(), &Device::Cpu).unwrap();
        assert!(free.outside_bound.iter().all(|&o| !o));
        // A bound that is no radius is refused.
        for r in [0.0, -1.0, f64::NAN] {
            let bad = FrameMap { bound_radius: Some(r), ..FrameMap::nerf_synthetic() };
            let err = Nerf::new(config.clone(), bad, &Device::Cpu).err().expect("refused").to_string();
            assert!(err.contains("bound_radius"), "{err}");
        }
    }

    /// The fused step's hand-written gradients against candle's autograd of `graph_loss`, with every
    /// loss term on, on a small network with a random hash table.
    #[test]
    fn the_fused_step_matches_candle_autograd() {
        let config = NerfConfig { levels: 4, log2_table_size: 10, max_resolution: 64, hidden: 16, geo_features: 4, alpha_weight: 0.3, haze_weight: 0.5, solid_prior_weight: 0.2, density_bias: 0.5, photo_weight: 0.7, ..Default::default() };
        let nerf = Nerf::new(config, FrameMap::nerf_synthetic(), &Device::Cpu).unwrap();
        let mut seed = 7u64;
        let table: Vec<f32> = (0..nerf.table.elem_count()).map(|_| lcg(&mut seed)).collect();
        nerf.table.set(&Tensor::from_vec(table, nerf.table.shape(), &Device::Cpu).unwrap()).unwrap();
        // 12 rays of 1 to 9 samples each, in back-to-back ranges as march_until_opaque lays them out.
        let mut rays = Vec::new();
        let mut n = 0u32;
        for r in 0..12u32 {
            let count = 1 + (r * 5) % 9;
            rays.push((n, count));
            n += count;
        }
        let n = n as usize;
        let pos: Vec<f32> = (0..3 * n).map(|_| 1.2 * lcg(&mut seed)).collect();
        let dirs: Vec<f32> = (0..n)
            .flat_map(|_| {
                let d = [lcg(&mut seed), lcg(&mut seed), lcg(&mut seed) + 0.1];
                let l = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                d.map(|v| v / l)
            })
            .collect();
        let deltas: Vec<f32> = (0..n).map(|_| 0.02 + 0.02 * lcg(&mut seed)).collect();
        let composite = Composite { samples: Arc::new(RaySamples { rays, deltas }) };
        let target: Vec<f32> = (0..36).map(|_| 0.5 + 0.5 * lcg(&mut seed)).collect();
        let bg: Vec<f32> = (0..36).map(|_| 0.5 + 0.5 * lcg(&mut seed)).collect();
        let alpha: Vec<f32> = (0..12).map(|k| [0.0, 1.0, 0.5][k % 3]).collect();
        let inside: Vec<f32> = (0..15).map(|_| lcg(&mut seed)).collect();
        let photo: Vec<f32> = (0..n).map(|_| 0.2 + 0.2 * lcg(&mut seed)).collect();

        let (loss, mse) = nerf.graph_loss(&pos, &dirs, &composite, &target, &bg, &alpha, &inside, &photo).unwrap();
        let grads = loss.backward().unwrap();
        let mut ws = fused::Workspace::default();
        let fused = nerf.fused_step(&pos, &dirs, &composite, &target, &bg, &alpha, &inside, &photo, &mut ws).unwrap();
        let total = loss.to_scalar::<f32>().unwrap() as f64;
        assert!((fused.total - total).abs() <= 1e-5 * total.abs().max(1e-3), "loss {} vs {total}", fused.total);
        assert!((fused.mse - mse).abs() <= 1e-6, "mse {} vs {mse}", fused.mse);
        let ours = [&ws.grads.table, &ws.grads.w1, &ws.grads.w2, &ws.grads.c1, &ws.grads.c2, &ws.grads.c3];
        for ((name, var), g) in Nerf::NAMES.iter().zip(nerf.vars()).zip(ours) {
            let reference = grads.get(var).unwrap().flatten_all().unwrap().to_vec1::<f32>().unwrap();
            let scale = reference.iter().fold(0f32, |m, v| m.max(v.abs()));
            assert!(scale > 1e-6, "{name}: no gradient to compare");
            let worst = reference.iter().zip(g.iter()).fold(0f32, |m, (a, b)| m.max((a - b).abs()));
            assert!(worst <= 1e-4 * scale, "{name}: fused gradient off by {worst} (largest {scale})");
        }
    }

    /// Six axis views of a sphere of radius 0.5: their visual hull holds the sphere and leaves out
    /// what any one silhouette shows as background.
    #[test]
    fn the_visual_hull_holds_what_every_silhouette_covers() {
        let size = 64;
        let eyes = [[3.0, 0.0, 0.0], [-3.0, 0.0, 0.0], [0.0, 3.0, 0.0], [0.0, -3.0, 0.0], [0.0, 0.01, 3.0], [0.0, 0.01, -3.0]];
        let mut cameras = Vec::new();
        let mut images = Vec::new();
        for e in eyes {
            let cam = Camera::look_at(Point3::from(e), Point3::origin(), size, 0.6911);
            let img: Vec<[f32; 4]> = (0..size * size)
                .map(|k| {
                    let d = cam.ray_dir((k % size) as f64 + 0.5, (k / size) as f64 + 0.5);
                    // Distance from the ray to the centre, against the radius.
                    let o = cam.origin.coords;
                    let miss = (o - d * o.dot(&d)).norm();
                    [1.0, 1.0, 1.0, if miss < 0.5 { 1.0 } else { 0.0 }]
                })
                .collect();
            cameras.push(cam);
            images.push(img);
        }
        let data = Dataset { dir: "x".into(), split: "train".into(), cameras, images, frame: FrameMap::nerf_synthetic() };
        let hull = VisualHull::new(&data, 0);
        for p in [[0.0, 0.0, 0.0], [0.45, 0.0, 0.0], [0.0, -0.3, 0.3], [0.28, 0.28, 0.28]] {
            assert!(hull.contains(p), "{p:?} is in the sphere");
        }
        for p in [[0.6, 0.0, 0.0], [0.0, 0.0, -0.6], [0.45, 0.45, 0.0], [0.9, 0.9, 0.9]] {
            assert!(!hull.contains(p), "{p:?} is outside a silhouette");
        }
        // Eroded by 2 px (about 0.07 units at this distance), it leaves out the sphere's rim.
        let eroded = VisualHull::new(&data, 2);
        assert!(eroded.contains([0.0, 0.0, 0.0]) && eroded.contains([0.3, 0.0, 0.0]));
        assert!(!eroded.contains([0.47, 0.0, 0.0]) && hull.contains([0.47, 0.0, 0.0]));
    }

    /// Six axis views of a sphere of radius 0.5 with its exact depth maps, one of them with a pit
    /// seen into: the hull holds the sphere's inside, not the space in front of it, nor the pit.
    #[test]
    fn the_depth_hull_holds_what_no_view_sees() {
        let size = 64u32;
        let eyes = [[3.0, 0.0, 0.0], [-3.0, 0.0, 0.0], [0.0, 3.0, 0.0], [0.0, -3.0, 0.0], [0.0, 0.01, 3.0], [0.0, 0.01, -3.0]];
        let views: Vec<(Camera, usize, Vec<f32>)> = eyes
            .iter()
            .map(|e| {
                let cam = Camera::look_at(Point3::from(*e), Point3::origin(), size, 0.6911);
                let depth = (0..size * size)
                    .map(|k| {
                        let d = cam.ray_dir((k % size) as f64 + 0.5, (k / size) as f64 + 0.5);
                        let o = cam.origin.coords;
                        let b = o.dot(&d);
                        let disc = b * b - (o.norm_squared() - 0.25);
                        if disc < 0.0 { return f32::INFINITY; }
                        let t = -b - disc.sqrt();
                        // The view from +x sees 0.3 deep into a pit around the x axis.
                        let hit = o + d * t;
                        if e[0] > 0.0 && hit.y.hypot(hit.z) < 0.15 { (t + 0.3) as f32 } else { t as f32 }
                    })
                    .collect();
                (cam, 1, depth)
            })
            .collect();
        let hull = DepthHull::from_depths(views, 0.02, [[-1.0; 3], [1.0; 3]], 16);
        for p in [[0.0, 0.0, 0.0], [0.0, 0.3, 0.0], [-0.4, 0.0, 0.0], [0.0, -0.2, 0.35], [0.1, 0.0, 0.0]] {
            assert!(hull.contains(p), "{p:?} is inside the sphere, behind every view's surface");
        }
        for p in [[0.6, 0.0, 0.0], [0.0, 0.0, -0.55], [0.4, 0.4, 0.0], [0.4, 0.0, 0.0], [0.3, 0.05, 0.0]] {
            assert!(!hull.contains(p), "{p:?} is in front of a surface or in the pit");
        }
        // The cells it draws from lie within the sphere's bounds, and so do its points.
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        let pts = hull.sample(&mut rng, 500);
        assert!(pts.len() >= 3 * 200, "{} of 500 points drawn", pts.len() / 3);
        assert!(pts.chunks(3).all(|p| (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt() < 0.5), "a point outside the sphere");
    }

    /// A textured plane seen from five views 20 degrees apart: a point on it costs (nearly) nothing,
    /// one 0.15 units in front of it along the ray costs much more.
    #[test]
    fn photo_consistency_prefers_the_surface() {
        let size = 64u32;
        let colour = |x: f64, y: f64| {
            let t = (8.0 * x).sin() * (8.0 * y).sin();
            [(0.5 + 0.4 * t) as f32, (0.5 - 0.3 * t) as f32, 0.3, if x.abs() < 1.5 && y.abs() < 1.5 { 1.0 } else { 0.0 }]
        };
        let tilt = 20f64.to_radians();
        let eyes: Vec<Point3<f64>> = std::iter::once(Point3::new(0.01, 0.01, 3.0))
            .chain((0..4).map(|k| {
                let b = k as f64 * std::f64::consts::FRAC_PI_2;
                Point3::new(3.0 * tilt.sin() * b.cos(), 3.0 * tilt.sin() * b.sin(), 3.0 * tilt.cos())
            }))
            .collect();
        let mut cameras = Vec::new();
        let mut images = Vec::new();
        for e in eyes {
            let cam = Camera::look_at(e, Point3::origin(), size, 0.6911);
            let img: Vec<[f32; 4]> = (0..size * size)
                .map(|k| {
                    let d = cam.ray_dir((k % size) as f64 + 0.5, (k / size) as f64 + 0.5);
                    let t = -cam.origin.z / d.z;
                    colour(cam.origin.x + t * d.x, cam.origin.y + t * d.y)
                })
                .collect();
            cameras.push(cam);
            images.push(img);
        }
        let data = Dataset { dir: "x".into(), split: "train".into(), cameras, images, frame: FrameMap::nerf_synthetic() };
        let pc = PhotoConsistency::new(&data);
        let cam = &data.cameras[0];
        let mut on = Vec::new();
        let mut off = Vec::new();
        for (u, v) in [(20u32, 20u32), (32, 40), (45, 25), (30, 30)] {
            let d = cam.ray_dir(u as f64 + 0.5, v as f64 + 0.5);
            let t = -cam.origin.z / d.z;
            let px = pc.pixel(0, (v * size + u) as usize);
            let at = |s: f64| {
                let p = cam.origin + d * s;
                [p.x as f32, p.y as f32, p.z as f32]
            };
            on.push(pc.cost(&data, 0, px, at(t)));
            off.push(pc.cost(&data, 0, px, at(t - 0.15)));
        }
        let (on, off) = (on.iter().sum::<f32>() / 4.0, off.iter().sum::<f32>() / 4.0);
        assert!(on < 0.01, "cost on the surface {on}");
        assert!(off > 5.0 * on && off > 0.004, "cost in front of it {off} (on it {on})");
    }

    /// Training with the photo-consistency loss and a carving phase runs through the switch to the
    /// priors (the depth hull built from the NeRF itself) with a finite loss.
    #[test]
    fn carving_then_priors_trains() {
        let cameras: Vec<Camera> = [[3.0, 0.0, 0.5], [0.0, 3.0, 0.5], [-3.0, 0.3, 0.5]].iter().map(|e| Camera::look_at(Point3::from(*e), Point3::origin(), 16, 0.6911)).collect();
        // A disc of object in the middle of each view, over transparency.
        let images: Vec<Vec<[f32; 4]>> = (0..3).map(|_| (0..256).map(|k| { let (x, y) = ((k % 16) as f32 - 7.5, (k / 16) as f32 - 7.5); if x * x + y * y < 16.0 { [0.2, 0.6, 0.4, 1.0] } else { [0.0; 4] } }).collect()).collect();
        let data = Dataset { dir: "x".into(), split: "train".into(), cameras, images, frame: FrameMap::nerf_synthetic() };
        let config = NerfConfig { levels: 4, log2_table_size: 10, max_resolution: 32, grid_resolution: 8, hidden: 16, steps: 6, target_samples: 1024, photo_weight: 1.0, carve_fraction: 0.5, ..Default::default() };
        let mut losses = Vec::new();
        let (_, sidecar) = train(&data, config, &Device::Cpu, |e| losses.push(e.loss)).unwrap();
        assert_eq!(sidecar.steps, 6);
        assert!(losses.iter().all(|l| l.is_finite()), "{losses:?}");
        assert_eq!((sidecar.config.photo_weight, sidecar.config.carve_fraction), (1.0, 0.5));
    }

    /// A capture without transparency trains without the alpha loss and the deep solid prior (its
    /// sidecar says so); one with transparent pixels keeps them.
    #[test]
    fn rgb_images_turn_the_alpha_loss_and_the_deep_prior_off() {
        let cameras: Vec<Camera> = [[3.0, 0.0, 0.5], [0.0, 3.0, 0.5]].iter().map(|e| Camera::look_at(Point3::from(*e), Point3::origin(), 16, 0.6911)).collect();
        let config = NerfConfig { levels: 4, log2_table_size: 10, max_resolution: 32, grid_resolution: 8, hidden: 16, steps: 2, target_samples: 1024, ..Default::default() };
        let mut images = vec![vec![[0.5, 0.5, 0.5, 1.0]; 256]; 2];
        let data = |images: Vec<Vec<[f32; 4]>>| Dataset { dir: "x".into(), split: "train".into(), cameras: cameras.clone(), images, frame: FrameMap::nerf_synthetic() };
        let (_, rgb) = train(&data(images.clone()), config.clone(), &Device::Cpu, |_| {}).unwrap();
        assert_eq!((rgb.config.alpha_weight, rgb.config.solid_prior_max_depth), (0.0, 0.0));
        images[0][0][3] = 0.0;
        let (_, rgba) = train(&data(images), config.clone(), &Device::Cpu, |_| {}).unwrap();
        assert_eq!((rgba.config.alpha_weight, rgba.config.solid_prior_max_depth), (config.alpha_weight, config.solid_prior_max_depth));
        assert!(config.alpha_weight > 0.0 && config.solid_prior_max_depth > 0.0);
    }
}
