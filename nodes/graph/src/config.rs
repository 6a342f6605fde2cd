//! Typed configuration files (YAML or JSON): a node's config struct derives `Deserialize` with
//! `#[serde(deny_unknown_fields)]`, so a misspelt key is an error that names the key and the file.
use crate::{Error, Result};
use serde::de::DeserializeOwned;
use std::path::Path;

pub fn load<T: DeserializeOwned>(path: &Path) -> Result<T> {
    let text = std::fs::read_to_string(path).map_err(|cause| Error::Io {
        what: "reading config".to_string(),
        path: path.to_path_buf(),
        cause,
    })?;
    serde_yaml::from_str(&text).map_err(|cause| Error::Parse {
        path: path.to_path_buf(),
        cause,
    })
}

/// YAML is a superset of JSON, so one parser serves both.
pub fn parse<T: DeserializeOwned>(text: &str) -> Result<T> {
    serde_yaml::from_str(text).map_err(Error::Yaml)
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
        assert_eq!(
            parse::<Example>("{\"horizon_steps\": 5}").unwrap(),
            Example {
                horizon_steps: 5,
                max_push_length_m: 0.1
            }
        );
        assert!(format!(
            "{:#}",
            parse::<Example>("max_push_length_m: 1").unwrap_err()
        )
        .contains("horizon_steps"));
    }
}
