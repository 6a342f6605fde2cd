//! Posed renders of an object's visual mesh in the NeRF-synthetic (Blender) format: a z-buffer
//! rasteriser with supersampled edges, two-light Lambert shading fixed in the object's frame (so the
//! colour of a surface point does not depend on the view), transparent background, RGBA PNGs and
//! `transforms_{train,val,test}.json`.
use crate::camera::{Camera, FrameMap};
use crate::mesh::ColoredMesh;
use crate::{Error, Result};
use nalgebra::{Point3, Vector3};
use rayon::prelude::*;
use serde::Serialize;
use std::path::Path;

#[derive(Debug, Clone)]
pub struct RenderOptions {
    pub train_views: usize,
    pub val_views: usize,
    pub test_views: usize,
    pub size: u32,
    /// Horizontal field of view (rad); Blender's synthetic scenes use 0.6911.
    pub camera_angle_x: f64,
    /// Camera distance from the object's centre, in NeRF units (the object fits a unit sphere).
    pub camera_distance: f64,
    /// Supersampling per axis for anti-aliased edges.
    pub supersample: u32,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            train_views: 100,
            val_views: 10,
            test_views: 20,
            size: 256,
            camera_angle_x: 0.6911,
            camera_distance: 3.2,
            supersample: 3,
        }
    }
}

/// The mapping that puts the mesh's bounding box centre at the NeRF origin and its bounding sphere in
/// the unit sphere, inside the box [-1.05, 1.05]^3. The sphere is the data's `bound_radius`: the
/// cameras frame the object so tightly that the box's corners beyond it are only ever seen over the
/// object or out of frame, where training cannot clear a floater.
pub fn frame_for(mesh: &ColoredMesh, object: &str, com_height_m: f64) -> FrameMap {
    let (lo, hi) = mesh.bounds();
    let centre = nalgebra::center(&lo, &hi);
    let radius = mesh
        .vertices
        .iter()
        .map(|v| (v - centre).norm())
        .fold(0.0, f64::max)
        .max(1e-6);
    FrameMap {
        object: Some(object.to_string()),
        scale: 1.0 / radius,
        offset_m: [centre.x, centre.y, centre.z],
        com_height_m,
        aabb: [[-1.05; 3], [1.05; 3]],
        bound_radius: Some(1.0),
    }
}

/// `n` directions spread evenly over the sphere (a Fibonacci lattice), rotated by `phase` turns.
pub fn sphere_directions(n: usize, phase: f64) -> Vec<Vector3<f64>> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..n)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let r = (1.0 - z * z).sqrt();
            let a = golden * i as f64 + phase * std::f64::consts::TAU;
            Vector3::new(r * a.cos(), r * a.sin(), z)
        })
        .collect()
}

