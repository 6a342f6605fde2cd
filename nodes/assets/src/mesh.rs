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
    /// Every mesh of the file, merged here: merged by mesh-loader 0.1.13's own `merge_meshes`,
    /// the faces indexed the wrong vertices (link7.dae's 8 meshes: no index above 18,839 of its
    /// 36,246 vertices; its cylinder was in no triangle, V-HACD never saw it, and the simulator's
    /// link7 was 45 of its 85 mm tall).
    pub fn load(path: &Path) -> Result<TriMesh> {
        let scene = mesh_loader::Loader::default()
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
        let mut used = vec![false; m.vertices.len()];
        for i in m.indices.iter().flatten() {
            match used.get_mut(*i as usize) {
                Some(u) => *u = true,
                None => {
                    return Err(Error::Invalid(format!(
                        "mesh {}: a face indexes vertex {i} of {}",
                        path.display(),
                        m.vertices.len()
                    )))
                }
            }
        }
        if let Some(k) = used.iter().position(|u| !u) {
            tracing::debug!(
                "mesh {}: vertex {k} and {} more are in no face",
                path.display(),
                used.iter().filter(|u| !**u).count() - 1
            );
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
