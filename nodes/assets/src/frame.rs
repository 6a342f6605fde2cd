//! An object mesh's mass properties and its most stable resting pose: the object frame of
//! DESIGN.md (origin at the centre of mass, z up when resting).
use crate::mesh::TriMesh;
use crate::{Error, Result};
use parry3d::glamx as glam;
use parry3d::mass_properties::MassProperties;
use parry3d::math::Vector;

/// Mass properties and resting pose of an object mesh.
#[derive(Debug, Clone)]
pub struct ObjectFrame {
    /// Centre of mass in mesh coordinates.
    pub com: Vector,
    /// Rotation (mesh -> object frame) that puts the most stable resting face down, as roll, pitch, yaw.
    pub rpy: [f64; 3],
    /// Height of the centre of mass above the table when resting.
    pub com_height: f64,
    /// Extent of the object along the object frame's x, y and z when resting.
    pub extents: [f64; 3],
    pub mass: f64,
    /// Inertia about the centre of mass, in the object frame: ixx, ixy, ixz, iyy, iyz, izz.
    pub inertia: [f64; 6],
}

impl ObjectFrame {
    /// The rotation mesh -> object frame (URDF roll, pitch, yaw: R = Rz(yaw) Ry(pitch) Rx(roll)).
    pub fn rotation(&self) -> glam::Quat {
        let [r, p, y] = self.rpy;
        glam::Quat::from_euler(glam::EulerRot::ZYX, y as f32, p as f32, r as f32)
    }
}

/// Finds the most stable resting pose (the hull face with the centre of mass above its interior
/// and the lowest centre of mass) and the mass properties for total `mass`.
pub fn object_frame(mesh: &TriMesh, mass: f64) -> Result<ObjectFrame> {
    let unit = MassProperties::from_trimesh(1.0, &mesh.vertices, &mesh.indices);
    let volume = unit.mass();
    if !(volume > 0.0) {
        return Err(Error::Invalid(format!(
            "mesh volume is {volume}: not a closed, outward-facing mesh"
        )));
    }
    let com = unit.local_com;
    let (hull_v, hull_i) = parry3d::transformation::try_convex_hull(&mesh.vertices)
        .map_err(|e| Error::Invalid(format!("convex hull: {e:?}")))?;
    // Candidate resting normals: hull triangle normals, coplanar ones merged.
    let mut best: Option<(f32, Vector)> = None;
    for t in &hull_i {
        let (a, b, c) = (
            hull_v[t[0] as usize],
            hull_v[t[1] as usize],
            hull_v[t[2] as usize],
        );
        let n = (b - a).cross(c - a);
        if n.length() < 1e-12 {
            continue;
        }
        let n = n.normalize();
        let height = (a - com).dot(n); // distance from the COM to the face plane along n (> 0)
                                       // Support polygon: every hull vertex on this plane; the COM must project inside it.
        let on_plane: Vec<Vector> = hull_v
            .iter()
            .copied()
            .filter(|p| ((*p - a).dot(n)).abs() < 1e-5)
            .collect();
        if !projects_inside(com, n, &on_plane) {
            continue;
        }
        if best.is_none_or(|(h, _)| height < h - 1e-6) {
            best = Some((height, n));
        }
    }
    let (com_height, down) =
        best.ok_or_else(|| Error::Invalid("no stable resting face found".into()))?;
    // The rotation that turns the resting face's normal to -z (the smallest such rotation keeps
    // the mesh's own x/y axes where it can).
    let rot = glam::Quat::from_rotation_arc(down, -Vector::Z);
    let to_obj = |p: Vector| rot * (p - com);
    let (mut lo, mut hi) = (Vector::splat(f32::MAX), Vector::splat(f32::MIN));
    for &v in &mesh.vertices {
        let p = to_obj(v);
        lo = lo.min(p);
        hi = hi.max(p);
    }
    let i_unit = unit.reconstruct_inertia_matrix();
    let r = glam::Mat3::from_quat(rot);
    let i_obj = r * i_unit * r.transpose();
    let s = (mass / volume as f64) as f32; // density that gives the real mass
    let i = |row: usize, col: usize| (i_obj.col(col)[row] * s) as f64;
    let (roll, pitch, yaw) = rpy_of(rot);
    Ok(ObjectFrame {
        com,
        rpy: [roll, pitch, yaw],
        com_height: com_height as f64,
        extents: [
            (hi.x - lo.x) as f64,
            (hi.y - lo.y) as f64,
            (hi.z - lo.z) as f64,
        ],
        mass,
        inertia: [i(0, 0), i(0, 1), i(0, 2), i(1, 1), i(1, 2), i(2, 2)],
    })
}

