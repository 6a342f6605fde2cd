//! The object's visual mesh, read from its URDF: what the renderer draws and what the evaluation
//! cuts for the exact cross-section. Nothing at control time reads it. The inside tests of a section
//! (winding numbers of its oriented segments) are `planar::segments`'.
use crate::{Error, Result};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use planar::segments::on_boundary;
use std::path::{Path, PathBuf};

/// A coloured triangle mesh in the object frame (metres).
#[derive(Debug, Clone, Default)]
pub struct ColoredMesh {
    pub vertices: Vec<Point3<f64>>,
    pub triangles: Vec<[u32; 3]>,
    /// Linear RGB of each triangle.
    pub colors: Vec<[f32; 3]>,
}

/// Used where neither the mesh nor the URDF gives a colour: a light grey.
pub const DEFAULT_COLOR: [f32; 3] = [0.7, 0.7, 0.7];

impl ColoredMesh {
    /// The visual geometry of every link of a URDF, each in its visual origin, merged in the link frame
    /// (the object frame for the objects `nerfpush assets` writes). Boxes are meshed; mesh files are
    /// resolved relative to the URDF.
    pub fn from_urdf_visuals(urdf_path: &Path) -> Result<ColoredMesh> {
        let robot = urdf_rs::read_file(urdf_path).map_err(|cause| Error::Urdf {
            path: urdf_path.to_path_buf(),
            cause,
        })?;
        let base = urdf_path.parent().unwrap_or(Path::new("."));
        let named: std::collections::HashMap<String, [f32; 3]> = robot
            .materials
            .iter()
            .filter_map(|m| {
                m.color.as_ref().map(|c| {
                    (
                        m.name.clone(),
                        [c.rgba[0] as f32, c.rgba[1] as f32, c.rgba[2] as f32],
                    )
                })
            })
            .collect();
        let mut out = ColoredMesh::default();
        for link in &robot.links {
            for visual in &link.visual {
                let urdf_color = visual.material.as_ref().and_then(|m| {
                    m.color
                        .as_ref()
                        .map(|c| [c.rgba[0] as f32, c.rgba[1] as f32, c.rgba[2] as f32])
                        .or_else(|| named.get(&m.name).copied())
                });
                let o = &visual.origin;
                let pose = Isometry3::from_parts(
                    Translation3::new(o.xyz[0], o.xyz[1], o.xyz[2]),
                    UnitQuaternion::from_euler_angles(o.rpy[0], o.rpy[1], o.rpy[2]),
                );
                let part = match &visual.geometry {
                    urdf_rs::Geometry::Box { size } => ColoredMesh::cuboid(
                        [size[0], size[1], size[2]],
                        urdf_color.unwrap_or(DEFAULT_COLOR),
                    ),
                    urdf_rs::Geometry::Mesh { filename, scale } => {
                        let path = resolve(base, filename);
                        let mut m = ColoredMesh::load(&path, urdf_color)?;
                        if let Some(s) = scale {
                            for v in &mut m.vertices {
                                *v = Point3::new(v.x * s[0], v.y * s[1], v.z * s[2]);
                            }
                        }
                        m
                    }
                    other => {
                        return Err(Error::Format {
                            path: urdf_path.to_path_buf(),
                            message: format!(
                                "visual geometry {other:?} is not supported (use a mesh or a box)"
                            ),
                        })
                    }
                };
                out.append(&part, &pose);
            }
        }
        if out.triangles.is_empty() {
            return Err(Error::Invalid(format!(
                "{} has no visual geometry",
                urdf_path.display()
            )));
        }
        Ok(out)
    }

    /// A mesh file (STL, COLLADA) with its materials' diffuse colours, else `fallback`, else grey.
    pub fn load(path: &Path, fallback: Option<[f32; 3]>) -> Result<ColoredMesh> {
        let scene = mesh_loader::Loader::default()
            .load(path)
            .map_err(|cause| Error::Io {
                what: "loading mesh".into(),
                path: path.to_path_buf(),
                cause,
            })?;
        let mut out = ColoredMesh::default();
        for (i, mesh) in scene.meshes.iter().enumerate() {
            let color = scene
                .materials
                .get(i)
                .and_then(|m| m.color.diffuse)
                .map(|c| [c[0], c[1], c[2]])
                .or(fallback)
                .unwrap_or(DEFAULT_COLOR);
            let base = out.vertices.len() as u32;
            out.vertices.extend(
                mesh.vertices
                    .iter()
                    .map(|v| Point3::new(v[0] as f64, v[1] as f64, v[2] as f64)),
            );
            for f in &mesh.faces {
                out.triangles.push([f[0] + base, f[1] + base, f[2] + base]);
                out.colors.push(color);
            }
        }
        if out.triangles.is_empty() {
            return Err(Error::Invalid(format!(
                "mesh {} has no triangles",
                path.display()
            )));
        }
        Ok(out)
    }

