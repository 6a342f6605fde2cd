//! The training loss of one batch on a `Nerf`: as a candle graph for autograd (`graph_loss`, the
//! reference, and the path for non-CPU devices) and through the fused, hand-differentiated step
//! (`fused_step`, which calls `crate::fused`).
use crate::fused::{self, HAZE_SIGMA, SOLID_SIGMA};
use crate::model::{cpu_slice, Nerf};
use crate::ops::Composite;
use crate::Result;
use candle_core::Tensor;

impl Nerf {
    /// `fused::train_step` on this network's parameters (read in place): the loss `graph_loss` builds
    /// with the same weights `w`, with its gradients left in `ws.grads`.
    #[allow(clippy::too_many_arguments)]
    pub fn fused_step(
        &self,
        pos: &[f32],
        dirs: &[f32],
        composite: &Composite,
        target: &[f32],
        bg: &[f32],
        alpha_gt: &[f32],
        inside: &[f32],
        photo: &[f32],
        w: fused::LossWeights,
        ws: &mut fused::Workspace,
    ) -> Result<fused::StepLoss> {
        let (pos, inside) = (self.unit(pos), self.unit(inside));
        let batch = fused::Batch {
            pos: &pos,
            dirs,
            composite,
            target,
            bg,
            alpha: alpha_gt,
            inside: &inside,
            photo,
        };
        let guards: Vec<_> = self.vars().iter().map(|v| v.storage_and_layout()).collect();
        let host: Vec<&[f32]> = guards
            .iter()
            .map(|(s, l)| cpu_slice(s, l))
            .collect::<Result<_>>()?;
        let encoder = self.encoder();
        let net = fused::Net {
            encoder: &encoder,
            table: host[0],
            w1: host[1],
            w2: host[2],
            c1: host[3],
            c2: host[4],
            c3: host[5],
            hidden: self.config.hidden,
            geo: self.config.geo_features,
            density_bias: self.config.density_bias,
        };
        Ok(fused::train_step(&net, &batch, w, ws))
    }

