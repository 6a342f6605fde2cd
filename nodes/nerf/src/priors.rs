//! What training knows of the object besides each pixel's colour, from the posed images: the band of
//! pixels around each silhouette (drawn more often), the silhouettes' visual hull, the space the
//! NeRF's own depth maps hide from every view (`DepthHull`), and the multi-view photo-consistency
//! cost of points along the rays.
use crate::camera::Camera;
use crate::dataset::Dataset;
use crate::model::Nerf;
use crate::Result;
use nalgebra::{Point3, Vector3};
use rand::Rng;
use rayon::prelude::*;

/// Pixels within this many pixels of an alpha change are silhouette pixels for `edge_fraction`.
pub const EDGE_RADIUS: i64 = 2;

/// Every pixel, as (image, index), whose (2 EDGE_RADIUS + 1)^2 neighbourhood holds both alpha < 0.5
/// and alpha >= 0.5: the band around each image's silhouette.
pub fn silhouette_pixels(data: &Dataset) -> Vec<(u32, u32)> {
    let mut out = Vec::new();
    for (img, (cam, px)) in data.cameras.iter().zip(&data.images).enumerate() {
        let (w, h) = (cam.width as i64, cam.height as i64);
        let inside = |x: i64, y: i64| px[(y * w + x) as usize][3] >= 0.5;
        for y in 0..h {
            for x in 0..w {
                let me = inside(x, y);
                let mixed = (-EDGE_RADIUS..=EDGE_RADIUS).any(|dy| {
                    (-EDGE_RADIUS..=EDGE_RADIUS).any(|dx| {
                        let (u, v) = (x + dx, y + dy);
                        (0..w).contains(&u) && (0..h).contains(&v) && inside(u, v) != me
                    })
                });
                if mixed {
                    out.push((img as u32, (y * w + x) as u32));
                }
            }
        }
    }
    out
}

/// The visual hull of a dataset's silhouettes: a point is inside when no training image that sees it
/// shows background (alpha < 0.5) there. It holds the object, and only the concavities no
/// silhouette reveals besides; it is built from the images alone.
pub struct VisualHull {
    views: Vec<(Camera, Vec<bool>)>,
}

impl VisualHull {
    /// The hull of the silhouettes eroded by `erode` pixels, so that it lies inside the object's
    /// outline by about that much rather than up to half a pixel outside it.
    pub fn new(data: &Dataset, erode: usize) -> VisualHull {
        let views = data
            .cameras
            .iter()
            .zip(&data.images)
            .map(|(c, px)| {
                let (w, h) = (c.width as usize, c.height as usize);
                let mut mask: Vec<bool> = px.iter().map(|p| p[3] >= 0.5).collect();
                // A square erosion, one axis at a time.
                for axis in 0..2 {
                    let src = mask.clone();
                    for y in 0..h {
                        for x in 0..w {
                            let (i, n) = if axis == 0 { (x, w) } else { (y, h) };
                            let lo = i.saturating_sub(erode);
                            let hi = (i + erode).min(n - 1);
                            mask[y * w + x] = (lo..=hi).all(|j| {
                                if axis == 0 {
                                    src[y * w + j]
                                } else {
                                    src[j * w + x]
                                }
                            });
                        }
                    }
                }
                (c.clone(), mask)
            })
            .collect();
        VisualHull { views }
    }

    pub fn contains(&self, p: [f32; 3]) -> bool {
        let p = Point3::new(p[0] as f64, p[1] as f64, p[2] as f64);
        self.views.iter().all(|(cam, mask)| match cam.project(&p) {
            Some((u, v, _))
                if u >= 0.0 && v >= 0.0 && u < cam.width as f64 && v < cam.height as f64 =>
            {
                mask[v as usize * cam.width as usize + u as usize]
            }
            _ => true,
        })
    }
}

/// The space no training camera sees, by the NeRF's own depth maps: a point is inside when, in every
/// training view it projects into, it lies behind that pixel's surface (where the transmittance falls
/// to 0.5) by more than a margin; a pixel the silhouette shows as background, or whose ray the NeRF
/// lets through, sees all of its ray. Unlike the silhouettes' visual hull, it leaves out concavities
/// the cameras see into, once the NeRF has carved them.
pub struct DepthHull {
    views: Vec<(Camera, usize, Vec<f32>)>,
    margin: f32,
    /// The lower corners of the occupancy-grid cells whose centre the hull holds, and their size.
    pub(crate) cells: Vec<[f32; 3]>,
    cell: [f32; 3],
}

