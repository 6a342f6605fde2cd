//! Pinhole cameras in the NeRF-synthetic (Blender, OpenGL) convention: `transform_matrix` is camera to
//! world, the camera looks down its -z axis with +y up. And the mapping between the object frame and
//! the NeRF frame.
use nalgebra::{Matrix3, Matrix4, Point3, Vector3};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone)]
pub struct Camera {
    /// Camera to world rotation (columns: right, up, back) and centre, in the NeRF frame.
    pub rotation: Matrix3<f64>,
    pub origin: Point3<f64>,
    pub width: u32,
    pub height: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

impl Camera {
    pub fn from_matrix(
        m: &Matrix4<f64>,
        width: u32,
        height: u32,
        fx: f64,
        fy: f64,
        cx: f64,
        cy: f64,
    ) -> Camera {
        Camera {
            rotation: m.fixed_view::<3, 3>(0, 0).into_owned(),
            origin: Point3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]),
            width,
            height,
            fx,
            fy,
            cx,
            cy,
        }
    }

    /// A square camera at `eye` looking at `target`, world +z as up (Blender's convention).
    pub fn look_at(
        eye: Point3<f64>,
        target: Point3<f64>,
        size: u32,
        camera_angle_x: f64,
    ) -> Camera {
        let back = (eye - target).normalize();
        let mut right = Vector3::z().cross(&back);
        if right.norm() < 1e-6 {
            right = Vector3::x();
        }
        let right = right.normalize();
        let up = back.cross(&right);
        let f = 0.5 * size as f64 / (0.5 * camera_angle_x).tan();
        let c = size as f64 / 2.0;
        Camera {
            rotation: Matrix3::from_columns(&[right, up, back]),
            origin: eye,
            width: size,
            height: size,
            fx: f,
            fy: f,
            cx: c,
            cy: c,
        }
    }

    pub fn matrix(&self) -> Matrix4<f64> {
        let mut m = Matrix4::identity();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.rotation);
        m[(0, 3)] = self.origin.x;
        m[(1, 3)] = self.origin.y;
        m[(2, 3)] = self.origin.z;
        m
    }

    pub fn camera_angle_x(&self) -> f64 {
        2.0 * (0.5 * self.width as f64 / self.fx).atan()
    }

    /// The unit world direction through image point (u, v) in pixels (v down).
    pub fn ray_dir(&self, u: f64, v: f64) -> Vector3<f64> {
        let d = Vector3::new((u - self.cx) / self.fx, -(v - self.cy) / self.fy, -1.0);
        (self.rotation * d).normalize()
    }

    /// Camera-space coordinates (x right, y up, depth along the view) of a world point.
    pub fn to_camera(&self, p: &Point3<f64>) -> Vector3<f64> {
        let c = self.rotation.transpose() * (p - self.origin);
        Vector3::new(c.x, c.y, -c.z)
    }

    /// Pixel coordinates and depth of a world point in front of the camera.
    pub fn project(&self, p: &Point3<f64>) -> Option<(f64, f64, f64)> {
        let c = self.to_camera(p);
        (c.z > 1e-9).then(|| {
            (
                self.cx + self.fx * c.x / c.z,
                self.cy - self.fy * c.y / c.z,
                c.z,
            )
        })
    }
}

/// Where the object sits in the NeRF's frame: `p_nerf = scale * (p_object - offset_m)`, the object frame
/// being the one its URDF is written in (origin at the centre of mass, z up at rest), which rests with its
/// origin `com_height_m` above the table. The NeRF models the box `aabb` (NeRF units); where the data
/// says the object lies within `bound_radius` of the NeRF origin, space outside that sphere is empty.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrameMap {
    #[serde(default)]
    pub object: Option<String>,
    pub scale: f64,
    pub offset_m: [f64; 3],
    #[serde(default)]
    pub com_height_m: f64,
    pub aabb: [[f64; 3]; 2],
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bound_radius: Option<f64>,
}

