//! The dynamics node's logic, without DDS: a PredictBatch request in, its response out.
use crate::model::ModelKind;
use crate::predictor::Predictor;
use nerfpush_msgs::{PredictBatchRequest, PredictBatchResponse, Validate};
use planar::{Pose2, PushAction};

/// The loaded models: at least one; the first loaded is the default.
/// The node's command line (shared with `nerfpush replay-check`).
#[derive(clap::Parser, Debug)]
#[command(
    name = "dynamics",
    about = "Learned SE(2) push dynamics: /dynamics/predict"
)]
pub struct Args {
    /// Model directories from `nerfpush dynamics train` (the first is the default).
    #[arg(long = "model", required = true)]
    pub models: Vec<std::path::PathBuf>,
    /// Publish each call's request and response on `/dynamics/predict/_service_event` (rcl's
    /// service introspection, contents on), so that a recording keeps the calls and
    /// `nerfpush replay-check --node dynamics` can answer them again. Off by default, as in rcl.
    #[arg(long)]
    pub service_events: bool,
}

impl Models {
    /// Loads the model directories (one model per kind; the first is the default).
    pub fn load(dirs: &[std::path::PathBuf]) -> crate::Result<Models> {
        let mut models = Vec::new();
        for d in dirs {
            let (p, side) = Predictor::load(d)?;
            if models.iter().any(|(k, _)| *k == side.architecture.kind) {
                return Err(crate::Error::Invalid(format!(
                    "two {} models ({})",
                    side.architecture.kind,
                    d.display()
                )));
            }
            tracing::info!(
                "{}: {} model, hidden {:?}, r_g {:.4}, val loss {:.3e}",
                d.display(),
                side.architecture.kind,
                side.architecture.hidden,
                side.r_g,
                side.curve.last().map_or(f64::NAN, |e| e.val_loss)
            );
            models.push((p.kind(), p));
        }
        Ok(Models { models })
    }
}

pub struct Models {
    pub models: Vec<(ModelKind, Predictor)>,
}

/// The largest batch one request may ask for.
pub const MAX_BATCH: usize = 1_000_000;

impl Models {
    /// Answers one request: every (state, action) predicted by the model it names (or the
    /// default); lengths that differ, NaN, actions out of range and unknown models get
    /// `success = false` and the reason.
    pub fn answer(&mut self, req: &PredictBatchRequest) -> PredictBatchResponse {
        let refuse = |message: String| PredictBatchResponse {
            success: false,
            message,
            next_states: Vec::new(),
        };
        if let Err(e) = req.validate() {
            return refuse(format!("invalid request: {e}"));
        }
        if req.states.len() != req.actions.len() {
            return refuse(format!(
                "{} states but {} actions",
                req.states.len(),
                req.actions.len()
            ));
        }
        if req.states.len() > MAX_BATCH {
            return refuse(format!(
                "{} pairs, more than {MAX_BATCH} in one request",
                req.states.len()
            ));
        }
        let kind = match req.model.as_str() {
            "" => None,
            s => match s.parse::<ModelKind>() {
                Ok(k) => Some(k),
                Err(e) => return refuse(e),
            },
        };
        let Some((_, p)) = (match kind {
            None => self.models.first_mut(),
            Some(k) => self.models.iter_mut().find(|(m, _)| *m == k),
        }) else {
            let have: Vec<String> = self.models.iter().map(|(k, _)| k.to_string()).collect();
            return refuse(format!(
                "no {} model is loaded (loaded: {})",
                req.model,
                have.join(", ")
            ));
        };
        let actions: Vec<PushAction> = req.actions.iter().map(PushAction::from).collect();
        if let Some((i, e)) = actions
            .iter()
            .enumerate()
            .find_map(|(i, a)| a.check().err().map(|e| (i, e)))
        {
            return refuse(format!("action {i}: {e}"));
        }
        let states: Vec<Pose2> = req.states.iter().map(Pose2::from).collect();
        let next = p.predict(&states, &actions);
        PredictBatchResponse {
            success: true,
            message: format!("{} predictions", next.len()),
            next_states: next.into_iter().map(Into::into).collect(),
        }
    }
}