impl DepthHull {
    /// From the NeRF's depth maps, every `stride` pixels of every view of `data`.
    pub fn new(nerf: &Nerf, data: &Dataset, stride: usize, margin: f32) -> Result<DepthHull> {
        let mut views = Vec::new();
        for (cam, img) in data.cameras.iter().zip(&data.images) {
            let (w, h) = (cam.width as usize, cam.height as usize);
            let (ws, hs) = (w.div_ceil(stride), h.div_ceil(stride));
            let mut depth = vec![f32::INFINITY; ws * hs];
            let mut rays = Vec::new();
            let mut slots = Vec::new();
            for j in 0..hs {
                for i in 0..ws {
                    let (u, v) = (i * stride + stride / 2, j * stride + stride / 2);
                    if u < w && v < h && img[v * w + u][3] >= 0.5 {
                        rays.push((cam.origin, cam.ray_dir(u as f64 + 0.5, v as f64 + 0.5)));
                        slots.push(j * ws + i);
                    }
                }
            }
            let (_, opaque) = nerf.march_until_opaque(&rays, None, 0.5)?;
            for o in opaque {
                let d = [0, 1, 2].map(|c| o.at[c] as f64 - cam.origin[c]);
                depth[slots[o.ray]] = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt() as f32;
            }
            views.push((cam.clone(), stride, depth));
        }
        Ok(DepthHull::from_depths(
            views,
            margin,
            nerf.frame.aabb,
            nerf.config.grid_resolution,
        ))
    }

    /// From depth maps (distance along each pixel's ray; infinite where the ray meets nothing), one
    /// per camera, each sampled every `stride` pixels; the cells to draw points from are those of a
    /// `g`^3 grid over `aabb`.
    pub fn from_depths(
        views: Vec<(Camera, usize, Vec<f32>)>,
        margin: f32,
        aabb: [[f64; 3]; 2],
        g: usize,
    ) -> DepthHull {
        let [lo, hi] = aabb;
        let cell = [0, 1, 2].map(|k| ((hi[k] - lo[k]) / g as f64) as f32);
        let mut hull = DepthHull {
            views,
            margin,
            cells: Vec::new(),
            cell,
        };
        let corners: Vec<[f32; 3]> = (0..g * g * g)
            .map(|i| [i % g, (i / g) % g, i / (g * g)])
            .map(|c| [0, 1, 2].map(|k| lo[k] as f32 + c[k] as f32 * cell[k]))
            .collect();
        hull.cells = corners
            .into_par_iter()
            .filter(|c| hull.contains([0, 1, 2].map(|k| c[k] + 0.5 * cell[k])))
            .collect();
        hull
    }

    /// Up to `n` random points the hull holds, drawn uniformly in the cells whose centre it holds.
    pub fn sample(&self, rng: &mut rand::rngs::StdRng, n: usize) -> Vec<f32> {
        let mut out = Vec::with_capacity(3 * n);
        if self.cells.is_empty() {
            return out;
        }
        for _ in 0..n {
            let c = self.cells[rng.random_range(0..self.cells.len())];
            let p = [0, 1, 2].map(|k| c[k] + rng.random::<f32>() * self.cell[k]);
            if self.contains(p) {
                out.extend(p);
            }
        }
        out
    }

    pub fn contains(&self, p: [f32; 3]) -> bool {
        let q = Point3::new(p[0] as f64, p[1] as f64, p[2] as f64);
        self.views
            .iter()
            .all(|(cam, stride, depth)| match cam.project(&q) {
                Some((u, v, _))
                    if u >= 0.0 && v >= 0.0 && u < cam.width as f64 && v < cam.height as f64 =>
                {
                    let ws = (cam.width as usize).div_ceil(*stride);
                    let d = depth[(v as usize / stride) * ws + u as usize / stride];
                    (q - cam.origin).norm() as f32 > d + self.margin
                }
                _ => true,
            })
    }
}