    /// An axis-aligned box centred on the origin.
    pub fn cuboid(size: [f64; 3], color: [f32; 3]) -> ColoredMesh {
        let h = Vector3::new(size[0] / 2.0, size[1] / 2.0, size[2] / 2.0);
        let vertices = (0..8)
            .map(|i| {
                Point3::new(
                    if i & 1 == 0 { -h.x } else { h.x },
                    if i & 2 == 0 { -h.y } else { h.y },
                    if i & 4 == 0 { -h.z } else { h.z },
                )
            })
            .collect();
        // Outward-facing, counter-clockwise seen from outside.
        let quads = [
            [0, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 4, 6, 2],
            [1, 3, 7, 5],
        ];
        let mut triangles = Vec::new();
        for q in quads {
            triangles.push([q[0], q[1], q[2]]);
            triangles.push([q[0], q[2], q[3]]);
        }
        let colors = vec![color; triangles.len()];
        ColoredMesh {
            vertices,
            triangles,
            colors,
        }
    }

    pub fn append(&mut self, other: &ColoredMesh, pose: &Isometry3<f64>) {
        let base = self.vertices.len() as u32;
        self.vertices
            .extend(other.vertices.iter().map(|v| pose * v));
        self.triangles.extend(
            other
                .triangles
                .iter()
                .map(|t| [t[0] + base, t[1] + base, t[2] + base]),
        );
        self.colors.extend_from_slice(&other.colors);
    }

    /// The axis-aligned bounds (min, max).
    pub fn bounds(&self) -> (Point3<f64>, Point3<f64>) {
        let mut lo = Point3::new(f64::INFINITY, f64::INFINITY, f64::INFINITY);
        let mut hi = -lo;
        for v in &self.vertices {
            lo = lo.inf(v);
            hi = hi.sup(v);
        }
        (lo, hi)
    }

    pub fn triangle(&self, i: usize) -> [Point3<f64>; 3] {
        let t = self.triangles[i];
        [
            self.vertices[t[0] as usize],
            self.vertices[t[1] as usize],
            self.vertices[t[2] as usize],
        ]
    }

    /// The segments where the plane z = `z` cuts the mesh, as pairs of (x, y) points, oriented by
    /// the triangles' winding so the solid lies on the left (counter-clockwise around material).
    pub fn cross_section(&self, z: f64) -> Vec<[[f64; 2]; 2]> {
        let mut out = Vec::new();
        for i in 0..self.triangles.len() {
            let p = self.triangle(i);
            let n = (p[1] - p[0]).cross(&(p[2] - p[0]));
            let mut hits: Vec<[f64; 2]> = Vec::with_capacity(2);
            for (a, b) in [(0, 1), (1, 2), (2, 0)] {
                let (za, zb) = (p[a].z - z, p[b].z - z);
                // Half-open test: a vertex exactly on the plane counts as above, so each crossing is counted once.
                if (za < 0.0) != (zb < 0.0) {
                    let t = za / (za - zb);
                    hits.push([
                        p[a].x + t * (p[b].x - p[a].x),
                        p[a].y + t * (p[b].y - p[a].y),
                    ]);
                }
            }
            if hits.len() == 2 {
                // Along z x n: with the outward normal n on the right, the inside is on the left.
                let (tx, ty) = (-n.y, n.x);
                let (a, b) = (hits[0], hits[1]);
                if (b[0] - a[0]) * tx + (b[1] - a[1]) * ty >= 0.0 {
                    out.push([a, b]);
                } else {
                    out.push([b, a]);
                }
            }
        }
        out
    }
}

/// The segments on the boundary of the section's inside ([`planar::segments::inside_robust`]):
/// inside on one side and outside on the other, `offset` away ([`planar::segments::on_boundary`]),
/// tested in parallel. Faces inside the object, where the parts of a visual mesh overlap, are not
/// part of its outline.
pub fn boundary_segments(segments: &[[[f64; 2]; 2]], offset: f64) -> Vec<[[f64; 2]; 2]> {
    use rayon::prelude::*;
    segments
        .par_iter()
        .filter(|s| on_boundary(segments, s, offset))
        .copied()
        .collect()
}

