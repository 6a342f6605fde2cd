//! The convex parts the simulator collides with: V-HACD on the whole mesh, hulls from the mesh's
//! own triangles, thinned to a vertex budget within a tolerance, and the mesh's footprint.
use crate::frame::ObjectFrame;
use crate::mesh::TriMesh;
use parry3d::math::Vector;

/// At most this many convex parts per object, and this many vertices per part: contact cost
/// grows with both (link6's visual mesh, decomposed submesh by submesh, gave 430 parts and
/// 17,000 vertices, and the world stepped 300 times a second).
pub const MAX_HULLS: u32 = 16;
pub const MAX_HULL_VERTICES: usize = 128;

/// The convex parts the simulator collides with: V-HACD on the whole mesh, each part's hull
/// taken from the mesh's own triangles inside it (so the parts reach the true surface, and the
/// object rests as the mesh does), thinned to at most [`MAX_HULL_VERTICES`] of its vertices
/// (see [`thin_hull`]). Also returns how far the worst vertex of a part's full hull lies
/// outside its thinned one.
///
/// V-HACD's voxels (64 across) miss some thin features, and with them some of the points the
/// mesh rests on: link7's parts touched the table near one point and the link rolled 0.17 rad.
/// So one more part is the mesh's footprint, the hull of its vertices within [`FOOT_M`] of the
/// resting plane, each put on the plane, 1 mm thick: the object rests on the points the mesh
/// rests on, all of them (see [`flat_foot`]).
pub fn collision_hulls(mesh: &TriMesh, frame: &ObjectFrame) -> (Vec<TriMesh>, f32) {
    use parry3d::transformation::vhacd::{VHACDParameters, VHACD};
    let params = VHACDParameters {
        max_convex_hulls: MAX_HULLS,
        resolution: 64,
        ..Default::default()
    };
    let vhacd = VHACD::decompose(&params, &mesh.vertices, &mesh.indices, true);
    let mut worst = 0.0f32;
    let mut parts: Vec<TriMesh> = Vec::new();
    for (points, _) in vhacd.compute_exact_convex_hulls(&mesh.vertices, &mesh.indices) {
        if let Some((h, err)) = thin_hull(&points, MAX_HULL_VERTICES) {
            worst = worst.max(err);
            parts.push(h);
        }
    }
    // The resting plane in mesh coordinates: height along `up` of the lowest vertex.
    let up = frame.rotation().inverse() * Vector::Z;
    let floor = mesh
        .vertices
        .iter()
        .map(|v| v.dot(up))
        .fold(f32::INFINITY, f32::min);
    if let Some((h, err)) = thin_hull(&flat_foot(&mesh.vertices, up, floor), MAX_HULL_VERTICES) {
        worst = worst.max(err);
        parts.push(h);
    }
    for (h, err) in cover(mesh, &parts) {
        worst = worst.max(err);
        parts.push(h);
    }
    // The other parts' bottoms as flat as the footprint's.
    let parts = parts
        .into_iter()
        .map(|h| flatten_bottom(h, up, floor))
        .collect();
    (parts, worst)
}

/// `part` with its vertices within [`FOOT_M`] of the resting plane put on the plane, as
/// [`flat_foot`] does the footprint's: left as they were, a part's lowest vertices rocked the
/// object as the rough footprint did (the clamp tipped on 36 of 300 recorded pushes with only
/// the footprint part flat, 28 with every part's bottom flat).
pub fn flatten_bottom(part: TriMesh, up: Vector, floor: f32) -> TriMesh {
    if part.vertices.iter().all(|v| v.dot(up) >= floor + FOOT_M) {
        return part;
    }
    let on_plane: Vec<Vector> = part
        .vertices
        .iter()
        .map(|&v| {
            let h = v.dot(up) - floor;
            if h < FOOT_M {
                v - up * h
            } else {
                v
            }
        })
        .collect();
    thin_hull(&on_plane, MAX_HULL_VERTICES).map_or(part, |(h, _)| h)
}

/// How far outside every part a vertex of the mesh may lie before parts are added for it (m).
pub const COVER_TOLERANCE_M: f32 = 2e-3;

/// The vertices left uncovered are grouped in cubes of this side, one more part per cube (m).
pub const COVER_CELL_M: f32 = 0.015;