    /// The training loss as a candle graph (for autograd): the photometric MSE over each ray's
    /// background, plus the alpha, haze, photo-consistency and solid-prior terms the weights `w` turn
    /// on (a weight of 0 leaves its term out). Returns the total
    /// and the MSE alone. `fused::train_step` computes the same loss and its gradients by hand; this
    /// is the reference it is tested against, and the path for non-CPU devices.
    #[allow(clippy::too_many_arguments)]
    pub fn graph_loss(
        &self,
        pos: &[f32],
        dirs: &[f32],
        composite: &Composite,
        target: &[f32],
        bg: &[f32],
        alpha_gt: &[f32],
        inside: &[f32],
        photo: &[f32],
        w: fused::LossWeights,
    ) -> Result<(Tensor, f64)> {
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
        if w.alpha > 0.0 {
            // The pixel's alpha says how much of it the object covers: on background pixels an L1
            // loss pulls stray opacity to zero, where the colour loss over a random background
            // barely sees it.
            let a_t = Tensor::from_slice(alpha_gt, (n_rays, 1), device)?;
            loss = (loss + ((alpha - a_t)?.abs()?.mean_all()? * w.alpha)?)?;
        }
        if w.haze > 0.0 {
            // Haze: thin density (below HAZE_SIGMA) barely changes a rendering when its colour
            // matches the surface behind it, yet it moves the tau = 1 level set outwards. An L1
            // penalty on the optical depth of thin samples clears it.
            let thin = sigma.clamp(0f32, HAZE_SIGMA)?;
            loss = (loss + (thin.mean_all()? * (w.haze * w.haze_dt as f64))?)?;
        }
        if w.photo > 0.0 && photo.len() == pos.len() / 3 {
            // Each ray's expected photo-consistency cost: the samples' costs composited as a colour.
            let cost: Vec<f32> = photo.iter().flat_map(|&c| [c, 0.0, 0.0]).collect();
            let cost = Tensor::from_vec(cost, (photo.len(), 3), device)?;
            let expected = sigma.apply_op2(&cost, composite.clone())?.narrow(1, 0, 1)?;
            loss = (loss + (expected.mean_all()? * w.photo)?)?;
        }
        if w.solid > 0.0 && !inside.is_empty() {
            // Solid objects: just behind where a ray turned opaque the density stays high, so the
            // inside, which no camera sees, slices as filled rather than as noise.
            let logit =
                (self.density_head(inside)?.narrow(1, 0, 1)? + self.config.density_bias as f64)?;
            let short = (logit.neg()? + (SOLID_SIGMA.ln() as f64))?.relu()?;
            loss = (&loss + (short.sqr()?.mean_all()? * w.solid)?)?;
        }
        let mse = mse.to_scalar::<f32>()? as f64;
        Ok((loss, mse))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::FrameMap;
    use crate::ops::RaySamples;
    use crate::ModelConfig;
    use candle_core::Device;
    use std::sync::Arc;

    fn lcg(seed: &mut u64) -> f32 {
        *seed = seed
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        ((*seed >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
    }

    /// The fused step's hand-written gradients against candle's autograd of `graph_loss`, with every
    /// loss term on, on a small network with a random hash table.
    #[test]
    fn the_fused_step_matches_candle_autograd() {
        let config = ModelConfig {
            levels: 4,
            log2_table_size: 10,
            max_resolution: 64,
            hidden: 16,
            geo_features: 4,
            density_bias: 0.5,
            ..Default::default()
        };
        let nerf = Nerf::new(config, FrameMap::nerf_synthetic(), 0, &Device::Cpu).unwrap();
        let w = fused::LossWeights {
            alpha: 0.3,
            haze: 0.5,
            haze_dt: nerf.step_size(),
            solid: 0.2,
            photo: 0.7,
        };
        let mut seed = 7u64;
        let table: Vec<f32> = (0..nerf.table.elem_count())
            .map(|_| lcg(&mut seed))
            .collect();
        nerf.table
            .set(&Tensor::from_vec(table, nerf.table.shape(), &Device::Cpu).unwrap())
            .unwrap();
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
        let composite = Composite {
            samples: Arc::new(RaySamples { rays, deltas }),
        };
        let target: Vec<f32> = (0..36).map(|_| 0.5 + 0.5 * lcg(&mut seed)).collect();
        let bg: Vec<f32> = (0..36).map(|_| 0.5 + 0.5 * lcg(&mut seed)).collect();
        let alpha: Vec<f32> = (0..12).map(|k| [0.0, 1.0, 0.5][k % 3]).collect();
        let inside: Vec<f32> = (0..15).map(|_| lcg(&mut seed)).collect();
        let photo: Vec<f32> = (0..n).map(|_| 0.2 + 0.2 * lcg(&mut seed)).collect();

        let (loss, mse) = nerf
            .graph_loss(
                &pos, &dirs, &composite, &target, &bg, &alpha, &inside, &photo, w,
            )
            .unwrap();
        let grads = loss.backward().unwrap();
        let mut ws = fused::Workspace::default();
        let fused = nerf
            .fused_step(
                &pos, &dirs, &composite, &target, &bg, &alpha, &inside, &photo, w, &mut ws,
            )
            .unwrap();
        let total = loss.to_scalar::<f32>().unwrap() as f64;
        assert!(
            (fused.total - total).abs() <= 1e-5 * total.abs().max(1e-3),
            "loss {} vs {total}",
            fused.total
        );
        assert!(
            (fused.mse - mse).abs() <= 1e-6,
            "mse {} vs {mse}",
            fused.mse
        );
        let ours = [
            &ws.grads.table,
            &ws.grads.w1,
            &ws.grads.w2,
            &ws.grads.c1,
            &ws.grads.c2,
            &ws.grads.c3,
        ];
        for ((name, var), g) in Nerf::NAMES.iter().zip(nerf.vars()).zip(ours) {
            let reference = grads
                .get(var)
                .unwrap()
                .flatten_all()
                .unwrap()
                .to_vec1::<f32>()
                .unwrap();
            let scale = reference.iter().fold(0f32, |m, v| m.max(v.abs()));
            assert!(scale > 1e-6, "{name}: no gradient to compare");
            let worst = reference
                .iter()
                .zip(g.iter())
                .fold(0f32, |m, (a, b)| m.max((a - b).abs()));
            assert!(
                worst <= 1e-4 * scale,
                "{name}: fused gradient off by {worst} (largest {scale})"
            );
        }
    }
}
