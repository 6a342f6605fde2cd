//! Rays through the NeRF box: the ray/box intersection, marching through the occupied cells up to
//! where each ray turns opaque (the samples training and rendering use, and where the rays stopped),
//! and rendering rays and whole images by compositing those samples.
use crate::camera::Camera;
use crate::model::Nerf;
use crate::ops::{Composite, RaySamples};
use crate::Result;
use nalgebra::{Point3, Vector3};
use rand::Rng;
use rayon::prelude::*;
use std::sync::Arc;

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

/// Ray-box intersection: the entry and exit distances, if any.
pub fn ray_aabb(
    o: &Point3<f64>,
    d: &Vector3<f64>,
    lo: [f64; 3],
    hi: [f64; 3],
) -> Option<(f64, f64)> {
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
    /// March rays through the occupied cells in rounds of a few samples per ray, with densities from a
    /// forward pass, and keep each ray's samples up to where its transmittance falls below `eps`: the
    /// samples behind an opaque surface carry no gradient and are never evaluated. Also returns, for
    /// each ray that became opaque, that sample and the ray's direction.
    pub fn march_until_opaque(
        &self,
        rays: &[(Point3<f64>, Vector3<f64>)],
        jitter: Option<&mut rand::rngs::StdRng>,
        eps: f32,
    ) -> Result<(Marched, Vec<Opaque>)> {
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
                Some((t0, t1)) => Ray {
                    t: t0,
                    t1,
                    trans: 1.0,
                    active: true,
                    kept: Vec::new(),
                    opaque: None,
                },
                None => Ray {
                    t: 0.0,
                    t1: 0.0,
                    trans: 1.0,
                    active: false,
                    kept: Vec::new(),
                    opaque: None,
                },
            })
            .collect();
        match jitter {
            Some(rng) => state
                .iter_mut()
                .for_each(|r| r.t += rng.random::<f64>() * dt),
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
                            r.opaque = Some(Opaque {
                                at: *q,
                                dir: [d.x as f32, d.y as f32, d.z as f32],
                                ray: i,
                            });
                        }
                    }
                    k += 1;
                }
            }
        }
        let total: usize = state.iter().map(|r| r.kept.len()).sum();
        let mut m = Marched {
            pos: Vec::with_capacity(3 * total),
            dirs: Vec::with_capacity(3 * total),
            samples: RaySamples {
                rays: Vec::with_capacity(rays.len()),
                deltas: vec![dt as f32; total],
            },
        };
        let mut opaque = Vec::new();
        for (r, (_, d)) in state.iter().zip(rays) {
            m.samples
                .rays
                .push((m.pos.len() as u32 / 3, r.kept.len() as u32));
            for q in &r.kept {
                m.pos.extend_from_slice(q);
                m.dirs
                    .extend_from_slice(&[d.x as f32, d.y as f32, d.z as f32]);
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
            let comp = Composite {
                samples: Arc::new(m.samples),
            }
            .forward_slice(&sigma, &rgb);
            out.extend(comp.chunks(4).map(|c| [c[0], c[1], c[2], c[3]]));
        }
        Ok(out)
    }

    /// A whole image over a background colour.
    pub fn render_image(&self, cam: &Camera, background: [f32; 3]) -> Result<Vec<[f32; 3]>> {
        let rays: Vec<_> = (0..cam.height)
            .flat_map(|v| (0..cam.width).map(move |u| (u, v)))
            .map(|(u, v)| (cam.origin, cam.ray_dir(u as f64 + 0.5, v as f64 + 0.5)))
            .collect();
        Ok(self
            .render_rays(&rays)?
            .into_iter()
            .map(|c| {
                [
                    c[0] + (1.0 - c[3]) * background[0],
                    c[1] + (1.0 - c[3]) * background[1],
                    c[2] + (1.0 - c[3]) * background[2],
                ]
            })
            .collect())
    }
}