/// Multi-view photo-consistency of points along the training rays, from the posed images alone: a
/// point on a ray of view i that lies on the (Lambertian) surface shows the same colour in the views
/// near i that see it; one in front of a concavity's floor, such as a lid over the clamp's
/// channels, projects onto different parts of the floor in different views. The cost of a point is
/// the mean of the two smallest of its colour differences to its pixel in the four nearest views
/// (the smallest two, as an MVS matcher does, so that a view in which the point is occluded does not
/// count against it); training penalises the ray weights on costly points.
pub struct PhotoConsistency {
    neighbours: Vec<Vec<usize>>,
    images: Vec<Vec<[f32; 4]>>,
}

impl PhotoConsistency {
    pub const VIEWS: usize = 4;

    pub fn new(data: &Dataset) -> PhotoConsistency {
        let centre = Point3::origin();
        let dirs: Vec<Vector3<f64>> = data
            .cameras
            .iter()
            .map(|c| (c.origin - centre).normalize())
            .collect();
        let neighbours = dirs
            .iter()
            .enumerate()
            .map(|(i, d)| {
                let mut by: Vec<(f64, usize)> = dirs
                    .iter()
                    .enumerate()
                    .filter(|&(j, _)| j != i)
                    .map(|(j, e)| (-d.dot(e), j))
                    .collect();
                by.sort_by(|a, b| a.0.total_cmp(&b.0));
                by.iter().take(Self::VIEWS).map(|&(_, j)| j).collect()
            })
            .collect();
        // A 3 x 3 box blur, so that a point's colour does not alias between pixels.
        let images = data
            .cameras
            .iter()
            .zip(&data.images)
            .map(|(c, px)| {
                let (w, h) = (c.width as i64, c.height as i64);
                let mut out = vec![[0f32; 4]; px.len()];
                for y in 0..h {
                    for x in 0..w {
                        let mut acc = [0f32; 4];
                        let mut n = 0f32;
                        for dy in -1..=1 {
                            for dx in -1..=1 {
                                let (u, v) = (x + dx, y + dy);
                                if (0..w).contains(&u) && (0..h).contains(&v) {
                                    let p = px[(v * w + u) as usize];
                                    // Premultiplied, so background pixels add no colour.
                                    for c in 0..3 {
                                        acc[c] += p[c] * p[3];
                                    }
                                    acc[3] += p[3];
                                    n += 1.0;
                                }
                            }
                        }
                        out[(y * w + x) as usize] =
                            [acc[0] / n, acc[1] / n, acc[2] / n, acc[3] / n];
                    }
                }
                out
            })
            .collect();
        PhotoConsistency { neighbours, images }
    }

    fn sample(&self, data: &Dataset, view: usize, p: &Point3<f64>) -> Option<[f32; 4]> {
        let cam = &data.cameras[view];
        let (u, v, _) = cam.project(p)?;
        let (x, y) = (u - 0.5, v - 0.5);
        if x < 0.0 || y < 0.0 || x >= cam.width as f64 - 1.0 || y >= cam.height as f64 - 1.0 {
            return None;
        }
        let (x0, y0) = (x as usize, y as usize);
        let (fx, fy) = ((x - x0 as f64) as f32, (y - y0 as f64) as f32);
        let w = cam.width as usize;
        let img = &self.images[view];
        let at = |xx: usize, yy: usize| img[yy * w + xx];
        let (a, b, c, d) = (
            at(x0, y0),
            at(x0 + 1, y0),
            at(x0, y0 + 1),
            at(x0 + 1, y0 + 1),
        );
        Some(std::array::from_fn(|k| {
            (a[k] * (1.0 - fx) + b[k] * fx) * (1.0 - fy) + (c[k] * (1.0 - fx) + d[k] * fx) * fy
        }))
    }

    /// The cost of point `p` (NeRF frame) on a ray of view `view` whose pixel (blurred,
    /// premultiplied) is `px`.
    pub fn cost(&self, data: &Dataset, view: usize, px: [f32; 4], p: [f32; 3]) -> f32 {
        let p = Point3::new(p[0] as f64, p[1] as f64, p[2] as f64);
        let mut costs = [f32::INFINITY; Self::VIEWS];
        for (slot, &j) in costs.iter_mut().zip(&self.neighbours[view]) {
            if let Some(q) = self.sample(data, j, &p) {
                *slot = (0..4).map(|c| (q[c] - px[c]).abs()).sum::<f32>() / 4.0;
            }
        }
        costs.sort_by(|a, b| a.total_cmp(b));
        match (costs[0].is_finite(), costs[1].is_finite()) {
            (true, true) => 0.5 * (costs[0] + costs[1]),
            (true, false) => costs[0],
            // Out of frame in every neighbour: nothing to compare.
            _ => 0.0,
        }
    }

