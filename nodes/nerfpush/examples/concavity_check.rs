//! Where a trained NeRF puts matter the object's mesh does not have, and whether the cameras could
//! have shown it: a diagnostic for concavities (the YCB clamp's channels) that a NeRF fills in.
//!
//! `cargo run --release -p nerfpush --example concavity_check -- MODEL DATASET [TEST_VIEW OUT.png]`
//! (the object's mesh and `slice_z_m` from the data directory, `$NERFPUSH_DATA` or `data/`)
//!
//! 1. The cells of the slice at the object's `slice_z_m` (128 x 128) above tau = 1 that lie outside the
//!    mesh's exact cross-section, and for each, how many training cameras see it: the segment from the
//!    camera to it crosses no triangle of the mesh (parry3d ray casts).
//! 2. With TEST_VIEW, that test view's pixels where the point at which the NeRF's transmittance falls to
//!    0.5 lies more than 3 mm in front of the mesh's first hit, and a PNG of that depth difference
//!    (red: NeRF in front, blue: behind, 25 levels per mm; yellow: NeRF only, green: mesh only).
use nerf::{dataset::Dataset, mesh::ColoredMesh, surface, Nerf};
use parry3d::math::Vector;
use parry3d::query::{Ray, RayCast};
use parry3d::shape::TriMesh;
use std::path::Path;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() != 2 && args.len() != 4 {
        anyhow::bail!("usage: concavity_check MODEL DATASET [TEST_VIEW OUT.png]");
    }
    let (nerf, sidecar) = Nerf::load(Path::new(&args[0]), &candle_core::Device::Cpu)?;
    let train = Dataset::load(Path::new(&args[1]), "train")?;
    let object = sidecar
        .frame
        .object
        .clone()
        .ok_or_else(|| anyhow::anyhow!("the model names no object"))?;
    let data_dir = assets::data_dir();
    let info = assets::ObjectInfo::load(&data_dir, &object)?;
    let mesh = ColoredMesh::from_urdf_visuals(&info.urdf_path(&data_dir))?;
    let info_z = info.slice_z_m;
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
    let first_hit = |o: [f64; 3], d: [f64; 3], max: f64| {
        let ray = Ray::new(
            Vector::new(o[0] as f32, o[1] as f32, o[2] as f32),
            Vector::new(d[0] as f32, d[1] as f32, d[2] as f32),
        );
        trimesh
            .cast_local_ray(&ray, max as f32, false)
            .map(|t| t as f64)
    };

    let slice = surface::slice(&nerf, info_z, 128)?;
    let object_z = frame.world_z_to_object(info_z);
    let segments = mesh.cross_section(object_z);
    // For each cell above tau outside the section, the training views that see it.
    let mut counts = Vec::new();
    for j in 0..slice.res {
        for i in 0..slice.res {
            let (x, y) = (
                slice.x0 + (i as f64 + 0.5) * slice.cell,
                slice.y0 + (j as f64 + 0.5) * slice.cell,
            );
            if slice.sigma[j * slice.res + i] <= 1.0
                || planar::segments::inside_robust(&segments, x, y)
            {
                continue;
            }
            let p = frame.object_to_nerf([x, y, object_z]);
            let views = train
                .cameras
                .iter()
                .filter(|cam| {
                    let o = [cam.origin.x, cam.origin.y, cam.origin.z];
                    let d = [p[0] - o[0], p[1] - o[1], p[2] - o[2]];
                    let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                    first_hit(o, d.map(|v| v / len), len * 0.999).is_none()
                })
                .count();
            counts.push(views);
        }
    }
    let excess = counts.len();
    let area_cm2 = excess as f64 * slice.cell * slice.cell * 1e4;
    println!("slice at z = {info_z:.4} m: {excess} cells ({area_cm2:.1} cm^2) above tau outside the mesh's section");
    let mut seen_by = vec![0usize; 12];
    for &v in &counts {
        seen_by[v.min(11)] += 1;
    }
    counts.sort_unstable();
    let median = counts.get(counts.len() / 2).copied().unwrap_or(0);
    println!(
        "training views that see each of them, 0..=10 and 11+: {seen_by:?}; median {median} of {}",
        train.cameras.len()
    );

    if args.len() == 4 {
        let test = Dataset::load(Path::new(&args[1]), "test")?;
        let k: usize = args[2].parse()?;
        let cam = test
            .cameras
            .get(k)
            .ok_or_else(|| anyhow::anyhow!("the test split has {} views", test.cameras.len()))?;
        let mm_per_unit = 1e3 / frame.scale;
        let mut img = image::RgbImage::new(cam.width, cam.height);
        let (mut both, mut front) = (0, 0);
        for y in 0..cam.height {
            let rays: Vec<_> = (0..cam.width)
                .map(|x| (cam.origin, cam.ray_dir(x as f64 + 0.5, y as f64 + 0.5)))
                .collect();
            let (_, opaque) = nerf.march_until_opaque(&rays, None, 0.5)?;
            let mut nerf_at = vec![None; rays.len()];
            for q in opaque {
                nerf_at[q.ray] = Some(q.at);
            }
            for (x, ((o, d), at)) in rays.iter().zip(nerf_at).enumerate() {
                let nerf_t = at.map(|at| (0..3).map(|c| (at[c] as f64 - o[c]) * d[c]).sum::<f64>());
                let mesh_t = first_hit([o.x, o.y, o.z], [d.x, d.y, d.z], 100.0);
                let px = match (nerf_t, mesh_t) {
                    (Some(n), Some(m)) => {
                        both += 1;
                        let gap = (m - n) * mm_per_unit;
                        front += (gap > 3.0) as usize;
                        let v = (gap.abs() * 25.0).min(255.0) as u8;
                        if gap > 0.0 {
                            [v, 40, 40]
                        } else {
                            [40, 40, v]
                        }
                    }
                    (Some(_), None) => [255, 255, 0],
                    (None, Some(_)) => [0, 255, 0],
                    (None, None) => [0, 0, 0],
                };
                img.put_pixel(x as u32, y, image::Rgb(px));
            }
        }
        img.save(&args[3])?;
        println!("test view {k}: {both} pixels on both; the NeRF more than 3 mm in front of the mesh in {front}; {}", args[3]);
    }
    Ok(())
}