/// Parts for the vertices of `mesh` that lie more than [`COVER_TOLERANCE_M`] outside every one
/// of `parts`, so that the simulator never lacks a piece the renders (and so the NeRF) show: while
/// [`TriMesh::load`] misindexed link7's faces, its parts reached 45 of its 85 mm and a finger at
/// push height touched the NeRF's link7 but not the simulator's; V-HACD's 64 voxels can lose
/// thin pieces too. Each triangle with such a vertex goes, whole, to the cube of
/// [`COVER_CELL_M`] its centroid lies in; each cube gets the hull of its triangles, thickened by
/// 1 mm towards the uncovered vertices' centroid so that a patch of a thin shell makes a solid.
pub fn cover(mesh: &TriMesh, parts: &[TriMesh]) -> Vec<(TriMesh, f32)> {
    let uncovered: Vec<bool> = mesh
        .vertices
        .iter()
        .map(|v| {
            parts
                .iter()
                .all(|h| outside(&h.vertices, &h.indices, *v) > COVER_TOLERANCE_M)
        })
        .collect();
    let out: Vec<Vector> = mesh
        .vertices
        .iter()
        .zip(&uncovered)
        .filter(|(_, u)| **u)
        .map(|(v, _)| *v)
        .collect();
    if out.is_empty() {
        return Vec::new();
    }
    let centre = out.iter().fold(Vector::ZERO, |a, v| a + *v) / out.len() as f32;
    let mut cells: std::collections::BTreeMap<[i32; 3], Vec<Vector>> = Default::default();
    for t in mesh
        .indices
        .iter()
        .filter(|t| t.iter().any(|i| uncovered[*i as usize]))
    {
        let p = t.map(|i| mesh.vertices[i as usize]);
        let c = (p[0] + p[1] + p[2]) / 3.0;
        let key = [c.x, c.y, c.z].map(|x| (x / COVER_CELL_M).floor() as i32);
        cells.entry(key).or_default().extend(p);
    }
    cells
        .into_values()
        .filter_map(|mut pts| {
            // Shared vertices come once per triangle: parry's hull fails on repeated points.
            pts.sort_by(|a, b| {
                a.x.total_cmp(&b.x)
                    .then(a.y.total_cmp(&b.y))
                    .then(a.z.total_cmp(&b.z))
            });
            pts.dedup();
            let thick: Vec<Vector> = pts
                .iter()
                .flat_map(|&v| [v, v + (centre - v).normalize_or_zero() * 1e-3])
                .collect();
            thin_hull(&thick, MAX_HULL_VERTICES)
        })
        .collect()
}

/// How far above the resting plane a vertex still counts as resting on the table.
pub const FOOT_M: f32 = 5e-4;

/// The footprint part's points: every vertex within [`FOOT_M`] of the resting plane (at height
/// `floor` along `up`), moved onto the plane, and the same 1 mm above it.
///
/// On the plane, not at their own heights: a scanned mesh's bottom is rough at this scale (the
/// clamp's lowest vertices lie 0 to 0.5 mm above its resting plane), and a rigid foot with that
/// roughness rests on its three lowest points. rapier stood the clamp on such a tripod, its
/// nearest edge 2.2 mm from the centre of mass, and tipped it on 68 of 300 recorded pushes
/// against PyBullet's 24; with every part's bottom flat ([`flatten_bottom`]) and parry's support
/// feature patched (`vendor/parry3d`), 28 against PyBullet's 8 (`bench/pybullet_replay.py`). A
/// real object's contact patch is flat to well under a millimetre (the scan's own noise, the
/// materials' give), so the footprint the mesh shows is what it stands on.
pub fn flat_foot(vertices: &[Vector], up: Vector, floor: f32) -> Vec<Vector> {
    vertices
        .iter()
        .filter(|v| v.dot(up) < floor + FOOT_M)
        .map(|&v| v - up * (v.dot(up) - floor))
        .flat_map(|v| [v, v + up * 1e-3])
        .collect()
}

/// How far outside a part's thinned hull any vertex of its full hull may stay.
pub const HULL_TOLERANCE_M: f32 = 5e-4;

