//! A model directory: the weights and occupancy grid as safetensors (`WEIGHTS_FILE`) and the JSON
//! sidecar (`SIDECAR_FILE`: format, configuration, frame mapping, training log); saving and loading
//! them, with the checks that name the file at fault.
use crate::camera::FrameMap;
use crate::model::{ModelConfig, Nerf};
use crate::settings::{LogEntry, TrainConfig};
use crate::{Error, Result};
use candle_core::{DType, Device, Tensor};
use serde::{Deserialize, Serialize};
use std::path::Path;

pub const WEIGHTS_FILE: &str = "model.safetensors";
pub const SIDECAR_FILE: &str = "model.json";
pub(crate) const FORMAT: &str = "nerfpush-ngp-1";

/// Everything the sidecar records of how a model was made: its architecture and the settings of the
/// run that trained it. In `model.json` the two are one flat object (`FlatConfig`), the layout the
/// file has always had, so existing model directories load unchanged.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(from = "FlatConfig", into = "FlatConfig")]
pub struct NerfConfig {
    pub model: ModelConfig,
    pub train: TrainConfig,
}

impl NerfConfig {
    pub fn validate(&self) -> Result<()> {
        self.model.validate()?;
        self.train.validate()
    }
}

/// The `config` object of `model.json`, key for key, in its order; keys missing from a file take
/// the defaults, and unknown keys are refused.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct FlatConfig {
    levels: usize,
    features_per_level: usize,
    log2_table_size: u32,
    base_resolution: u32,
    max_resolution: u32,
    hidden: usize,
    geo_features: usize,
    grid_resolution: usize,
    steps_per_diagonal: usize,
    target_samples: usize,
    density_bias: f32,
    solid_prior_weight: f64,
    solid_prior_depth_steps: f32,
    solid_prior_max_depth: f32,
    haze_weight: f64,
    alpha_weight: f64,
    photo_weight: f64,
    carve_fraction: f64,
    edge_fraction: f64,
    time_schedule: bool,
    prune_floaters: bool,
    lr: f64,
    steps: usize,
    max_seconds: f64,
    seed: u64,
}

impl Default for FlatConfig {
    fn default() -> Self {
        NerfConfig::default().into()
    }
}

impl From<NerfConfig> for FlatConfig {
    fn from(c: NerfConfig) -> Self {
        let ModelConfig {
            levels,
            features_per_level,
            log2_table_size,
            base_resolution,
            max_resolution,
            hidden,
            geo_features,
            grid_resolution,
            steps_per_diagonal,
            density_bias,
        } = c.model;
        let TrainConfig {
            target_samples,
            solid_prior_weight,
            solid_prior_depth_steps,
            solid_prior_max_depth,
            haze_weight,
            alpha_weight,
            photo_weight,
            carve_fraction,
            edge_fraction,
            time_schedule,
            prune_floaters,
            lr,
            steps,
            max_seconds,
            seed,
        } = c.train;
        FlatConfig {
            levels,
            features_per_level,
            log2_table_size,
            base_resolution,
            max_resolution,
            hidden,
            geo_features,
            grid_resolution,
            steps_per_diagonal,
            target_samples,
            density_bias,
            solid_prior_weight,
            solid_prior_depth_steps,
            solid_prior_max_depth,
            haze_weight,
            alpha_weight,
            photo_weight,
            carve_fraction,
            edge_fraction,
            time_schedule,
            prune_floaters,
            lr,
            steps,
            max_seconds,
            seed,
        }
    }
}

