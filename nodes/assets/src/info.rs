//! What every stage knows of an object besides its meshes: `<data>/objects/<name>/object.json`,
//! written by `nerfpush assets`, and where the data directory is.
use crate::{Error, Result};
use std::path::{Path, PathBuf};

/// The data directory (assets, datasets, models): `$NERFPUSH_DATA`, else `./data`.
pub fn data_dir() -> PathBuf {
    std::env::var_os("NERFPUSH_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("data"))
}

pub fn object_dir(data: &Path, name: &str) -> PathBuf {
    data.join("objects").join(name)
}

/// What the renderer, the simulator and the surface need to know of an object besides its URDF.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectInfo {
    pub name: String,
    pub urdf: String,
    pub mass_kg: f64,
    /// Height of the centre of mass (the object frame's origin) above the table when resting.
    pub com_height_m: f64,
    /// Extents along the object frame's x, y and z when resting (m).
    pub extents_m: [f64; 3],
    /// World height where the surface is sliced, and the finger tip's height while pushing.
    pub slice_z_m: f64,
    pub push_z_m: f64,
    pub source: String,
    pub license: String,
}

impl ObjectInfo {
    /// The object as `nerfpush assets` wrote it: `<data>/objects/<name>/object.json`.
    pub fn load(data: &Path, name: &str) -> Result<ObjectInfo> {
        let path = object_dir(data, name).join("object.json");
        if !path.exists() {
            return Err(Error::UnknownObject {
                name: name.into(),
                path,
            });
        }
        let text = std::fs::read_to_string(&path).map_err(|cause| Error::Io {
            what: "reading".into(),
            path: path.clone(),
            cause,
        })?;
        serde_json::from_str(&text).map_err(|cause| Error::Parse { path, cause })
    }

    pub fn urdf_path(&self, data: &Path) -> PathBuf {
        object_dir(data, &self.name).join(&self.urdf)
    }

    /// The object's height when resting.
    pub fn height_m(&self) -> f64 {
        self.extents_m[2]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_or_misspelt_object_file_is_a_clear_error() {
        let dir = tempfile::tempdir().unwrap();
        let e = ObjectInfo::load(dir.path(), "cube").unwrap_err();
        assert!(format!("{e:#}").contains("run `nerfpush assets`"), "{e:#}");
        std::fs::create_dir_all(object_dir(dir.path(), "cube")).unwrap();
        std::fs::write(
            object_dir(dir.path(), "cube").join("object.json"),
            r#"{"name": "cube", "urdff": "x"}"#,
        )
        .unwrap();
        let e = ObjectInfo::load(dir.path(), "cube").unwrap_err();
        assert!(format!("{e:#}").contains("urdff"), "{e:#}");
    }
}
