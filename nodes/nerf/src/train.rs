//! The training loop: rays through random pixels (more of them near the silhouettes), marched through
//! the occupied cells, the priors' points, the loss and its gradients (fused on the CPU, autograd
//! elsewhere), Adam and the learning-rate schedule; the log it keeps; and PSNR on test views.
use crate::dataset::Dataset;
use crate::fused::{self, LossWeights};
use crate::model::{ModelConfig, Nerf};
use crate::ops::Composite;
use crate::optim::Adam;
use crate::persist::{NerfConfig, Sidecar, FORMAT};
use crate::priors::{silhouette_pixels, DepthHull, PhotoConsistency, VisualHull, EDGE_RADIUS};
use crate::settings::{LogEntry, TrainConfig};
use crate::{Error, Result};
use candle_core::Device;
use rand::{Rng, SeedableRng};
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// The loss terms' weights for one step: the settings' own, but with the alpha loss and the solid
/// prior off while the run is still `carving` (the first `carve_fraction` of it). `haze_dt` is the
/// ray step the haze penalty scales by.
fn loss_weights(settings: &TrainConfig, carving: bool, haze_dt: f32) -> LossWeights {
    let after_carving = |w: f64| if carving { 0.0 } else { w };
    LossWeights {
        alpha: after_carving(settings.alpha_weight),
        haze: settings.haze_weight,
        haze_dt,
        solid: after_carving(settings.solid_prior_weight),
        photo: settings.photo_weight,
    }
}

pub fn psnr(mse: f64) -> f64 {
    -10.0 * mse.max(1e-12).log10()
}

/// Train a model of architecture `model` on `data` with `settings`; `progress` is called after every
/// step with the latest log entry. The sidecar records the settings the run used: those given, but
/// with the alpha loss and the deep solid prior off for images without transparency.
pub fn train(
    data: &Dataset,
    model: ModelConfig,
    settings: TrainConfig,
    device: &Device,
    progress: impl FnMut(&LogEntry),
) -> Result<(Nerf, Sidecar)> {
    train_until(
        data,
        model,
        settings,
        device,
        &AtomicBool::new(false),
        progress,
    )
}

