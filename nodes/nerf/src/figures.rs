//! The PNG figures the command line draws: the density slice with its contour beside a NeRF
//! rendering (`nerfpush surface --png`, the report's Fig. 2), and the slice against the mesh's exact
//! cross-section with where the Hausdorff distances are reached (`nerfpush nerf eval --png`).
use crate::camera::Camera;
use crate::eval::SliceMetrics;
use crate::surface::{Slice, Surface};
use crate::Nerf;
use crate::{Error, Result};
use nalgebra::Point3;
use std::path::Path;

/// The report's Fig. 2: the density slice (log scale) with the contour and its resampled points, beside
/// a NeRF rendering of the object from above at an angle.
pub fn fig2(model: &Nerf, slice: &Slice, s: &Surface, path: &Path) -> Result<()> {
    let panel = 384u32;
    let mut img = image::RgbImage::from_pixel(2 * panel, panel, image::Rgb([255, 255, 255]));
    image::imageops::overlay(&mut img, &slice_image(slice, panel), 0, 0);
    let to_px = slice_to_px(slice, panel);
    draw_loops(&mut img, &s.loops, &to_px);
    for p in &s.points {
        let (x, y) = to_px(*p);
        imageproc::drawing::draw_hollow_circle_mut(
            &mut img,
            (x as i32, y as i32),
            3,
            image::Rgb([255, 255, 255]),
        );
    }
    // The NeRF seen from above at 35 degrees of elevation.
    let eye = Point3::new(2.2, -1.6, 2.0);
    let cam = Camera::look_at(eye, Point3::origin(), panel, 0.6911);
    let rgb = model.render_image(&cam, [1.0; 3])?;
    for (k, c) in rgb.iter().enumerate() {
        let (x, y) = (k as u32 % panel, k as u32 / panel);
        let q = |v: f32| (v.clamp(0.0, 1.0) * 255.0).round() as u8;
        img.put_pixel(panel + x, y, image::Rgb([q(c[0]), q(c[1]), q(c[2])]));
    }
    img.save(path).map_err(|cause| Error::Image {
        what: "writing".into(),
        path: path.to_path_buf(),
        cause,
    })?;
    Ok(())
}

/// The slice's log density, `panel` pixels a side, +y up.
fn slice_image(slice: &Slice, panel: u32) -> image::RgbImage {
    let r = slice.res;
    let max = slice.sigma.iter().cloned().fold(1.0f32, f32::max).ln_1p();
    image::RgbImage::from_fn(panel, panel, |x, y| {
        let i = (x as usize * r / panel as usize).min(r - 1);
        let j = ((panel - 1 - y) as usize * r / panel as usize).min(r - 1);
        image::Rgb(colormap(slice.sigma[j * r + i].max(0.0).ln_1p() / max))
    })
}

/// Object-frame (x, y) to pixel coordinates of `slice_image`.
fn slice_to_px(slice: &Slice, panel: u32) -> impl Fn([f64; 2]) -> (f32, f32) {
    let (x0, y0, side) = (slice.x0, slice.y0, slice.cell * slice.res as f64);
    move |p: [f64; 2]| {
        (
            ((p[0] - x0) / side * panel as f64) as f32,
            (panel as f64 - (p[1] - y0) / side * panel as f64) as f32,
        )
    }
}

fn draw_loops(
    img: &mut image::RgbImage,
    loops: &[Vec<[f64; 2]>],
    to_px: &impl Fn([f64; 2]) -> (f32, f32),
) {
    for lp in loops {
        for k in 0..lp.len() {
            imageproc::drawing::draw_line_segment_mut(
                img,
                to_px(lp[k]),
                to_px(lp[(k + 1) % lp.len()]),
                image::Rgb([255, 40, 40]),
            );
        }
    }
}

/// A perceptually ordered dark-blue to yellow ramp.
fn colormap(v: f32) -> [u8; 3] {
    let stops = [
        [68.0, 1.0, 84.0],
        [59.0, 82.0, 139.0],
        [33.0, 145.0, 140.0],
        [94.0, 201.0, 98.0],
        [253.0, 231.0, 37.0],
    ];
    let t = v.clamp(0.0, 1.0) * 4.0;
    let i = (t.floor() as usize).min(3);
    let f = t - i as f32;
    let c = |k: usize| (stops[i][k] * (1.0 - f) + stops[i + 1][k] * f) as u8;
    [c(0), c(1), c(2)]
}

