//! How a model is trained: the settings training reads and the model file's sidecar records
//! (apart from both, so the model's file format and the training loop each depend on it and
//! not on each other).
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    pub epochs: usize,
    pub learning_rate: f64,
    pub batch_size: usize,
    /// Share of the trajectories held out for validation.
    pub val_fraction: f64,
    pub seed: u64,
    pub hidden: Vec<usize>,
    /// Train and validate the model on the pushes that did not tip the object only (its tip
    /// head still sees them all): the model then predicts the pushes a planner that avoids
    /// tipping makes, not their average with the tipped ones.
    /// (Written only when set, so the sidecars of models trained on every push stay as before.)
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub leave_out_tipped: bool,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            epochs: 1000,
            learning_rate: 1e-3,
            batch_size: 128,
            val_fraction: 0.2,
            seed: 1,
            hidden: vec![100, 100, 100],
            leave_out_tipped: false,
        }
    }
}