/// [`train`], stopped with an error between two steps once `stop` is set (a Ctrl-C's flag).
pub fn train_until(
    data: &Dataset,
    model: ModelConfig,
    mut settings: TrainConfig,
    device: &Device,
    stop: &AtomicBool,
    mut progress: impl FnMut(&LogEntry),
) -> Result<(Nerf, Sidecar)> {
    if (settings.alpha_weight > 0.0 || settings.solid_prior_max_depth > 0.0)
        && data
            .images
            .iter()
            .all(|img| img.iter().all(|p| p[3] >= 1.0))
    {
        // RGB images (a user's capture): alpha 1 everywhere says nothing about where the object is,
        // and the silhouettes' visual hull would be the whole box.
        tracing::warn!("the training images have no transparency: the alpha loss and the deep solid prior are off for this run");
        settings.alpha_weight = 0.0;
        settings.solid_prior_max_depth = 0.0;
    }
    model.validate()?;
    settings.validate()?;
    let mut nerf = Nerf::new(model, data.frame.clone(), settings.seed, device)?;
    let mut rng = rand::rngs::StdRng::seed_from_u64(settings.seed ^ 0x9e37_79b9);
    let mut adam = Adam::default();
    let mut workspace = fused::Workspace::default();
    let started = std::time::Instant::now();
    let mut log = Vec::new();
    let mut n_rays = 1024usize;
    let sizes: Vec<usize> = data.images.iter().map(|i| i.len()).collect();
    let total: usize = sizes.iter().sum();
    let edges = if settings.edge_fraction > 0.0 {
        silhouette_pixels(data)
    } else {
        Vec::new()
    };
    let hull = (settings.solid_prior_max_depth > 0.0 && settings.carve_fraction == 0.0)
        .then(|| VisualHull::new(data, EDGE_RADIUS as usize));
    let mut depth_hull: Option<DepthHull> = None;
    let mut carving = settings.carve_fraction > 0.0;
    let photo = (settings.photo_weight > 0.0).then(|| PhotoConsistency::new(data));
    let mut step = 0;
    let mut last: Option<LogEntry> = None;
    // Seconds spent in: grid updates, ray generation, marching, forward (the fused step: forward and
    // backward), autograd's backward, Adam.
    let mut prof = [0f64; 6];
    while step < settings.steps && started.elapsed().as_secs_f64() < settings.max_seconds {
        if stop.load(Ordering::Relaxed) {
            return Err(Error::Interrupted { steps: step });
        }
        if step % 16 == 0 {
            let t = std::time::Instant::now();
            nerf.update_grid(&mut rng)?;
            prof[0] += t.elapsed().as_secs_f64();
        }
        // The share of the run used: of the steps, or of the wall time when that ends the run first.
        let used = (step as f64 / settings.steps as f64)
            .max(started.elapsed().as_secs_f64() / settings.max_seconds);
        if carving && used >= settings.carve_fraction {
            carving = false;
            let t = std::time::Instant::now();
            if settings.solid_prior_max_depth > 0.0 {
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
            let (img, k) = if !edges.is_empty() && rng.random::<f64>() < settings.edge_fraction {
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
            let (u, v) = (
                (k as u32 % cam.width) as f64 + rng.random::<f64>(),
                (k as u32 / cam.width) as f64 + rng.random::<f64>(),
            );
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
        let behind = settings.solid_prior_depth_steps * nerf.step_size();
        let mut inside = Vec::with_capacity(6 * opaque.len());
        for o in opaque.iter().filter(|_| !carving) {
            inside.extend((0..3).map(|c| o.at[c] + behind * o.dir[c]));
            if let Some(hull) = &hull {
                let depth = behind + rng.random::<f32>() * settings.solid_prior_max_depth;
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
                    samples
                        .map(|s| {
                            pc.cost(
                                data,
                                img,
                                px,
                                [
                                    marched.pos[3 * s],
                                    marched.pos[3 * s + 1],
                                    marched.pos[3 * s + 2],
                                ],
                            )
                        })
                        .collect()
                })
                .collect::<Vec<Vec<f32>>>()
                .concat(),
            None => Vec::new(),
        };
        prof[2] += t_compact.elapsed().as_secs_f64();
        let t_fwd = std::time::Instant::now();
        let m = marched.samples.deltas.len();
        // The learning-rate schedule counts the wall time too only with `time_schedule`.
        let spent = if settings.time_schedule {
            used
        } else {
            step as f64 / settings.steps as f64
        };
        let lr = settings.lr
            * if spent >= 0.9 {
                0.1
            } else if spent >= 0.75 {
                0.33
            } else {
                1.0
            };
        let weights = loss_weights(&settings, carving, nerf.step_size());
        let loss = if m == 0 {
            // Every ray missed the occupied cells: the prediction is the background, exactly.
            target
                .iter()
                .zip(&bg)
                .map(|(t, b)| ((t - b) as f64).powi(2))
                .sum::<f64>()
                / target.len() as f64
        } else if device.is_cpu() {
            let composite = Composite {
                samples: Arc::new(marched.samples),
            };
            let step_loss = nerf.fused_step(
                &marched.pos,
                &marched.dirs,
                &composite,
                &target,
                &bg,
                &alpha_gt,
                &inside,
                &photo_cost,
                weights,
                &mut workspace,
            )?;
            prof[3] += t_fwd.elapsed().as_secs_f64();
            let t_adam = std::time::Instant::now();
            let g = &workspace.grads;
            adam.step_in_place(
                &nerf.vars(),
                [&g.table, &g.w1, &g.w2, &g.c1, &g.c2, &g.c3],
                lr,
            )?;
            prof[5] += t_adam.elapsed().as_secs_f64();
            step_loss.mse
        } else {
            let composite = Composite {
                samples: Arc::new(marched.samples),
            };
            let (loss, mse) = nerf.graph_loss(
                &marched.pos,
                &marched.dirs,
                &composite,
                &target,
                &bg,
                &alpha_gt,
                &inside,
                &photo_cost,
                weights,
            )?;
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
        let entry = LogEntry {
            step,
            seconds: started.elapsed().as_secs_f64(),
            loss,
            psnr_db: psnr(loss),
            rays: n_rays,
            samples: m,
        };
        progress(&entry);
        if step % 50 == 0 || step == 1 {
            log.push(entry.clone());
        }
        last = Some(entry);
        // Aim the next batch at the sample budget.
        let per_ray = (m.max(1) as f64 / n_rays as f64).max(1.0);
        n_rays = ((settings.target_samples as f64 / per_ray) as usize).clamp(256, 1 << 14);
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
    if settings.prune_floaters {
        let cleared = nerf.prune_floaters();
        tracing::info!("cleared {cleared} occupancy cells not connected to the object");
    }
    let train_seconds = started.elapsed().as_secs_f64();
    let sidecar = Sidecar {
        format: FORMAT.into(),
        config: NerfConfig {
            model: nerf.config.clone(),
            train: settings,
        },
        frame: data.frame.clone(),
        dataset: data.dir.display().to_string(),
        train_seconds,
        steps: step,
        log,
    };
    Ok((nerf, sidecar))
}

/// Mean test-view PSNR over a white background (Blender convention), with the per-view figures.
pub fn test_psnr(nerf: &Nerf, data: &Dataset) -> Result<(f64, Vec<f64>)> {
    let mut views = Vec::new();
    for (cam, img) in data.cameras.iter().zip(&data.images) {
        let pred = nerf.render_image(cam, [1.0; 3])?;
        let mse = pred
            .iter()
            .zip(img)
            .map(|(p, t)| {
                (0..3)
                    .map(|c| ((p[c] - (t[c] * t[3] + 1.0 - t[3])) as f64).powi(2))
                    .sum::<f64>()
            })
            .sum::<f64>()
            / (3 * pred.len()) as f64;
        views.push(psnr(mse));
    }
    let mean = views.iter().sum::<f64>() / views.len().max(1) as f64;
    Ok((mean, views))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{Camera, FrameMap};
    use nalgebra::Point3;

    /// The carving schedule is a value the loop computes: the alpha loss and the solid prior are 0
    /// while carving and the settings' own after it; the other terms are never touched.
    #[test]
    fn carving_turns_the_alpha_loss_and_the_solid_prior_off_and_nothing_else() {
        let s = TrainConfig {
            alpha_weight: 0.3,
            solid_prior_weight: 0.2,
            haze_weight: 0.5,
            photo_weight: 0.7,
            carve_fraction: 0.5,
            ..Default::default()
        };
        let w = loss_weights(&s, true, 0.01);
        assert_eq!(
            (w.alpha, w.solid, w.haze, w.photo, w.haze_dt),
            (0.0, 0.0, 0.5, 0.7, 0.01)
        );
        let w = loss_weights(&s, false, 0.01);
        assert_eq!(
            (w.alpha, w.solid, w.haze, w.photo, w.haze_dt),
            (0.3, 0.2, 0.5, 0.7, 0.01)
        );
    }

    /// Training with the photo-consistency loss and a carving phase runs through the switch to the
    /// priors (the depth hull built from the NeRF itself) with a finite loss.
    #[test]
    fn carving_then_priors_trains() {
        let cameras: Vec<Camera> = [[3.0, 0.0, 0.5], [0.0, 3.0, 0.5], [-3.0, 0.3, 0.5]]
            .iter()
            .map(|e| Camera::look_at(Point3::from(*e), Point3::origin(), 16, 0.6911))
            .collect();
        // A disc of object in the middle of each view, over transparency.
        let images: Vec<Vec<[f32; 4]>> = (0..3)
            .map(|_| {
                (0..256)
                    .map(|k| {
                        let (x, y) = ((k % 16) as f32 - 7.5, (k / 16) as f32 - 7.5);
                        if x * x + y * y < 16.0 {
                            [0.2, 0.6, 0.4, 1.0]
                        } else {
                            [0.0; 4]
                        }
                    })
                    .collect()
            })
            .collect();
        let data = Dataset {
            dir: "x".into(),
            split: "train".into(),
            cameras,
            images,
            frame: FrameMap::nerf_synthetic(),
        };
        let model = ModelConfig {
            levels: 4,
            log2_table_size: 10,
            max_resolution: 32,
            grid_resolution: 8,
            hidden: 16,
            ..Default::default()
        };
        let settings = TrainConfig {
            steps: 6,
            target_samples: 1024,
            photo_weight: 1.0,
            carve_fraction: 0.5,
            ..Default::default()
        };
        let mut losses = Vec::new();
        let (nerf, sidecar) = train(&data, model.clone(), settings.clone(), &Device::Cpu, |e| {
            losses.push(e.loss)
        })
        .unwrap();
        assert_eq!(sidecar.steps, 6);
        assert!(losses.iter().all(|l| l.is_finite()), "{losses:?}");
        assert_eq!(
            (
                sidecar.config.train.photo_weight,
                sidecar.config.train.carve_fraction
            ),
            (1.0, 0.5)
        );
        // The run's settings and the model's architecture come back as given: carving changed neither.
        assert_eq!(
            (&sidecar.config.train, &sidecar.config.model, &nerf.config),
            (&settings, &model, &model)
        );
    }

    /// A capture without transparency trains without the alpha loss and the deep solid prior (its
    /// sidecar says so); one with transparent pixels keeps them.
    #[test]
    fn rgb_images_turn_the_alpha_loss_and_the_deep_prior_off() {
        let cameras: Vec<Camera> = [[3.0, 0.0, 0.5], [0.0, 3.0, 0.5]]
            .iter()
            .map(|e| Camera::look_at(Point3::from(*e), Point3::origin(), 16, 0.6911))
            .collect();
        let model = ModelConfig {
            levels: 4,
            log2_table_size: 10,
            max_resolution: 32,
            grid_resolution: 8,
            hidden: 16,
            ..Default::default()
        };
        let config = TrainConfig {
            steps: 2,
            target_samples: 1024,
            ..Default::default()
        };
        let mut images = vec![vec![[0.5, 0.5, 0.5, 1.0]; 256]; 2];
        let data = |images: Vec<Vec<[f32; 4]>>| Dataset {
            dir: "x".into(),
            split: "train".into(),
            cameras: cameras.clone(),
            images,
            frame: FrameMap::nerf_synthetic(),
        };
        let (_, rgb) = train(
            &data(images.clone()),
            model.clone(),
            config.clone(),
            &Device::Cpu,
            |_| {},
        )
        .unwrap();
        assert_eq!(
            (
                rgb.config.train.alpha_weight,
                rgb.config.train.solid_prior_max_depth
            ),
            (0.0, 0.0)
        );
        images[0][0][3] = 0.0;
        let (_, rgba) = train(&data(images), model, config.clone(), &Device::Cpu, |_| {}).unwrap();
        assert_eq!(
            (
                rgba.config.train.alpha_weight,
                rgba.config.train.solid_prior_max_depth
            ),
            (config.alpha_weight, config.solid_prior_max_depth)
        );
        assert!(config.alpha_weight > 0.0 && config.solid_prior_max_depth > 0.0);
    }
}