/// The NeRF's slice (`tau` its level, `surface` its contours) over the mesh's exact cross-section
/// from `metrics`: grey where only the exact section is, white where only the NeRF's mask is, the
/// NeRF's iso-lines red, the section's outline bright green and its faces inside the object dark
/// green, and circles where the Hausdorff distances are reached.
pub fn eval_figure(
    slice: &Slice,
    tau: f64,
    surface: &Surface,
    metrics: &SliceMetrics,
    path: &Path,
) -> Result<()> {
    let mut img = slice_image(slice, 512);
    let to_px = slice_to_px(slice, 512);
    // Grey where only the exact section is, white where only the NeRF's mask is.
    let cells = slice.res as f64 / 512.0;
    for (x, y, px) in img.enumerate_pixels_mut() {
        let (i, j) = (
            ((x as f64 + 0.5) * cells) as usize,
            ((512.0 - y as f64 - 0.5) * cells) as usize,
        );
        let k = j.min(slice.res - 1) * slice.res + i.min(slice.res - 1);
        match (metrics.exact.mask[k], slice.sigma[k] as f64 > tau) {
            (true, false) => *px = image::Rgb([128, 128, 128]),
            (false, true) => *px = image::Rgb([255, 255, 255]),
            _ => {}
        }
    }
    // The mesh's section: its outline bright green, faces inside the object dark green.
    for [p, q] in &metrics.exact.segments {
        imageproc::drawing::draw_line_segment_mut(
            &mut img,
            to_px(*p),
            to_px(*q),
            image::Rgb([0, 110, 0]),
        );
    }
    for [p, q] in &metrics.exact.outline {
        imageproc::drawing::draw_line_segment_mut(
            &mut img,
            to_px(*p),
            to_px(*q),
            image::Rgb([40, 255, 40]),
        );
    }
    draw_loops(&mut img, &surface.loops, &to_px);
    // Where the Hausdorff distances are reached: yellow for the mask's two, cyan for the outer one.
    for (p, color) in [
        (metrics.worst_nerf_point, [255, 220, 0]),
        (metrics.worst_mesh_point, [255, 220, 0]),
        (metrics.worst_outer_point, [0, 220, 255]),
    ] {
        if p[0].is_finite() {
            let (x, y) = to_px(p);
            imageproc::drawing::draw_hollow_circle_mut(
                &mut img,
                (x as i32, y as i32),
                8,
                image::Rgb(color),
            );
        }
    }
    img.save(path).map_err(|cause| Error::Image {
        what: "writing".into(),
        path: path.to_path_buf(),
        cause,
    })?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::ColoredMesh;

    /// A 44 mm "NeRF" square over a 40 mm box: the figure is 512 px a side, white where only the
    /// NeRF's mask is, with the NeRF's iso-line in red and the exact outline in green.
    #[test]
    fn the_eval_figure_draws_both_sections() {
        let mesh = ColoredMesh::cuboid([0.04, 0.04, 0.04], [1.0; 3]);
        let (res, cell) = (100, 0.001);
        let sigma: Vec<f32> = (0..res * res)
            .map(|k| {
                let (x, y) = (
                    -0.05 + ((k % res) as f64 + 0.5) * cell,
                    -0.05 + ((k / res) as f64 + 0.5) * cell,
                );
                (1.0 + (0.022 - x.abs().max(y.abs())) * 1000.0) as f32
            })
            .collect();
        let slice = Slice {
            z_m: 0.0,
            res,
            x0: -0.05,
            y0: -0.05,
            cell,
            sigma,
        };
        let s = crate::surface::extract(&slice, 1.0, 64).unwrap();
        let m = crate::eval::compare(&slice, 1.0, &s.loops, &mesh, 0.0);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("eval.png");
        eval_figure(&slice, 1.0, &s, &m, &path).unwrap();
        let img = image::open(&path).unwrap().to_rgb8();
        assert_eq!(img.dimensions(), (512, 512));
        let count = |c: [u8; 3]| img.pixels().filter(|p| p.0 == c).count();
        // The 2 mm band between the squares is white, bar the lines drawn over it.
        let band = (0.044f64.powi(2) - 0.04f64.powi(2)) / 0.1f64.powi(2) * 512.0 * 512.0;
        assert!(
            count([255, 255, 255]) as f64 > 0.5 * band,
            "{} white pixels of a {band} px band",
            count([255, 255, 255])
        );
        assert!(count([255, 40, 40]) > 4 * 200 && count([40, 255, 40]) > 4 * 180);
    }
}