impl From<FlatConfig> for NerfConfig {
    fn from(f: FlatConfig) -> Self {
        let FlatConfig {
            levels,
            features_per_level,
            log2_table_size,
            base_resolution,
            max_resolution,
            hidden,
            geo_features,
            grid_resolution,
            steps_per_diagonal,
            target_samples,
            density_bias,
            solid_prior_weight,
            solid_prior_depth_steps,
            solid_prior_max_depth,
            haze_weight,
            alpha_weight,
            photo_weight,
            carve_fraction,
            edge_fraction,
            time_schedule,
            prune_floaters,
            lr,
            steps,
            max_seconds,
            seed,
        } = f;
        NerfConfig {
            model: ModelConfig {
                levels,
                features_per_level,
                log2_table_size,
                base_resolution,
                max_resolution,
                hidden,
                geo_features,
                grid_resolution,
                steps_per_diagonal,
                density_bias,
            },
            train: TrainConfig {
                target_samples,
                solid_prior_weight,
                solid_prior_depth_steps,
                solid_prior_max_depth,
                haze_weight,
                alpha_weight,
                photo_weight,
                carve_fraction,
                edge_fraction,
                time_schedule,
                prune_floaters,
                lr,
                steps,
                max_seconds,
                seed,
            },
        }
    }
}

/// The JSON sidecar next to the weights.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sidecar {
    pub format: String,
    pub config: NerfConfig,
    pub frame: FrameMap,
    pub dataset: String,
    pub train_seconds: f64,
    pub steps: usize,
    pub log: Vec<LogEntry>,
}

impl Nerf {
    pub fn save(&self, dir: &Path, sidecar: &Sidecar) -> Result<()> {
        std::fs::create_dir_all(dir).map_err(|cause| Error::Io {
            what: "creating model directory".into(),
            path: dir.to_path_buf(),
            cause,
        })?;
        let mut tensors: Vec<(String, Tensor)> = Self::NAMES
            .iter()
            .zip(self.vars())
            .map(|(n, v)| (n.to_string(), v.as_tensor().clone()))
            .collect();
        tensors.push((
            "occupancy_grid".into(),
            Tensor::from_vec(self.grid.clone(), self.grid.len(), &self.device)?,
        ));
        let map: std::collections::HashMap<String, Tensor> = tensors.into_iter().collect();
        let weights = dir.join(WEIGHTS_FILE);
        candle_core::safetensors::save(&map, &weights).map_err(|cause| Error::Weights {
            message: format!("writing {}", weights.display()),
            cause,
        })?;
        let side = dir.join(SIDECAR_FILE);
        std::fs::write(&side, serde_json::to_string_pretty(sidecar)?).map_err(|cause| {
            Error::Io {
                what: "writing".into(),
                path: side.clone(),
                cause,
            }
        })?;
        Ok(())
    }

