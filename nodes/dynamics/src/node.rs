//! The dynamics node's logic, without DDS: a PredictBatch request in, its response out.
use crate::model::ModelKind;
use crate::predictor::Predictor;
use crate::tip::TipHead;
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
    /// Loads the model directories (one model per kind; the first is the default), each with its
    /// tip head where the directory has one.
    pub fn load(dirs: &[std::path::PathBuf]) -> crate::Result<Models> {
        let mut models = Vec::new();
        let mut tips = Vec::new();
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
            let tip = if TipHead::exists(d) {
                let (head, side) = TipHead::load(d)?;
                match &side.validation {
                    Some(v) => tracing::info!(
                        "{}: tip head, validation AUC {}, cross entropy {:.3} (base rate {:.3}: {:.3})",
                        d.display(),
                        v.auc.map_or("-".to_string(), |a| format!("{a:.3}")),
                        v.bce,
                        side.base_rate,
                        v.bce_base_rate
                    ),
                    None => tracing::info!("{}: tip head (not validated)", d.display()),
                }
                Some(head)
            } else {
                None
            };
            models.push((p.kind(), p));
            tips.push(tip);
        }
        Ok(Models { models, tips })
    }
}

pub struct Models {
    pub models: Vec<(ModelKind, Predictor)>,
    /// Each model's tip head, where its directory has one: the response's `tip_probabilities`.
    pub tips: Vec<Option<TipHead>>,
}

/// The largest batch one request may ask for.
pub const MAX_BATCH: usize = 1_000_000;

/// A request that passed the checks: the model it asks for (an index into
/// [`Models::models`]) and its pairs.
struct Accepted {
    model: usize,
    states: Vec<Pose2>,
    actions: Vec<PushAction>,
    /// The request asked for tip probabilities.
    tips: bool,
}

impl Models {
    /// Answers one request: every (state, action) predicted by the model it names (or the
    /// default), every action from the origin where it has no states, and the tip head's
    /// probabilities where it asks for them and the model has one; lengths that differ, NaN,
    /// actions out of range and unknown models get `success = false` and the reason.
    pub fn answer(&mut self, req: &PredictBatchRequest) -> PredictBatchResponse {
        self.answer_many(&[req])
            .pop()
            .expect("one response per request")
    }

    /// Answers several requests at once, one response each, in order: each as
    /// [`Self::answer`] would, but the accepted pairs of all the requests that name one model go
    /// through it in one batch. A row's prediction does not depend on the rows beside it (each
    /// is its own row of the kernels' tiles, a tile's spare rows zeros), so the answers are bit
    /// for bit those of one request at a time; a client that sends its batch as several requests
    /// at once (mppi's graph path) pays for one pass instead of one per request.
    pub fn answer_many(&mut self, reqs: &[&PredictBatchRequest]) -> Vec<PredictBatchResponse> {
        let checked: Vec<Result<Accepted, String>> = reqs.iter().map(|r| self.check(r)).collect();
        let mut next: Vec<Vec<Pose2>> = vec![Vec::new(); reqs.len()];
        let mut tips: Vec<Vec<f32>> = vec![Vec::new(); reqs.len()];
        for (m, ((_, p), tip)) in self.models.iter_mut().zip(&self.tips).enumerate() {
            let mine: Vec<&Accepted> = checked
                .iter()
                .filter_map(|c| c.as_ref().ok())
                .filter(|a| a.model == m)
                .collect();
            if mine.is_empty() {
                continue;
            }
            let states: Vec<Pose2> = mine.iter().flat_map(|a| a.states.iter().copied()).collect();
            let actions: Vec<PushAction> = mine
                .iter()
                .flat_map(|a| a.actions.iter().copied())
                .collect();
            let mut all = p.predict(&states, &actions).into_iter();
            for (i, c) in checked.iter().enumerate() {
                if let Ok(a) = c {
                    if a.model == m {
                        next[i] = all.by_ref().take(a.states.len()).collect();
                        if let Some(head) = tip.as_ref().filter(|_| a.tips) {
                            tips[i] = head.probabilities(&a.actions);
                        }
                    }
                }
            }
        }
        checked
            .into_iter()
            .zip(next.into_iter().zip(tips))
            .map(|(c, (next, tip_probabilities))| match c {
                Ok(_) => PredictBatchResponse {
                    success: true,
                    message: format!("{} predictions", next.len()),
                    next_states: next.into_iter().map(Into::into).collect(),
                    tip_probabilities,
                },
                Err(message) => PredictBatchResponse {
                    success: false,
                    message,
                    next_states: Vec::new(),
                    tip_probabilities: Vec::new(),
                },
            })
            .collect()
    }

    /// The checks [`Self::answer`] makes: the request's pairs and model, or why it is refused.
    fn check(&self, req: &PredictBatchRequest) -> Result<Accepted, String> {
        if let Err(e) = req.validate() {
            return Err(format!("invalid request: {e}"));
        }
        // No states: every action from the origin.
        if !req.states.is_empty() && req.states.len() != req.actions.len() {
            return Err(format!(
                "{} states but {} actions",
                req.states.len(),
                req.actions.len()
            ));
        }
        if req.actions.len() > MAX_BATCH {
            return Err(format!(
                "{} pairs, more than {MAX_BATCH} in one request",
                req.actions.len()
            ));
        }
        let kind = match req.model.as_str() {
            "" => None,
            s => Some(s.parse::<ModelKind>()?),
        };
        let Some(model) = (match kind {
            None => (!self.models.is_empty()).then_some(0),
            Some(k) => self.models.iter().position(|(m, _)| *m == k),
        }) else {
            let have: Vec<String> = self.models.iter().map(|(k, _)| k.to_string()).collect();
            return Err(format!(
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
            return Err(format!("action {i}: {e}"));
        }
        let states = match req.states.is_empty() {
            true => vec![Pose2::IDENTITY; actions.len()],
            false => req.states.iter().map(Pose2::from).collect(),
        };
        Ok(Accepted {
            model,
            states,
            actions,
            tips: req.with_tip_probabilities,
        })
    }
}