impl FrameMap {
    /// For a dataset without one: the NeRF-synthetic scenes' box, metres taken as NeRF units.
    pub fn nerf_synthetic() -> FrameMap {
        FrameMap {
            object: None,
            scale: 1.0,
            offset_m: [0.0; 3],
            com_height_m: 0.0,
            aabb: [[-1.5; 3], [1.5; 3]],
            bound_radius: None,
        }
    }

    /// Refuse a mapping that cannot be used: a `bound_radius` that is no radius would empty the box.
    pub fn check(&self) -> crate::Result<()> {
        if let Some(r) = self.bound_radius.filter(|r| !(r.is_finite() && *r > 0.0)) {
            return Err(crate::Error::Invalid(format!(
                "bound_radius must be a finite radius > 0 (got {r})"
            )));
        }
        Ok(())
    }

    pub fn object_to_nerf(&self, p: [f64; 3]) -> [f64; 3] {
        [
            self.scale * (p[0] - self.offset_m[0]),
            self.scale * (p[1] - self.offset_m[1]),
            self.scale * (p[2] - self.offset_m[2]),
        ]
    }

    pub fn nerf_to_object(&self, p: [f64; 3]) -> [f64; 3] {
        [
            p[0] / self.scale + self.offset_m[0],
            p[1] / self.scale + self.offset_m[1],
            p[2] / self.scale + self.offset_m[2],
        ]
    }

    /// The object-frame height of world height `z`, the object resting in its stable pose.
    pub fn world_z_to_object(&self, z: f64) -> f64 {
        z - self.com_height_m
    }

    /// The object-frame (x, y) window that the NeRF box covers.
    pub fn object_xy_window(&self) -> ([f64; 2], [f64; 2]) {
        let lo = self.nerf_to_object(self.aabb[0]);
        let hi = self.nerf_to_object(self.aabb[1]);
        ([lo[0], lo[1]], [hi[0], hi[1]])
    }

    /// The world heights the NeRF box covers.
    pub fn world_z_range(&self) -> (f64, f64) {
        let lo = self.nerf_to_object(self.aabb[0])[2] + self.com_height_m;
        let hi = self.nerf_to_object(self.aabb[1])[2] + self.com_height_m;
        (lo, hi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn look_at_projects_its_target_to_the_centre_and_rays_round_trip() {
        let cam = Camera::look_at(Point3::new(2.0, 1.0, 1.5), Point3::origin(), 64, 0.69);
        let (u, v, d) = cam.project(&Point3::origin()).unwrap();
        assert!(
            (u - 32.0).abs() < 1e-9 && (v - 32.0).abs() < 1e-9,
            "{u} {v}"
        );
        assert!((d - (4.0f64 + 1.0 + 2.25).sqrt()).abs() < 1e-9);
        let p = Point3::new(0.1, -0.2, 0.3);
        let (u, v, d) = cam.project(&p).unwrap();
        let back = cam.origin + cam.ray_dir(u, v) * (p - cam.origin).norm();
        assert!((back - p).norm() < 1e-9, "{back} {d}");
        // Up in the image is up in the world.
        let (_, v_top, _) = cam.project(&Point3::new(0.0, 0.0, 0.5)).unwrap();
        assert!(v_top < 32.0);
        assert!((cam.camera_angle_x() - 0.69).abs() < 1e-12);
    }

    #[test]
    fn frame_map_round_trips() {
        let f = FrameMap {
            object: None,
            scale: 10.0,
            offset_m: [0.01, -0.02, 0.005],
            com_height_m: 0.05,
            aabb: [[-1.0; 3], [1.0; 3]],
            bound_radius: None,
        };
        let p = [0.03, 0.04, -0.01];
        let q = f.nerf_to_object(f.object_to_nerf(p));
        assert!(p.iter().zip(q).all(|(a, b)| (a - b).abs() < 1e-15));
        let (lo, hi) = f.world_z_range();
        assert!(
            (lo - (-0.1 + 0.005 + 0.05)).abs() < 1e-12 && (hi - (0.1 + 0.005 + 0.05)).abs() < 1e-12
        );
    }
}