    pub fn load(dir: &Path, device: &Device) -> Result<(Nerf, Sidecar)> {
        let side_path = dir.join(SIDECAR_FILE);
        let text = std::fs::read_to_string(&side_path).map_err(|cause| Error::Input {
            path: side_path.clone(),
            hint: "is --model a directory written by `nerfpush nerf train`?",
            cause,
        })?;
        let sidecar: Sidecar = serde_json::from_str(&text).map_err(|cause| Error::Parse {
            path: side_path.clone(),
            expected: "a valid model sidecar",
            cause,
        })?;
        if sidecar.format != FORMAT {
            return Err(Error::Format {
                path: side_path,
                message: format!("format {:?}, this build reads {FORMAT:?}", sidecar.format),
            });
        }
        let config = &sidecar.config;
        let mut nerf = config
            .validate()
            .and_then(|()| {
                Nerf::new(
                    config.model.clone(),
                    sidecar.frame.clone(),
                    config.train.seed,
                    device,
                )
            })
            .map_err(|cause| Error::Sidecar {
                path: side_path.clone(),
                cause: Box::new(cause),
            })?;
        let weights = dir.join(WEIGHTS_FILE);
        let map =
            candle_core::safetensors::load(&weights, device).map_err(|cause| Error::Weights {
                message: format!("reading weights {} (missing or corrupt)", weights.display()),
                cause,
            })?;
        let bad = |message: String| Error::Format {
            path: weights.clone(),
            message,
        };
        for (name, var) in Self::NAMES.iter().zip(nerf.vars()) {
            let t = map
                .get(*name)
                .ok_or_else(|| bad(format!("no tensor {name:?}")))?;
            if t.dims() != var.dims() || t.dtype() != DType::F32 {
                return Err(bad(format!(
                    "tensor {name:?} is {:?} {:?}, the sidecar's config needs {:?} f32",
                    t.dims(),
                    t.dtype(),
                    var.dims()
                )));
            }
            let v = t.flatten_all()?.to_vec1::<f32>()?;
            if v.iter().any(|x| !x.is_finite()) {
                return Err(bad(format!("tensor {name:?} has non-finite values")));
            }
            var.set(t)?;
        }
        let grid = map
            .get("occupancy_grid")
            .ok_or_else(|| bad("no occupancy_grid".into()))?;
        let grid = grid.to_vec1::<f32>().map_err(|cause| Error::Weights {
            message: format!("{}: bad occupancy_grid", weights.display()),
            cause,
        })?;
        if grid.len() != nerf.grid.len() {
            return Err(bad(format!(
                "occupancy grid has {} cells, expected {}",
                grid.len(),
                nerf.grid.len()
            )));
        }
        nerf.grid = grid;
        Ok((nerf, sidecar))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The `config` object of a model.json written before the architecture and the training
    /// settings were apart (every key, none at its default): it reads into the right halves and
    /// writes back key for key, in the same order.
    #[test]
    fn model_json_written_before_the_split_reads_and_writes_back_the_same() {
        let old = r#"{"levels":8,"features_per_level":4,"log2_table_size":14,"base_resolution":12,"max_resolution":256,"hidden":32,"geo_features":8,"grid_resolution":32,"steps_per_diagonal":256,"target_samples":8192,"density_bias":2.5,"solid_prior_weight":0.004,"solid_prior_depth_steps":3.0,"solid_prior_max_depth":0.5,"haze_weight":0.25,"alpha_weight":0.2,"photo_weight":0.1,"carve_fraction":0.24,"edge_fraction":0.4,"time_schedule":true,"prune_floaters":false,"lr":0.02,"steps":3000,"max_seconds":120.0,"seed":7}"#;
        let c: NerfConfig = serde_json::from_str(old).unwrap();
        let model = ModelConfig {
            levels: 8,
            features_per_level: 4,
            log2_table_size: 14,
            base_resolution: 12,
            max_resolution: 256,
            hidden: 32,
            geo_features: 8,
            grid_resolution: 32,
            steps_per_diagonal: 256,
            density_bias: 2.5,
        };
        assert_eq!(c.model, model);
        let train = TrainConfig {
            target_samples: 8192,
            solid_prior_weight: 0.004,
            solid_prior_depth_steps: 3.0,
            solid_prior_max_depth: 0.5,
            haze_weight: 0.25,
            alpha_weight: 0.2,
            photo_weight: 0.1,
            carve_fraction: 0.24,
            edge_fraction: 0.4,
            time_schedule: true,
            prune_floaters: false,
            lr: 0.02,
            steps: 3000,
            max_seconds: 120.0,
            seed: 7,
        };
        assert_eq!(c.train, train);
        assert_eq!(serde_json::to_string(&c).unwrap(), old);
        // Keys left out take the defaults; unknown keys are refused, as before.
        let partial: NerfConfig = serde_json::from_str(r#"{"levels": 8, "steps": 10}"#).unwrap();
        assert_eq!(
            partial,
            NerfConfig {
                model: ModelConfig {
                    levels: 8,
                    ..Default::default()
                },
                train: TrainConfig {
                    steps: 10,
                    ..Default::default()
                }
            }
        );
        let err = serde_json::from_str::<NerfConfig>(r#"{"levels": 8, "alpha_wieght": 0.1}"#)
            .unwrap_err()
            .to_string();
        assert!(err.contains("alpha_wieght"), "{err}");
    }
}
