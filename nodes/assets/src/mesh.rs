//! Triangle meshes in metres: loading (STL, COLLADA), the cube, volume, and binary STL output.
use crate::{Error, Result};
use parry3d::mass_properties::MassProperties;
use parry3d::math::Vector;
use std::path::Path;

/// A closed triangle mesh in metres.
#[derive(Debug, Clone)]
pub struct TriMesh {
    pub vertices: Vec<Vector>,
    pub indices: Vec<[u32; 3]>,
}

impl TriMesh {
    pub fn load(path: &Path) -> Result<TriMesh> {
        let scene = mesh_loader::Loader::default()
            .merge_meshes(true)
            .load(path)
            .map_err(|cause| Error::Io {
                what: "loading mesh".into(),
                path: path.to_path_buf(),
                cause,
            })?;
        let mut m = TriMesh {
            vertices: Vec::new(),
            indices: Vec::new(),
        };
        for mesh in scene.meshes {
            let base = m.vertices.len() as u32;
            m.vertices
                .extend(mesh.vertices.iter().map(|v| Vector::new(v[0], v[1], v[2])));
            m.indices.extend(
                mesh.faces
                    .iter()
                    .map(|f| [f[0] + base, f[1] + base, f[2] + base]),
            );
        }
        if m.indices.is_empty() {
            return Err(Error::Invalid(format!(
                "mesh {} has no triangles",
                path.display()
            )));
        }
        Ok(m)
    }

    /// An axis-aligned box centred at the origin.
    pub fn cuboid(size: [f32; 3]) -> TriMesh {
        let (vertices, indices) =
            parry3d::shape::Cuboid::new(Vector::new(size[0] / 2.0, size[1] / 2.0, size[2] / 2.0))
                .to_trimesh();
        TriMesh { vertices, indices }
    }

    pub fn volume(&self) -> f32 {
        MassProperties::from_trimesh(1.0, &self.vertices, &self.indices).mass()
    }
}

/// Binary STL (what rapier3d-urdf and mesh-loader read).
pub fn write_stl(m: &TriMesh, path: &Path) -> Result<()> {
    let mut bytes = vec![0u8; 80];
    bytes.extend_from_slice(&(m.indices.len() as u32).to_le_bytes());
    for t in &m.indices {
        let (a, b, c) = (
            m.vertices[t[0] as usize],
            m.vertices[t[1] as usize],
            m.vertices[t[2] as usize],
        );
        let n = (b - a).cross(c - a).normalize_or_zero();
        for v in [n, a, b, c] {
            for x in [v.x, v.y, v.z] {
                bytes.extend_from_slice(&x.to_le_bytes());
            }
        }
        bytes.extend_from_slice(&[0, 0]);
    }
    std::fs::write(path, bytes).map_err(|cause| Error::Io {
        what: "writing".into(),
        path: path.to_path_buf(),
        cause,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stl_writer_round_trips_through_mesh_loader() {
        let dir = tempfile::tempdir().unwrap();
        let m = TriMesh::cuboid([0.1, 0.1, 0.1]);
        let p = dir.path().join("c.stl");
        write_stl(&m, &p).unwrap();
        let back = TriMesh::load(&p).unwrap();
        assert!((back.volume() - 0.001).abs() < 1e-8);
    }

    #[test]
    fn a_missing_mesh_is_an_error_that_names_it() {
        let dir = tempfile::tempdir().unwrap();
        let e = TriMesh::load(&dir.path().join("missing.stl")).unwrap_err();
        assert!(format!("{e:#}").contains("missing.stl"));
    }
}
