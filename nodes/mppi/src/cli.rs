//! The node's command line and the settings it resolves to (the config file, then the flags, then
//! the model's r_g), shared by the node and `nerfpush replay-check`, so that a replay runs with
//! exactly the settings the recorded node had.
use crate::{EpisodeConfig, Error, MppiConfig, Result};
use clap::Parser;
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(
    name = "mppi",
    about = "MPPI over the learned push dynamics: /goal_pose and /push_to_goal"
)]
pub struct Args {
    /// The dynamics model to roll out through in process (the fast path): the directory the
    /// dynamics node serves.
    #[arg(long, conflicts_with = "remote")]
    pub model: Option<PathBuf>,
    /// Roll out through /dynamics/predict instead (the graph path), asking for this model.
    #[arg(long, value_name = "absolute|residual")]
    pub remote: Option<String>,
    /// MPPI and episode settings (YAML or JSON: samples, horizon_steps, temperature, noise_sigma,
    /// terminal_weight, iterations, seed; max_pushes, position_tolerance_m, angle_tolerance_rad,
    /// max_refusals). The command line's values win.
    #[arg(long)]
    pub config: Option<PathBuf>,
    #[arg(long)]
    pub samples: Option<usize>,
    #[arg(long)]
    pub horizon: Option<usize>,
    #[arg(long)]
    pub seed: Option<u64>,
    /// r_g of the cost (default: the model's, from its contour).
    #[arg(long)]
    pub r_g: Option<f64>,
}

#[derive(Debug, Default, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConfigFile {
    #[serde(default)]
    pub mppi: Option<MppiConfig>,
    #[serde(default)]
    pub episode: Option<EpisodeConfig>,
}

/// What the arguments resolve to.
pub struct Resolved {
    pub mppi: MppiConfig,
    pub episode: EpisodeConfig,
    /// The in-process predictor (the fast path); `None` with `--remote`.
    pub local: Option<crate::controller::Local>,
}

impl Args {
    pub fn resolve(&self) -> Result<Resolved> {
        let file: ConfigFile = match &self.config {
            Some(p) => graph::config::load(p)?,
            None => ConfigFile::default(),
        };
        let mut cfg = file.mppi.unwrap_or_default();
        let episode = file.episode.unwrap_or_default();
        if let Some(k) = self.samples {
            cfg.samples = k;
        }
        if let Some(h) = self.horizon {
            cfg.horizon_steps = h;
        }
        if let Some(s) = self.seed {
            cfg.seed = s;
        }
        let local = match &self.model {
            Some(dir) => {
                let (p, side) =
                    dynamics::Predictor::load(dir).map_err(dynamics::Error::from)?;
                cfg.r_g = side.r_g;
                let tip = if dynamics::TipHead::exists(dir) {
                    Some(dynamics::TipHead::load(dir).map_err(dynamics::Error::from)?.0)
                } else {
                    None
                };
                Some(crate::controller::Local::new(p, tip))
            }
            None if self.remote.is_some() => None,
            None => return Err(Error::Invalid("give the model to roll out through: --model DIR (in process) or --remote absolute|residual (through /dynamics/predict)".into())),
        };
        if let Some(r) = self.r_g {
            cfg.r_g = r;
        }
        if !(cfg.r_g.is_finite() && cfg.r_g > 0.0) {
            return Err(Error::Invalid(format!("r_g = {} is not a radius", cfg.r_g)));
        }
        Ok(Resolved {
            mppi: cfg,
            episode,
            local,
        })
    }
}
