//! How well the NeRF's slice matches the object: IoU of its mask and the symmetric Hausdorff distance
//! of its iso-lines against the exact cross-section of the mesh at the same height (from the mesh,
//! never from the NeRF).
use crate::mesh::{boundary_segments, ColoredMesh};
use crate::surface::Slice;
use planar::segments::{inside, inside_robust};

#[derive(Debug, Clone, serde::Serialize)]
pub struct SliceMetrics {
    pub iou: f64,
    pub hausdorff_mm: f64,
    /// Largest distance from the NeRF's iso-lines to the exact outline, and back.
    pub nerf_to_mesh_mm: f64,
    pub mesh_to_nerf_mm: f64,
    pub exact_area_m2: f64,
    pub nerf_area_m2: f64,
    /// The same two figures for the regions the pushes see: inside the NeRF's largest contour, and the
    /// exact section with its holes filled (hollow parts, like the clamp's U-channel handles, have
    /// thin walls at mid-height that no camera sees from outside), against the section's outer outline.
    pub outer_iou: f64,
    pub outer_hausdorff_mm: f64,
    /// Where (object frame, m) each of the two directed distances is largest: on the NeRF's iso-lines
    /// and on the exact outline.
    pub worst_nerf_point: [f64; 2],
    pub worst_mesh_point: [f64; 2],
    /// Where the outer Hausdorff distance is reached, on either outline.
    pub worst_outer_point: [f64; 2],
    #[serde(skip)]
    pub exact: ExactSection,
}

/// The exact section, for drawing: the plane's cut through the mesh, its inside on the slice's grid
/// (row-major), and its outline (the cut segments on the boundary of that inside).
#[derive(Clone, Default)]
pub struct ExactSection {
    pub segments: Vec<[[f64; 2]; 2]>,
    pub mask: Vec<bool>,
    pub outline: Vec<[[f64; 2]; 2]>,
}

impl std::fmt::Debug for ExactSection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "ExactSection {{ {} segments, {} of {} cells inside, {} on the outline }}",
            self.segments.len(),
            self.mask.iter().filter(|&&m| m).count(),
            self.mask.len(),
            self.outline.len()
        )
    }
}

fn point_segment(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let l2 = dx * dx + dy * dy;
    let t = if l2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    ((p[0] - a[0] - t * dx).powi(2) + (p[1] - a[1] - t * dy).powi(2)).sqrt()
}

