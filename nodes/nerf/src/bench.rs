//! `nerfpush bench nerf`: hash-encoding and density throughput on random points of the NeRF's
//! box, and the wall time of a 256 x 256 surface query (check, slice, contour), medians of
//! repeated runs.
use crate::{surface, Nerf};
use crate::{Error, Result};
use rand::{Rng, SeedableRng};
use serde::Serialize;
use std::time::Instant;

#[derive(Debug, Clone, Serialize)]
pub struct NerfBench {
    pub points: usize,
    pub threads: usize,
    pub hash_encode_points_per_s: f64,
    pub density_points_per_s: f64,
    pub get_surface_256_ms: f64,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The figures for `model` on `points` random points (seeded), on rayon's threads.
pub fn run(model: &Nerf, points: usize) -> Result<NerfBench> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(1);
    let [lo, hi] = model.frame.aabb;
    let pts: Vec<f32> = (0..points)
        .flat_map(|_| {
            (0..3)
                .map(|k| rng.random_range(lo[k]..hi[k]) as f32)
                .collect::<Vec<_>>()
        })
        .collect();
    let time = |f: &mut dyn FnMut() -> Result<()>| -> Result<f64> {
        f()?;
        let mut v = Vec::new();
        for _ in 0..5 {
            let t = Instant::now();
            f()?;
            v.push(t.elapsed().as_secs_f64());
        }
        Ok(median(v))
    };
    let enc_s = time(&mut || model.encode(&pts).map(|_| ()))?;
    let dens_s = time(&mut || model.density(&pts).map(|_| ()))?;
    let z = model.frame.com_height_m;
    let mut surf = Vec::new();
    for _ in 0..11 {
        let t = Instant::now();
        let s = surface::query(model, z, 1.0, 256, 64);
        surf.push(t.elapsed().as_secs_f64() * 1e3);
        // A slice with nothing above tau still times the query; a refused one times nothing.
        if let Err(e @ surface::SurfaceError::Invalid(_)) = &s {
            return Err(Error::Invalid(format!(
                "the benchmark's query at z = {z} m: {e}"
            )));
        }
        std::hint::black_box(s.ok());
    }
    Ok(NerfBench {
        points,
        threads: rayon::current_num_threads(),
        hash_encode_points_per_s: points as f64 / enc_s,
        density_points_per_s: points as f64 / dens_s,
        get_surface_256_ms: median(surf),
    })
}
