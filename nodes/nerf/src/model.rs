//! The network itself: its architecture (`ModelConfig`), the `Nerf` struct holding the parameters (the hash
//! table and the two MLPs' weights) beside its frame and occupancy grid, and the forward passes: the
//! hash encoding, density (candle and fused) and colour, with the spherical-harmonics encoding of
//! the view direction. Training, marching and persistence build on this module; it depends on none
//! of them.
use crate::camera::FrameMap;
use crate::ops::{levels, HashEncode, Level};
use crate::sh::sh4;
use crate::{Error, Result};
use candle_core::{Device, Tensor, Var};
use rand::{Rng, SeedableRng};
use rayon::prelude::*;
use std::sync::Arc;

/// The network's architecture: what a model is, as opposed to how it was trained
/// ([`TrainConfig`](crate::TrainConfig)). Fixed when the model is made; nothing changes it after.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelConfig {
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
    /// Added to sigma's logit, so space starts dense (sigma = e^bias) and is carved by the rays: parts
    /// no camera sees, like the inside of a solid, stay above tau.
    pub density_bias: f32,
}

impl Default for ModelConfig {
    fn default() -> Self {
        ModelConfig {
            levels: 16,
            features_per_level: 2,
            log2_table_size: 16,
            base_resolution: 16,
            max_resolution: 512,
            hidden: 64,
            geo_features: 16,
            grid_resolution: 64,
            steps_per_diagonal: 384,
            density_bias: 3.0,
        }
    }
}

impl ModelConfig {
    pub fn validate(&self) -> Result<()> {
        let c = self;
        if !(1..=32).contains(&c.levels)
            || !(1..=8).contains(&c.features_per_level)
            || !(8..=24).contains(&c.log2_table_size)
        {
            return Err(Error::Invalid(format!("config: levels 1..32, features_per_level 1..8 and log2_table_size 8..24 (got {}, {}, {})", c.levels, c.features_per_level, c.log2_table_size)));
        }
        if c.base_resolution < 2
            || c.max_resolution < c.base_resolution
            || c.hidden == 0
            || c.geo_features < 1
            || c.grid_resolution < 4
            || c.steps_per_diagonal < 8
        {
            return Err(Error::Invalid(format!("config: resolutions, hidden width, geo features, grid resolution or steps out of range: {c:?}")));
        }
        Ok(())
    }
}

pub struct Nerf {
    pub config: ModelConfig,
    pub frame: FrameMap,
    pub(crate) levels: Arc<Vec<Level>>,
    pub(crate) table: Var,
    pub(crate) dw1: Var,
    pub(crate) dw2: Var,
    pub(crate) cw1: Var,
    pub(crate) cw2: Var,
    pub(crate) cw3: Var,
    /// Per cell, a decaying maximum of the density seen there; cells above the threshold are marched.
    pub grid: Vec<f32>,
    /// Cells wholly outside the frame's `bound_radius`: empty for good (0 in `grid`).
    pub(crate) outside_bound: Vec<bool>,
    pub(crate) device: Device,
}

fn uniform(rng: &mut impl Rng, n: usize, a: f32) -> Vec<f32> {
    (0..n).map(|_| rng.random_range(-a..a)).collect()
}

impl Nerf {
    /// A fresh model: the hash table and weights drawn from `seed`, the occupancy grid all
    /// occupied (but outside the frame's bound sphere).
    pub fn new(config: ModelConfig, frame: FrameMap, seed: u64, device: &Device) -> Result<Nerf> {
        config.validate()?;
        frame.check()?;
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let t = 1usize << config.log2_table_size;
        let lv = levels(
            config.levels,
            config.base_resolution,
            config.max_resolution,
            t,
        );
        let enc = config.levels * config.features_per_level;
        let (h, g) = (config.hidden, config.geo_features);
        let var = |data: Vec<f32>, shape: (usize, usize)| Var::from_vec(data, shape, device);
        let table = var(
            uniform(
                &mut rng,
                config.levels * t * config.features_per_level,
                1e-4,
            ),
            (config.levels * t, config.features_per_level),
        )?;
        let kaiming = |fan_in: usize| (6.0 / fan_in as f32).sqrt();
        let dw1 = var(uniform(&mut rng, enc * h, kaiming(enc)), (enc, h))?;
        let dw2 = var(uniform(&mut rng, h * g, kaiming(h) * 0.5), (h, g))?;
        let cw1 = var(
            uniform(&mut rng, (g + 16) * h, kaiming(g + 16)),
            (g + 16, h),
        )?;
        let cw2 = var(uniform(&mut rng, h * h, kaiming(h)), (h, h))?;
        let cw3 = var(uniform(&mut rng, h * 3, kaiming(h) * 0.5), (h, 3))?;
        let g = config.grid_resolution;
        let [lo, hi] = frame.aabb;
        let outside_bound: Vec<bool> = (0..g * g * g)
            .map(|c| {
                let Some(r) = frame.bound_radius else {
                    return false;
                };
                let (mut d2, mut h2) = (0.0, 0.0);
                for (k, i) in [c % g, c / g % g, c / (g * g)].into_iter().enumerate() {
                    let size = (hi[k] - lo[k]) / g as f64;
                    d2 += (lo[k] + (i as f64 + 0.5) * size).powi(2);
                    h2 += (size / 2.0).powi(2);
                }
                d2.sqrt() - h2.sqrt() > r
            })
            .collect();
        let grid = outside_bound
            .iter()
            .map(|&out| if out { 0.0 } else { f32::MAX })
            .collect();
        Ok(Nerf {
            levels: Arc::new(lv),
            table,
            dw1,
            dw2,
            cw1,
            cw2,
            cw3,
            grid,
            outside_bound,
            frame,
            config,
            device: device.clone(),
        })
    }