/// Points every `step` along each segment, ends included.
fn densify(segs: &[[[f64; 2]; 2]], step: f64) -> Vec<[f64; 2]> {
    let mut out = Vec::new();
    for [a, b] in segs {
        let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        let n = (len / step).ceil().max(1.0) as usize;
        out.extend((0..=n).map(|k| {
            let t = k as f64 / n as f64;
            [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
        }));
    }
    out
}

/// The largest distance from any of `points` to the nearest of `segs`, and the point it is reached at.
fn directed_at(points: &[[f64; 2]], segs: &[[[f64; 2]; 2]]) -> (f64, [f64; 2]) {
    use rayon::prelude::*;
    points
        .par_iter()
        .map(|&p| {
            (
                segs.iter()
                    .map(|s| point_segment(p, s[0], s[1]))
                    .fold(f64::INFINITY, f64::min),
                p,
            )
        })
        .reduce(
            || (0.0, [f64::NAN; 2]),
            |a, b| if b.0 > a.0 { b } else { a },
        )
}

/// Compare the NeRF's `slice` (its mask sigma > tau and its iso-lines `loops`, object frame) with the
/// mesh (object frame) cut at the same height, `object_z` in the object frame.
pub fn compare(
    slice: &Slice,
    tau: f64,
    loops: &[Vec<[f64; 2]>],
    mesh: &ColoredMesh,
    object_z: f64,
) -> SliceMetrics {
    use rayon::prelude::*;
    let segments = mesh.cross_section(object_z);
    let r = slice.res;
    let exact_mask: Vec<bool> = (0..r * r)
        .into_par_iter()
        .map(|k| {
            let c = slice.centre(k % r, k / r);
            inside_robust(&segments, c[0], c[1])
        })
        .collect();
    // Distances are to the section's outline: faces inside it, where a visual mesh's parts overlap,
    // are no edge of the object.
    let exact = boundary_segments(&segments, 0.25 * slice.cell);
    let outside = reachable_from_border(&exact_mask, r);
    // The exact outline: the segments with border-reachable outside next to them.
    let cell_of = |p: [f64; 2]| -> Option<usize> {
        let (i, j) = (
            ((p[0] - slice.x0) / slice.cell).floor(),
            ((p[1] - slice.y0) / slice.cell).floor(),
        );
        (i >= 0.0 && j >= 0.0 && (i as usize) < r && (j as usize) < r)
            .then(|| j as usize * r + i as usize)
    };
    let outer_segs: Vec<[[f64; 2]; 2]> = exact
        .iter()
        .filter(|[a, b]| {
            let m = [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0];
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let l = (dx * dx + dy * dy).sqrt().max(1e-12);
            let n = [-dy / l * 0.75 * slice.cell, dx / l * 0.75 * slice.cell];
            [1.0, -1.0]
                .iter()
                .any(|s| cell_of([m[0] + s * n[0], m[1] + s * n[1]]).is_none_or(|c| outside[c]))
        })
        .copied()
        .collect();
    let largest: Option<&Vec<[f64; 2]>> = loops.first();
    let (mut oi, mut ou) = (0usize, 0usize);
    if let Some(lp) = largest {
        let lsegs: Vec<[[f64; 2]; 2]> = (0..lp.len())
            .map(|k| [lp[k], lp[(k + 1) % lp.len()]])
            .collect();
        for k in 0..r * r {
            let c = slice.centre(k % r, k / r);
            let a = inside(&lsegs, c[0], c[1]);
            let b = !outside[k];
            oi += (a && b) as usize;
            ou += (a || b) as usize;
        }
    }
    let outer_iou = if ou == 0 { 0.0 } else { oi as f64 / ou as f64 };
    let (outer_hausdorff_mm, worst_outer_point) = match largest {
        Some(lp) if !outer_segs.is_empty() => {
            let lsegs: Vec<[[f64; 2]; 2]> = (0..lp.len())
                .map(|k| [lp[k], lp[(k + 1) % lp.len()]])
                .collect();
            let (a, b) = (
                directed_at(lp, &outer_segs),
                directed_at(&densify(&outer_segs, slice.cell / 4.0), &lsegs),
            );
            let worst = if a.0 >= b.0 { a } else { b };
            (1e3 * worst.0, worst.1)
        }
        _ => (f64::INFINITY, [f64::NAN; 2]),
    };
    let (mut inter, mut union, mut exact_cells, mut nerf_cells) = (0usize, 0usize, 0usize, 0usize);
    for j in 0..slice.res {
        for i in 0..slice.res {
            let a = slice.sigma[j * slice.res + i] as f64 > tau;
            let b = exact_mask[j * slice.res + i];
            inter += (a && b) as usize;
            union += (a || b) as usize;
            exact_cells += b as usize;
            nerf_cells += a as usize;
        }
    }
    let iou = if union == 0 {
        1.0
    } else {
        inter as f64 / union as f64
    };
    let nerf_segs: Vec<[[f64; 2]; 2]> = loops
        .iter()
        .flat_map(|l| (0..l.len()).map(move |k| [l[k], l[(k + 1) % l.len()]]))
        .collect();
    let nerf_points: Vec<[f64; 2]> = loops.iter().flatten().copied().collect();
    let ((a, worst_nerf_point), (b, worst_mesh_point)) = if exact.is_empty() || nerf_segs.is_empty()
    {
        (
            (f64::INFINITY, [f64::NAN; 2]),
            (f64::INFINITY, [f64::NAN; 2]),
        )
    } else {
        (
            directed_at(&nerf_points, &exact),
            directed_at(&densify(&exact, slice.cell / 4.0), &nerf_segs),
        )
    };
    SliceMetrics {
        iou,
        hausdorff_mm: 1e3 * a.max(b),
        nerf_to_mesh_mm: 1e3 * a,
        mesh_to_nerf_mm: 1e3 * b,
        exact_area_m2: exact_cells as f64 * slice.cell * slice.cell,
        nerf_area_m2: nerf_cells as f64 * slice.cell * slice.cell,
        outer_iou,
        outer_hausdorff_mm,
        worst_nerf_point,
        worst_mesh_point,
        worst_outer_point,
        exact: ExactSection {
            segments,
            mask: exact_mask,
            outline: exact,
        },
    }
}

/// Cells not in `mask` that connect (4-neighbour) to the grid's border through cells not in `mask`.
pub fn reachable_from_border(mask: &[bool], r: usize) -> Vec<bool> {
    let mut out = vec![false; r * r];
    for k in (0..r).flat_map(|i| [i, (r - 1) * r + i, i * r, i * r + r - 1]) {
        planar::grid::flood(k, r, r, |n| !mask[n], &mut out);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::surface::extract;

    #[test]
    fn a_slightly_larger_square_scores_as_expected_against_a_box() {
        // The box is 40 x 40 mm; the "NeRF" density is a 44 x 44 mm square: IoU (40/44)^2. The exact
        // outline is 2 mm from the NeRF's everywhere; the NeRF's corners are 2 sqrt 2 mm from the box's.
        let mesh = ColoredMesh::cuboid([0.04, 0.04, 0.04], [1.0; 3]);
        let res = 200;
        let cell = 0.1 / res as f64;
        let sigma: Vec<f32> = (0..res * res)
            .map(|k| {
                let (x, y) = (
                    -0.05 + ((k % res) as f64 + 0.5) * cell,
                    -0.05 + ((k / res) as f64 + 0.5) * cell,
                );
                // A smooth ramp crossing tau = 1 exactly at |x|, |y| = 22 mm.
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
        let s = extract(&slice, 1.0, 64).unwrap();
        let m = compare(&slice, 1.0, &s.loops, &mesh, 0.0);
        assert!((m.iou - (40.0f64 / 44.0).powi(2)).abs() < 0.01, "{m:?}");
        assert!((m.mesh_to_nerf_mm - 2.0).abs() < 0.1, "{m:?}");
        // Marching squares cuts the NeRF square's corners by up to half a cell (0.25 mm) diagonally.
        assert!(
            (m.nerf_to_mesh_mm - 2.0 * 2f64.sqrt()).abs() < 0.25,
            "{m:?}"
        );
        assert!((m.hausdorff_mm - m.nerf_to_mesh_mm).abs() < 1e-12, "{m:?}");
        assert!((m.exact_area_m2 - 0.0016).abs() < 2e-5);
        // A solid box has no holes: the outer figures are the same.
        assert!(
            (m.outer_iou - m.iou).abs() < 0.01
                && (m.outer_hausdorff_mm - m.hausdorff_mm).abs() < 0.05,
            "{m:?}"
        );
    }

    #[test]
    fn faces_inside_overlapping_parts_are_no_part_of_the_outline() {
        // Two 40 mm boxes 20 mm apart: a 60 x 40 mm union whose inside holds a face of each box,
        // 10 mm from the union's outline. The "NeRF" is that union exactly.
        let mut mesh = ColoredMesh::cuboid([0.04, 0.04, 0.04], [1.0; 3]);
        let box2 = mesh.clone();
        mesh.append(&box2, &nalgebra::Isometry3::translation(0.02, 0.0, 0.0));
        let res = 200;
        let cell = 0.1 / res as f64;
        let sigma: Vec<f32> = (0..res * res)
            .map(|k| {
                let (x, y) = (
                    -0.04 + ((k % res) as f64 + 0.5) * cell,
                    -0.05 + ((k / res) as f64 + 0.5) * cell,
                );
                // Crossing tau = 1 on the union's outline, x in [-0.02, 0.04], y in [-0.02, 0.02].
                (1.0 + (0.03 - (x - 0.01).abs()).min(0.02 - y.abs()) * 1000.0) as f32
            })
            .collect();
        let slice = Slice {
            z_m: 0.0,
            res,
            x0: -0.04,
            y0: -0.05,
            cell,
            sigma,
        };
        let s = extract(&slice, 1.0, 64).unwrap();
        let m = compare(&slice, 1.0, &s.loops, &mesh, 0.0);
        assert!(m.iou > 0.99, "{m:?}");
        assert!(
            m.hausdorff_mm < 0.3,
            "the faces inside are 10 mm from the outline: {m:?}"
        );
        assert!((m.exact_area_m2 - 0.0024).abs() < 2e-5, "{m:?}");
    }

    #[test]
    fn a_hollow_box_is_filled_for_the_outer_figures() {
        // A 40 mm box with a 30 mm box inside it (a thin-walled shell, inner faces inward).
        let mut mesh = ColoredMesh::cuboid([0.04, 0.04, 0.04], [1.0; 3]);
        let mut inner = ColoredMesh::cuboid([0.03, 0.03, 0.03], [1.0; 3]);
        inner.triangles.iter_mut().for_each(|t| t.swap(1, 2));
        mesh.append(&inner, &nalgebra::Isometry3::identity());
        let res = 200;
        let cell = 0.1 / res as f64;
        // The NeRF sees it from outside: a solid 40 mm square.
        let sigma: Vec<f32> = (0..res * res)
            .map(|k| {
                let (x, y) = (
                    -0.05 + ((k % res) as f64 + 0.5) * cell,
                    -0.05 + ((k / res) as f64 + 0.5) * cell,
                );
                (1.0 + (0.02 - x.abs().max(y.abs())) * 1000.0) as f32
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
        let s = extract(&slice, 1.0, 64).unwrap();
        let m = compare(&slice, 1.0, &s.loops, &mesh, 0.0);
        assert!((m.exact_area_m2 - (0.0016 - 0.0009)).abs() < 2e-5, "{m:?}");
        assert!((m.iou - 0.7 / 1.6).abs() < 0.01, "{m:?}");
        assert!(
            (m.hausdorff_mm - 5.0).abs() < 0.1,
            "the inner walls are 5 mm inside the outline: {m:?}"
        );
        assert!(m.outer_iou > 0.99 && m.outer_hausdorff_mm < 0.3, "{m:?}");
    }
}
