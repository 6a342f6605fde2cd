//! dynamics: the report's learned single-step SE(2) push dynamics (Sec. III-C). It owns the
//! transitions read from bags ([`data`]), the absolute and residual models and their files
//! ([`model`]), the training settings ([`config`]), training with candle ([`train`]), fast
//! batched prediction ([`predictor`]; its fused kernels `avx512` and `avx2` over `tiles`), the losses and open-loop errors ([`eval`]), the loss-curve
//! PNG ([`figure`]), the dynamics node's logic ([`node`]) and the node on DDS ([`server`]).
#[cfg(target_arch = "x86_64")]
pub mod avx2;
#[cfg(target_arch = "x86_64")]
pub mod avx512;
pub mod config;
pub mod data;
mod error;
pub mod eval;
pub mod figure;
pub mod model;
pub mod node;
pub mod predictor;
pub mod server;
#[cfg(target_arch = "x86_64")]
pub mod tiles;
pub mod tip;
pub mod train;

pub use config::TrainConfig;
pub use error::{Error, Result};
pub use model::{Architecture, ModelKind};
pub use predictor::Predictor;
pub use tip::TipHead;

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

/// What training a model gave.
#[derive(Debug, Clone, serde::Serialize)]
pub struct FitReport {
    pub kind: ModelKind,
    /// The last epoch's losses over the whole training and validation sets.
    pub train_loss: f64,
    pub val_loss: f64,
    /// 5-push open-loop predictions on the validation trajectories.
    pub open_loop: eval::OpenLoop,
    pub train_seconds: f64,
    pub train_transitions: usize,
    pub val_transitions: usize,
    pub r_g: f64,
    pub data: data::DataSummary,
    /// The tip head trained beside the model on the same split ([`tip`]), scored on the
    /// validation trajectories.
    pub tip: Option<tip::TipScore>,
    pub out: PathBuf,
}

/// Reads the bags, trains `kind` and writes the model directory `out` (weights, sidecar with the
/// loss curves, and their PNG). r_g comes from the bags' contour unless given.
pub fn fit(
    bags: &[PathBuf],
    kind: ModelKind,
    cfg: &TrainConfig,
    r_g: Option<f64>,
    out: &Path,
    progress: impl FnMut(&model::Epoch),
) -> Result<FitReport> {
    fit_until(bags, kind, cfg, r_g, out, &AtomicBool::new(false), progress)
}

/// [`fit`], stopped with an error (and nothing written) once `stop` is set (a Ctrl-C's flag).
pub fn fit_until(
    bags: &[PathBuf],
    kind: ModelKind,
    cfg: &TrainConfig,
    r_g: Option<f64>,
    out: &Path,
    stop: &AtomicBool,
    progress: impl FnMut(&model::Epoch),
) -> Result<FitReport> {
    let (transitions, summary) = data::load(bags)?;
    let r_g = r_g.or(summary.r_g).ok_or_else(|| {
        Error::Invalid("the bags hold no /surface/contour to take r_g from; give it (--r-g)".into())
    })?;
    let (train_set, val_set) = data::split(&transitions, cfg.val_fraction, cfg.seed);
    let (model_train, model_val): (Vec<_>, Vec<_>) = if cfg.leave_out_tipped {
        (
            train_set.iter().filter(|t| !t.tipped).copied().collect(),
            val_set.iter().filter(|t| !t.tipped).copied().collect(),
        )
    } else {
        (train_set.clone(), val_set.clone())
    };
    let trained = train::train_until(kind, &model_train, &model_val, r_g, cfg, stop, progress)?;
    let last = *trained
        .curve
        .last()
        .ok_or_else(|| Error::Invalid("no epochs".into()))?;
    let sidecar = model::Sidecar {
        format: model::FORMAT.into(),
        architecture: Architecture {
            kind,
            hidden: cfg.hidden.clone(),
        },
        normalisation: trained.normalisation.clone(),
        r_g,
        train: cfg.clone(),
        data: summary.clone(),
        train_transitions: model_train.len(),
        val_transitions: model_val.len(),
        train_seconds: trained.seconds,
        curve: trained.curve.clone(),
    };
    trained.weights.save(out, &sidecar)?;
    let curve_path = out.join(model::CURVE_FILE);
    figure::draw(&trained.curve)
        .save(&curve_path)
        .map_err(|cause| Error::Png {
            path: curve_path,
            cause,
        })?;
    let mut p = Predictor::new(&trained.weights, &sidecar);
    let open_loop = eval::open_loop(&mut p, &model_val, 5);
    let (head, tip_side) = tip::train_tip(&train_set, &val_set, cfg, stop)?;
    head.save(out, &tip_side)?;
    Ok(FitReport {
        kind,
        train_loss: last.train_loss,
        val_loss: last.val_loss,
        open_loop,
        train_seconds: trained.seconds,
        train_transitions: model_train.len(),
        val_transitions: model_val.len(),
        r_g,
        data: summary,
        tip: tip_side.validation,
        out: out.to_path_buf(),
    })
}

/// Trains a tip head on `bags` (the split [`fit`] makes with `cfg`'s seed) and writes it into the
/// model directory `out`, beside the model there; its sidecar is returned.
pub fn fit_tip(
    bags: &[PathBuf],
    cfg: &TrainConfig,
    out: &Path,
    stop: &AtomicBool,
) -> Result<tip::TipSidecar> {
    let (transitions, _) = data::load(bags)?;
    let (train_set, val_set) = data::split(&transitions, cfg.val_fraction, cfg.seed);
    let (head, side) = tip::train_tip(&train_set, &val_set, cfg, stop)?;
    head.save(out, &side)?;
    Ok(side)
}
