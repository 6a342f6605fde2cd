//! The object's surface at a world height, from the NeRF alone (report Sec. III-B): a grid of world
//! (x, y) at fixed z moved into the NeRF frame, the density there, the mask sigma > tau, its largest
//! contour by sub-pixel marching squares, and points resampled uniformly along it by arc length. The
//! plane geometry (areas, resampling, connected components) is `planar`'s.
use crate::error::chain;
pub use crate::error::SurfaceError;
use crate::Nerf;
use crate::Result;
use planar::grid::components;
use planar::polygon::{centroid, extents, radius_of_gyration, resample, signed_area};
use std::collections::HashMap;

/// The density on a square grid of object-frame (x, y) at one height; `sigma[j * res + i]` is at
/// (x0 + (i + 0.5) cell, y0 + (j + 0.5) cell).
#[derive(Debug, Clone)]
pub struct Slice {
    pub z_m: f64,
    pub res: usize,
    pub x0: f64,
    pub y0: f64,
    pub cell: f64,
    pub sigma: Vec<f32>,
}

impl Slice {
    pub fn centre(&self, i: usize, j: usize) -> [f64; 2] {
        [
            self.x0 + (i as f64 + 0.5) * self.cell,
            self.y0 + (j as f64 + 0.5) * self.cell,
        ]
    }
}

pub const MAX_RESOLUTION: u32 = 2048;
pub const MAX_POINTS: u32 = 100_000;

/// Refuse NaN, out-of-range or nonsensical parameters before touching the NeRF.
pub fn check_query(
    nerf: &Nerf,
    z_m: f64,
    tau: f64,
    resolution: u32,
    points: u32,
) -> Result<(), SurfaceError> {
    let (lo, hi) = nerf.frame.world_z_range();
    if !z_m.is_finite() || z_m < lo || z_m > hi {
        return Err(SurfaceError::Invalid(format!(
            "z = {z_m} m is outside the NeRF's box, world z in [{lo:.4}, {hi:.4}] m"
        )));
    }
    if !tau.is_finite() || tau <= 0.0 || tau > 1e6 {
        return Err(SurfaceError::Invalid(format!(
            "tau = {tau} must be a density in (0, 1e6] (the report uses 1)"
        )));
    }
    if !(8..=MAX_RESOLUTION).contains(&resolution) {
        return Err(SurfaceError::Invalid(format!(
            "resolution {resolution} must be in 8..={MAX_RESOLUTION}"
        )));
    }
    if !(3..=MAX_POINTS).contains(&points) {
        return Err(SurfaceError::Invalid(format!(
            "points {points} must be in 3..={MAX_POINTS}"
        )));
    }
    Ok(())
}

/// A whole surface query, the one chain the node and the command line share: the request checked
/// ([`check_query`]), the density sliced at world height `z_m` on a `resolution`-cell grid
/// ([`slice()`]) and its largest contour above `tau` extracted with `points` resampled along it
/// ([`extract`]). The slice comes back beside the surface, for the evaluation and the figures.
pub fn query(
    nerf: &Nerf,
    z_m: f64,
    tau: f64,
    resolution: u32,
    points: u32,
) -> Result<(Slice, Surface), SurfaceError> {
    check_query(nerf, z_m, tau, resolution, points)?;
    let slice = slice(nerf, z_m, resolution as usize)
        .map_err(|e| SurfaceError::Invalid(format!("density query failed: {}", chain(&e))))?;
    let surface = extract(&slice, tau, points as usize)?;
    Ok((slice, surface))
}

/// The density at world height `z_m` over the NeRF box's (x, y) window, `res` cells a side: the
/// density the NeRF renders with (`Nerf::rendered_density`), so specks in cells its occupancy grid
/// skips do not count.
pub fn slice(nerf: &Nerf, z_m: f64, res: usize) -> Result<Slice> {
    let (lo, hi) = nerf.frame.object_xy_window();
    let side = (hi[0] - lo[0]).max(hi[1] - lo[1]);
    let cell = side / res as f64;
    let (x0, y0) = (
        (lo[0] + hi[0]) / 2.0 - side / 2.0,
        (lo[1] + hi[1]) / 2.0 - side / 2.0,
    );
    let zo = nerf.frame.world_z_to_object(z_m);
    let mut pts = Vec::with_capacity(3 * res * res);
    for j in 0..res {
        for i in 0..res {
            let p = nerf.frame.object_to_nerf([
                x0 + (i as f64 + 0.5) * cell,
                y0 + (j as f64 + 0.5) * cell,
                zo,
            ]);
            pts.extend(p.map(|v| v as f32));
        }
    }
    let sigma = nerf.rendered_density(&pts)?;
    Ok(Slice {
        z_m,
        res,
        x0,
        y0,
        cell,
        sigma,
    })
}