/// Distance of `p` outside the convex mesh (v, t): the largest signed distance to a face
/// plane (exact when the nearest feature is a face, a lower bound otherwise; 0 or less inside).
pub fn outside(v: &[Vector], t: &[[u32; 3]], p: Vector) -> f32 {
    t.iter()
        .map(|f| {
            let (a, b, c) = (v[f[0] as usize], v[f[1] as usize], v[f[2] as usize]);
            (b - a).cross(c - a).normalize_or_zero().dot(p - a)
        })
        .fold(f32::NEG_INFINITY, f32::max)
}

/// The hull of at most `max` of `points`, grown greedily from the six axis extremes by adding,
/// again and again, the full hull's vertex farthest outside, until none is more than
/// [`HULL_TOLERANCE_M`] out. Returns the hull and how far out the worst vertex stayed.
pub fn thin_hull(points: &[Vector], max: usize) -> Option<(TriMesh, f32)> {
    let (v, i) = parry3d::transformation::try_convex_hull(points).ok()?;
    if i.len() < 4 {
        return None;
    }
    if v.len() <= max {
        return Some((
            TriMesh {
                vertices: v,
                indices: i,
            },
            0.0,
        ));
    }
    let mut keep: Vec<Vector> = Vec::new();
    for d in [
        Vector::X,
        -Vector::X,
        Vector::Y,
        -Vector::Y,
        Vector::Z,
        -Vector::Z,
    ] {
        let p = *v.iter().max_by(|a, b| a.dot(d).total_cmp(&b.dot(d)))?;
        if !keep.contains(&p) {
            keep.push(p);
        }
    }
    loop {
        let (hv, hi) = parry3d::transformation::try_convex_hull(&keep).ok()?;
        let (far, dist) = v
            .iter()
            .map(|p| (*p, outside(&hv, &hi, *p)))
            .max_by(|a, b| a.1.total_cmp(&b.1))?;
        if dist <= HULL_TOLERANCE_M || keep.len() >= max || hi.len() >= 4 && keep.contains(&far) {
            return (hi.len() >= 4).then_some((
                TriMesh {
                    vertices: hv,
                    indices: hi,
                },
                dist.max(0.0),
            ));
        }
        keep.push(far);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::object_frame;

    #[test]
    fn the_collision_parts_keep_a_gap_and_the_footprint() {
        // Two 4 cm boxes 4 cm apart: one hull of everything would fill the gap.
        let a = TriMesh::cuboid([0.04, 0.04, 0.04]);
        let mut m = a.clone();
        let base = m.vertices.len() as u32;
        m.vertices
            .extend(a.vertices.iter().map(|v| *v + Vector::new(0.08, 0.0, 0.0)));
        m.indices.extend(
            a.indices
                .iter()
                .map(|t| [t[0] + base, t[1] + base, t[2] + base]),
        );
        let frame = object_frame(&m, 1.0).unwrap();
        let (parts, _) = collision_hulls(&m, &frame);
        assert!(parts.len() >= 3, "{} parts", parts.len());
        let gap = Vector::new(0.04, 0.0, 0.0);
        let inside = |h: &TriMesh, p: Vector| {
            let poly = parry3d::shape::ConvexPolyhedron::from_convex_hull(&h.vertices).unwrap();
            parry3d::query::PointQuery::contains_local_point(&poly, p)
        };
        // The last part is the footprint (1 mm thick on the resting plane); none of the others
        // reaches into the gap, and together they hold both boxes' volume.
        let (foot, bodies) = parts.split_last().unwrap();
        assert!(
            bodies.iter().all(|h| !inside(h, gap)),
            "a part fills the gap"
        );
        let volume: f32 = bodies.iter().map(|h| h.volume()).sum();
        assert!(
            (volume - 2.0 * 0.04f32.powi(3)).abs() < 0.1 * 2.0 * 0.04f32.powi(3),
            "volume {volume}"
        );
        assert!(bodies.iter().all(|h| h.vertices.len() <= MAX_HULL_VERTICES));
        let up = frame.rotation().inverse() * Vector::Z;
        let heights: Vec<f32> = foot.vertices.iter().map(|v| v.dot(up)).collect();
        let floor = m
            .vertices
            .iter()
            .map(|v| v.dot(up))
            .fold(f32::INFINITY, f32::min);
        assert!(
            heights
                .iter()
                .all(|h| (h - floor).abs() < 1e-5 || (h - floor - 1e-3).abs() < 1e-5),
            "{heights:?}"
        );
    }

    #[test]
    fn a_rough_bottom_gives_a_flat_foot() {
        // A 4 cm box whose four bottom corners lie 0, 0.1, 0.2 and 0.3 mm above its lowest: the
        // foot holds all four, on the resting plane, so the box stands on its whole bottom face
        // and not on the three lowest corners.
        let mut m = TriMesh::cuboid([0.04, 0.04, 0.04]);
        let mut k = 0;
        for v in m.vertices.iter_mut().filter(|v| v.z < 0.0) {
            v.z += 1e-4 * k as f32;
            k += 1;
        }
        assert_eq!(k, 4);
        let floor = m.vertices.iter().map(|v| v.z).fold(f32::INFINITY, f32::min);
        let foot = flat_foot(&m.vertices, Vector::Z, floor);
        assert_eq!(foot.len(), 8, "{foot:?}");
        let bottom: Vec<&Vector> = foot.iter().filter(|v| v.z < floor + 1e-4).collect();
        assert_eq!(bottom.len(), 4, "{foot:?}");
        assert!(bottom.iter().all(|v| v.z == floor), "{bottom:?}");
        let (lo, hi) = bottom.iter().fold((f32::MAX, f32::MIN), |(lo, hi), v| {
            (lo.min(v.x.min(v.y)), hi.max(v.x.max(v.y)))
        });
        assert!((hi - lo - 0.04).abs() < 1e-6, "{bottom:?}");
        // A corner more than FOOT_M up is not part of it.
        m.vertices
            .iter_mut()
            .filter(|v| v.z < 0.0)
            .nth(3)
            .unwrap()
            .z = floor + 6e-4;
        assert_eq!(flat_foot(&m.vertices, Vector::Z, floor).len(), 6);
    }

    #[test]
    fn vertices_no_part_holds_get_parts_of_their_own() {
        // One part for the lower of two stacked boxes: the upper box's vertices are covered by
        // new parts, and every vertex then lies within the tolerance of a part.
        let low = TriMesh::cuboid([0.04, 0.04, 0.04]);
        let mut m = low.clone();
        let base = m.vertices.len() as u32;
        m.vertices.extend(
            low.vertices
                .iter()
                .map(|v| *v + Vector::new(0.0, 0.0, 0.04)),
        );
        m.indices.extend(
            low.indices
                .iter()
                .map(|t| [t[0] + base, t[1] + base, t[2] + base]),
        );
        let added = cover(&m, std::slice::from_ref(&low));
        assert!(!added.is_empty());
        let mut parts = vec![low];
        parts.extend(added.into_iter().map(|(h, _)| h));
        for v in &m.vertices {
            let d = parts
                .iter()
                .map(|h| outside(&h.vertices, &h.indices, *v))
                .fold(f32::INFINITY, f32::min);
            assert!(d <= COVER_TOLERANCE_M, "{v:?} is {d} m outside every part");
        }
        // Nothing to add where the parts hold every vertex.
        assert!(cover(&parts[0].clone(), &parts).is_empty());
    }

    #[test]
    fn a_thinned_hull_stays_within_its_tolerance() {
        // 2000 points on a 5 cm sphere: every one of them within 0.5 mm of the thinned hull.
        let golden = std::f32::consts::PI * (3.0 - 5f32.sqrt());
        let pts: Vec<Vector> = (0..2000)
            .map(|k| {
                let z = 1.0 - 2.0 * (k as f32 + 0.5) / 2000.0;
                let r = (1.0 - z * z).sqrt();
                Vector::new(
                    r * (golden * k as f32).cos(),
                    r * (golden * k as f32).sin(),
                    z,
                ) * 0.05
            })
            .collect();
        let (h, err) = thin_hull(&pts, 1000).unwrap();
        assert!(
            err <= HULL_TOLERANCE_M && h.vertices.len() < 1000,
            "{} vertices, {err} m",
            h.vertices.len()
        );
        let worst = pts
            .iter()
            .map(|p| outside(&h.vertices, &h.indices, *p))
            .fold(0.0f32, f32::max);
        assert!(worst <= HULL_TOLERANCE_M, "{worst}");
        // Capped at 32 vertices it reports how far out it had to stop.
        let (h, err) = thin_hull(&pts, 32).unwrap();
        assert!(
            h.vertices.len() <= 32 && err > HULL_TOLERANCE_M,
            "{} vertices, {err}",
            h.vertices.len()
        );
    }
}