/// Draw the mesh (already in the NeRF frame) as straight-alpha RGBA, 8 bits, sRGB.
pub fn render(mesh: &ColoredMesh, cam: &Camera, supersample: u32) -> image::RgbaImage {
    let k = supersample.max(1);
    let (w, h) = (cam.width * k, cam.height * k);
    let mut big = cam.clone();
    big.width = w;
    big.height = h;
    big.fx *= k as f64;
    big.fy *= k as f64;
    big.cx *= k as f64;
    big.cy *= k as f64;
    let mut depth = vec![f64::INFINITY; (w * h) as usize];
    let mut color = vec![[0f32; 3]; (w * h) as usize];
    let key = Vector3::new(0.3, 0.5, 1.0).normalize();
    let fill = Vector3::new(-0.5, -0.3, -0.4).normalize();
    for t in 0..mesh.triangles.len() {
        let p = mesh.triangle(t);
        let Some(q) = p
            .iter()
            .map(|v| big.project(v).filter(|q| q.2 > 1e-3))
            .collect::<Option<Vec<_>>>()
        else {
            continue;
        };
        let mut n = (p[1] - p[0]).cross(&(p[2] - p[0]));
        if n.norm() < 1e-18 {
            continue;
        }
        n = n.normalize();
        if n.dot(&(big.origin - p[0])) < 0.0 {
            n = -n;
        }
        let shade = (0.25 + 0.65 * n.dot(&key).max(0.0) + 0.25 * n.dot(&fill).max(0.0)) as f32;
        let base = mesh.colors[t];
        let c = [
            (base[0] * shade).min(1.0),
            (base[1] * shade).min(1.0),
            (base[2] * shade).min(1.0),
        ];
        let area = (q[1].0 - q[0].0) * (q[2].1 - q[0].1) - (q[1].1 - q[0].1) * (q[2].0 - q[0].0);
        if area.abs() < 1e-12 {
            continue;
        }
        let x0 = q
            .iter()
            .map(|v| v.0)
            .fold(f64::INFINITY, f64::min)
            .floor()
            .max(0.0) as u32;
        let x1 = q
            .iter()
            .map(|v| v.0)
            .fold(f64::NEG_INFINITY, f64::max)
            .ceil()
            .min(w as f64 - 1.0);
        let y0 = q
            .iter()
            .map(|v| v.1)
            .fold(f64::INFINITY, f64::min)
            .floor()
            .max(0.0) as u32;
        let y1 = q
            .iter()
            .map(|v| v.1)
            .fold(f64::NEG_INFINITY, f64::max)
            .ceil()
            .min(h as f64 - 1.0);
        if x1 < 0.0 || y1 < 0.0 {
            continue;
        }
        for y in y0..=(y1 as u32) {
            for x in x0..=(x1 as u32) {
                let (px, py) = (x as f64 + 0.5, y as f64 + 0.5);
                let e = |a: usize, b: usize| {
                    (q[b].0 - q[a].0) * (py - q[a].1) - (q[b].1 - q[a].1) * (px - q[a].0)
                };
                let (w0, w1, w2) = (e(1, 2) / area, e(2, 0) / area, e(0, 1) / area);
                if w0 < 0.0 || w1 < 0.0 || w2 < 0.0 {
                    continue;
                }
                // 1/depth is linear in screen space.
                let inv = w0 / q[0].2 + w1 / q[1].2 + w2 / q[2].2;
                let d = 1.0 / inv;
                let i = (y * w + x) as usize;
                if d < depth[i] {
                    depth[i] = d;
                    color[i] = c;
                }
            }
        }
    }
    let mut img = image::RgbaImage::new(cam.width, cam.height);
    let n = (k * k) as f32;
    for y in 0..cam.height {
        for x in 0..cam.width {
            let (mut rgb, mut a) = ([0f32; 3], 0f32);
            for sy in 0..k {
                for sx in 0..k {
                    let i = ((y * k + sy) * w + x * k + sx) as usize;
                    if depth[i].is_finite() {
                        a += 1.0;
                        for c in 0..3 {
                            rgb[c] += color[i][c];
                        }
                    }
                }
            }
            let px = if a > 0.0 {
                let s = |v: f32| (linear_to_srgb(v / a) * 255.0).round() as u8;
                [
                    s(rgb[0]),
                    s(rgb[1]),
                    s(rgb[2]),
                    (a / n * 255.0).round() as u8,
                ]
            } else {
                [0, 0, 0, 0]
            };
            img.put_pixel(x, y, image::Rgba(px));
        }
    }
    img
}

pub fn linear_to_srgb(v: f32) -> f32 {
    let v = v.clamp(0.0, 1.0);
    if v <= 0.0031308 {
        12.92 * v
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    }
}

#[derive(Serialize)]
struct FrameJson {
    file_path: String,
    rotation: f64,
    transform_matrix: [[f64; 4]; 4],
}

#[derive(Serialize)]
struct TransformsJson<'a> {
    camera_angle_x: f64,
    w: u32,
    h: u32,
    /// Not part of the Blender format; other trainers ignore it.
    nerfpush_frame: &'a FrameMap,
    frames: Vec<FrameJson>,
}