/// Closed iso-lines of `values` (w x h, row-major, y up) at `level`, in grid coordinates (the value
/// at index (i, j) sits at (i, j)). The grid is padded with "outside", so every loop closes.
/// Saddles are resolved by the cell centre's mean value.
pub fn marching_squares(values: &[f32], w: usize, h: usize, level: f32) -> Vec<Vec<[f64; 2]>> {
    let (pw, ph) = (w + 2, h + 2);
    let f = |i: usize, j: usize| -> f32 {
        if i == 0 || j == 0 || i > w || j > h {
            -1.0
        } else {
            let v = values[(j - 1) * w + (i - 1)] - level;
            // Exactly on the level counts as inside, consistently with `v > 0` elsewhere being inside.
            if v == 0.0 {
                f32::MIN_POSITIVE
            } else if v.is_nan() {
                -1.0
            } else {
                v
            }
        }
    };
    // Edge ids: horizontal edge from (i, j) to (i+1, j) is 2 (j pw + i); vertical (i, j)-(i, j+1) is +1.
    let hid = |i: usize, j: usize| 2 * (j * pw + i) as u64;
    let vid = |i: usize, j: usize| 2 * (j * pw + i) as u64 + 1;
    let mut point: HashMap<u64, [f64; 2]> = HashMap::new();
    let mut adj: HashMap<u64, Vec<u64>> = HashMap::new();
    let cross = |a: f32, b: f32| (a / (a - b)) as f64;
    for j in 0..ph - 1 {
        for i in 0..pw - 1 {
            let (a, b, c, d) = (f(i, j), f(i + 1, j), f(i + 1, j + 1), f(i, j + 1));
            let case = (a > 0.0) as u8
                | ((b > 0.0) as u8) << 1
                | ((c > 0.0) as u8) << 2
                | ((d > 0.0) as u8) << 3;
            if case == 0 || case == 15 {
                continue;
            }
            let (bottom, right, top, left) = (hid(i, j), vid(i + 1, j), hid(i, j + 1), vid(i, j));
            let mut pt = |id: u64, p: [f64; 2]| {
                point.entry(id).or_insert([p[0] - 1.0, p[1] - 1.0]);
            };
            let (x, y) = (i as f64, j as f64);
            if (a > 0.0) != (b > 0.0) {
                pt(bottom, [x + cross(a, b), y]);
            }
            if (b > 0.0) != (c > 0.0) {
                pt(right, [x + 1.0, y + cross(b, c)]);
            }
            if (d > 0.0) != (c > 0.0) {
                pt(top, [x + cross(d, c), y + 1.0]);
            }
            if (a > 0.0) != (d > 0.0) {
                pt(left, [x, y + cross(a, d)]);
            }
            let centre_in = (a + b + c + d) / 4.0 > 0.0;
            let pairs: Vec<(u64, u64)> = match case {
                1 | 14 => vec![(left, bottom)],
                2 | 13 => vec![(bottom, right)],
                3 | 12 => vec![(left, right)],
                4 | 11 => vec![(right, top)],
                6 | 9 => vec![(bottom, top)],
                7 | 8 => vec![(left, top)],
                5 => {
                    if centre_in {
                        vec![(bottom, right), (left, top)]
                    } else {
                        vec![(left, bottom), (right, top)]
                    }
                }
                10 => {
                    if centre_in {
                        vec![(left, bottom), (right, top)]
                    } else {
                        vec![(bottom, right), (left, top)]
                    }
                }
                _ => unreachable!(),
            };
            for (p, q) in pairs {
                adj.entry(p).or_default().push(q);
                adj.entry(q).or_default().push(p);
            }
        }
    }
    let mut loops = Vec::new();
    let mut seen: std::collections::HashSet<u64> = std::collections::HashSet::new();
    let mut ids: Vec<u64> = adj.keys().copied().collect();
    ids.sort_unstable();
    for start in ids {
        if seen.contains(&start) {
            continue;
        }
        let mut lp = vec![point[&start]];
        seen.insert(start);
        let (mut prev, mut cur) = (start, adj[&start][0]);
        while cur != start && seen.insert(cur) {
            lp.push(point[&cur]);
            let next = adj[&cur]
                .iter()
                .copied()
                .find(|&n| n != prev)
                .unwrap_or(adj[&cur][0]);
            prev = cur;
            cur = next;
        }
        if lp.len() >= 3 {
            loops.push(lp);
        }
    }
    loops
}