    pub(crate) fn encoder(&self) -> HashEncode {
        HashEncode {
            levels: self.levels.clone(),
            table_size: 1 << self.config.log2_table_size,
            features: self.config.features_per_level,
        }
    }

    pub(crate) fn vars(&self) -> [&Var; 6] {
        [
            &self.table,
            &self.dw1,
            &self.dw2,
            &self.cw1,
            &self.cw2,
            &self.cw3,
        ]
    }

    pub(crate) const NAMES: [&'static str; 6] = [
        "hash_table",
        "density.w1",
        "density.w2",
        "color.w1",
        "color.w2",
        "color.w3",
    ];

    pub fn step_size(&self) -> f32 {
        let [lo, hi] = self.frame.aabb;
        let diag =
            ((hi[0] - lo[0]).powi(2) + (hi[1] - lo[1]).powi(2) + (hi[2] - lo[2]).powi(2)).sqrt();
        (diag / self.config.steps_per_diagonal as f64) as f32
    }

    /// NeRF-frame points to the unit cube the hash grid covers.
    pub(crate) fn unit(&self, p: &[f32]) -> Vec<f32> {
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
    pub(crate) fn density_head(&self, pos: &[f32]) -> Result<Tensor> {
        let n = pos.len() / 3;
        let p = Tensor::from_vec(self.unit(pos), (n, 3), &self.device)?;
        let enc = p.apply_op2(self.table.as_tensor(), self.encoder())?;
        Ok(enc
            .matmul(self.dw1.as_tensor())?
            .relu()?
            .matmul(self.dw2.as_tensor())?)
    }

    pub(crate) fn sigma_of(&self, head: &Tensor) -> Result<Tensor> {
        // exp, with the logit clamped so neither it nor its gradient overflows.
        Ok((head.narrow(1, 0, 1)? + self.config.density_bias as f64)?
            .clamp(-15f32, 15f32)?
            .exp()?
            .squeeze(1)?)
    }

    pub(crate) fn rgb_of(&self, head: &Tensor, dirs: &[f32]) -> Result<Tensor> {
        let n = dirs.len() / 3;
        let mut sh = vec![0f32; n * 16];
        sh.par_chunks_mut(16)
            .zip(dirs.par_chunks(3))
            .for_each(|(o, d)| sh4([d[0], d[1], d[2]], o));
        let sh = Tensor::from_vec(sh, (n, 16), &self.device)?;
        let x = Tensor::cat(&[head, &sh], 1)?;
        let h = x
            .matmul(self.cw1.as_tensor())?
            .relu()?
            .matmul(self.cw2.as_tensor())?
            .relu()?;
        let logits = h.matmul(self.cw3.as_tensor())?;
        // sigmoid(x) = (tanh(x / 2) + 1) / 2
        Ok((((logits * 0.5)?.tanh()? + 1.0)? * 0.5)?)
    }

    /// The hash encoding alone ([N, L * F], row-major), forward only.
    pub fn encode(&self, pos: &[f32]) -> Result<Vec<f32>> {
        let n = pos.len() / 3;
        let mut out = vec![0f32; n * self.config.levels * self.config.features_per_level];
        with_host(&self.table, |table| {
            self.encoder()
                .forward_slice(&self.unit(pos), table, &mut out)
        })?;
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
                    out.extend(crate::ops::density_mlp(
                        &enc,
                        enc_dim,
                        w1,
                        &w2,
                        self.config.density_bias,
                    ));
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
        let occupied: Vec<usize> = (0..pos.len() / 3)
            .filter(|&i| {
                self.cell_of([pos[3 * i], pos[3 * i + 1], pos[3 * i + 2]])
                    .is_some_and(|c| self.grid[c] > thr)
            })
            .collect();
        let pts: Vec<f32> = occupied
            .iter()
            .flat_map(|&i| [pos[3 * i], pos[3 * i + 1], pos[3 * i + 2]])
            .collect();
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
}

/// A contiguous f32 CPU tensor's values, from its storage guard.
pub(crate) fn cpu_slice<'a>(
    storage: &'a candle_core::Storage,
    layout: &candle_core::Layout,
) -> Result<&'a [f32]> {
    match (storage, layout.contiguous_offsets()) {
        (candle_core::Storage::Cpu(cpu), Some((a, b))) => Ok(&cpu.as_slice::<f32>()?[a..b]),
        _ => Err(Error::Invalid(
            "the fused training step needs contiguous f32 tensors on the CPU".into(),
        )),
    }
}

/// Run `f` on a tensor's values, in place when it is a contiguous CPU tensor, else on a host copy.
pub(crate) fn with_host<R>(t: &Tensor, f: impl FnOnce(&[f32]) -> R) -> Result<R> {
    {
        let (storage, layout) = t.storage_and_layout();
        if let (candle_core::Storage::Cpu(cpu), Some((a, b))) =
            (&*storage, layout.contiguous_offsets())
        {
            return Ok(f(&cpu.as_slice::<f32>()?[a..b]));
        }
    }
    Ok(f(&t.flatten_all()?.to_vec1::<f32>()?))
}