/// Render the train, val and test splits of `mesh` (object frame) into `out`.
pub fn write_dataset(
    mesh_object: &ColoredMesh,
    frame: &FrameMap,
    out: &Path,
    opt: &RenderOptions,
) -> Result<()> {
    if opt.size < 8 || opt.size > 4096 {
        return Err(Error::Invalid(format!(
            "--size {} is out of range (8..4096)",
            opt.size
        )));
    }
    if opt.train_views == 0 {
        return Err(Error::Invalid("--views must be at least 1".into()));
    }
    let mut mesh = mesh_object.clone();
    for v in &mut mesh.vertices {
        let p = frame.object_to_nerf([v.x, v.y, v.z]);
        *v = Point3::new(p[0], p[1], p[2]);
    }
    for (split, n, phase) in [
        ("train", opt.train_views, 0.0),
        ("val", opt.val_views, 0.37),
        ("test", opt.test_views, 0.71),
    ] {
        let dir = out.join(split);
        std::fs::create_dir_all(&dir).map_err(|cause| Error::Io {
            what: "creating".into(),
            path: dir.clone(),
            cause,
        })?;
        let mut dirs = sphere_directions(n, phase);
        if split != "train" {
            // Held-out views also differ in elevation from the training lattice.
            for d in &mut dirs {
                *d = nalgebra::Rotation3::from_axis_angle(&Vector3::x_axis(), 0.21) * *d;
            }
        }
        let frames: Vec<FrameJson> = dirs
            .par_iter()
            .enumerate()
            .map(|(i, d)| -> Result<FrameJson> {
                let cam = Camera::look_at(
                    Point3::from(d * opt.camera_distance),
                    Point3::origin(),
                    opt.size,
                    opt.camera_angle_x,
                );
                let img = render(&mesh, &cam, opt.supersample);
                let name = format!("r_{i}");
                let path = dir.join(format!("{name}.png"));
                img.save(&path).map_err(|cause| Error::Image {
                    what: "writing".into(),
                    path: path.clone(),
                    cause,
                })?;
                let m = cam.matrix();
                let mut tm = [[0.0; 4]; 4];
                for (r, row) in tm.iter_mut().enumerate() {
                    for (c, v) in row.iter_mut().enumerate() {
                        *v = m[(r, c)];
                    }
                }
                Ok(FrameJson {
                    file_path: format!("./{split}/{name}"),
                    rotation: 0.0,
                    transform_matrix: tm,
                })
            })
            .collect::<Result<_>>()?;
        let json = TransformsJson {
            camera_angle_x: opt.camera_angle_x,
            w: opt.size,
            h: opt.size,
            nerfpush_frame: frame,
            frames,
        };
        let path = out.join(format!("transforms_{split}.json"));
        std::fs::write(&path, serde_json::to_string_pretty(&json)?).map_err(|cause| Error::Io {
            what: "writing".into(),
            path: path.clone(),
            cause,
        })?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cube_seen_face_on_fills_the_expected_square() {
        // A 2-unit cube 4 units away along +y: it spans tan(half angle) = 1/3 of the half width.
        let mesh = ColoredMesh::cuboid([2.0, 2.0, 2.0], [0.5, 0.5, 0.5]);
        let cam = Camera::look_at(
            Point3::new(0.0, -4.0, 0.0),
            Point3::origin(),
            90,
            2.0 * (0.5f64).atan(),
        );
        // f = 45 / 0.5 = 90 px; the front face at depth 3 spans +-1 -> +-30 px.
        let img = render(&mesh, &cam, 2);
        let alpha: Vec<u8> = (0..90).map(|x| img.get_pixel(x, 45)[3]).collect();
        let covered = alpha.iter().filter(|&&a| a == 255).count();
        assert_eq!(covered, 60, "{alpha:?}");
        assert_eq!(img.get_pixel(5, 5)[3], 0);
        assert!(img.get_pixel(45, 45)[0] > 0);
    }

    #[test]
    fn sphere_directions_are_unit_and_balanced() {
        let d = sphere_directions(200, 0.0);
        assert!(d.iter().all(|v| (v.norm() - 1.0).abs() < 1e-12));
        let mean: Vector3<f64> = d.iter().sum::<Vector3<f64>>() / 200.0;
        assert!(mean.norm() < 0.02, "{mean}");
    }
}
