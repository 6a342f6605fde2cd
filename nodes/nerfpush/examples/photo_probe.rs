//! The multi-view photo-consistency cost (`nerf::PhotoConsistency`) along the rays of
//! one training view where a trained NeRF's surface lies more than 5 mm in front of the mesh (the
//! clamp's lidded channels), averaged over those pixels, against the depth relative to the mesh's
//! first hit: whether the images can tell the lid from the channel's floor, and by how much.
//!
//! `cargo run --release -p nerfpush --example photo_probe -- MODEL DATASET TRAIN_VIEW`
//! (the object's mesh from the data directory, `$NERFPUSH_DATA` or `data/`)
use nerf::dataset::Dataset;
use nerf::mesh::ColoredMesh;
use nerf::{Nerf, PhotoConsistency};
use parry3d::math::Vector;
use parry3d::query::{Ray, RayCast};
use parry3d::shape::TriMesh;
use std::path::Path;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() != 3 {
        anyhow::bail!("usage: photo_probe MODEL DATASET TRAIN_VIEW");
    }
    let (nerf, sidecar) = Nerf::load(Path::new(&args[0]), &candle_core::Device::Cpu)?;
    let train = Dataset::load(Path::new(&args[1]), "train")?;
    let view: usize = args[2].parse()?;
    let cam = train
        .cameras
        .get(view)
        .ok_or_else(|| anyhow::anyhow!("the train split has {} views", train.cameras.len()))?;
    let object = sidecar
        .frame
        .object
        .clone()
        .ok_or_else(|| anyhow::anyhow!("the model names no object"))?;
    let data_dir = assets::data_dir();
    let info = assets::ObjectInfo::load(&data_dir, &object)?;
    let mesh = ColoredMesh::from_urdf_visuals(&info.urdf_path(&data_dir))?;
    let frame = &train.frame;
    let vertices: Vec<Vector> = mesh
        .vertices
        .iter()
        .map(|v| {
            let p = frame.object_to_nerf([v.x, v.y, v.z]);
            Vector::new(p[0] as f32, p[1] as f32, p[2] as f32)
        })
        .collect();
    let trimesh =
        TriMesh::new(vertices, mesh.triangles.clone()).map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let pc = PhotoConsistency::new(&train);
    let mm = 1e3 / frame.scale;
    let offsets: Vec<f64> = (-20..=4).map(|k| k as f64).collect();
    let mut sums = vec![0f64; offsets.len()];
    let (mut n, mut gaps) = (0usize, 0f64);
    for y in 0..cam.height {
        let rays: Vec<_> = (0..cam.width)
            .map(|x| (cam.origin, cam.ray_dir(x as f64 + 0.5, y as f64 + 0.5)))
            .collect();
        let (_, opaque) = nerf.march_until_opaque(&rays, None, 0.5)?;
        for q in opaque {
            let (o, d) = rays[q.ray];
            let nerf_t = (0..3).map(|c| (q.at[c] as f64 - o[c]) * d[c]).sum::<f64>();
            let ray = Ray::new(
                Vector::new(o.x as f32, o.y as f32, o.z as f32),
                Vector::new(d.x as f32, d.y as f32, d.z as f32),
            );
            let Some(mesh_t) = trimesh.cast_local_ray(&ray, 100.0, false) else {
                continue;
            };
            let gap = (mesh_t as f64 - nerf_t) * mm;
            let k = (y * cam.width) as usize + q.ray;
            if train.images[view][k][3] < 0.999 || gap < 5.0 {
                continue;
            }
            n += 1;
            gaps += gap;
            let px = pc.pixel(view, k);
            for (s, off) in sums.iter_mut().zip(&offsets) {
                let p = o + d * (mesh_t as f64 + off / mm);
                *s += pc.cost(&train, view, px, [p.x as f32, p.y as f32, p.z as f32]) as f64;
            }
        }
    }
    println!("train view {view}: {n} covered pixels where the NeRF's surface is more than 5 mm in front of the mesh (mean {:.1} mm)", gaps / n.max(1) as f64);
    println!("depth from the mesh's surface (mm, - is towards the camera), mean cost");
    for (s, off) in sums.iter().zip(&offsets) {
        println!("{off:+4.0}  {:.4}", s / n.max(1) as f64);
    }
    Ok(())
}