/// URDF's fixed-axis roll-pitch-yaw (R = Rz(yaw) Ry(pitch) Rx(roll)) of a rotation.
fn rpy_of(q: glam::Quat) -> (f64, f64, f64) {
    let m = glam::Mat3::from_quat(q);
    // atan2 rather than asin: asin loses precision near +-pi/2, where lying objects often are.
    let pitch = (-m.x_axis.z).atan2((m.x_axis.x * m.x_axis.x + m.x_axis.y * m.x_axis.y).sqrt());
    let roll = m.y_axis.z.atan2(m.z_axis.z);
    let yaw = m.x_axis.y.atan2(m.x_axis.x);
    (roll as f64, pitch as f64, yaw as f64)
}

/// Whether `p` projected along `n` falls inside the convex polygon `pts` (all on one plane).
fn projects_inside(p: Vector, n: Vector, pts: &[Vector]) -> bool {
    if pts.len() < 3 {
        return false;
    }
    let u = n.any_orthonormal_vector();
    let v = n.cross(u);
    let flat: Vec<(f32, f32)> = pts.iter().map(|q| (q.dot(u), q.dot(v))).collect();
    let (px, py) = (p.dot(u), p.dot(v));
    // 2-D hull of the support points (gift wrapping is fine for a handful of points).
    let hull: Vec<(f32, f32)> = planar::convex_hull(
        &flat
            .iter()
            .map(|&(x, y)| nalgebra::Point2::new(x, y))
            .collect::<Vec<_>>(),
        1e-7,
    )
    .into_iter()
    .map(|p| (p.x, p.y))
    .collect();
    let margin = 1e-4; // a COM on an edge is not a stable rest
    let m = hull.len();
    if m < 3 {
        return false;
    }
    (0..m).all(|k| {
        let (ax, ay) = hull[k];
        let (bx, by) = hull[(k + 1) % m];
        let (ex, ey) = (bx - ax, by - ay);
        let len = (ex * ex + ey * ey).sqrt().max(1e-12);
        (ex * (py - ay) - ey * (px - ax)) / len > margin
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_mass_properties_are_analytic() {
        let m = TriMesh::cuboid([0.1, 0.2, 0.3]);
        assert!((m.volume() - 0.006).abs() < 1e-7);
        let f = object_frame(&m, 6.0).unwrap();
        // It rests on its largest face (0.2 x 0.3): the COM is 0.05 m up, 0.1 m tall.
        assert!((f.com_height - 0.05).abs() < 1e-5, "{f:?}");
        assert!((f.extents[2] - 0.1).abs() < 1e-5, "{f:?}");
        assert!(
            (f.rpy[1].abs() - std::f64::consts::FRAC_PI_2).abs() < 1e-5,
            "{f:?}"
        );
        // Inertia of a box about its centre, along the object frame's axes.
        let [ixx, ixy, ixz, iyy, iyz, izz] = f.inertia;
        let [a, b, c] = f.extents;
        for (got, want) in [
            (ixx, 6.0 * (b * b + c * c) / 12.0),
            (iyy, 6.0 * (a * a + c * c) / 12.0),
            (izz, 6.0 * (a * a + b * b) / 12.0),
        ] {
            assert!((got - want).abs() < 1e-4 * want, "{got} vs {want}");
        }
        assert!(ixy.abs() < 1e-6 && ixz.abs() < 1e-6 && iyz.abs() < 1e-6);
    }

    #[test]
    fn a_tall_box_is_laid_down_on_its_largest_face() {
        // 0.3 m along the mesh's z... but 0.02 m along y: resting on the 0.1 x 0.3 face is lowest.
        let m = TriMesh::cuboid([0.1, 0.02, 0.3]);
        let f = object_frame(&m, 1.0).unwrap();
        assert!((f.com_height - 0.01).abs() < 1e-5, "{f:?}");
        assert!((f.extents[2] - 0.02).abs() < 1e-5, "{f:?}");
    }
}