#[derive(Debug, Clone, serde::Serialize)]
pub struct Surface {
    pub z_m: f64,
    pub tau: f64,
    /// Resampled along the largest contour, counter-clockwise, object frame (m).
    pub points: Vec<[f64; 2]>,
    /// Object-frame extents of the largest contour: w along x, l along y (m).
    pub extents_m: [f64; 2],
    pub r_g: f64,
    pub components: usize,
    pub area_m2: f64,
    pub centroid_m: [f64; 2],
    /// Every iso-line at tau (object frame, m), the largest first.
    #[serde(skip)]
    pub loops: Vec<Vec<[f64; 2]>>,
}

/// The largest contour of `slice` above `tau`, with `n_points` resampled along it.
pub fn extract(slice: &Slice, tau: f64, n_points: usize) -> Result<Surface, SurfaceError> {
    let r = slice.res;
    let mut loops = marching_squares(&slice.sigma, r, r, tau as f32);
    if loops.is_empty() {
        return Err(SurfaceError::Empty {
            z_m: slice.z_m,
            tau,
        });
    }
    // Grid coordinates to object-frame metres.
    for lp in &mut loops {
        for p in lp.iter_mut() {
            *p = [
                slice.x0 + (p[0] + 0.5) * slice.cell,
                slice.y0 + (p[1] + 0.5) * slice.cell,
            ];
        }
    }
    loops.sort_by(|a, b| signed_area(b).abs().total_cmp(&signed_area(a).abs()));
    let mut largest = loops[0].clone();
    if signed_area(&largest) < 0.0 {
        largest.reverse();
    }
    let extents_m = extents(&largest);
    let mask: Vec<bool> = slice.sigma.iter().map(|&s| s as f64 > tau).collect();
    Ok(Surface {
        z_m: slice.z_m,
        tau,
        points: resample(&largest, n_points),
        extents_m,
        r_g: radius_of_gyration(extents_m),
        components: components(&mask, r, r),
        area_m2: signed_area(&largest),
        centroid_m: centroid(&largest),
        loops,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use planar::polygon::dist;

    fn grid(res: usize, f: impl Fn(f64, f64) -> f32) -> Vec<f32> {
        (0..res * res)
            .map(|k| f((k % res) as f64, (k / res) as f64))
            .collect()
    }

    #[test]
    fn a_disc_gives_one_round_loop_of_the_right_area() {
        let (res, r) = (64, 20.0);
        let v = grid(res, |x, y| {
            (r - ((x - 31.5).powi(2) + (y - 31.5).powi(2)).sqrt()) as f32
        });
        let loops = marching_squares(&v, res, res, 0.0);
        assert_eq!(loops.len(), 1);
        let a = signed_area(&loops[0]).abs();
        assert!(
            (a - std::f64::consts::PI * r * r).abs() / (std::f64::consts::PI * r * r) < 0.005,
            "{a}"
        );
        for p in &loops[0] {
            let d = ((p[0] - 31.5).powi(2) + (p[1] - 31.5).powi(2)).sqrt();
            assert!((d - r).abs() < 0.05, "{p:?} at {d}");
        }
        let pts = resample(&loops[0], 40);
        let gaps: Vec<f64> = (0..40).map(|i| dist(pts[i], pts[(i + 1) % 40])).collect();
        let mean = gaps.iter().sum::<f64>() / 40.0;
        assert!(
            gaps.iter().all(|g| (g - mean).abs() / mean < 0.02),
            "{gaps:?}"
        );
    }

    #[test]
    fn a_square_with_a_hole_and_a_speck() {
        // A 30x30 square with a 10x10 hole, and a separate 3x3 speck.
        let res = 64;
        let v = grid(res, |x, y| {
            let sq = (10.0..40.0).contains(&x)
                && (10.0..40.0).contains(&y)
                && !((20.0..30.0).contains(&x) && (20.0..30.0).contains(&y));
            let speck = (50.0..53.0).contains(&x) && (50.0..53.0).contains(&y);
            if sq || speck {
                5.0
            } else {
                0.0
            }
        });
        let slice = Slice {
            z_m: 0.0,
            res,
            x0: 0.0,
            y0: 0.0,
            cell: 0.001,
            sigma: v,
        };
        let s = extract(&slice, 1.0, 100).unwrap();
        assert_eq!(s.loops.len(), 3);
        assert_eq!(s.components, 2);
        // Threshold 1 of a 0..5 step lies 1/5 of a cell outside the last inside sample.
        let side = (29.0 + 2.0 * 0.8) * 0.001;
        assert!(
            (s.extents_m[0] - side).abs() < 1e-9 && (s.extents_m[1] - side).abs() < 1e-9,
            "{:?}",
            s.extents_m
        );
        assert!((s.r_g - (2.0 * side * side / 12.0).sqrt()).abs() < 1e-9);
        assert!(s.area_m2 > 0.0, "counter-clockwise");
        assert!(
            (s.centroid_m[0] - 0.025).abs() < 1e-4 && (s.centroid_m[1] - 0.025).abs() < 1e-4,
            "{:?}",
            s.centroid_m
        );
        assert_eq!(s.points.len(), 100);
    }

    #[test]
    fn nothing_above_tau_is_an_empty_surface() {
        let slice = Slice {
            z_m: 0.3,
            res: 16,
            x0: 0.0,
            y0: 0.0,
            cell: 0.01,
            sigma: vec![0.5; 256],
        };
        assert_eq!(
            extract(&slice, 1.0, 10).unwrap_err(),
            SurfaceError::Empty { z_m: 0.3, tau: 1.0 }
        );
    }

    /// The shared chain refuses a bad request before any density is computed, and otherwise gives
    /// the slice and the surface `extract` finds in it. The model is untrained: its density is
    /// e^bias everywhere, so the contour is the box's (x, y) window.
    #[test]
    fn query_checks_then_slices_then_extracts() {
        use crate::camera::FrameMap;
        use crate::ModelConfig;
        let config = ModelConfig {
            log2_table_size: 10,
            levels: 4,
            max_resolution: 32,
            grid_resolution: 8,
            ..Default::default()
        };
        let frame = FrameMap {
            object: None,
            scale: 10.0,
            offset_m: [0.0; 3],
            com_height_m: 0.1,
            aabb: [[-1.0; 3], [1.0; 3]],
            bound_radius: None,
        };
        let nerf = Nerf::new(config, frame, 0, &candle_core::Device::Cpu).unwrap();
        for (z, tau, res, points, what) in [
            (5.0, 1.0, 32, 16, "outside"),
            (0.1, 0.0, 32, 16, "tau"),
            (0.1, 1.0, 4, 16, "resolution"),
            (0.1, 1.0, 32, 2, "points"),
        ] {
            match query(&nerf, z, tau, res, points) {
                Err(SurfaceError::Invalid(m)) => assert!(m.contains(what), "{m}"),
                other => panic!("{what}: {other:?}"),
            }
        }
        let (slice, s) = query(&nerf, 0.1, 1.0, 32, 16).unwrap();
        assert_eq!((slice.res, slice.z_m, s.points.len()), (32, 0.1, 16));
        let again = extract(&slice, 1.0, 16).unwrap();
        assert_eq!(
            (s.points, s.extents_m, s.components),
            (again.points, again.extents_m, again.components)
        );
        assert!(
            (s.extents_m[0] - 0.2).abs() < 0.2 / 32.0 + 1e-9,
            "{:?}",
            s.extents_m
        );
        assert!(matches!(
            query(&nerf, 0.1, 1e6, 32, 16),
            Err(SurfaceError::Empty { .. })
        ));
    }

    #[test]
    fn saddles_follow_the_centre_value() {
        // Two inside corners on a diagonal; the centre decides whether they join.
        let joined = marching_squares(&[2.0, -1.0, -1.0, 2.0], 2, 2, 0.0);
        let split = marching_squares(&[1.0, -2.0, -2.0, 1.0], 2, 2, 0.0);
        assert_eq!(joined.len(), 1);
        assert_eq!(split.len(), 2);
    }
}
