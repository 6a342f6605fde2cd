//! Typed configuration files (YAML or JSON): a node's config struct derives `Deserialize` with
//! `#[serde(deny_unknown_fields)]`, so a misspelt key is an error that names the key and the file.
use anyhow::{Context, Result};
use serde::de::DeserializeOwned;
use std::path::Path;

/// The data directory (assets, datasets, models): `$NERFPUSH_DATA`, else `./data`.
pub fn data_dir() -> std::path::PathBuf {
    std::env::var_os("NERFPUSH_DATA").map(std::path::PathBuf::from).unwrap_or_else(|| std::path::PathBuf::from("data"))
}

/// What the renderer, the simulator and the surface need to know of an object besides its URDF.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectInfo {
    pub name: String,
    pub urdf: String,
    pub mass_kg: f64,
    /// Height of the centre of mass (the object frame's origin) above the table when resting.
    pub com_height_m: f64,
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
            anyhow::bail!("{} does not exist: unknown object {name:?} or assets not installed (run `nerfpush assets`)", path.display());
        }
        load(&path)
    }

    pub fn urdf_path(&self, data: &Path) -> std::path::PathBuf {
        object_dir(data, &self.name).join(&self.urdf)
    }
}

pub fn object_dir(data: &Path, name: &str) -> std::path::PathBuf {
    data.join("objects").join(name)
}

pub fn load<T: DeserializeOwned>(path: &Path) -> Result<T> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading config {}", path.display()))?;
    parse(&text).with_context(|| format!("in config {}", path.display()))
}

/// YAML is a superset of JSON, so one parser serves both.
pub fn parse<T: DeserializeOwned>(text: &str) -> Result<T> {
    Ok(serde_yaml::from_str(text)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, serde::Deserialize, PartialEq)]
    #[serde(deny_unknown_fields)]
    struct Example {
        horizon_steps: u32,
        #[serde(default = "default_len")]
        max_push_length_m: f64,
    }

    fn default_len() -> f64 {
        0.1
    }

    #[test]
    fn unknown_keys_are_rejected_by_name() {
        let err = parse::<Example>("horizon_steps: 5\nhorizon_step: 6\n").unwrap_err();
        assert!(format!("{err:#}").contains("horizon_step"), "{err:#}");
        assert_eq!(parse::<Example>("{\"horizon_steps\": 5}").unwrap(), Example { horizon_steps: 5, max_push_length_m: 0.1 });
        assert!(format!("{:#}", parse::<Example>("max_push_length_m: 1").unwrap_err()).contains("horizon_steps"));
    }
}