fn resolve(base: &Path, filename: &str) -> PathBuf {
    let f = filename.strip_prefix("file://").unwrap_or(filename);
    let p = Path::new(f);
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        base.join(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use planar::segments::{
        inside as inside_section, inside_robust as inside_section_robust, winding_number,
    };

    #[test]
    fn box_cross_section_is_its_rectangle() {
        let m = ColoredMesh::cuboid([0.2, 0.1, 0.05], DEFAULT_COLOR);
        let segs = m.cross_section(0.01);
        // Four side faces, two triangles each, each cut once.
        assert_eq!(segs.len(), 8);
        let xs: Vec<f64> = segs.iter().flat_map(|s| [s[0][0], s[1][0]]).collect();
        let ys: Vec<f64> = segs.iter().flat_map(|s| [s[0][1], s[1][1]]).collect();
        let max = |v: &[f64]| v.iter().cloned().fold(f64::MIN, f64::max);
        let min = |v: &[f64]| v.iter().cloned().fold(f64::MAX, f64::min);
        assert!((max(&xs) - 0.1).abs() < 1e-12 && (min(&xs) + 0.1).abs() < 1e-12);
        assert!((max(&ys) - 0.05).abs() < 1e-12 && (min(&ys) + 0.05).abs() < 1e-12);
        assert!(inside_section(&segs, 0.0, 0.0));
        assert!(inside_section(&segs, 0.099, 0.049));
        assert!(!inside_section(&segs, 0.101, 0.0));
        assert!(!inside_section(&segs, 0.0, -0.051));
        // Above the box there is nothing.
        assert!(m.cross_section(0.03).is_empty());
        // Two overlapping boxes are their union, not their symmetric difference.
        let mut two = m.clone();
        two.append(&m, &Isometry3::translation(0.05, 0.0, 0.0));
        let segs2 = two.cross_section(0.01);
        assert!(
            inside_section(&segs2, 0.0, 0.0)
                && inside_section(&segs2, 0.12, 0.0)
                && !inside_section(&segs2, 0.16, 0.0)
        );
        assert!(
            inside_section_robust(&segs2, 0.0, 0.0)
                && inside_section_robust(&segs2, 0.12, 0.0)
                && !inside_section_robust(&segs2, 0.16, 0.0)
        );
        assert!(
            (winding_number(&segs2, 0.0, 0.0) - 2.0).abs() < 1e-9
                && (winding_number(&segs2, 0.12, 0.0) - 1.0).abs() < 1e-9
        );
        // Its outline leaves out the face of each box inside the other (x = 0.1 of the first, x = -0.05
        // of the second): 16 segments less those two faces' four.
        let outline = boundary_segments(&segs2, 1e-4);
        assert_eq!(outline.len(), 12, "{outline:?}");
        let on_face =
            |s: &[[f64; 2]; 2], x: f64| (s[0][0] - x).abs() < 1e-9 && (s[1][0] - x).abs() < 1e-9;
        assert!(
            outline
                .iter()
                .all(|s| !on_face(s, 0.1) && !on_face(s, -0.05)),
            "{outline:?}"
        );
        // With one side's segments missing (a gap), the winding number still finds the box.
        let gapped: Vec<_> = segs
            .iter()
            .filter(|s| !(s[0][0] < -0.099 && s[1][0] < -0.099))
            .copied()
            .collect();
        assert_eq!(gapped.len(), segs.len() - 2);
        assert!(
            inside_section_robust(&gapped, 0.0, 0.0) && inside_section_robust(&gapped, 0.05, 0.02)
        );
        assert!(
            !inside_section_robust(&gapped, -0.15, 0.0)
                && !inside_section_robust(&gapped, 0.15, 0.0)
        );
        assert!((0..8).all(|k| inside_section_robust(&gapped, -0.09 + 0.025 * k as f64, 0.01)));
        assert!((0..8).all(|k| inside_section_robust(&segs, -0.09 + 0.025 * k as f64, 0.01)));
        // The area by sampling agrees with 0.2 x 0.1.
        let n = 200;
        let mut hits = 0;
        for i in 0..n {
            for j in 0..n {
                let (x, y) = (
                    -0.15 + 0.3 * (i as f64 + 0.5) / n as f64,
                    -0.15 + 0.3 * (j as f64 + 0.5) / n as f64,
                );
                hits += inside_section(&segs, x, y) as usize;
            }
        }
        let area = hits as f64 * (0.3 / n as f64).powi(2);
        assert!((area - 0.02).abs() < 2e-4, "{area}");
    }
}
