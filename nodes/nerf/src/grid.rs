//! The occupancy grid: per cell of a `grid_resolution`^3 grid over the NeRF box, a decaying maximum
//! of the density seen there. Marching skips the cells below its threshold, the surface query counts
//! their density as 0, training re-estimates it, and after training the cells apart from the object
//! (floaters) are cleared.
use crate::model::Nerf;
use crate::Result;
use rand::Rng;

impl Nerf {
    pub(crate) fn grid_threshold(&self) -> f32 {
        let mean =
            self.grid.iter().map(|&v| v.min(1e6) as f64).sum::<f64>() / self.grid.len() as f64;
        (mean as f32).min(0.5)
    }

    pub(crate) fn cell_of(&self, p: [f32; 3]) -> Option<usize> {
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

    /// Re-estimate the occupancy grid: the density at a random point of every cell, against the old
    /// value decayed. Instant-NGP decays by 0.95 over tens of thousands of steps; our runs are a few
    /// thousand steps, so the memory is shorter (0.8 per update, one update every 16 steps).
    pub(crate) fn update_grid(&mut self, rng: &mut rand::rngs::StdRng) -> Result<()> {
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
            *c = if out {
                0.0
            } else if *c == f32::MAX {
                s
            } else {
                (*c * 0.8).max(s)
            };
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
        let Some(keep) = (0..sizes.len()).max_by_key(|&i| sizes[i]) else {
            return 0;
        };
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
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::FrameMap;
    use crate::ModelConfig;
    use candle_core::Device;
    use rand::SeedableRng;

    #[test]
    fn floaters_apart_from_the_object_are_pruned() {
        let config = ModelConfig {
            levels: 4,
            log2_table_size: 10,
            max_resolution: 32,
            grid_resolution: 8,
            hidden: 16,
            ..Default::default()
        };
        let mut nerf = Nerf::new(config, FrameMap::nerf_synthetic(), 0, &Device::Cpu).unwrap();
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
        assert_eq!(
            (nerf.grid[cell(7, 0, 7)], nerf.grid[cell(7, 1, 7)]),
            (0.0, 0.0)
        );
        assert_eq!(
            (nerf.grid[cell(3, 3, 3)], nerf.grid[cell(5, 5, 5)]),
            (50.0, 50.0)
        );
        assert_eq!(nerf.prune_floaters(), 0);
    }

    #[test]
    fn space_outside_the_bound_sphere_stays_empty() {
        let config = ModelConfig {
            levels: 4,
            log2_table_size: 10,
            max_resolution: 32,
            grid_resolution: 8,
            hidden: 16,
            ..Default::default()
        };
        let frame = FrameMap {
            bound_radius: Some(1.0),
            aabb: [[-1.05; 3], [1.05; 3]],
            ..FrameMap::nerf_synthetic()
        };
        let mut nerf = Nerf::new(config.clone(), frame, 0, &Device::Cpu).unwrap();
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
        assert!(
            cut as f64 > (4.0 / 3.0 * std::f64::consts::PI) / 2.1f64.powi(3) * (g * g * g) as f64,
            "{cut}"
        );
        // Without a bound, every cell is live.
        let free = Nerf::new(config.clone(), FrameMap::nerf_synthetic(), 0, &Device::Cpu).unwrap();
        assert!(free.outside_bound.iter().all(|&o| !o));
        // A bound that is no radius is refused.
        for r in [0.0, -1.0, f64::NAN] {
            let bad = FrameMap {
                bound_radius: Some(r),
                ..FrameMap::nerf_synthetic()
            };
            let err = Nerf::new(config.clone(), bad, 0, &Device::Cpu)
                .err()
                .expect("refused")
                .to_string();
            assert!(err.contains("bound_radius"), "{err}");
        }
    }
}