    /// The blurred pixel `k` of view `view`.
    pub fn pixel(&self, view: usize, k: usize) -> [f32; 4] {
        self.images[view][k]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::FrameMap;
    use rand::SeedableRng;

    /// Six axis views of a sphere of radius 0.5: their visual hull holds the sphere and leaves out
    /// what any one silhouette shows as background.
    #[test]
    fn the_visual_hull_holds_what_every_silhouette_covers() {
        let size = 64;
        let eyes = [
            [3.0, 0.0, 0.0],
            [-3.0, 0.0, 0.0],
            [0.0, 3.0, 0.0],
            [0.0, -3.0, 0.0],
            [0.0, 0.01, 3.0],
            [0.0, 0.01, -3.0],
        ];
        let mut cameras = Vec::new();
        let mut images = Vec::new();
        for e in eyes {
            let cam = Camera::look_at(Point3::from(e), Point3::origin(), size, 0.6911);
            let img: Vec<[f32; 4]> = (0..size * size)
                .map(|k| {
                    let d = cam.ray_dir((k % size) as f64 + 0.5, (k / size) as f64 + 0.5);
                    // Distance from the ray to the centre, against the radius.
                    let o = cam.origin.coords;
                    let miss = (o - d * o.dot(&d)).norm();
                    [1.0, 1.0, 1.0, if miss < 0.5 { 1.0 } else { 0.0 }]
                })
                .collect();
            cameras.push(cam);
            images.push(img);
        }
        let data = Dataset {
            dir: "x".into(),
            split: "train".into(),
            cameras,
            images,
            frame: FrameMap::nerf_synthetic(),
        };
        let hull = VisualHull::new(&data, 0);
        for p in [
            [0.0, 0.0, 0.0],
            [0.45, 0.0, 0.0],
            [0.0, -0.3, 0.3],
            [0.28, 0.28, 0.28],
        ] {
            assert!(hull.contains(p), "{p:?} is in the sphere");
        }
        for p in [
            [0.6, 0.0, 0.0],
            [0.0, 0.0, -0.6],
            [0.45, 0.45, 0.0],
            [0.9, 0.9, 0.9],
        ] {
            assert!(!hull.contains(p), "{p:?} is outside a silhouette");
        }
        // Eroded by 2 px (about 0.07 units at this distance), it leaves out the sphere's rim.
        let eroded = VisualHull::new(&data, 2);
        assert!(eroded.contains([0.0, 0.0, 0.0]) && eroded.contains([0.3, 0.0, 0.0]));
        assert!(!eroded.contains([0.47, 0.0, 0.0]) && hull.contains([0.47, 0.0, 0.0]));
    }

    /// Six axis views of a sphere of radius 0.5 with its exact depth maps, one of them with a pit
    /// seen into: the hull holds the sphere's inside, not the space in front of it, nor the pit.
    #[test]
    fn the_depth_hull_holds_what_no_view_sees() {
        let size = 64u32;
        let eyes = [
            [3.0, 0.0, 0.0],
            [-3.0, 0.0, 0.0],
            [0.0, 3.0, 0.0],
            [0.0, -3.0, 0.0],
            [0.0, 0.01, 3.0],
            [0.0, 0.01, -3.0],
        ];
        let views: Vec<(Camera, usize, Vec<f32>)> = eyes
            .iter()
            .map(|e| {
                let cam = Camera::look_at(Point3::from(*e), Point3::origin(), size, 0.6911);
                let depth = (0..size * size)
                    .map(|k| {
                        let d = cam.ray_dir((k % size) as f64 + 0.5, (k / size) as f64 + 0.5);
                        let o = cam.origin.coords;
                        let b = o.dot(&d);
                        let disc = b * b - (o.norm_squared() - 0.25);
                        if disc < 0.0 {
                            return f32::INFINITY;
                        }
                        let t = -b - disc.sqrt();
                        // The view from +x sees 0.3 deep into a pit around the x axis.
                        let hit = o + d * t;
                        if e[0] > 0.0 && hit.y.hypot(hit.z) < 0.15 {
                            (t + 0.3) as f32
                        } else {
                            t as f32
                        }
                    })
                    .collect();
                (cam, 1, depth)
            })
            .collect();
        let hull = DepthHull::from_depths(views, 0.02, [[-1.0; 3], [1.0; 3]], 16);
        for p in [
            [0.0, 0.0, 0.0],
            [0.0, 0.3, 0.0],
            [-0.4, 0.0, 0.0],
            [0.0, -0.2, 0.35],
            [0.1, 0.0, 0.0],
        ] {
            assert!(
                hull.contains(p),
                "{p:?} is inside the sphere, behind every view's surface"
            );
        }
        for p in [
            [0.6, 0.0, 0.0],
            [0.0, 0.0, -0.55],
            [0.4, 0.4, 0.0],
            [0.4, 0.0, 0.0],
            [0.3, 0.05, 0.0],
        ] {
            assert!(
                !hull.contains(p),
                "{p:?} is in front of a surface or in the pit"
            );
        }
        // The cells it draws from lie within the sphere's bounds, and so do its points.
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        let pts = hull.sample(&mut rng, 500);
        assert!(
            pts.len() >= 3 * 200,
            "{} of 500 points drawn",
            pts.len() / 3
        );
        assert!(
            pts.chunks(3)
                .all(|p| (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt() < 0.5),
            "a point outside the sphere"
        );
    }

    /// A textured plane seen from five views 20 degrees apart: a point on it costs (nearly) nothing,
    /// one 0.15 units in front of it along the ray costs much more.
    #[test]
    fn photo_consistency_prefers_the_surface() {
        let size = 64u32;
        let colour = |x: f64, y: f64| {
            let t = (8.0 * x).sin() * (8.0 * y).sin();
            [
                (0.5 + 0.4 * t) as f32,
                (0.5 - 0.3 * t) as f32,
                0.3,
                if x.abs() < 1.5 && y.abs() < 1.5 {
                    1.0
                } else {
                    0.0
                },
            ]
        };
        let tilt = 20f64.to_radians();
        let eyes: Vec<Point3<f64>> = std::iter::once(Point3::new(0.01, 0.01, 3.0))
            .chain((0..4).map(|k| {
                let b = k as f64 * std::f64::consts::FRAC_PI_2;
                Point3::new(
                    3.0 * tilt.sin() * b.cos(),
                    3.0 * tilt.sin() * b.sin(),
                    3.0 * tilt.cos(),
                )
            }))
            .collect();
        let mut cameras = Vec::new();
        let mut images = Vec::new();
        for e in eyes {
            let cam = Camera::look_at(e, Point3::origin(), size, 0.6911);
            let img: Vec<[f32; 4]> = (0..size * size)
                .map(|k| {
                    let d = cam.ray_dir((k % size) as f64 + 0.5, (k / size) as f64 + 0.5);
                    let t = -cam.origin.z / d.z;
                    colour(cam.origin.x + t * d.x, cam.origin.y + t * d.y)
                })
                .collect();
            cameras.push(cam);
            images.push(img);
        }
        let data = Dataset {
            dir: "x".into(),
            split: "train".into(),
            cameras,
            images,
            frame: FrameMap::nerf_synthetic(),
        };
        let pc = PhotoConsistency::new(&data);
        let cam = &data.cameras[0];
        let mut on = Vec::new();
        let mut off = Vec::new();
        for (u, v) in [(20u32, 20u32), (32, 40), (45, 25), (30, 30)] {
            let d = cam.ray_dir(u as f64 + 0.5, v as f64 + 0.5);
            let t = -cam.origin.z / d.z;
            let px = pc.pixel(0, (v * size + u) as usize);
            let at = |s: f64| {
                let p = cam.origin + d * s;
                [p.x as f32, p.y as f32, p.z as f32]
            };
            on.push(pc.cost(&data, 0, px, at(t)));
            off.push(pc.cost(&data, 0, px, at(t - 0.15)));
        }
        let (on, off) = (on.iter().sum::<f32>() / 4.0, off.iter().sum::<f32>() / 4.0);
        assert!(on < 0.01, "cost on the surface {on}");
        assert!(
            off > 5.0 * on && off > 0.004,
            "cost in front of it {off} (on it {on})"
        );
    }
}
